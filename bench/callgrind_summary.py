"""Where the instructions go, from a callgrind output file.

Two views:
* by symbol (self cost), as callgrind_annotate prints it: with fat LTO most of the model is
  inlined into a few symbols, so this view is coarse;
* by source function, from the line tables (debug = "line-tables-only" in the harness build):
  every instruction is charged to the source line it came from, inlined or not, and the line
  to the Rust `fn` that encloses it in that file (found by scanning the file). Code of the
  standard library is grouped by its file; code without line information by its symbol.

Usage: python callgrind_summary.py CALLGRIND_OUT [--root REPO] [--top N] [--json]
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import re

_FN_RE = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:const\s+)?(?:unsafe\s+)?(?:extern\s+\"C\"\s+)?fn\s+([A-Za-z_][A-Za-z0-9_]*)")
_IMPL_RE = re.compile(r"^\s*impl(?:<[^>]*>)?\s+(?:([A-Za-z_][A-Za-z0-9_:<>]*)\s+for\s+)?([A-Za-z_][A-Za-z0-9_]*)")


def parse(path: str):
    """Self cost (first event) per (file, line, symbol); total; the event name."""
    tables = {"file": {}, "fn": {}, "ob": {}}
    kind_of = {"fl": "file", "fi": "file", "fe": "file", "cfl": "file", "cfi": "file",
               "fn": "fn", "cfn": "fn", "ob": "ob", "cob": "ob"}
    cost = collections.Counter()
    calls = collections.Counter()     # (caller file, call line, caller symbol, callee) -> inclusive
    total = None
    events = None
    cur_fl = cur_file = cur_fn = None
    callee = None
    last = 0
    skip_next = False

    def resolve(kind, val):
        val = val.strip()
        m = re.match(r"\((\d+)\)\s*(.*)", val)
        if not m:
            return val
        idx, name = m.group(1), m.group(2)
        if name:
            tables[kind][idx] = name
            return name
        return tables[kind].get(idx, f"({idx})")

    with open(path, errors="replace") as f:
        for raw in f:
            line = raw.rstrip("\n")
            if not line or line[0] == "#":
                continue
            c = line[0]
            if c.isdigit() or c in "+-*":
                parts = line.split()
                pos = parts[0]
                if pos == "*":
                    ln = last
                elif pos[0] in "+-":
                    ln = last + int(pos)
                else:
                    ln = int(pos)
                last = ln
                if skip_next:
                    skip_next = False
                    if len(parts) > 1:
                        calls[(cur_file, ln, cur_fn, callee)] += int(parts[1])
                    continue
                if len(parts) > 1:
                    cost[(cur_file, ln, cur_fn)] += int(parts[1])
                continue
            key, _, val = line.partition("=")
            if key in kind_of and _ == "=":
                name = resolve(kind_of[key], val)
                if key == "fl":
                    cur_fl = cur_file = name
                elif key in ("fi", "fe"):
                    cur_file = name
                elif key == "fn":
                    cur_fn = name
                    cur_file = cur_fl
                elif key == "cfn":
                    callee = name
                continue
            if line.startswith("calls="):
                skip_next = True
                continue
            if line.startswith("events:"):
                events = line.split(":", 1)[1].split()
            elif line.startswith("summary:") or line.startswith("totals:"):
                total = int(line.split(":", 1)[1].split()[0])
    if total is None:
        total = sum(cost.values())
    return cost, calls, total, (events or ["Ir"])[0]


_fn_cache: dict = {}


def enclosing_fn(path: str, line: int) -> str | None:
    """The `Type::fn` (or `fn`) whose definition precedes `line` in the Rust file `path`."""
    if path not in _fn_cache:
        defs = []
        impl = None
        try:
            with open(path, errors="replace") as f:
                for i, text in enumerate(f, 1):
                    m = _IMPL_RE.match(text)
                    if m and not text.lstrip().startswith("impl<'"):
                        impl = m.group(2) if not m.group(1) else f"{m.group(2)} as {m.group(1).split('::')[-1]}"
                    elif text.startswith("}"):
                        impl = None
                    m = _FN_RE.match(text)
                    if m:
                        defs.append((i, f"{impl}::{m.group(1)}" if impl and text.startswith("    ") else m.group(1)))
        except OSError:
            defs = None
        _fn_cache[path] = defs
    defs = _fn_cache[path]
    if not defs:
        return None
    best = None
    for i, name in defs:
        if i <= line:
            best = name
        else:
            break
    return best


def short_symbol(sym: str) -> str:
    sym = re.sub(r"::h[0-9a-f]{16}$", "", sym or "???")
    sym = re.sub(r"'[0-9]+$", "", sym)
    return sym if len(sym) < 110 else sym[:107] + "..."


LIBM = re.compile(r"(exp|expm1|log|log1p|tanh|pow|sqrt|sin|cos|atan)(f)?(@@GLIBC.*)?$|__ieee754_|_fma$|__math_")


def summarize(path: str, root: str, top: int = 20) -> dict:
    cost, calls, total, event = parse(path)
    by_sym = collections.Counter()
    by_src = collections.Counter()
    root = os.path.abspath(root)

    def crate_key(file, line):
        if file and os.path.isabs(file) and file.startswith(root + os.sep):
            return f"{os.path.relpath(file, root)}: {enclosing_fn(file, line) or '?'}"
        return None

    # cost lines in address order within each symbol: inlined std code is charged to the crate
    # function whose code precedes it in the same symbol (its caller, as a rule)
    last_crate: dict = {}
    for (file, line, fn), c in cost.items():
        by_sym[short_symbol(fn)] += c
        key = crate_key(file, line)
        if key:
            by_src[key] += c
            last_crate[fn] = key
        elif file and "/library/" in file:
            owner = last_crate.get(fn)
            by_src[f"{owner} (+ inlined std)" if owner else "[std] " + file.split("/library/", 1)[1]] += c
        else:
            by_src[f"[no line info] {short_symbol(fn)}"] += c
    # merge "X" and "X (+ inlined std)"
    merged = collections.Counter()
    for k, c in by_src.items():
        merged[k.replace(" (+ inlined std)", "")] += c
    libm_callers = collections.Counter()
    for (file, line, fn, callee), c in calls.items():
        if callee and LIBM.search(short_symbol(callee)) and not LIBM.search(short_symbol(fn)):
            who = crate_key(file, line) or short_symbol(fn)
            libm_callers[f"{who} → {short_symbol(callee).split('@')[0]}"] += c
    pct = lambda c: 100.0 * c / total if total else 0.0
    libm_self = sum(c for s_, c in by_sym.items() if LIBM.search(s_))
    return {
        "event": event,
        "total": total,
        "libm_self_pct": pct(libm_self),
        "by_symbol": [(s_, c, pct(c)) for s_, c in by_sym.most_common(top)],
        "by_source": [(s_, c, pct(c)) for s_, c in merged.most_common(top)],
        "libm_callers": [(s_, c, pct(c)) for s_, c in libm_callers.most_common(top)],
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--root", default=os.path.join(os.path.dirname(__file__), ".."))
    ap.add_argument("--top", type=int, default=20)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    s = summarize(a.file, a.root, a.top)
    if a.json:
        print(json.dumps(s, indent=1))
        return
    print(f"total {s['total']:,} {s['event']}")
    print(f"libm (self): {s['libm_self_pct']:.1f} %")
    for title, rows in (("by symbol (self)", s["by_symbol"]), ("by source function", s["by_source"]),
                        ("libm calls by caller (inclusive)", s["libm_callers"])):
        print(f"\n{title}:")
        for name, c, p in rows:
            print(f"  {p:6.2f} %  {c:>14,}  {name}")


if __name__ == "__main__":
    main()
