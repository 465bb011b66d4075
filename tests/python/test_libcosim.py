"""The FMU under libcosim (cosim_util.run_libcosim), compared with fmpy.

libcosim calls fmi2SetupExperiment without a tolerance, so the FMU integrates with its
default 1e-6 -- the same tolerance fmpy passes here (relative_tolerance=1e-6).  Both
masters use 1 ms communication steps, but they compute the communication points
differently:

* fmpy:     t_{n+1} = start + (n+1) * 1e-3,   h = t_{n+1} - t_n
* libcosim: t_k = (k * 1_000_000 ns) / 1e9,   h = t_{k+1} - t_k  (cosim::to_double_duration)

282 of the 2001 points differ by one ulp, so the FMU's last internal step of those
communication steps differs by ~1e-16 s, and the adaptive step-size control carries that
round-off along.  Measured (default scenario, 0..2 s): max |fmpy - libcosim| / max|signal|
= 7.9e-16 (y), 2.9e-14 (v), 7.3e-15 (p_A), 4.5e-13 (p_B, just after the impact),
2.9e-14 (q_A), 8.3e-15 (x_v), 2.1e-14 (F_f); with the log-volume chamber states q_A (a small
difference of two edge flows) reached 6.5e-11.  The comparison bound is 1e-9 of each
signal's peak: >= 20x above that round-off, and 5 orders of magnitude below what a real
protocol difference produces (a different tolerance changes y by ~1e-6 relative, an input
applied a step late by ~1e-3).  That the difference is *only* the communication-point
rounding is shown exactly: an fmpy FMU2Slave loop that calls fmi2DoStep with libcosim's
time arithmetic reproduces libcosim bit for bit, and one with fmpy's arithmetic
reproduces simulate_fmu bit for bit.

All libcosim runs use isolate=True: an FMU error during initialization makes libcosim
call std::terminate, which would otherwise kill pytest (see cosim_util's docstring).
Runtime ~2 s.
"""

from __future__ import annotations

import faulthandler
import signal
import sys

import numpy as np
import pytest

import fmpy
from fmpy.simulation import instantiate_fmu

from cosim_util import LibcosimCrash, run_libcosim

OUTS = ["y", "v", "p_A", "p_B", "q_A", "x_v", "F_f"]
STEP, STOP = 1e-3, 2.0
N = 2000
REL_BOUND = 1e-9           # of each signal's peak magnitude; see the module docstring
STROKE = 0.3


@pytest.fixture(scope="module")
def lc_default(fmu_path):
    return run_libcosim(fmu_path, STEP, STOP, {}, OUTS, isolate=True)


@pytest.fixture(scope="module")
def fmpy_default(fmu_path):
    return fmpy.simulate_fmu(fmu_path, step_size=STEP, output_interval=STEP,
                             relative_tolerance=1e-6, start_values={}, output=OUTS)


def _compare(a, b, names, what):
    diffs = {}
    for n in names:
        peak = float(np.max(np.abs(a[n])))
        d = float(np.max(np.abs(a[n] - b[n])))
        diffs[n] = d / peak if peak > 0 else d
    print(f"\n{what}: max|diff| / max|signal|: " + ", ".join(f"{n} {v:.1e}" for n, v in diffs.items()))
    bad = {n: v for n, v in diffs.items() if v > REL_BOUND}
    assert not bad, f"{what}: relative differences above {REL_BOUND:g}: {bad}"


