"""Closed-loop position step of a 1 m stroke cylinder fed by a fixed pump with a relief valve
(the benchmark's closed-loop position servo, S2), through fmpy and libcosim.

The PI controller inside the FMU turns the position error into a spool demand; the step
0.2 -> 0.7 m saturates the valve, drives the piston to ~10 m/s, makes both chambers cavitate
and the rod chamber spike near 87 MPa, sags the supply, and leaves a marginal limit cycle.
"""
from __future__ import annotations

import numpy as np
import pytest
import fmpy

from cosim_util import run_libcosim
from servo_scenarios import start_values

# The shipped scenario scenarios/closed-loop-step.toml is the one source of the parameters.
PARAMS = {**start_values("closed-loop-step"), "y_ref": 0.2}
OUT = ["y", "v", "p_A", "p_B", "x_v", "u_valve", "y_d", "p_supply", "q_pump", "q_relief", "q_P"]
STOP, STEP = 3.0, 1e-3


T_STEP = 1.0


def y_ref_at(t: float) -> float:
    return 0.2 if t < T_STEP - 1e-9 else 0.7


@pytest.fixture(scope="module")
def fmpy_run(fmu_path):
    sig = np.array([(0.0, 0.2), (T_STEP, 0.2), (T_STEP, 0.7), (STOP, 0.7)], dtype=[("time", float), ("y_ref", float)])
    start = {k: v for k, v in PARAMS.items() if k != "y_ref"}
    r = fmpy.simulate_fmu(fmu_path, start_values=start, input=sig, stop_time=STOP, step_size=STEP,
                          output_interval=STEP, relative_tolerance=1e-6, output=OUT)
    # fmpy may repeat the last communication point: keep one row per time.
    _, first = np.unique(np.asarray(r["time"]), return_index=True)
    return {n: np.asarray(r[n], dtype=float)[first] for n in ["time"] + OUT}


def test_violent_step_is_survived_with_physical_extremes(fmpy_run):
    r = fmpy_run
    for n in OUT:
        assert np.all(np.isfinite(r[n])), n
    move = r["time"] > 1.0
    assert np.all(np.abs(r["u_valve"]) <= 1.0) and np.any(np.abs(r["u_valve"][move]) == 1.0), "valve saturates"
    v_peak = np.max(np.abs(r["v"]))
    assert 8.0 < v_peak < 12.5, f"peak piston speed {v_peak} m/s (expected ~10)"
    pb_peak = np.max(r["p_B"])
    assert 70e6 < pb_peak < 100e6, f"rod-chamber spike {pb_peak / 1e6:.1f} MPa (expected near 87)"
    # Both chambers cavitate: towards 0 Pa absolute, never below.
    assert 0.0 < np.min(r["p_A"]) < 1e3 and 0.0 < np.min(r["p_B"]) < 1e3
    # Overshoot past the demand, within the stroke.
    assert np.max(r["y"]) > 0.7 and np.all((r["y"] >= 0.0) & (r["y"] <= 1.0))
    # Around 0.2 m before the step (already on a small limit cycle: the loop is marginal).
    before = (r["time"] > 0.8) & (r["time"] <= 1.0)
    assert abs(np.mean(r["y"][before]) - 0.2) < 0.02 and np.all(np.abs(r["y"][before] - 0.2) < 0.08)
    # A marginal limit cycle around the demand persists: count mean crossings in 2..3 s.
    late = r["time"] > 2.0
    y = r["y"][late] - np.mean(r["y"][late])
    cycles = np.count_nonzero((y[:-1] < 0) & (y[1:] >= 0))
    assert abs(np.mean(r["y"][late]) - 0.7) < 0.01 and 15 <= cycles <= 30, (np.mean(r["y"][late]), cycles)
    print(f"\npeak speed {v_peak:.2f} m/s, p_B peak {pb_peak / 1e6:.1f} MPa, "
          f"min p_A {np.min(r['p_A']):.3g} Pa, min p_B {np.min(r['p_B']):.3g} Pa, limit cycle ~{cycles} Hz")


