#!/usr/bin/env python3
"""Monte-Carlo parameter sweep of the ServoCylinder FMU on a Dask cluster, through fmpy.

The study: how do the plant's tolerances and operating conditions spread the positioning
performance of the FMU's own position loop (control.mode = pid_feedforward: the seed's
feedforward + PID, here with a faster demand filter, omega_ref = 80 rad/s, and kp = 40/m)?
Each variant draws the moving mass, the friction, the bulk modulus, the external force and the
supply pressure at random (the controller's feedforward keeps its nominal 100 kg / 2000 N·s/m /
400 N model of the load), steps the demand y_ref from 0.10 to 0.12 m at 0.1 s and records the
rise time, overshoot, final error and pressure extremes. One deliberately invalid variant
(friction.F_c > friction.F_s) is added: the FMU refuses it at fmi2ExitInitializationMode, fmpy
raises FMICallException, and the sweep reports the FMU's own sentence in that row instead of
dying.

Run it (after `cargo fmu`, which builds target/fmu/ServoCylinder.fmu):

    python examples/sweep_dask.py                      # LocalCluster, 2 worker processes
    python examples/sweep_dask.py -n 200 --workers 4 --out sweep.csv
    python examples/sweep_dask.py --scheduler tcp://scheduler-host:8786    # a real cluster
    python examples/sweep_dask.py --serial             # no Dask: the reference run

On a real cluster only the scheduler address changes: the FMU's bytes travel to the workers
through the scheduler (each worker process extracts them once), and this file is sent to them
with Client.upload_file, so no shared file system is needed. The workers need Python with the
packages of tests/python/requirements.txt (fmpy, numpy, dask, distributed) and must be
x86_64 Linux, the FMU's only binary (binaries/linux64).

The results are one pandas DataFrame, one row per variant (the CSV of --out). The runs are
deterministic: a cluster run gives bit-identical numbers to the serial one (--compare checks).
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import os
import socket
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_FMU = REPO / "target" / "fmu" / "ServoCylinder.fmu"

#: The fixed part of every variant: the closed position loop and the experiment.
BASE = {"control.mode": 2, "control.omega_ref": 80.0, "control.kp": 40.0,
        "cylinder.y_start": 0.1}
STOP_TIME, STEP = 0.6, 1e-3
T_STEP, Y0, Y1 = 0.1, 0.10, 0.12
OUTPUTS = ["y", "v", "p_A", "p_B", "u_valve", "y_d"]

#: Monte-Carlo distributions: name -> (low, high), uniform.
SPACE = {
    "load.m": (50.0, 400.0),
    "friction.F_s": (100.0, 800.0),
    "fluid.beta": (0.6e9, 1.6e9),
    "F_ext": (0.0, 3000.0),
    "p_S": (14e6, 25e6),
}
#: friction.F_c is drawn as this fraction of friction.F_s (so F_c <= F_s holds).
FC_RATIO = (0.3, 0.9)

METRICS = ["t_rise", "overshoot", "error_final", "p_A_max", "p_B_max", "p_min", "v_max",
           "steps", "digest"]


def variants(n: int, seed: int = 20261213, invalid: bool = True) -> list[dict]:
    """n random variants (a seeded generator: the same list everywhere), plus one invalid."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        v = {k: float(rng.uniform(*lim)) for k, lim in SPACE.items()}
        v["friction.F_c"] = float(v["friction.F_s"] * rng.uniform(*FC_RATIO))
        out.append({"id": i, **v})
    if invalid:
        # Refused by the FMU at initialization: Coulomb friction above the breakaway level.
        out.append({"id": n, "load.m": 100.0, "friction.F_s": 300.0, "friction.F_c": 450.0,
                    "fluid.beta": 1e9, "F_ext": 1000.0, "p_S": 21e6})
    return out


# ------------------------------------------------------------------ worker side
_EXTRACTED: dict[str, tuple[str, object]] = {}