def _replay(unzipdir, md, vr, times, tolerance=None):
    """Drive the FMU with FMU2Slave: setup (optional tolerance), init, doStep(t_k, t_{k+1}-t_k)."""
    fmu = instantiate_fmu(unzipdir, md, "CoSimulation")
    try:
        fmu.setupExperiment(tolerance=tolerance, startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        refs = [vr[n] for n in OUTS]
        rows = [fmu.getReal(refs)]
        for t0, t1 in zip(times[:-1], times[1:]):
            fmu.doStep(currentCommunicationPoint=t0, communicationStepSize=t1 - t0)
            rows.append(fmu.getReal(refs))
        fmu.terminate()
    finally:
        fmu.freeInstance()
    rows = np.array(rows)
    return {n: rows[:, i] for i, n in enumerate(OUTS)}


def test_default_scenario_libcosim_vs_fmpy(lc_default, fmpy_default):
    lc, fp = lc_default, fmpy_default
    assert len(lc["time"]) == len(fp["time"]) == N + 1
    assert lc["time"][0] == 0.0 and lc["time"][-1] == STOP
    # same grid up to one ulp of the communication point
    assert np.max(np.abs(lc["time"] - fp["time"])) <= 4.5e-16
    assert np.allclose(lc["time"], np.arange(N + 1) * STEP, rtol=0, atol=1e-15)
    _compare(fp, lc, OUTS, "fmpy vs libcosim, default scenario")
    # and the physics under libcosim: extended stop, held exactly, bridge at p_S / p_T
    assert lc["y"][-1] == STROKE and lc["v"][-1] == 0.0
    assert abs(lc["p_A"][-1] - 21e6) <= 1e-3 * 21e6 and abs(lc["p_B"][-1] - 1e5) <= 0.1 * 1e5
    i_hit = int(np.argmax(lc["y"] == STROKE))
    assert lc["time"][i_hit] == pytest.approx(1.024, abs=1e-12)   # impact at 1.023645 s
    assert np.all(lc["y"][i_hit:] == STROKE) and np.all(lc["v"][i_hit:] == 0.0)


def test_difference_is_only_the_communication_point_rounding(
        lc_default, fmpy_default, unzipdir, model_description, vr):
    k = np.arange(N + 1)
    lc_times = [int(i) * 1_000_000 / 1e9 for i in k]            # libcosim: ns -> s
    fp_times = [0.0] + [0.0 + (int(i) + 1) * STEP for i in range(N)]   # fmpy's simulateCS
    md = model_description
    # no tolerance, like libcosim: the FMU falls back to its default (1e-6)
    as_lc = _replay(unzipdir, md, vr, lc_times, tolerance=None)
    for n in OUTS:
        assert np.array_equal(as_lc[n], lc_default[n]), f"{n}: replay != libcosim"
    # an explicit 1e-6 is the same run: the FMU's fallback tolerance is 1e-6
    as_lc_tol = _replay(unzipdir, md, vr, lc_times, tolerance=1e-6)
    for n in OUTS:
        assert np.array_equal(as_lc_tol[n], lc_default[n]), f"{n}: default tolerance is not 1e-6"
    as_fp = _replay(unzipdir, md, vr, fp_times, tolerance=1e-6)
    for n in OUTS:
        assert np.array_equal(as_fp[n], fmpy_default[n]), f"{n}: replay != fmpy"
    n_diff = sum(a != b for a, b in zip(lc_times, fp_times))
    assert 0 < n_diff < N   # the two masters really do round some points differently


def test_retraction_to_the_retracted_stop(fmu_path):
    """u = -0.3, F_ext = -500 N via libcosim start values: slides out, sticks 2.868-3.430 ms,
    retracts and stops at y = 0 (reference impact time 1.061840 s) with v = 0 exactly,
    p_B -> p_S and p_A -> p_T."""
    start = {"u": -0.3, "F_ext": -500.0}
    lc = run_libcosim(fmu_path, STEP, STOP, start, OUTS, isolate=True)
    y, v, t = lc["y"], lc["v"], lc["time"]
    assert y[-1] == 0.0 and v[-1] == 0.0
    i_hit = int(np.argmax(y == 0.0))
    assert t[i_hit] == pytest.approx(1.062, abs=1e-12)
    assert np.all(y[i_hit:] == 0.0) and np.all(v[i_hit:] == 0.0)
    assert np.all(y[:i_hit] > 0.0) and np.all(y <= 0.1 + 1e-4)
    assert v[3] == 0.0 and v[2] > 0.0 and v[4] < 0.0          # stick phase at the 3 ms sample
    assert np.all(v[10:i_hit] < 0.0)
    assert np.max(np.abs(lc["x_v"][100:] - (-0.3 * 1e-3))) <= 1e-12   # spool at u * x_max
    assert abs(lc["p_A"][-1] - 1e5) <= 0.1 * 1e5 and abs(lc["p_B"][-1] - 21e6) <= 1e-3 * 21e6
    fp = fmpy.simulate_fmu(fmu_path, step_size=STEP, output_interval=STEP,
                           relative_tolerance=1e-6, start_values=start, output=OUTS)
    _compare(fp, lc, OUTS, "fmpy vs libcosim, retraction")


def test_inconsistent_parameters_fail_initialization_without_killing_the_run(fmu_path):
    """friction.F_c > friction.F_s passes each variable's own limits, but the FMU refuses
    the set during initialization (libcosim's fmi2GetReal of the initial outputs in
    initialization mode returns fmi2Error naming friction.F_c); libcosim then aborts its
    process (std::terminate), which isolate=True turns into LibcosimCrash."""
    # the forked child dies by SIGABRT: keep pytest's faulthandler from dumping the
    # inherited Python stack of the child into the log (libcosim's own message remains)
    was_enabled = faulthandler.is_enabled()
    faulthandler.disable()
    try:
        with pytest.raises((LibcosimCrash, RuntimeError)) as exc:
            run_libcosim(fmu_path, STEP, 0.01, {"friction.F_c": 500.0}, ["y"], isolate=True)
    finally:
        if was_enabled:
            faulthandler.enable(file=sys.__stderr__)
    if isinstance(exc.value, LibcosimCrash):
        assert exc.value.exitcode == -signal.SIGABRT
    # the same FMU is still usable afterwards in this process
    ok = run_libcosim(fmu_path, STEP, 0.01, {}, ["y"], isolate=True)
    assert len(ok["y"]) == 11 and np.all(np.isfinite(ok["y"])) and ok["y"][1] < 0.1