def test_supply_sags_and_the_flow_balance_holds(fmpy_run):
    r = fmpy_run
    t, p = r["time"], r["p_supply"]
    # Idle at the relief setting before the step; the demand pulls the supply down after it.
    idle = (t > 0.5) & (t <= 1.0)
    assert np.all((p[idle] > 20.5e6) & (p[idle] < 22.6e6)), (p[idle].min(), p[idle].max())
    assert np.min(p[t > 1.0]) < 10e6, "supply pressure sags under the valve demand"
    assert np.max(p[t > 2.5]) > 19e6, "and recovers"
    # Integral balance of the supply volume over [0.2 s, 3 s]: V/β Δp = ∫(Q_pump − Q_relief − Q_P) dt.
    w = t >= 0.2
    net = r["q_pump"][w] - r["q_relief"][w] - r["q_P"][w]
    delivered = np.trapezoid(net, t[w])
    stored = 1e-3 / 1e9 * (p[w][-1] - p[w][0])
    through = np.trapezoid(r["q_pump"][w], t[w])
    assert abs(delivered - stored) < 2e-3 * through, (delivered, stored, through)


def fmpy_fixed_step(fmu_path: str, start: dict) -> dict:
    """A plain fmpy master loop with libcosim's time arithmetic, y_ref set before each step
    (zero-order hold), outputs after each step. The marginal loop amplifies even a one-ulp
    difference in a step size, so the arithmetic must be the same to compare runs."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.simulation import instantiate_fmu
    from fmpy import read_model_description, extract
    md = read_model_description(fmu_path)
    vr = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
    unzip = extract(fmu_path)
    fmu = instantiate_fmu(unzip, md, fmi_type="CoSimulation")
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for n, val in {**start, "y_ref": y_ref_at(0.0)}.items():
            ref, kind = vr[n]
            if kind == "Integer":
                fmu.setInteger([ref], [int(val)])
            else:
                fmu.setReal([ref], [float(val)])
        fmu.exitInitializationMode()
        refs = [vr[n][0] for n in OUT]
        n_steps = int(round(STOP / STEP))
        rows = [fmu.getReal(refs)]
        for k in range(n_steps):
            # libcosim: t_k = (k·10⁶ ns)/1e9 and h = t_{k+1} − t_k (cosim::to_double_duration)
            t, t_next = k * 1_000_000 / 1e9, (k + 1) * 1_000_000 / 1e9
            fmu.setReal([vr["y_ref"][0]], [y_ref_at(t)])
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
            rows.append(fmu.getReal(refs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    data = np.array(rows)
    return {"time": np.arange(n_steps + 1) * STEP, **{n: data[:, i] for i, n in enumerate(OUT)}}


def test_libcosim_runs_the_same_step_and_agrees_with_fmpy(fmu_path, fmpy_run):
    start = {k: v for k, v in PARAMS.items() if k != "y_ref"}
    c = run_libcosim(fmu_path, STEP, STOP, start, OUT, real_inputs_at=lambda t: {"y_ref": y_ref_at(t)}, isolate=True)
    r = fmpy_fixed_step(fmu_path, start)
    # The same physics as fmpy's simulate_fmu (which adds a communication point at the input
    # discontinuity, so its limit cycle runs at a slightly different phase).
    assert abs(np.max(c["p_B"]) - np.max(fmpy_run["p_B"])) < 0.02 * np.max(fmpy_run["p_B"])
    assert len(c["time"]) == len(r["time"])
    assert np.allclose(c["time"], r["time"], rtol=0, atol=1e-12)
    for n in ["y", "p_A", "p_B", "p_supply"]:
        scale = np.max(np.abs(r[n]))
        diff = np.max(np.abs(c[n] - r[n])) / scale
        assert diff < 1e-6, f"{n}: libcosim vs fmpy differ by {diff:.2e} of the peak"
