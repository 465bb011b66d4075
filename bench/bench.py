#!/usr/bin/env python3
"""The measurements behind `bash bench/run.sh` (bench/README.md): builds nothing itself; expects
bench/out/libservo_cylinder.so, bench/out/ServoCylinder.fmu, the harness binary and the
harness, and writes bench/results.md (and prints it).

Everything reported is measured in this one run. Wall times are medians of several
repetitions (the minimum is shown beside them: the machine may be shared). Accuracy is the
maximum |y - y_ref| over all communication points (1 ms), against the FMU itself at
rtol 1e-10, which the run checks against independent solutions (tests/python/reference_model.py
and bench/servo_py.py, scipy Radau).
"""
from __future__ import annotations

import argparse
import contextlib
import datetime
import hashlib
import io
import json
import math
import os
import platform
import re
import shlex
import statistics
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
import zipfile

import numpy as np

BENCH = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(BENCH)
OUT = os.path.join(BENCH, "out")
TRAJ = os.path.join(OUT, "traj")
sys.path.insert(0, BENCH)

import callgrind_summary  # noqa: E402
import scenarios as sc  # noqa: E402
import servo_py  # noqa: E402

HARNESS = os.path.join(BENCH, "harness", "target", "release", "servo-bench")
LIB = os.path.join(OUT, "libservo_cylinder.so")
FMU = os.path.join(OUT, "ServoCylinder.fmu")

TARGET_ERR = 1e-4            # 0.1 mm: "matched accuracy"
DEFAULT_RTOL = 1e-6          # the FMU's default tolerance (DefaultExperiment)
REF_RTOL = 1e-10
FMU_SWEEP = [1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6]
SCIPY_SWEEP = [1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7]
SCIPY_METHODS = ["Radau", "BDF", "LSODA"]
GRID_FACTORS = [1, 10, 100, 1000]  # communication steps of 1, 10, 100, 1000 ms for the grid's share
RK4_SUBS = [1, 2, 5, 10, 20, 50, 100, 200, 250, 400, 500, 1000, 2000]
COMMANDS: list[str] = []     # every harness/tool command line of this run (bench/out/commands.txt)


# ------------------------------------------------------------------------------ helpers
def log(msg: str) -> None:
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def rel(p: str) -> str:
    return os.path.relpath(p, ROOT)


def sh(argv: list, check=True) -> str:
    COMMANDS.append(" ".join(shlex.quote(rel(a) if os.path.isabs(str(a)) and str(a).startswith(ROOT) else str(a))
                             for a in argv))
    p = subprocess.run([str(a) for a in argv], capture_output=True, text=True, cwd=ROOT)
    if check and p.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, argv))} failed ({p.returncode}):\n{p.stderr[-3000:]}")
    return p.stdout


def hx(cmd: str, *args, scen: sc.Scenario | None = None, lib: bool = False) -> list[dict]:
    argv = [HARNESS, cmd] + (["--lib", LIB] if lib else []) + (scen.harness_args() if scen else []) + list(args)
    return [json.loads(line) for line in sh(argv).splitlines() if line.startswith("{")]


def traj(path: str) -> np.ndarray:
    return np.fromfile(path, dtype="<f8")


def max_err(y: np.ndarray, ref: np.ndarray) -> float:
    if y.shape != ref.shape:
        return float("nan")
    d = np.abs(y - ref)
    return float("inf") if not np.all(np.isfinite(d)) else float(np.max(d))


def fmt_t(s: float) -> str:
    if s is None or not math.isfinite(s):
        return "–"
    ms = s * 1e3
    return f"{ms:.3g} ms" if ms < 1000 else f"{s:.3g} s"


def fmt_e(e: float) -> str:
    if e is None:
        return "–"
    if not math.isfinite(e):
        return "diverged"
    return f"{e:.1e} m"


def fmt_n(n) -> str:
    return "–" if n is None else f"{int(n):,}"


def med(xs):
    return statistics.median(xs) if xs else float("nan")


def src_hash() -> str:
    h = hashlib.sha256()
    for base in ("src", "build.rs", "Cargo.toml", "modelDescription/variables.txt"):
        p = os.path.join(ROOT, base)
        files = [p] if os.path.isfile(p) else sorted(
            os.path.join(d, f) for d, _, fs in os.walk(p) for f in fs if f.endswith(".rs"))
        for f in files:
            h.update(rel(f).encode())
            with open(f, "rb") as fh:
                h.update(fh.read())
    return h.hexdigest()[:12]


def git(*args) -> str:
    try:
        return subprocess.run(["git", "--no-optional-locks", *args], capture_output=True, text=True,
                              cwd=ROOT).stdout.rstrip("\n")
    except OSError:
        return "?"


def loadavg() -> str:
    try:
        return " ".join(open("/proc/loadavg").read().split()[:3])
    except OSError:
        return "?"


# ------------------------------------------------------------------------------ runners
def fmu_rlib(S, rtol, tag) -> dict:
    """The FMU through Instance (rlib): trajectory and solver statistics."""
    path = os.path.join(TRAJ, f"{S.key}_rlib_{rtol:g}_{tag}.bin")
    spath = path.replace(".bin", ".steps.bin")
    r = hx("rlib", "--rtol", repr(rtol), "--traj", path, "--out", spath, scen=S)[0]
    r["y"] = traj(path)
    tr = traj(spath).reshape(-1, 2)
    r["steps_per_comm"] = np.diff(np.concatenate([[0.0], tr[:, 0]]))
    return r


def fmu_cabi(S, rtol, reps, per_step=False) -> dict:
    path = os.path.join(TRAJ, f"{S.key}_cabi_{rtol:g}.bin")
    extra = ["--per-step"] if per_step else []
    r = hx("cabi", "--rtol", repr(rtol), "--reps", str(reps), "--traj", path, *extra, scen=S, lib=True)[0]
    r["y"] = traj(path)
    return r


def adaptive_reps(base: int, t_one: float, quick: bool) -> int:
    """Repetitions for a run of about t_one seconds: at least `base`, more for short runs (about
    2 s of repetitions, at most 51), so that the median resists bursts of load on a shared machine."""
    if quick:
        return base
    return int(min(51, max(base, 2.0 / max(t_one, 1e-6))))


