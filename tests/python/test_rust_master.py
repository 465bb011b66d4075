"""The packaged FMU under a third master: tests/rust-master, rust-fmi's importer `fmi` driving the
FMU through its C ABI, against fmpy's `simulate_fmu` making the same calls.

The Rust master makes fmpy's FMI 2.0 co-simulation call sequence (tests/rust-master/src/main.rs
lists it): the DefaultExperiment's tolerance and the stop time in fmi2SetupExperiment, the start
values one call each in model-description order before fmi2EnterInitializationMode, all inputs
in one fmi2SetReal before each step, interpolated in fmpy's arithmetic (w0·v0 + w1·v1), the
communication points t0 + k·h with steps t_{k+1} − t_k, every Real output read after each step.
With the same calls the FMU is deterministic, so the two CSVs are equal bit for bit. Where the
calls differ, the difference is bounded here and the reason given:
- fmpy's own default grid: without output_interval, simulate_fmu doubles the DefaultExperiment's
  1 ms step while the run would have more than 1000 points, so `simulate_fmu(fmu)` steps 2 ms
  (bit for bit the Rust master's --step 2e-3); against 1 ms the outputs differ at the common
  points by the integrator's error (each fmi2DoStep ends the FMU's adaptive integration at the
  communication point, so another grid takes other internal steps).
- the input arithmetic: v0 + (v1 − v0)·s instead of fmpy's form moves an input on a ramp by
  one ulp at about half the points, and the outputs by the integrator's error again.

The master is built by tests/all.sh (`cargo build --release --manifest-path
tests/rust-master/Cargo.toml`); $RUST_MASTER overrides its path.
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import fmpy
import numpy as np
import pytest

from servo_scenarios import start_values

REPO = Path(__file__).resolve().parents[2]
STEP = 1e-3


@pytest.fixture(scope="module")
def master() -> str:
    path = Path(os.environ.get("RUST_MASTER", REPO / "tests/rust-master/target/release/rust-master"))
    if not path.is_file():
        pytest.fail(f"Rust master not found at {path}: build it with `cargo build --release "
                    f"--manifest-path tests/rust-master/Cargo.toml`", pytrace=False)
    return str(path)


def run_master(master: str, fmu: str, out: Path, *args: str) -> np.ndarray:
    done = subprocess.run([master, fmu, str(out), *args], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return np.genfromtxt(out, delimiter=",", names=True)


def master_args(start: dict, table: list[tuple[float, float]] | None, **opts) -> list[str]:
    args = []
    for k, v in opts.items():
        args += [f"--{k.replace('_', '-')}", repr(v) if isinstance(v, float) else str(v)]
    for name, value in start.items():
        args += ["--set", f"{name}={value!r}"]
    if table is not None:
        args += ["--input", "y_ref=" + ",".join(f"{t!r}:{v!r}" for t, v in table)]
    return args


def run_fmpy(fmu: str, start: dict, table: list[tuple[float, float]] | None, **kwargs) -> np.ndarray:
    sig = None if table is None else np.array(table, dtype=[("time", float), ("y_ref", float)])
    return fmpy.simulate_fmu(fmu, start_values=start, input=sig, **kwargs)


def assert_bit_identical(rust: np.ndarray, py: np.ndarray):
    assert list(rust.dtype.names) == list(py.dtype.names), "the same outputs in the same order"
    assert len(rust) == len(py), (len(rust), len(py))
    for n in rust.dtype.names:
        a, b = np.asarray(rust[n], dtype=np.float64), np.asarray(py[n], dtype=np.float64)
        differ = np.flatnonzero(a.view(np.int64) != b.view(np.int64))
        assert differ.size == 0, (f"{n}: {differ.size} of {len(a)} points differ, first at "
                                  f"t = {rust['time'][differ[0]]} s: "
                                  f"{a[differ[0]]!r} vs {b[differ[0]]!r}")


def relative_differences(a: np.ndarray, b: np.ndarray, names) -> dict[str, float]:
    """max |a − b| over each output's range in a."""
    return {n: float(np.max(np.abs(a[n] - b[n])) / max(np.ptp(a[n]), 1e-300)) for n in names}


def test_default_experiment_from_the_model_description_equals_fmpy_bit_for_bit(master, fmu_path, model_description, tmp_path):
    rust = run_master(master, fmu_path, tmp_path / "default.csv")
    de = model_description.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 2.0, STEP)
    assert len(rust) == 2001 and rust["time"][0] == 0.0 and rust["time"][-1] == 2.0
    outputs = [v.name for v in model_description.modelVariables if v.causality == "output"]
    assert list(rust.dtype.names) == ["time", *outputs]
    assert_bit_identical(rust, fmpy.simulate_fmu(fmu_path, output_interval=STEP))
    # The DefaultExperiment's physics: the piston ends at the extended stop, chamber A at supply.
    md_vars = {v.name: v for v in model_description.modelVariables}
    stroke = float(md_vars["cylinder.stroke"].start)
    assert abs(rust["y"][-1] - stroke) < 1e-9 and rust["v"][-1] == pytest.approx(0.0, abs=1e-9)
    assert rust["p_A"][-1] == pytest.approx(float(md_vars["p_S"].start), rel=1e-3)


