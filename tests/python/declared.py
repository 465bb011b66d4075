"""The FMU's variables as declared in the Rust sources (on the fields that hold them), read
through the command line's `servo-fmu variables` (JSON), and fmpy's reading of a model
description with each variable's declared type resolved (FMI 2.0: a variable takes the unit,
display unit, range and nominal of its declaredType; fmpy keeps those on `declaredType`)."""
from __future__ import annotations

import functools
import json
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]


@functools.cache
def declarations() -> list[dict]:
    """Every declared variable, Reals by value reference then the enumerations (the model
    description's order)."""
    exe = ROOT / "target" / "release" / "servo-fmu"
    cmd = [str(exe), "variables"] if exe.is_file() else \
        ["cargo", "run", "-q", "--release", "--bin", "servo-fmu", "--", "variables"]
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def by_name() -> dict[str, dict]:
    return {d["name"]: d for d in declarations()}


def enum_items() -> dict[str, list[str]]:
    """Enumeration parameter name -> its items in order (value 1, 2, ...)."""
    return {d["name"]: d["items"] for d in declarations() if d["type"] == "Integer"}


def resolve_declared_types(md):
    """Copies each variable's declared-type attributes onto it where it has none itself."""
    for v in md.modelVariables:
        t = v.declaredType
        if t is None:
            continue
        for attr in ("unit", "displayUnit", "min", "max", "nominal", "quantity"):
            if getattr(v, attr, None) is None and getattr(t, attr, None) is not None:
                setattr(v, attr, getattr(t, attr))
    return md