def _unpacked(fmu) -> tuple[str, object]:
    """(unzip dir, model description) of the FMU, extracted once per process. `fmu` is the
    FMU's bytes (as sent to cluster workers) or a path."""
    import fmpy

    data = fmu if isinstance(fmu, (bytes, bytearray)) else Path(fmu).read_bytes()
    key = hashlib.sha256(data).hexdigest()
    if key not in _EXTRACTED:
        d = tempfile.mkdtemp(prefix="servo_fmu_")
        path = os.path.join(d, "ServoCylinder.fmu")
        with open(path, "wb") as f:
            f.write(data)
        unzip = fmpy.extract(path, unzipdir=os.path.join(d, "x"))
        _EXTRACTED[key] = (unzip, fmpy.read_model_description(unzip))
    return _EXTRACTED[key]


def simulate_variant(fmu, variant: dict) -> dict:
    """Runs one variant; never raises for a model failure: the row says what went wrong."""
    import fmpy

    row = {k: v for k, v in variant.items()}
    start = {k: v for k, v in variant.items() if k != "id"}
    start.update(BASE)
    messages: list[str] = []

    def logger(_env, _inst, status, category, message):
        if int(status) > 1:  # errors and worse: the FMU's sentence
            messages.append(message.decode() if isinstance(message, bytes) else str(message))

    sig = np.array([(0.0, Y0), (T_STEP, Y0), (T_STEP, Y1), (STOP_TIME, Y1)],
                   dtype=[("time", float), ("y_ref", float)])
    t0 = time.perf_counter()
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    try:
        unzip, md = _unpacked(fmu)
        # fmpy prints a warning per input without a signal (they keep their start values).
        with contextlib.redirect_stdout(io.StringIO()):
            r = fmpy.simulate_fmu(unzip, model_description=md, start_values=start, input=sig,
                                  stop_time=STOP_TIME, step_size=STEP, output_interval=STEP,
                                  relative_tolerance=1e-6, output=OUTPUTS, logger=logger)
    except Exception as e:  # fmpy raises FMICallException when the FMU refuses a call
        row.update(status="failed", error=f"{type(e).__name__}: {e} {' '.join(messages)}".strip())
        row.update({m: np.nan for m in METRICS if m != "digest"}, digest="")
        row["wall_s"] = time.perf_counter() - t0
        return row
    t = np.asarray(r["time"])
    y = np.asarray(r["y"])
    after = t >= T_STEP
    dy = Y1 - Y0
    crossed = np.nonzero(after & (y >= Y0 + 0.9 * dy))[0]
    row.update(
        status="ok", error="",
        t_rise=float(t[crossed[0]] - T_STEP) if len(crossed) else np.nan,
        overshoot=float(max(0.0, (y[after].max() - Y1) / dy)),
        error_final=float(y[-1] - Y1),
        p_A_max=float(np.max(r["p_A"])), p_B_max=float(np.max(r["p_B"])),
        p_min=float(min(np.min(r["p_A"]), np.min(r["p_B"]))),
        v_max=float(np.max(np.abs(r["v"]))),
        steps=int(len(t)),
        # The whole trajectory, bit for bit: equal digests = bit-identical runs.
        digest=hashlib.sha256(np.ascontiguousarray(r).tobytes()).hexdigest(),
    )
    row["wall_s"] = time.perf_counter() - t0
    return row


# ------------------------------------------------------------------ driver side
def _table(rows: list[dict]):
    import pandas as pd

    df = pd.DataFrame(rows).sort_values("id").reset_index(drop=True)
    first = ["id", "status"] + list(SPACE) + ["friction.F_c"] + METRICS + ["error", "worker", "wall_s"]
    return df[[c for c in first if c in df.columns] + [c for c in df.columns if c not in first]]


def run_serial(fmu_path, vs: list[dict]):
    """The same runs in this process, one after the other (the reference)."""
    return _table([simulate_variant(str(fmu_path), v) for v in vs])


