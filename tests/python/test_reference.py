"""The FMU against the independent SciPy reference (reference_model.py, Radau, rtol 1e-10).

Scenarios (constant inputs, 1 ms output grid; the FMU run under fmpy with
output_interval = step_size = 1e-3 and relative_tolerance in 1e-4, 1e-6, 1e-8):

* ``extend``  -- the defaults (u = 0.5, F_ext = 1000 N), 0..2 s: F_app(0) = -898 N, so the
  piston starts sliding in, **reverses** at 2.276190 ms (sliding- -> sliding+, F_app is
  already > F_s there), extends and **hits the extended stop** at 1.023645395 s.
* ``retract`` -- u = -0.3, F_ext = -500 N (load pulling the rod out), 0..1.5 s: starts
  sliding out (F_app(0) = +601.8 N), comes to rest at 2.868057 ms and **sticks** (|F_app|
  <= F_s) until 3.430050 ms, breaks away inwards (**reversal** through a stick phase)
  and **hits the retracted stop** at 1.061840346 s.

Measured on this machine (max over the 1 ms grid; FMU minus reference; Pa columns are
absolute errors, p_S = 21e6 Pa; dt_ev = largest event-time error, from the FMU's
logEvents lines, which print t with 1 ns resolution):

  scenario  tol    |dy| m    |dv| m/s  |dp_A| Pa |dp_B| Pa |dx_v| m   |dF_f| N   dt_ev s
  extend    1e-4   1.60e-06  7.84e-04  8.87e+03  5.60e+03  4.52e-08  1.57e+00  1.24e-06
  extend    1e-6   3.45e-08  1.69e-05  1.89e+02  5.83e+02  8.11e-10  3.38e-02  3.5e-09
  extend    1e-8   4.35e-10  2.08e-07  4.00e+00  4.05e+00  9.23e-12  4.17e-04  <=1e-9
  retract   1e-4   1.06e-06  5.44e-04  6.63e+03  3.57e+03  4.16e-08  1.09e+00  1.43e-06
  retract   1e-6   2.64e-08  1.34e-05  4.28e+02  8.66e+01  8.27e-10  2.69e-02  9e-09
  retract   1e-8   3.74e-10  1.92e-07  2.69e+00  1.62e+00  9.59e-12  3.84e-04  <=1e-9

  Error reduction per 100x tolerance step: y 40-80x, v 46-80x, p 9.6-144x.
  The reference itself (rtol 1e-10 vs 1e-11): |dy| <= 1.2e-13 m, |dp| <= 8e-4 Pa, event
  times <= 5e-14 s, i.e. >= 1000x below the FMU's errors at tol 1e-8.

Bounds below are ~3x the measured figures (rounded up).  Total runtime ~8 s (the two
rtol-1e-10 reference runs take ~1 s each).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import fsolve

import fmpy
import reference_model as rm

TOLS = (1e-4, 1e-6, 1e-8)
P_S = rm.DEFAULTS["p_S"]

SCENARIOS = {
    "extend": dict(
        params={},
        stop=2.0,
        events=[("sliding-", "sliding+"), ("sliding+", "at extended stop")],
        stop_pos=rm.DEFAULTS["cylinder.stroke"],
    ),
    "retract": dict(
        params={"u": -0.3, "F_ext": -500.0},
        stop=1.5,
        events=[("sliding+", "stuck"), ("stuck", "sliding-"), ("sliding-", "at retracted stop")],
        stop_pos=0.0,
    ),
}

# Per tolerance: max |dy| [m], max |dv| [m/s], max |dp| / p_S, max |dx_v| [m],
# max |dF_f| [N], event time [s].  ~3x the largest measured value of both scenarios.
BOUNDS = {
    1e-4: dict(y=5e-6, v=2.5e-3, p=1.5e-3, x_v=1.5e-7, F_f=5.0, t_ev=5e-6),
    1e-6: dict(y=1e-7, v=5e-5, p=1e-4, x_v=2.5e-9, F_f=0.1, t_ev=3e-8),
    1e-8: dict(y=1.5e-9, v=6e-7, p=7e-7, x_v=3e-11, F_f=1.5e-3, t_ev=3e-9),
}
# Minimum error reduction from one tolerance to the next (100x smaller tolerance).
MIN_REDUCTION = dict(y=10.0, v=10.0, x_v=10.0, p_A=5.0, p_B=5.0, F_f=5.0)
COMPARED = ("y", "v", "p_A", "p_B", "q_A", "q_B", "x_v", "F_f")


def _grid(stop: float) -> np.ndarray:
    return np.round(np.arange(int(round(stop / 1e-3)) + 1) * 1e-3, 12)


@pytest.fixture(scope="module")
def reference():
    cache = {}

    def get(name):
        if name not in cache:
            sc = SCENARIOS[name]
            cache[name] = rm.simulate(sc["params"], _grid(sc["stop"]), rtol=1e-10)
        return cache[name]

    return get


@pytest.fixture(scope="module")
def fmu_run(simulate_logged):
    cache = {}

    def get(name, tol):
        if (name, tol) not in cache:
            sc = SCENARIOS[name]
            r, events, messages = simulate_logged(
                start_values=sc["params"], stop_time=sc["stop"], relative_tolerance=tol,
                output_interval=1e-3, step_size=1e-3)
            assert not [m for m in messages if m[0] > 1], f"FMU reported problems: {messages}"
            cache[(name, tol)] = (r, events)
        return cache[(name, tol)]

    return get


def _errors(r, ref) -> dict[str, float]:
    assert len(r["time"]) == len(ref["time"])
    assert np.allclose(r["time"], ref["time"], rtol=0, atol=1e-12), "time grids differ"
    return {k: float(np.max(np.abs(r[k] - ref[k]))) for k in COMPARED}


def _event_error(events, ref_events) -> float:
    return max(abs(a[0] - b[0]) for a, b in zip(events, ref_events))


# ----------------------------------------------------------------------------- tests
@pytest.mark.parametrize("name", SCENARIOS)
def test_reference_scenario_is_as_described(name, reference, ref_piston_events):
    """Guards the scenario itself: the reference shows the intended event sequence."""
    ref = reference(name)
    assert ref["warnings"] == []
    assert [e[1:] for e in ref_piston_events(ref)] == SCENARIOS[name]["events"]


@pytest.mark.parametrize("tol", TOLS)
@pytest.mark.parametrize("name", SCENARIOS)
def test_fmu_matches_reference(name, tol, reference, fmu_run, ref_piston_events):
    ref = reference(name)
    r, events = fmu_run(name, tol)
    err = _errors(r, ref)
    b = BOUNDS[tol]
    assert err["y"] <= b["y"], f"max|dy| = {err['y']:.3e} m > {b['y']:.1e} m"
    assert err["v"] <= b["v"], f"max|dv| = {err['v']:.3e} m/s > {b['v']:.1e} m/s"
    for p in ("p_A", "p_B"):
        assert err[p] <= b["p"] * P_S, f"max|d{p}| = {err[p]:.3e} Pa > {b['p']:.0e} p_S"
    assert err["x_v"] <= b["x_v"], f"max|dx_v| = {err['x_v']:.3e} m"
    assert err["F_f"] <= b["F_f"], f"max|dF_f| = {err['F_f']:.3e} N"

    # same mode switches, at the same times
    ref_ev = ref_piston_events(ref)
    assert [e[1:] for e in events] == [e[1:] for e in ref_ev], (events, ref_ev)
    assert _event_error(events, ref_ev) <= b["t_ev"], (events, ref_ev)

    # impact: first sample with y exactly at the stop is the same; held there with v == 0
    stop_pos = SCENARIOS[name]["stop_pos"]
    i_ref = int(np.argmax(ref["y"] == stop_pos))
    i_fmu = int(np.argmax(r["y"] == stop_pos))
    assert ref["y"][i_ref] == stop_pos and r["y"][i_fmu] == stop_pos, "stop never reached"
    assert i_fmu == i_ref, f"impact sample t = {r['time'][i_fmu]} vs reference {ref['time'][i_ref]}"
    assert np.all(r["y"][i_fmu:] == stop_pos) and np.all(r["v"][i_fmu:] == 0.0)
    assert np.all(r["y"][:i_fmu] != stop_pos)


@pytest.mark.parametrize("name", SCENARIOS)
def test_errors_shrink_with_tolerance(name, reference, fmu_run, ref_piston_events):
    ref = reference(name)
    ref_ev = ref_piston_events(ref)
    errs = {}
    print(f"\n[{name}] FMU - reference (rtol 1e-10), max over the 1 ms grid")
    print("  tol    " + " ".join(f"{k:>9}" for k in COMPARED) + "   dt_event")
    for tol in TOLS:
        r, events = fmu_run(name, tol)
        errs[tol] = _errors(r, ref)
        dte = _event_error(events, ref_ev) if len(events) == len(ref_ev) else float("nan")
        print(f"  {tol:.0e}  " + " ".join(f"{errs[tol][k]:9.2e}" for k in COMPARED) + f"   {dte:.2e}")
    for coarse, fine in zip(TOLS, TOLS[1:]):
        for k, factor in MIN_REDUCTION.items():
            assert errs[fine][k] * factor <= errs[coarse][k], (
                f"{k}: error {errs[fine][k]:.3e} at tol {fine:g} is not {factor:g}x below "
                f"{errs[coarse][k]:.3e} at tol {coarse:g}")
    # The flows' largest errors sit at different features from one tolerance to the next (at
    # 1e-4 the start, where the explicit method is accurate, 6.3e-8 m³/s; at 1e-6 the
    # settling after the end-stop impact, 1.2e-7 m³/s, as with ROS34PW2 alone): they must
    # converge over the range, not step by step.
    for k in ("q_A", "q_B"):
        assert errs[TOLS[-1]][k] * 10.0 <= errs[TOLS[0]][k], (k, errs)
        assert max(errs[t][k] for t in TOLS[1:]) < 3.0 * errs[TOLS[0]][k], (k, errs)


def test_stick_phase_and_reversals_on_the_grid(reference, fmu_run):
    """Sample-level physics at tol 1e-6: the reversal of `extend` falls between the 2 and
    3 ms samples; in `retract` the 3 ms sample lies in the stick phase (2.868-3.430 ms)."""
    r, _ = fmu_run("extend", 1e-6)
    ref = reference("extend")
    assert r["v"][2] < 0.0 < r["v"][3] and ref["v"][2] < 0.0 < ref["v"][3]
    assert np.all(r["v"][:3][1:] < 0.0)

    r, _ = fmu_run("retract", 1e-6)
    ref = reference("retract")
    A_A, A_B = rm.DEFAULTS["cylinder.A_A"], rm.DEFAULTS["cylinder.A_B"]
    assert r["v"][2] > 0.0 and ref["v"][2] > 0.0           # still sliding out at 2 ms
    assert r["v"][3] == 0.0 and ref["v"][3] == 0.0         # stuck, exactly at rest
    f_app = r["p_A"][3] * A_A - r["p_B"][3] * A_B - (-500.0)
    assert r["F_f"][3] == pytest.approx(f_app, rel=1e-12)   # static friction = F_app
    assert abs(f_app) <= rm.DEFAULTS["friction.F_s"]
    assert r["F_f"][3] == pytest.approx(ref["F_f"][3], abs=1.0)
    assert r["v"][4] < 0.0 and ref["v"][4] < 0.0           # broken away inwards


def test_leakage_breakaway(simulate_logged, ref_piston_events):
    """u = 0, F_ext = 100 N, default radial clearance c_r = 3e-6 m: the closed valve's
    clearance leaks pressurise both chambers until F_app reaches F_s and the piston breaks
    away.  Reference breakaway 0.043730917 s; FMU (tol 1e-6) measured 0.043730919 s."""
    params = {"u": 0.0, "F_ext": 100.0}
    t_out = _grid(0.1)
    ref = rm.simulate(params, t_out, rtol=1e-10)
    ref_ev = ref_piston_events(ref)
    assert [e[1:] for e in ref_ev] == [("stuck", "sliding+")], ref_ev
    r, events, _ = simulate_logged(start_values=params, stop_time=0.1, output_interval=1e-3)
    assert [e[1:] for e in events] == [("stuck", "sliding+")], events
    assert abs(events[0][0] - ref_ev[0][0]) <= 3e-8, (events, ref_ev)
    before = r["time"] < ref_ev[0][0] - 1e-4
    assert np.all(r["v"][before] == 0.0) and np.all(r["y"][before] == 0.1)
    assert np.max(np.abs(r["p_A"] - ref["p_A"])) <= 1e-4 * P_S
    assert np.max(np.abs(r["y"] - ref["y"])) <= 1e-7


def test_input_steps_match_reference(fmu_path):
    """The input scenario of test_fmpy.py (u: 0 -> 0.5 at 0.2 s -> -0.5 at 1.0 s via fmpy's
    `input`, F_ext = 100 N, leak-tight valve c_r = 0) against the reference:

    * 0..0.2 s the state is exactly constant (checked in test_fmpy.py), so on 0.2..1.0 s the
      FMU must equal the constant-input reference for u = 0.5 started at rest, shifted by
      0.2 s.  A step applied one communication step late would show up as ~2e-4 m in y.
      Measured (tol 1e-6): max|dy| 3.4e-8 m, max|dv| 1.7e-5 m/s, max|dp| 186 Pa.
    * at 1.5 s, 0.5 s after the reversal, the retraction runs at the steady state of
      docs/model.md's equations with x_v = -0.5 x_max (dp/dt = 0, dv/dt = 0; solved here
      with the reference's valve and friction functions).  Measured: v within 7e-8
      relative, p_A within 3e-10 relative.
    """
    sig = np.array([(0.0, 0.0), (0.2, 0.0), (0.2, 0.5), (1.0, 0.5), (1.0, -0.5), (1.5, -0.5)],
                   dtype=[("time", float), ("u", float)])
    base = {"F_ext": 100.0, "valve.c_r": 0.0}
    r = fmpy.simulate_fmu(fmu_path, start_values=base, input=sig, stop_time=1.5,
                          output_interval=1e-3)
    t = r["time"]
    seg = (t >= 0.2 - 1e-12) & (t <= 1.0 + 1e-12)
    ref = rm.simulate({**base, "u": 0.5}, _grid(0.8), rtol=1e-10)
    assert seg.sum() == len(ref["time"])
    assert np.allclose(t[seg] - 0.2, ref["time"], rtol=0, atol=1e-12)
    dy = np.max(np.abs(r["y"][seg] - ref["y"]))
    dv = np.max(np.abs(r["v"][seg] - ref["v"]))
    dp = max(np.max(np.abs(r[p][seg] - ref[p])) for p in ("p_A", "p_B"))
    assert dy <= 1e-7 and dv <= 5e-5 and dp <= 1e-4 * P_S, (dy, dv, dp)

    # steady retraction
    M = rm._Model({**base, "u": -0.5})
    x_v = -0.5 * M.x_max

    def residual(z):
        p_A, p_B, v = z[0] * 1e6, z[1] * 1e6, z[2]
        q_A, q_B = M.valve_flows(x_v, p_A, p_B)
        q_L = M.C_leak * (p_A - p_B)
        return [(q_A - M.A_A * v - q_L) * 1e4, (q_B + M.A_B * v + q_L) * 1e4,
                (M.F_app(p_A, p_B) - M.F_tustin(v, -1.0)) * 1e-3]

    z, info, ier, msg = fsolve(residual, [8.0, 12.0, -0.15], xtol=1e-13, full_output=True)
    assert max(abs(x) for x in residual(z)) < 1e-9, msg
    p_A, p_B, v = z[0] * 1e6, z[1] * 1e6, z[2]
    assert r["v"][-1] == pytest.approx(v, rel=1e-6), (r["v"][-1], v)
    assert r["p_A"][-1] == pytest.approx(p_A, rel=1e-6) and r["p_B"][-1] == pytest.approx(p_B, rel=1e-6)
    assert r["x_v"][-1] == pytest.approx(x_v, rel=1e-12)


@pytest.mark.parametrize("tol", (1e-3, 1e-4, 1e-5))
def test_chamber_pressures_settle_through_coarse_communication_steps(fmu_path, reference, tol):
    """After the impact (``extend``) the bridge settles with p_A -> p_S and p_B -> p_T, where
    the orifices' slope grows without bound as their Δp vanishes: a loose tolerance and long
    communication steps (10, 100, 500 ms) leave the integrator free to take long steps there.
    The pressures at the communication points after 1.05 s stay within 3·tol·p_S of the
    reference (the chamber states' absolute tolerance is tol·p_S/β, their error weight
    tol·(p_S/β + |s|), ≈ 2·tol·p_S/β for chamber A at supply pressure). Measured: at most
    2.4·tol·p_S (p_A through 10 ms steps at tol 1e-3 and 1e-4), p_B at most 1.45·tol·p_S; no
    grid point of p_B below 96.9 kPa.

    Before the explicit method's stalled steps counted for the implicit one it stalled there:
    at tol 1e-4 with 100 ms steps it held chamber B 25 kPa (11.8·tol·p_S) above its
    equilibrium for a second (a fixed point of its step map, f ≠ 0); 6.7·tol·p_S at tol 1e-5
    through 10 ms steps; at tol 1e-3 through 100 ms steps chamber B went into cavitation
    (p_B down to 49 kPa at the grid points).
    """
    ref = reference("extend")
    t_ref = np.round(ref["time"], 9)
    for h in (0.01, 0.1, 0.5):
        r = fmpy.simulate_fmu(fmu_path, stop_time=2.0, relative_tolerance=tol, output_interval=h)
        after = r["time"] > 1.05
        idx = np.searchsorted(t_ref, np.round(r["time"][after], 9))
        assert np.allclose(ref["time"][idx], r["time"][after], rtol=0, atol=1e-9)
        for p in ("p_A", "p_B"):
            err = float(np.max(np.abs(r[p][after] - ref[p][idx])))
            assert err <= 3 * tol * P_S, f"{p}: {err:.3g} Pa off at tol {tol:g}, step {h:g} s"
        assert np.min(r["p_B"]) > 0.5 * rm.DEFAULTS["p_T"], f"p_B down to {np.min(r['p_B']):.3g} Pa"