def fmpy_run(S, rtol) -> tuple[float, float, np.ndarray]:
    import fmpy
    start = dict(S.params)
    sig = S.fmpy_input()
    t0, c0 = time.perf_counter(), time.process_time()
    with contextlib.redirect_stdout(io.StringIO()):
        r = fmpy.simulate_fmu(FMU, start_values=start, input=sig, stop_time=S.t_end, step_size=sc.H,
                              output_interval=sc.H, relative_tolerance=rtol, output=["y"])
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    n = S.n_steps()
    y = np.full(n + 1, np.nan)
    idx = np.round(np.asarray(r["time"]) / sc.H).astype(int)
    ok = (idx >= 0) & (idx <= n)
    y[idx[ok]] = np.asarray(r["y"])[ok]     # last row per time: the value after an event
    return wall, cpu, y


def scipy_run(S, method, rtol) -> dict:
    t0, c0 = time.perf_counter(), time.process_time()
    r = servo_py.simulate(S.params, S.breakpoints(), S.t_end, S.t_grid(), method=method, rtol=rtol)
    r["wall"], r["cpu"] = time.perf_counter() - t0, time.process_time() - c0
    return r


# ------------------------------------------------------------------------------ the run
def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (development)")
    ap.add_argument("--skip-profile", action="store_true")
    ap.add_argument("--results", default=os.path.join(BENCH, "results.md"))
    ap.add_argument("--packaged", default="?", help="how the FMU was packaged (from run.sh)")
    ap.add_argument("--report-only", action="store_true",
                    help="re-render results.md from bench/out/raw.pkl (the data of the last run)")
    a = ap.parse_args()
    raw = os.path.join(OUT, "raw.pkl")
    if a.report_only:
        import pickle
        with open(raw, "rb") as f:
            d = pickle.load(f)
        COMMANDS.extend(d.pop("commands"))
        d["a"].results = a.results
        md = report(**d)
        with open(a.results, "w") as f:
            f.write(md)
        print(md)
        return
    os.makedirs(TRAJ, exist_ok=True)
    reps_c = 3 if a.quick else 9      # C ABI / RK4 repetitions
    reps_py = 2 if a.quick else 5     # fmpy / scipy repetitions
    t_start = time.time()
    R: dict = {"load_start": loadavg(), "src_start": src_hash()}
    scen = sc.SCENARIOS

    # ---- references: the FMU at rtol 1e-10, its convergence, and independent solutions
    log("references: FMU at rtol 1e-10 and 1e-9")
    ref, refinfo = {}, {}
    for k, S in scen.items():
        r10 = fmu_rlib(S, REF_RTOL, "ref")
        r9 = fmu_rlib(S, 1e-9, "ref")
        ref[k] = r10["y"]
        refinfo[k] = {"steps": r10["steps"], "wall": r10["median_s"], "conv": max_err(r9["y"], r10["y"])}
    log("independent solutions (scipy Radau on bench/servo_py.py; tests/python/reference_model.py)")
    sys.path.insert(0, os.path.join(ROOT, "tests", "python"))
    try:
        import reference_model
        t0 = time.perf_counter()
        rm = reference_model.simulate({}, sc.S1.t_grid(), rtol=1e-10)
        refinfo["S1"]["ref_model"] = (max_err(np.asarray(rm["y"]), ref["S1"]), time.perf_counter() - t0)
    except Exception as e:  # noqa: BLE001
        refinfo["S1"]["ref_model"] = (None, f"failed: {e}")
    for k, S, rt in (("S1", sc.S1, 1e-8), ("S2", sc.S2, 1e-8), ("S3", sc.S3.with_t_end(2.0), 1e-8)):
        r = scipy_run(S, "Radau", rt)
        refinfo[k]["indep"] = (max_err(r["y"], ref[k][: S.n_steps() + 1]), r["wall"], S.t_end, rt)

    # ---- the FMU's tolerance sweep (rlib: statistics; trajectories)
    log("FMU tolerance sweep")
    sweep = {}
    for k, S in scen.items():
        sweep[k] = []
        for rt in FMU_SWEEP:
            r = fmu_rlib(S, rt, "sweep")
            sweep[k].append({"rtol": rt, "err": max_err(r["y"], ref[k]), "steps": r["steps"], "wall": r["median_s"],
                             "rejected": r["rejected"], "rhs": r["rhs_evals"], "jac": r["jacobians"],
                             "events": r["events"], "kinks": r["kinks"], "explicit": r["explicit_steps"],
                             "y": r["y"],
                             "steps_per_comm": r["steps_per_comm"]})
    matched = {}
    for k in scen:
        ok = [s for s in sweep[k] if s["err"] <= TARGET_ERR]
        # loosest tolerance that meets the target with every tighter one meeting it too
        rt = None
        for s in sweep[k]:
            if all(t["err"] <= TARGET_ERR for t in sweep[k] if t["rtol"] <= s["rtol"]):
                rt = s["rtol"]
                break
        matched[k] = rt if rt is not None else (ok[-1]["rtol"] if ok else DEFAULT_RTOL)

    # ---- the FMU through the C ABI in-process (dlopen of the .so)
    log("FMU through the C ABI (dlopen)")
    cabi = {}
    for k, S in scen.items():
        cabi[k] = {}
        for rt in sorted({DEFAULT_RTOL, matched[k]}, reverse=True):
            n_reps = adaptive_reps(reps_c, next(s_ for s_ in sweep[k] if s_["rtol"] == rt)["wall"], a.quick)
            r = fmu_cabi(S, rt, n_reps, per_step=(k == "S3" and rt == DEFAULT_RTOL))
            sw = next(s for s in sweep[k] if s["rtol"] == rt)
            r["err"] = max_err(r["y"], ref[k])
            r["identical_to_rlib"] = bool(np.array_equal(r["y"], sw["y"]))
            r["stats"] = sw
            cabi[k][rt] = r

    # ---- the communication grid's share: S1, S2 at the matched rtol through coarser grids
    log("communication grid (S1, S2 at their matched rtol)")
    grid = {}
    for k in ("S1", "S2"):
        S, rt = scen[k], matched[k]
        grid[k] = []
        for m in GRID_FACTORS:
            path = os.path.join(TRAJ, f"{S.key}_cabi_{rt:g}_grid{m}.bin")
            n_reps = adaptive_reps(reps_c, cabi[k][rt]["median_s"], a.quick)
            r = hx("cabi", "--rtol", repr(rt), "--reps", str(n_reps), "--traj", path, "--h", repr(m * sc.H),
                   scen=S, lib=True)[0]
            st = hx("rlib", "--rtol", repr(rt), "--h", repr(m * sc.H), scen=S)[0]
            y = traj(path)
            # the reference at the coarse grid's points (its own first point is t = 0 when it has one)
            sub = ref[k][:: m] if len(ref[k]) == m * (len(y) - 1) + 1 else ref[k][m - 1:: m]
            grid[k].append({"m": m, "rtol": rt, "median_s": r["median_s"], "min_s": min(r["wall_s"]),
                            "comm": r["comm_steps"], "steps": st["steps"], "rejected": st["rejected"],
                            "rhs": st["rhs_evals"], "err": max_err(y, sub)})

    # ---- fmpy.simulate_fmu
    log("fmpy.simulate_fmu")
    fm = {}
    for k, S in scen.items():
        walls, cpus, y = [], [], None
        for _ in range(reps_py):
            w, c, y = fmpy_run(S, DEFAULT_RTOL)
            walls.append(w)
            cpus.append(c)
        fm[k] = {"walls": walls, "cpus": cpus, "err": max_err(y, ref[k])}

    # ---- fixed-step RK4 (Rust, on servo_cylinder::model::Dynamics)
    log("RK4 sweep")
    rk4 = {}
    for k, S in scen.items():
        tried, best = [], None
        for sub in RK4_SUBS:
            path = os.path.join(TRAJ, f"{S.key}_rk4_{sub}.bin")
            r = hx("rk4", "--sub", str(sub), "--traj", path, scen=S)[0]
            e = max_err(traj(path), ref[k])
            tried.append((sub, e, r["median_s"]))
            if e <= TARGET_ERR:
                best = sub
                break
            if r["median_s"] > 30.0:
                break
        res = {"tried": tried, "sub": best}
        if best is not None:
            n_reps = adaptive_reps(reps_c, tried[-1][2], a.quick)
            r = hx("rk4", "--sub", str(best), "--reps", str(n_reps), scen=S)[0]
            res.update(r)
            res["err"] = tried[-1][1]
        rk4[k] = res

    # ---- scipy solve_ivp (Python model) at matched accuracy, scenarios 1-2
    log("scipy solve_ivp sweeps (S1, S2)")
    sp = {}
    for k in ("S1", "S2"):
        S = scen[k]
        sp[k] = {}
        for m in SCIPY_METHODS:
            tried, chosen = [], None
            for rt in SCIPY_SWEEP:
                try:
                    r = scipy_run(S, m, rt)
                except Exception as e:  # noqa: BLE001
                    tried.append((rt, None, None, str(e)[:80]))
                    continue
                e = max_err(r["y"], ref[k])
                tried.append((rt, e, r["wall"], ""))
                if e <= TARGET_ERR:
                    chosen = (rt, r)
                    break
                if r["wall"] > 60.0:
                    break
            res = {"tried": tried}
            if chosen:
                rt, r = chosen
                walls, cpus = [r["wall"]], [r["cpu"]]
                for _ in range(reps_py - 1):
                    rr = scipy_run(S, m, rt)
                    walls.append(rr["wall"])
                    cpus.append(rr["cpu"])
                res.update({"rtol": rt, "walls": walls, "cpus": cpus, "err": max_err(r["y"], ref[k]),
                            "steps": r["steps"], "nfev": r["nfev"], "njev": r["njev"], "nlu": r["nlu"],
                            "events": r["events"]})
            sp[k][m] = res
            log(f"  {k} {m}: {res.get('rtol')} {med(res.get('walls', []))}")

    # ---- cost growth and instances on 2 cores
    log("cost growth 1 -> 10 -> 100 s; 1 -> 2 instances")
    growth = []
    for T, n in ((1.0, reps_c), (10.0, reps_c), (100.0, max(3, reps_c // 2))):
        S = sc.S3.with_t_end(T)
        r = hx("cabi", "--rtol", repr(DEFAULT_RTOL), "--reps", str(n), scen=S, lib=True)[0]
        growth.append((T, r["median_s"], min(r["wall_s"]), r["cpu_median_s"]))
    thr = hx("threads", "--threads", "2", "--reps", str(max(3, reps_c // 2)), "--rtol", repr(DEFAULT_RTOL),
             scen=sc.S3.with_t_end(20.0), lib=True)[0]

    # ---- FMI call overhead: the harness through the C ABI
    log("FMI call overhead (servo-bench rest)")
    rest_a = hx("rest", "--warm", "5000", "--n", "100000", "--reps", "3", lib=True)[0]
    rest_b = hx("rest", "--set", "u=0", "--set", "F_ext=0", "--set", "valve.c_r=0", "--warm", "100",
                "--n", "100000", "--reps", "3", lib=True)[0]

    # ---- allocations on the hot path (rlib's fmi2* under a counting allocator)
    log("allocation count")
    rest_scen = sc.Scenario("rest", "at rest", {"u": 0.0, "F_ext": 0.0, "valve.c_r": 0.0}, 10.0, ("const",))
    allocs = {}
    for k, S, warm in (("S1", sc.S1, 100), ("S2", sc.S2, 100), ("S3 (10 s)", sc.S3.with_t_end(10.0), 1000),
                       ("rest", rest_scen, 100)):
        allocs[k] = hx("alloc", "--warm", str(warm), scen=S)[0]
    traces = []
    if any(v["dostep_allocs"] + v["getreal_allocs"] + v["setreal_allocs"] for v in allocs.values()):
        worst = max(allocs, key=lambda k: allocs[k]["dostep_allocs"] + allocs[k]["getreal_allocs"]
                    + allocs[k]["setreal_allocs"])
        S = {"S1": sc.S1, "S2": sc.S2, "S3 (10 s)": sc.S3.with_t_end(3.0), "rest": rest_scen}[worst]
        bt = hx("alloc", "--warm", "100", "--backtrace", scen=S)[0]
        traces = [(t["count"], summarize_trace(t["trace"])) for t in bt["traces"]]
        traces.sort(key=lambda x: -x[0])
        allocs["_traced"] = worst

    # ---- profile
    prof = None
    if not a.skip_profile:
        log("callgrind on scenario 2")
        prof = profile(sc.S2)

    R.update({"load_end": loadavg(), "src_end": src_hash(), "wall_total": time.time() - t_start})
    d = dict(a=a, R=R, ref=ref, refinfo=refinfo, sweep=sweep, matched=matched, cabi=cabi, grid=grid, fm=fm, rk4=rk4,
             sp=sp, growth=growth, thr=thr, tool=tool, rest_a=rest_a, rest_b=rest_b, allocs=allocs,
             traces=traces, prof=prof)
    import pickle
    with open(raw, "wb") as f:
        pickle.dump({**d, "commands": COMMANDS}, f)
    md = report(**d)
    with open(a.results, "w") as f:
        f.write(md)
    with open(os.path.join(OUT, "commands.txt"), "w") as f:
        f.write("\n".join(COMMANDS) + "\n")
    print(md)
    log(f"done in {R['wall_total']:.0f} s; wrote {rel(a.results)}")


def summarize_trace(bt: str) -> str:
    """The allocating call chain: the nearest std frame, then the FMU crate's frames (innermost
    first, inlined frames included), as `function (file:line)`."""
    frames = []
    lines = bt.splitlines()
    for i, line in enumerate(lines):
        m = re.match(r"\s*\d+:\s+(.*)", line)
        if not m:
            continue
        name = re.sub(r"::h[0-9a-f]{16}$", "", m.group(1))
        while re.search(r"<[^<>]*>", name):                   # drop generic arguments
            name = re.sub(r"<[^<>]*>", "", name)
        at = ""
        if i + 1 < len(lines) and lines[i + 1].strip().startswith("at "):
            at = lines[i + 1].strip()[3:]
            at = re.sub(r"^\./", "", at.replace(ROOT + "/", ""))
            at = re.sub(r":\d+$", "", at)                       # drop the column
            at = re.sub(r"^/rustc/[0-9a-f]+/library/", "", at)
        frames.append((name, at))
    crate = [i for i, (n, at) in enumerate(frames) if at.startswith("src/")]
    if not crate:
        return "(no frame of the FMU crate) " + " <- ".join(f"{n} ({at})" for n, at in frames[:8])
    first = crate[0]
    chain = [frames[first - 1]] if first > 0 else []
    chain += [frames[i] for i in crate if "fmi2/ffi.rs" not in frames[i][1]][:5]
    return " <- ".join(f"`{n}` ({at})" if at else f"`{n}`" for n, at in chain)


def profile(S) -> dict:
    cg_so = os.path.join(OUT, "callgrind.S2.so.out")
    cg_rl = os.path.join(OUT, "callgrind.S2.rlib.out")
    args = S.harness_args()
    sh(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg_so}", HARNESS, "cabi", "--lib", LIB, *args])
    sh(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg_rl}", HARNESS, "rlib", *args])
    ann = sh(["callgrind_annotate", cg_so], check=False)
    with open(os.path.join(OUT, "callgrind.S2.so.annotate.txt"), "w") as f:
        f.write(ann)
    return {"so": callgrind_summary.summarize(cg_so, ROOT, None),
            "rlib": callgrind_summary.summarize(cg_rl, ROOT, None)}


PROFILE_GROUPS = [
    ("chamber pressure p(s): `Fluid::root`, `Fluid::pressure_at_root` and their libm calls",
     r"^src/components/chamber\.rs", r"(chamber|Fluid::)"),
    ("Newton matrix: `Lu::factor`, `Lu::solve`, `Lu::invert`", r"^src/solver/linalg\.rs", None),
    ("integrators: ROS34PW2 and Dormand–Prince stages, error norms, step control, event and kink location",
     r"^src/solver/", r"(rosenbrock|dopri|do_step|integrate)"),
    ("valve edges: `SpoolValve::flows/edge`, `OrificeLaw::flow` incl. tanh", r"^src/components/(orifice|spool_valve)\.rs",
     r"(→ tanh|SpoolValve|Orifice)"),
    ("rest of the model: `Dynamics::point/rhs/events`, friction, inputs, outputs", r"^src/(model/|components/)", r"(Dynamics|model::)"),
    ("FMI layer (`src/fmi2`)", r"^src/fmi2/", r"fmi2"),
]


def profile_groups(summary) -> list[tuple[str, float]]:
    """Shares of the instructions by part of the FMU (self cost of the crate's source lines, plus
    the inclusive cost of the libm calls they make); the rest is memcpy/memset, start-up, harness."""
    total = summary["total"]
    src = [(n, c) for n, c, _ in summary["by_source"] if not n.startswith("[")]
    lm = [(n, c) for n, c, _ in summary["libm_callers"]]
    out, used_src, used_lm = [], set(), set()
    for title, src_re, lm_re in PROFILE_GROUPS:
        c = 0
        for n, v in src:
            if n not in used_src and re.search(src_re, n):
                c += v
                used_src.add(n)
        if lm_re:
            for n, v in lm:
                if n not in used_lm and re.search(lm_re, n):
                    c += v
                    used_lm.add(n)
        out.append((title, 100.0 * c / total))
    out.append(("everything else (memcpy/memset, std without a crate caller, start-up, harness)",
                100.0 - sum(p for _, p in out)))
    return out


# ------------------------------------------------------------------------------ report
def report(a, R, ref, refinfo, sweep, matched, cabi, fm, rk4, sp, growth, thr, tool, rest_a, rest_b,
           allocs, traces, prof, grid=None) -> str:
    import fmpy
    import scipy
    L = []
    w = L.append
    cpu = "?"
    try:
        cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    rustc = subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip()
    dirty = git("status", "--porcelain", "--", "src", "Cargo.toml", "build.rs", "modelDescription")
    w("# ServoCylinder benchmark results\n")
    w(f"Generated by `bash bench/run.sh` on {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')} "
      f"in {R['wall_total']:.0f} s. **Every figure below was measured in this run**; the harness and tool "
      f"command lines are in `bench/out/commands.txt`.\n")
    w(f"- machine: {cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}; "
      f"load average {R['load_start']} at the start, {R['load_end']} at the end (the machine may be shared: "
      f"wall times are medians, minima in brackets)")
    w(f"- source: git {git('rev-parse', '--short', 'HEAD')}"
      f"{' + uncommitted changes in ' + ', '.join(sorted({l[3:].split('/')[0] + ('/' + l[3:].split('/')[1] if '/' in l[3:] else '') for l in dirty.splitlines()})) if dirty else ''}; "
      f"tree hash {R['src_start']}"
      + ("" if R["src_start"] == R["src_end"] else f" → **{R['src_end']} (the sources changed during the run; "
         f"the .so and the rlib were built at the start)**"))
    w(f"- {rustc}; release profile (fat LTO, codegen-units 1); harness `bench/harness` (same profile + line tables); "
      f"FMU packaged by {a.packaged}; Python {platform.python_version()}, numpy {np.__version__}, "
      f"scipy {scipy.__version__}, fmpy {fmpy.__version__}")
    w(f"- accuracy: max |y − y_ref| over every 1 ms communication point; y_ref = the FMU at rtol {REF_RTOL:g} "
      f"(checked below); matched accuracy = ≤ {TARGET_ERR * 1e3:g} mm\n")

    # targets
    s2m = cabi["S2"][matched["S2"]]
    s2d = cabi["S2"][DEFAULT_RTOL]
    best2 = min((c for c in cabi["S2"].values() if c["err"] <= TARGET_ERR), key=lambda c: c["median_s"],
                default=s2d)
    s3 = cabi["S3"][DEFAULT_RTOL]
    rtf = sc.S3.t_end / s3["median_s"]
    w("## Targets\n")
    w("| target | measured | ratio to target | met? |")
    w("|---|---|---|---|")
    w(f"| S2 in-process (C ABI) ≤ 4.6 ms at ≤ 0.1 mm | {fmt_t(best2['median_s'])} (CPU {fmt_t(best2['cpu_median_s'])}) at rtol {best2['rtol']:g}, "
      f"error {fmt_e(best2['err'])} | {best2['median_s'] / 4.6e-3:.1f}× the budget | "
      f"{'**met**' if best2['median_s'] <= 4.6e-3 and best2['err'] <= TARGET_ERR else '**not met**'} |")
    for k in ("S1", "S2"):
        bests = [(m, med(v["walls"])) for m, v in sp[k].items() if "walls" in v]
        if not bests:
            w(f"| {k}: ≥ 200× faster than the best scipy method at matched accuracy | no scipy method reached "
              f"0.1 mm | – | – |")
            continue
        m, tb = min(bests, key=lambda x: x[1])
        fast = min((c for c in cabi[k].values() if c["err"] <= TARGET_ERR), key=lambda c: c["median_s"],
                   default=cabi[k][DEFAULT_RTOL])
        ratio = tb / fast["median_s"]
        coarse = min((g for g in (grid or {}).get(k, []) if g["err"] <= TARGET_ERR and g["m"] > 1),
                     key=lambda g: g["median_s"], default=None)
        free = ("" if coarse is None or ratio >= 200 else
                f"; through a {coarse['m'] * sc.H * 1e3:g} ms grid {fmt_t(coarse['median_s'])}, "
                f"{tb / coarse['median_s']:.1f}× (the grid's share below)")
        w(f"| {k}: ≥ 200× faster than the best scipy method at matched accuracy | best scipy: {m} "
          f"{fmt_t(tb)}; FMU (C ABI, rtol {fast['rtol']:g}) {fmt_t(fast['median_s'])} | {ratio:.1f}× faster "
          f"(needs 200×){free} | {'**met**' if ratio >= 200 else '**not met**'} |")
    s3m = cabi["S3"][matched["S3"]]
    rtf_m = sc.S3.t_end / s3m["median_s"]
    w(f"| S3 ≥ 1000× real time in-process | 60 s simulated in {fmt_t(s3['median_s'])} (CPU {fmt_t(s3['cpu_median_s'])}; rtol {DEFAULT_RTOL:g}, "
      f"error {fmt_e(s3['err'])}); at the loosest rtol within 0.1 mm ({matched['S3']:g}, error {fmt_e(s3m['err'])}) "
      f"{fmt_t(s3m['median_s'])} | {rtf:.0f}× real time at the default rtol ({rtf / 1000:.2f} of the target), "
      f"{rtf_m:.0f}× at matched accuracy | "
      f"{'**met**' if rtf >= 1000 else '**met at matched accuracy**' if rtf_m >= 1000 else '**not met**'} |")
    med_pair = rest_a["ns_per_pair_median"]
    med_rest = rest_a["ns_per_dostep_median"]
    w(f"| fmi2GetReal + fmi2SetReal ≤ 50 ns (reference C: 17–19 ns) | {med_pair:.1f} ns per pair | "
      f"{med_pair / 50:.2f} of the budget | {'**met**' if med_pair <= 50 else '**not met**'} |")
    w(f"| bare 1 ms fmi2DoStep at rest ≤ 1 µs (reference C: 11–12 ns) | {med_rest:.0f} ns "
      f"(default experiment at its extended end stop) | {med_rest / 1000:.2f} of the budget | "
      f"{'**met**' if med_rest <= 1000 else '**not met**'} |\n")

    # reference check
    w("## The reference solution\n")
    w("| scenario | FMU rtol 1e-10: internal steps, wall | FMU rtol 1e-9 vs 1e-10 | independent solution vs FMU rtol 1e-10 |")
    w("|---|---|---|---|")
    for k, S in sc.SCENARIOS.items():
        ri = refinfo[k]
        ind = ri["indep"]
        txt = (f"bench/servo_py.py, scipy Radau rtol {ind[3]:g}"
               f"{'' if ind[2] == S.t_end else f' (first {ind[2]:g} s: 2000 restarts at the 1 ms input steps)'}: "
               f"**{fmt_e(ind[0])}** ({fmt_t(ind[1])})")
        if k == "S1" and ri.get("ref_model"):
            e, t = ri["ref_model"]
            txt += (f"; tests/python/reference_model.py (Radau rtol 1e-10): **{fmt_e(e)}** ({fmt_t(t)})"
                    if e is not None else f"; reference_model.py {t}")
        w(f"| {k} | {fmt_n(ri['steps'])}, {fmt_t(ri['wall'])} | {fmt_e(ri['conv'])} | {txt} |")
    w("")

    # per-scenario tables
    for k, S in sc.SCENARIOS.items():
        base = cabi[k][DEFAULT_RTOL]["median_s"]
        n = S.n_steps()
        w(f"## {k}: {S.title}\n")
        w(f"{n:,} communication steps of 1 ms. Ratio = wall time ÷ the FMU's through the C ABI at rtol {DEFAULT_RTOL:g}.\n")
        w("| path | setting | wall: median [min] · CPU | internal steps (rejected) | rhs evals | per comm. step | max position error | ratio |")
        w("|---|---|---|---|---|---|---|---|")
        for rt, c in sorted(cabi[k].items(), reverse=True):
            st = c["stats"]
            lab = "default" if rt == DEFAULT_RTOL else "loosest ≤ 0.1 mm"
            w(f"| FMU, C ABI in-process (dlopen) | rtol {rt:g} ({lab}) | {fmt_t(c['median_s'])} [{fmt_t(min(c['wall_s']))}] · {fmt_t(c['cpu_median_s'])} | "
              f"{fmt_n(st['steps'])} ({fmt_n(st['rejected'])}) | {fmt_n(st['rhs'])} | "
              f"{c['median_s'] / n * 1e6:.2f} µs | {fmt_e(c['err'])} | {c['median_s'] / base:.2f} |")
        f_ = fm[k]
        st = next(s for s in sweep[k] if s["rtol"] == DEFAULT_RTOL)
        w(f"| FMU via fmpy.simulate_fmu | rtol {DEFAULT_RTOL:g} | {fmt_t(med(f_['walls']))} [{fmt_t(min(f_['walls']))}] · {fmt_t(med(f_['cpus']))} | "
          f"≈ {fmt_n(st['steps'])} (in-process count; not observable through fmpy) | – | "
          f"{med(f_['walls']) / n * 1e6:.1f} µs | {fmt_e(f_['err'])} | {med(f_['walls']) / base:.1f} |")
        r = rk4[k]
        if r.get("sub"):
            w(f"| RK4, fixed step (Rust, on `model::Dynamics`, settle() after each step) | h = {r['h_s'] * 1e6:.3g} µs | "
              f"{fmt_t(r['median_s'])} [{fmt_t(min(r['wall_s']))}] · {fmt_t(r['cpu_median_s'])} | {fmt_n(r['steps'])} | {fmt_n(r['rhs_evals'])} | "
              f"{r['median_s'] / n * 1e6:.2f} µs | {fmt_e(r['err'])} | {r['median_s'] / base:.2f} |")
        else:
            last = r["tried"][-1]
            w(f"| RK4, fixed step (Rust) | none of h = 1 ms … {1e3 / last[0]:.3g} µs reached 0.1 mm | – | – | – | – | "
              f"{fmt_e(last[1])} at h = {1e3 / last[0]:.3g} µs | – |")
        if k in sp:
            for m, v in sp[k].items():
                if "walls" in v:
                    w(f"| scipy solve_ivp {m} (Python model) | rtol {v['rtol']:g}, atol = rtol × scale | "
                      f"{fmt_t(med(v['walls']))} [{fmt_t(min(v['walls']))}] · {fmt_t(med(v['cpus']))} | {fmt_n(v['steps'])} | "
                      f"{fmt_n(v['nfev'])} (+{v['njev']} Jacobians, {v['nlu']} LU) | {med(v['walls']) / n * 1e6:.1f} µs | "
                      f"{fmt_e(v['err'])} | {med(v['walls']) / base:.1f} |")
                else:
                    last = v["tried"][-1] if v["tried"] else (None, None, None, "")
                    w(f"| scipy solve_ivp {m} | did not reach 0.1 mm (last: rtol {last[0]:g}, {fmt_e(last[1])}, "
                      f"{fmt_t(last[2])}) {last[3]} | – | – | – | – | – | – |")
        same = all(c["identical_to_rlib"] for c in cabi[k].values())
        w(f"\nThe C-ABI trajectories are {'bit-identical' if same else '**not** bit-identical'} to the rlib runs whose "
          f"internal steps are shown.\n")
        # sweep table
        w(f"<details><summary>{k}: the FMU's tolerance sweep (rlib: solver statistics)</summary>\n")
        w("| rtol | internal steps | of them explicit | rejected | rhs evals | Jacobians | mode switches | "
          "cavitation knees | max position error |")
        w("|---|---|---|---|---|---|---|---|---|")
        for s in sweep[k]:
            w(f"| {s['rtol']:g} | {fmt_n(s['steps'])} | {fmt_n(s['explicit'])} | {fmt_n(s['rejected'])} | "
              f"{fmt_n(s['rhs'])} | {fmt_n(s['jac'])} | {s['events']} | {s['kinks']} | {fmt_e(s['err'])} |")
        w("")
        if k in rk4:
            w("RK4 sweep (h, error, wall): " + "; ".join(
                f"{1e3 / sub:.3g} µs: {fmt_e(e)}, {fmt_t(t)}" for sub, e, t in rk4[k]["tried"]) + "\n")
        if k in sp:
            for m, v in sp[k].items():
                w(f"scipy {m} sweep (rtol, error, wall): " + "; ".join(
                    f"{rt:g}: {fmt_e(e)}, {fmt_t(t)}" if e is not None else f"{rt:g}: failed {msg}"
                    for rt, e, t, msg in v["tried"]) + "\n")
        w("</details>\n")
    c3 = cabi["S3"][DEFAULT_RTOL]
    if "step_ns_median" in c3:
        w(f"S3 per fmi2DoStep (C ABI, rtol {DEFAULT_RTOL:g}, one run of 60,000 steps): median "
          f"{c3['step_ns_median'] / 1e3:.2f} µs, 99 % {c3['step_ns_p99'] / 1e3:.2f} µs, 99.9 % "
          f"{c3['step_ns_p999'] / 1e3:.2f} µs, max {c3['step_ns_max'] / 1e3:.0f} µs (a real-time master's budget is "
          f"the worst case, not the mean).\n")

    # the communication grid's share
    w("## The communication grid's share (S1, S2 at their matched rtol, C ABI)\n")
    w("The same runs through coarser communication grids: how much of the FMU's cost the 1 ms grid imposes "
      "(scipy integrates without one and interpolates to the 1 ms points). The error is at the grid's own points.\n")
    w("| scenario | communication step | comm. steps | wall: median [min] | internal steps (rejected) | rhs evals | "
      "wall per internal step | max position error | ratio to the best scipy |")
    w("|---|---|---|---|---|---|---|---|---|")
    for k, rows in (grid or {}).items():
        bests = [med(v["walls"]) for v in sp[k].values() if "walls" in v]
        for g in rows:
            ratio = f"{min(bests) / g['median_s']:.1f}× faster" if bests else "–"
            w(f"| {k} | {g['m'] * sc.H * 1e3:g} ms | {fmt_n(g['comm'])} | {fmt_t(g['median_s'])} [{fmt_t(g['min_s'])}] | "
              f"{fmt_n(g['steps'])} ({fmt_n(g['rejected'])}) | {fmt_n(g['rhs'])} | "
              f"{g['median_s'] / max(g['steps'], 1) * 1e6:.2f} µs | {fmt_e(g['err'])} | {ratio} |")
    w("")
    # What 200x the best scipy method leaves: model evaluations at the RK4 run's cost per evaluation
    # (RK4 does little else), against the fewest evaluations any method needed at matched accuracy.
    for k in (grid or {}):
        r = rk4.get(k, {})
        best = [(med(v["walls"]), m, v) for m, v in sp.get(k, {}).items() if "walls" in v]
        if not r.get("sub") or not best:
            continue
        tb, m, _ = min(best, key=lambda x: x[0])
        per_eval = min(r["wall_s"]) / r["rhs_evals"]
        fmu_fewest = min(g["rhs"] for g in grid[k] if g["err"] <= TARGET_ERR)
        sp_fewest = min((u["nfev"], n_) for n_, u in sp[k].items() if "walls" in u)
        w(f"{k}: 200× {m}'s {fmt_t(tb)} is {fmt_t(tb / 200)}, {tb / 200 / per_eval:,.0f} evaluations of the model at "
          f"{per_eval * 1e9:.0f} ns each (the RK4 row: {fmt_t(min(r['wall_s']))} for {fmt_n(r['rhs_evals'])}), before any "
          f"solver work; at ≤ 0.1 mm the FMU needs {fmt_n(fmu_fewest)} at the fewest (the grids above), scipy "
          f"{fmt_n(sp_fewest[0])} ({sp_fewest[1]}).\n")

    # where the steps go (S2)
    s2 = next(s for s in sweep["S2"] if s["rtol"] == DEFAULT_RTOL)
    spc = s2["steps_per_comm"]
    win = 100
    wins = [(i * win * sc.H, spc[i * win:(i + 1) * win].sum()) for i in range(len(spc) // win)]
    top = sorted(wins, key=lambda x: -x[1])[:6]
    w("## Where the internal steps go (S2, rtol 1e-6)\n")
    w(f"{fmt_n(spc.sum())} accepted steps over {len(spc):,} communication steps; at least one per communication "
      f"step ({(spc == 1).sum():,} communication steps took exactly one, {(spc >= 10).sum():,} took ≥ 10, "
      f"the most {int(spc.max())}). Busiest 0.1 s windows: "
      + ", ".join(f"{t:.1f}–{t + 0.1:.1f} s: {int(n):,}" for t, n in top) + ".\n")

    # growth and threads
    w("## Cost growth (S3-style: 1 ms steps of u = 0.3 sin(2π t), C ABI, rtol 1e-6)\n")
    w("| simulated time | wall: median [min] · CPU | wall per simulated second | real-time factor (wall) | wall vs 1 s |")
    w("|---|---|---|---|---|")
    for T, m_, mn, cpu in growth:
        w(f"| {T:g} s | {fmt_t(m_)} [{fmt_t(mn)}] · {fmt_t(cpu)} | {fmt_t(m_ / T)} | {T / m_:.0f}× | {m_ / growth[0][1]:.1f}× for {T:g}× the time |")
    per = [g[1] / g[0] for g in growth]
    w(f"\nCost per simulated second varies by {max(per) / min(per):.2f}× over 1 → 100 s "
      f"({'linear within noise' if max(per) / min(per) < 1.3 else 'not linear: see the per-second column'}).\n")
    w(f"Instances 1 → 2 on 2 cores (S3-style, 20 s simulated, each thread its own instance through the C ABI): one "
      f"instance alone {fmt_t(thr['single_median_s'])}; two at once {fmt_t(thr['multi_median_s'])} wall "
      f"(each {fmt_t(thr['each_median_s'])}); wall-clock scaling: throughput ×{2 * thr['single_median_s'] / thr['multi_median_s']:.2f} "
      f"(ideal ×2; wall ratio {thr['multi_median_s'] / thr['single_median_s']:.2f}, ideal 1.00). CPU time per instance: "
      f"{fmt_t(thr['single_cpu_median_s'])} alone, {fmt_t(thr['each_cpu_median_s'])} each when two run "
      f"(ratio {thr['each_cpu_median_s'] / thr['single_cpu_median_s']:.2f}: the instances share nothing; a wall ratio "
      f"above the CPU ratio is the machine's other load taking a core).\n")

    # call overhead
    w("## FMI call overhead\n")
    w("`servo-bench rest` through the C ABI of the built `.so`, medians of 3:\n")
    w("| figure | this FMU | target |")
    w("|---|---|---|")
    w(f"| bare fmi2DoStep, 1 ms, system at rest | {rest_a['ns_per_dostep_median']:.0f} ns | ≤ 1 µs |")
    w(f"| fmi2SetReal + fmi2GetReal pair (one value each) | {rest_a['ns_per_pair_median']:.1f} ns | ≤ 50 ns |")
    w(f"\nThe harness's own figures (`servo-bench rest`): default experiment after 5 s: "
      f"{rest_a['ns_per_dostep_median']:.0f} ns per bare DoStep, {rest_a['internal_steps_per_dostep']:.2f} internal steps "
      f"and {rest_a['rhs_per_dostep']:.1f} rhs evaluations per DoStep; an exact equilibrium (u = 0, F_ext = 0, "
      f"valve.c_r = 0: every derivative 0): {rest_b['ns_per_dostep_median']:.0f} ns, "
      f"{rest_b['internal_steps_per_dostep']:.2f} internal steps, {rest_b['rhs_per_dostep']:.1f} rhs evaluations per DoStep; "
      f"Set+Get pair {rest_a['ns_per_pair_median']:.1f} ns.\n")

    # allocations
    w("## Allocations on the hot path\n")
    w("Counting global allocator in `bench/harness`, around the crate's own exported `fmi2SetReal` (one input), "
      "`fmi2DoStep` (1 ms) and `fmi2GetReal` (8 outputs) — the C-ABI bodies linked from the rlib — after a warm-up:\n")
    w("| run | calls of each | allocations in DoStep (bytes) | in GetReal | in SetReal |")
    w("|---|---|---|---|---|")
    for k, v in allocs.items():
        if k.startswith("_"):
            continue
        w(f"| {k} | {v['calls_each']:,} | {v['dostep_allocs']:,} ({v['dostep_bytes']:,} B) | {v['getreal_allocs']:,} | "
          f"{v['setreal_allocs']:,} |")
    if traces:
        w(f"\nWhere (backtraces under `--backtrace`, {allocs['_traced']}; innermost crate frame first):\n")
        for cnt, t in traces[:6]:
            w(f"- {cnt}×: {t}")
    w("")

    # profile
    if prof:
        so, rl = prof["so"], prof["rlib"]
        steps2 = s2["steps"]
        w("## Profile (callgrind, S2 at rtol 1e-6, in-process)\n")
        w(f"{so['total']:,} instructions for the whole run through the C ABI of the shipped .so "
          f"({so['total'] / steps2:,.0f} per internal step, {so['total'] / s2['rhs']:,.0f} per rhs evaluation "
          f"incl. the solver's share). By symbol (self; fat LTO has inlined most of the model into a few symbols):\n")
        w("| % Ir | instructions | symbol |")
        w("|---|---|---|")
        for name, c, p in so["by_symbol"][:12]:
            w(f"| {p:.1f} | {c:,} | `{name}` |")
        w("\nBy part of the FMU (the rlib run below; crate source lines plus the libm calls they make):\n")
        w("| % Ir | part |")
        w("|---|---|")
        for title, p in profile_groups(rl):
            w(f"| {p:.1f} | {title} |")
        w(f"\nThe same run linked from the rlib with line tables ({rl['total']:,} instructions), every instruction "
          f"charged to the source function it was inlined from:\n")
        w("| % Ir | instructions | source function |")
        w("|---|---|---|")
        for name, c, p in rl["by_source"][:20]:
            w(f"| {p:.1f} | {c:,} | `{name}` |")
        lm = [r for r in rl["libm_callers"] if r[2] >= 0.1]
        w(f"\nlibm (exp, log, expm1, log1p, tanh, pow) executes {rl['libm_self_pct']:.1f} % of all instructions; "
          f"its calls by caller (inclusive cost):\n")
        w("| % Ir | instructions | caller → libm function |")
        w("|---|---|---|")
        for name, c, p in lm:
            w(f"| {p:.1f} | {c:,} | `{name}` |")
        w("\nRaw data: `bench/out/callgrind.S2.*.out` (`callgrind_annotate` them), "
          "`bench/out/callgrind.S2.so.annotate.txt`, `python3 bench/callgrind_summary.py FILE`.\n")

    w("## Method\n")
    w("- **FMU in-process**: `bench/harness` (Rust) dlopens a snapshot of target/release/libservo_cylinder.so "
      "(`bench/out/libservo_cylinder.so`, copied right after the build so that concurrent rebuilds cannot change it "
      "mid-run) and calls fmi2Instantiate … fmi2FreeInstance; per step: SetReal of the input (if it changes), "
      "DoStep(t_k = k·1 ms, 1 ms), GetReal(y). The wall time covers the whole instance life. The tolerance is "
      "fmi2SetupExperiment's. Internal steps come from `Instance::model().stats()` of the same code linked as an "
      "rlib (its trajectory is checked bit-identical to the .so's).")
    w("- **fmpy**: `fmpy.simulate_fmu(fmu, start_values, input, step_size = output_interval = 1 ms, "
      "relative_tolerance)` as a user calls it (validation, extraction and recording included).")
    w("- **scipy**: `bench/servo_py.py`, the same equations written independently in Python (pump, relief valve "
      "with first-order opening, PI controller clipped to ±x_max with conditional-integration anti-windup, four "
      "lapped edges with the flow-number law, entrained-air bulk modulus, Tustin friction with stick-slip, end "
      "stops), scalar `math` rhs, terminal events and restarts for the mode switches, restarts at input changes; "
      "atol = rtol × the FMU's state scales. For each method the loosest rtol of "
      f"{', '.join(f'{r:g}' for r in SCIPY_SWEEP)} that reaches 0.1 mm is timed.")
    w("- **RK4**: classical fixed-step RK4 in Rust on `servo_cylinder::model::Dynamics` through "
      "`HybridSystem::rhs`, `settle()` after every step (mode switches at step ends, not located), an integer number "
      "of steps per 1 ms communication step; the largest h of 1 ms/{" + ",".join(map(str, RK4_SUBS)) +
      "} that reaches 0.1 mm is timed.")
    w("- **Matched accuracy**: ≤ 0.1 mm maximum position error over all communication points against the FMU at "
      "rtol 1e-10 (itself ≤ 1e-8 m from the independent scipy solutions above).")
    w("- The internal step count is not an FMU output: through fmpy it is the in-process count of the same run "
      "configuration (same code, tolerance and communication grid).")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    main()
