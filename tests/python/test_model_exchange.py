"""Model exchange: the same FMU integrated by fmpy's solvers (CVODE and forward Euler) against
its own co-simulation on the DefaultExperiment (0-2 s: the piston slips back under the 1 kN
load, reverses, extends against friction, hits the extended stop at ~1.0236 s), the model
description of both interfaces, and the directional derivatives through fmpy.

Tolerances are a few times the measured differences (``pytest -s`` prints them): CVODE at
rtol 1e-6 agrees with co-simulation (ROS34PW2 at rtol 1e-6) to ~4e-7 of the stroke and ~1e-7 s
in the impact time; forward Euler at h = 20 us is first order: ~4e-5 of the stroke, ~5e-6 s.
Runtime: ~5 s (the Euler run is 100,000 steps of Python).
"""

from __future__ import annotations

import numpy as np
import pytest

import fmpy
from fmpy.simulation import instantiate_fmu
from fmpy.validation import validate_fmu

STROKE = 0.3        # cylinder.stroke [m]
P_S = 21e6          # p_S [Pa]


def _impact_time(r) -> float:
    """First arrival at the extended stop, from the last sample before it and its velocity."""
    k = int(np.argmax(r["y"] >= STROKE - 1e-12)) - 1
    return float(r["time"][k] + (STROKE - r["y"][k]) / r["v"][k])


def _on_grid(r, grid):
    """The rows of `r` at the times of `grid` (the last row at a time: event rows come first)."""
    idx = np.searchsorted(r["time"], grid + 1e-12, side="right") - 1
    assert np.allclose(r["time"][idx], grid, rtol=0, atol=1e-9)
    return r[idx]


@pytest.fixture(scope="module")
def cs(fmu_path):
    return fmpy.simulate_fmu(fmu_path)


def _agreement(me, cs, label):
    g = _on_grid(me, cs["time"])
    dy = float(np.max(np.abs(g["y"] - cs["y"]))) / STROKE
    dp = max(float(np.max(np.abs(g[p] - cs[p]))) for p in ("p_A", "p_B")) / P_S
    dt = abs(_impact_time(me) - _impact_time(cs))
    print(f"\n{label}: max|dy|/stroke = {dy:.2e}, max|dp|/p_S = {dp:.2e}, "
          f"impact {_impact_time(me):.7f} s vs {_impact_time(cs):.7f} s (|dt| = {dt:.1e} s)")
    assert g["y"][-1] == STROKE and g["v"][-1] == 0.0, "ends held at the extended stop"
    return dy, dp, dt


def test_both_interfaces_are_declared_and_validate(fmu_path, model_description):
    assert validate_fmu(fmu_path) == []
    md = model_description
    assert md.modelExchange is not None and md.coSimulation is not None
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "ServoCylinder"
    assert md.modelExchange.providesDirectionalDerivative
    assert md.numberOfContinuousStates == 31 and len(md.derivatives) == 31
    assert md.numberOfEventIndicators == 24
    states = [d.variable.derivative for d in md.derivatives]
    assert [s.name for s in states][:6] == [
        "spool.x", "spool.v", "chamber_A.s", "chamber_B.s", "piston.y", "piston.v"]
    assert all(s.causality == "local" and float(s.nominal) > 0 for s in states)


def test_cvode_agrees_with_co_simulation(fmu_path, cs):
    me = fmpy.simulate_fmu(fmu_path, fmi_type="ModelExchange", solver="CVode",
                           relative_tolerance=1e-6, output_interval=1e-3)
    dy, dp, dt = _agreement(me, cs, "CVODE rtol 1e-6")
    assert dy < 2e-6 and dp < 2e-4 and dt < 1e-6


def test_the_plain_call_runs_the_default_experiment(fmu_path, cs):
    """`simulate_fmu(fmu, fmi_type="ModelExchange")` with no options (CVODE at fmpy's
    defaults, 2 ms output): CVODE stops at the end stop with y = stroke to the last digit,
    on the surface; the FMU still switches there (it looks a moment ahead)."""
    me = fmpy.simulate_fmu(fmu_path, fmi_type="ModelExchange")
    dy = float(np.max(np.abs(np.interp(cs["time"], me["time"], me["y"]) - cs["y"]))) / STROKE
    print(f"\nplain call: max|dy|/stroke = {dy:.1e}")
    assert me["y"].max() <= STROKE * (1 + 1e-12) and me["y"][-1] == STROKE
    assert dy < 2e-6


def test_forward_euler_agrees_with_co_simulation(fmu_path, cs):
    h = 2e-5
    me = fmpy.simulate_fmu(fmu_path, fmi_type="ModelExchange", solver="Euler",
                           step_size=h, output_interval=h)
    dy, dp, dt = _agreement(me, cs, f"Euler h = {h:g} s")
    assert dy < 2e-4 and dp < 1e-2 and dt < 2e-5