def test_tolerance_left_undefined_is_the_default_experiments(master, fmu_path, tmp_path):
    """fmpy passes the DefaultExperiment's tolerance (1e-6); a master that passes none gets the
    FMU's default, which is the same: the runs are bit-identical."""
    rust = run_master(master, fmu_path, tmp_path / "notol.csv", "--tolerance", "none")
    assert_bit_identical(rust, fmpy.simulate_fmu(fmu_path, output_interval=STEP))


PID_START = {"control.mode": 2, "control.ki": 5.0}  # pid_feedforward with integral action
PID_STEP = [(0.0, 0.1), (0.5, 0.1), (0.5, 0.2), (1.5, 0.2)]
SERVO_START = start_values("closed-loop-step")  # pi_spool, pump and relief valve: a marginal loop
SERVO_STEP = [(0.0, 0.2), (1.0, 0.2), (1.0, 0.7), (3.0, 0.7)]


@pytest.mark.parametrize("start, table, stop", [
    pytest.param(PID_START, PID_STEP, 1.5, id="pid_feedforward-step"),
    pytest.param(SERVO_START, SERVO_STEP, 3.0, id="closed-loop-step"),
])
def test_closed_loop_step_equals_fmpy_bit_for_bit(master, fmu_path, tmp_path, start, table, stop):
    rust = run_master(master, fmu_path, tmp_path / "loop.csv", *master_args(start, table, stop_time=stop))
    assert_bit_identical(rust, run_fmpy(fmu_path, start, table, stop_time=stop, output_interval=STEP))
    t, y = rust["time"], rust["y"]
    before, after = table[1], table[-1]
    # The loop holds the first demand and settles on the second (the marginal servo on a limit
    # cycle around it, test_closed_loop.py).
    assert abs(np.mean(y[(t > before[0] - 0.2) & (t < before[0])]) - before[1]) < 0.02
    assert abs(np.mean(y[t > stop - 0.5]) - after[1]) < 0.01


def test_fmpys_default_grid_is_2_ms_and_within_the_integrators_error_of_1_ms(master, fmu_path, tmp_path):
    r2 = fmpy.simulate_fmu(fmu_path)  # no output_interval: 2 s / 1 ms > 1000 points, doubled
    assert r2["time"][1] == 2e-3 and len(r2) == 1001
    assert_bit_identical(run_master(master, fmu_path, tmp_path / "2ms.csv", "--step", "2e-3"), r2)
    r1 = run_master(master, fmu_path, tmp_path / "1ms.csv")
    common = r1[::2]
    assert np.array_equal(common["time"], np.asarray(r2["time"]))
    rel = relative_differences(common, r2, r1.dtype.names[1:])
    print("\n1 ms vs 2 ms grid, max |diff| / range:", {n: f"{d:.2g}" for n, d in rel.items()})
    # rtol 1e-6: position 5e-8, pressures 3e-6, spool 2e-7 of their ranges measured; velocity
    # 1.4e-5 and the flows 1e-4 (the friction's stick-slip and the orifices near zero flow).
    bounds = {"y": 1e-6, "p_A": 3e-5, "p_B": 3e-5, "x_v": 1e-5, "v": 1e-4}
    for n, d in rel.items():
        assert d < bounds.get(n, 1e-3), (n, d)


def test_input_arithmetic_matters_to_the_last_bit_and_no_more(master, fmu_path, tmp_path):
    """y_ref on a ramp: fmpy's w0·v0 + w1·v1 gives fmpy's run bit for bit; v0 + (v1 − v0)·s
    moves y_ref by one ulp at about half the points and the outputs by the integrator's error."""
    ramp = [(0.0, 0.1), (0.2, 0.1), (0.7, 0.2), (1.5, 0.2)]
    args = master_args(PID_START, ramp, stop_time=1.5)
    same = run_master(master, fmu_path, tmp_path / "fmpy.csv", *args)
    assert_bit_identical(same, run_fmpy(fmu_path, PID_START, ramp, stop_time=1.5, output_interval=STEP))
    linear = run_master(master, fmu_path, tmp_path / "linear.csv", *args, "--interpolation", "linear")
    rel = relative_differences(same, linear, same.dtype.names[1:])
    print("\nlinear vs fmpy interpolation, max |diff| / range:", {n: f"{d:.2g}" for n, d in rel.items()})
    assert rel["y"] > 0, "one ulp in the demand reaches the outputs"
    # Measured: y 6e-9, v 7e-7, pressures 3e-7, F_rod 7e-6 of their ranges.
    for n, d in rel.items():
        assert d < 1e-4, (n, d)