def run_on_cluster(client, fmu_path, vs: list[dict]):
    """Maps the variants over the cluster's workers and gathers one table. A task that dies
    on a worker (not a model failure: those are rows already) becomes a row too."""
    from distributed import as_completed

    client.upload_file(__file__)  # workers import simulate_variant from this file
    data = client.scatter(Path(fmu_path).read_bytes(), broadcast=True)
    futures = {client.submit(simulate_variant, data, v, pure=False): v for v in vs}
    rows = []
    for fut in as_completed(futures):
        v = futures[fut]
        if fut.status == "finished":
            rows.append(fut.result())
        else:
            exc = fut.exception()
            rows.append({**v, "status": "failed", "error": f"task error: {type(exc).__name__}: {exc}",
                         **{m: np.nan for m in METRICS if m != "digest"}, "digest": ""})
    return _table(rows)


def local_cluster(workers: int = 2):
    """A LocalCluster of `workers` single-threaded worker processes, no dashboard."""
    from distributed import LocalCluster

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                        dashboard_address=None)


def compare(a, b) -> list[str]:
    """Differences between two result tables (the empty list: bit-identical)."""
    diffs = []
    if len(a) != len(b):
        return [f"{len(a)} rows against {len(b)}"]
    for col in ["status", "digest"] + [m for m in METRICS if m != "digest"]:
        x, y = a[col].to_numpy(), b[col].to_numpy()
        if x.dtype.kind == "f":
            same = (x == y) | (np.isnan(x) & np.isnan(y))
        else:
            same = x == y
        for i in np.nonzero(~same)[0]:
            diffs.append(f"variant {a['id'][i]}: {col} {x[i]!r} vs {y[i]!r}")
    return diffs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", default=str(DEFAULT_FMU), help="the .fmu (default: %(default)s)")
    ap.add_argument("-n", type=int, default=40, help="random variants (plus one invalid)")
    ap.add_argument("--seed", type=int, default=20261213)
    ap.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. "
                    "tcp://host:8786; default: a LocalCluster")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    ap.add_argument("--serial", action="store_true", help="no Dask: run in this process")
    ap.add_argument("--compare", action="store_true", help="also run serially and check "
                    "that the cluster's results are bit-identical")
    ap.add_argument("--out", help="write the table as CSV")
    a = ap.parse_args(argv)
    if not Path(a.fmu).is_file():
        print(f"no FMU at {a.fmu}: build it with `cargo fmu`", file=sys.stderr)
        return 2
    vs = variants(a.n, a.seed)
    t0 = time.perf_counter()
    if a.serial:
        df = run_serial(a.fmu, vs)
    else:
        from distributed import Client

        cluster = None if a.scheduler else local_cluster(a.workers)
        with Client(a.scheduler or cluster) as client:
            print(f"cluster: {len(client.scheduler_info()['workers'])} workers at "
                  f"{client.scheduler.address}", file=sys.stderr)
            t0 = time.perf_counter()
            df = run_on_cluster(client, a.fmu, vs)
        if cluster is not None:
            cluster.close()
    wall = time.perf_counter() - t0
    ok = df[df.status == "ok"]
    print(df[["id", "status", *SPACE, "t_rise", "overshoot", "error_final",
              "p_B_max"]].to_string(index=False))
    for _, r in df[df.status != "ok"].iterrows():
        print(f"variant {r['id']} failed: {r['error']}")
    print(f"{len(df)} variants ({len(ok)} ok) in {wall:.2f} s wall "
          f"({'serial' if a.serial else 'Dask'}; median {df.wall_s.median() * 1e3:.0f} ms per "
          f"variant on {df.worker.nunique()} process(es)); rise time {ok.t_rise.min() * 1e3:.0f} … "
          f"{ok.t_rise.max() * 1e3:.0f} ms, overshoot ≤ {ok.overshoot.max() * 100:.1f} %")
    if a.out:
        df.to_csv(a.out, index=False)
        print(f"table: {a.out}")
    if a.compare and not a.serial:
        t1 = time.perf_counter()
        ref = run_serial(a.fmu, vs)
        diffs = compare(df, ref)
        print(f"serial reference: {time.perf_counter() - t1:.2f} s wall; "
              + ("bit-identical to the cluster's results" if not diffs else f"{len(diffs)} differences"))
        for d in diffs[:20]:
            print("  " + d)
        return 1 if diffs else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