def test_directional_derivatives_through_fmpy_match_a_difference_quotient(unzipdir, model_description):
    """fmi2GetDirectionalDerivative of der(piston.v) and p_A w.r.t. chamber_A.s, piston.v and
    the input u at t = 0, against a central difference through fmi2SetContinuousStates."""
    md = model_description
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = instantiate_fmu(unzipdir, md, "ModelExchange")
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.newDiscreteStates()
        fmu.enterContinuousTimeMode()
        nx = md.numberOfContinuousStates
        x0 = np.zeros(nx)
        fmu.getContinuousStates(x0.ctypes.data_as(fmpy.fmi2.POINTER(fmpy.fmi2.c_double)), nx)
        unknowns = [vr["der(piston.v)"], vr["der(chamber_A.s)"], vr["p_A"]]

        def values():
            dx = np.zeros(nx)
            fmu.getDerivatives(dx.ctypes.data_as(fmpy.fmi2.POINTER(fmpy.fmi2.c_double)), nx)
            return np.array([dx[5], dx[2], fmu.getReal([vr["p_A"]])[0]])

        for known, index, step in (("chamber_A.s", 2, 2e-7), ("piston.v", 5, 1e-6)):
            got = np.array(fmu.getDirectionalDerivative(unknowns, [vr[known]], [1.0]))
            diffs = []
            for sign in (1, -1):
                x = x0.copy()
                x[index] += sign * step
                fmu.setContinuousStates(x.ctypes.data_as(fmpy.fmi2.POINTER(fmpy.fmi2.c_double)), nx)
                diffs.append(values())
            fmu.setContinuousStates(x0.ctypes.data_as(fmpy.fmi2.POINTER(fmpy.fmi2.c_double)), nx)
            want = (diffs[0] - diffs[1]) / (2 * step)
            scale = np.max(np.abs(want))
            print(f"\nd/d{known}: FMU {got}, difference quotient {want}")
            assert np.all(np.abs(got - want) <= 1e-5 * scale + 1e-12 * np.abs(want)), known
        got_u = fmu.getDirectionalDerivative([vr["der(spool.v)"]], [vr["u"]], [1.0])[0]
        # der(spool.v) = omega^2 (u x_max - x_v) - 2 zeta omega v_v: d/du = omega^2 x_max.
        assert got_u == pytest.approx(500.0**2 * 1e-3, rel=1e-8)
        fmu.terminate()
    finally:
        fmu.freeInstance()


def test_cvode_through_the_cavitating_position_servo_step(fmu_path, repo_root):
    """The shipped closed-loop-step scenario (pi_spool loop with a pump; y_ref 0.2 -> 0.7 m at
    1 s: valve saturated, both chambers cavitating to ~0.1 Pa, rod chamber spiking to ~87 MPa,
    then a limit cycle) under CVODE in model exchange against co-simulation. Co-simulation
    at rtol 1e-6 is itself ~2e-5 m off a converged solution (README, Numerics), so CVODE runs
    at rtol 1e-8 here; the log-volume chamber states carry it through the cavitation floor."""
    import tomllib

    sc = tomllib.loads((repo_root / "scenarios" / "closed-loop-step.toml").read_text())
    items = {"supply.model": {"fixed_pump": 2}, "control.mode": {"pi_spool": 3}}
    start = {k: items[k][v] if k in items else v for k, v in sc["parameters"].items()}
    start["F_ext"] = 0.0
    y_ref = np.array([(0.0, 0.2), (1.0, 0.2), (1.0, 0.7), (3.0, 0.7)],
                     dtype=[("time", float), ("y_ref", float)])
    common = dict(start_values=start, input=y_ref, stop_time=3.0, output_interval=1e-3,
                  output=["y", "p_A", "p_B"])
    cs = fmpy.simulate_fmu(fmu_path, relative_tolerance=1e-6, **common)
    me = fmpy.simulate_fmu(fmu_path, fmi_type="ModelExchange", relative_tolerance=1e-8,
                           record_events=False, **common)
    dy = float(np.max(np.abs(np.interp(cs["time"], me["time"], me["y"]) - cs["y"])))
    floor = (me["p_A"].min(), cs["p_A"].min())
    peak = (me["p_B"].max(), cs["p_B"].max())
    print(f"\nclosed-loop step, CVODE rtol 1e-8 vs co-simulation rtol 1e-6: max|dy| = {dy:.1e} m, "
          f"min p_A {floor[0]:.4f} vs {floor[1]:.4f} Pa, max p_B {peak[0] / 1e6:.3f} vs "
          f"{peak[1] / 1e6:.3f} MPa")
    assert dy < 1e-4
    assert floor[0] == pytest.approx(floor[1], rel=1e-2) and floor[0] < 1.0
    assert peak[0] == pytest.approx(peak[1], rel=1e-3) and peak[0] > 80e6
