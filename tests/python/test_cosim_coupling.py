"""ServoCylinder coupled to a separate load FMU (built here with pythonfmu from tests/python/loads/),
against the monolithic model: the same load inside the ServoCylinder, solved tightly.

Scenario: valve command u steps 0 -> 0.5 at t = 0.04 s (a communication point of every h used),
0.5 s, cylinder at y = y0 = 0.1 m, load k = 2e5 N/m, c = 2e3 N.s/m, mass 100 kg, the cylinder's
own viscous friction b = 2000 N.s/m, Tustin friction off (F_s = F_c = 0) except in one run.

* force_input (load.causality = 1): the ServoCylinder owns the 100 kg; SpringDamperLoad gives
  F_ext = k (y - y0) + c v.
* motion_input (load.causality = 2): MassSpringDamperLoad owns the 100 kg (exact step of its
  linear ODE), takes F_rod and returns y, v -> y_in, v_in.
* monolithic reference for both: force_input with load.m = 100 kg, load.k = k, F_ext = -k y0 (the
  spring relaxed at y0), friction.b = b + c; fmpy.simulate_fmu, relative_tolerance 1e-9, output
  every 1 ms.

The master (cosim_coupling.couple_fmpy) is Jacobi unless stated -- libcosim's fixed-step
algorithm. Run with ``pytest -s`` to see the tables.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim_coupling import (FORCE_INPUT, MOTION_INPUT, CouplingDiscard, Slave, build_load_fmus,
                            couple_fmpy, couple_libcosim_isolated, servo_can_interpolate, servo_has)

K, C, M, Y0, B_CYL = 2e5, 2e3, 100.0, 0.1, 2000.0
T_U, U_ON, STOP = 0.04, 0.5, 0.5
REF_DT = 1e-3
H_LIST = [4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4]
#: motion_input under Jacobi/ZOH is unstable for h >= 1 ms with this load (the external mass sees
#: the ~2e7 N/m hydraulic stiffness one step late), so its table goes further down.
H_LIST_MOTION = H_LIST + [1.25e-4, 6.25e-5]
CAUSALITIES = {"force_input": FORCE_INPUT, "motion_input": MOTION_INPUT}
SMOOTH = {"friction.F_s": 0.0, "friction.F_c": 0.0}


def u_of_t(t: float) -> float:
    return 0.0 if t < T_U - 1e-12 else U_ON


def setup_for(causality: int, *, friction: dict = SMOOTH, m=M, k=K, c=C):
    """(load key, ServoCylinder start values, load start values)."""
    base = {**friction, "friction.b": B_CYL, "cylinder.y_start": Y0}
    if causality == FORCE_INPUT:
        return "spring_damper", {**base, "load.m": m, "F_ext": 0.0}, {"k": k, "c": c, "y0": Y0}
    return ("mass", {**base, "load.causality": MOTION_INPUT, "y_in": Y0, "v_in": 0.0},
            {"m": m, "k": k, "c": c, "y0": Y0, "y_start": Y0})


def monolithic(fmu_path, stop, dt, *, friction: dict = SMOOTH, m=M, k=K, c=C, t_u=T_U, rtol=1e-9):
    import fmpy
    start = {**friction, "friction.b": B_CYL + c, "cylinder.y_start": Y0, "load.m": m, "load.k": k}
    # Every input given (fmpy warns about missing ones): u steps, F_ext = -k y0 relaxes the spring at y0.
    rest = (21e6, 1e5, Y0, Y0, 0.0)  # p_S, p_T, y_ref, y_in, v_in: their start values, unused here
    sig = np.array([(0.0, 0.0, -k * Y0, *rest), (t_u, 0.0, -k * Y0, *rest), (t_u, U_ON, -k * Y0, *rest),
                    (stop, U_ON, -k * Y0, *rest)],
                   dtype=[("time", float), ("u", float), ("F_ext", float), ("p_S", float), ("p_T", float),
                          ("y_ref", float), ("y_in", float), ("v_in", float)])
    r = fmpy.simulate_fmu(fmu_path, start_values=start, input=sig, stop_time=stop, step_size=dt,
                          output_interval=dt, relative_tolerance=rtol, output=["y", "p_A"])
    t = np.asarray(r["time"])
    _, first = np.unique(np.round(t / dt).astype(np.int64), return_index=True)
    out = {n: np.asarray(r[n], dtype=float)[first] for n in ("time", "y", "p_A")}
    assert len(out["time"]) == round(stop / dt) + 1
    return out


def coupling_error(run: dict, ref: dict, ref_dt: float, y_key: str = "servo.y") -> tuple[float, float]:
    """max |y - y_ref| and max |p_A - p_A,ref| over the communication points on the reference grid."""
    t = run["time"]
    idx = np.round(t / ref_dt).astype(np.int64)
    on_grid = np.abs(idx * ref_dt - t) < 1e-12
    assert np.count_nonzero(on_grid) >= 0.9 * min(len(t), len(ref["time"])) - 1
    idx = idx[on_grid]
    return (float(np.max(np.abs(run[y_key][on_grid] - ref["y"][idx]))),
            float(np.max(np.abs(run["servo.p_A"][on_grid] - ref["p_A"][idx]))))


def orders(errs: list[float]) -> list[float]:
    return [math.log2(a / b) for a, b in zip(errs, errs[1:])]


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def servo_fmu(fmu_path, model_description):
    missing = [n for n in ("load.causality", "y_in", "v_in", "F_rod") if not servo_has(fmu_path, n)]
    assert not missing, f"the ServoCylinder FMU lacks {missing}"
    assert servo_can_interpolate(fmu_path), "canInterpolateInputs / maxOutputDerivativeOrder >= 1 expected"
    return fmu_path


@pytest.fixture(scope="module")
def loads(tmp_path_factory):
    return build_load_fmus(tmp_path_factory.mktemp("load_fmus"))


@pytest.fixture(scope="module")
def reference(servo_fmu):
    return {"smooth": monolithic(servo_fmu, STOP, REF_DT),
            "tustin": monolithic(servo_fmu, STOP, REF_DT, friction={})}


def _run(servo_fmu, loads, causality, h, *, signals="zoh", scheme="jacobi", friction=SMOOTH, **kw):
    key, s_start, l_start = setup_for(causality, friction=friction)
    return couple_fmpy(servo_fmu, loads[key], causality, h, STOP, s_start, l_start, u_of_t,
                       signals=signals, scheme=scheme, tolerance=1e-9, **kw)


@pytest.fixture(scope="module")
def tables(servo_fmu, loads, reference):
    """{(causality, scheme, signals): {h: (err_y, err_pA) | "failed at t=...: ..."}}."""
    out = {}
    for cname, caus in CAUSALITIES.items():
        hs = H_LIST if caus == FORCE_INPUT else H_LIST_MOTION
        combos = [("jacobi", s) for s in ("zoh", "extrap", "deriv")] + [("gauss-seidel", "zoh")]
        for scheme, signals in combos:
            row = {}
            for h in (H_LIST if scheme == "gauss-seidel" else hs):
                try:
                    row[h] = coupling_error(_run(servo_fmu, loads, caus, h, signals=signals, scheme=scheme),
                                            reference["smooth"], REF_DT)
                except CouplingDiscard as e:
                    row[h] = f"failed at t={e.time:g} s: {e.detail}"
            out[(cname, scheme, signals)] = row
    return out


def _fmt(row: dict) -> str:
    lines, prev = [f"{'h [ms]':>8} {'max|dy| [m]':>12} {'order':>6} {'max|dp_A| [Pa]':>15} {'order':>6}"], None
    for h, e in row.items():
        if isinstance(e, str):
            lines.append(f"{h * 1e3:8.4g}  {e}")
            prev = None
            continue
        oy = op = ""
        if prev is not None:
            oy, op = f"{math.log2(prev[0] / e[0]):6.2f}", f"{math.log2(prev[1] / e[1]):6.2f}"
        lines.append(f"{h * 1e3:8.4g} {e[0]:12.3e} {oy:>6} {e[1]:15.4g} {op:>6}")
        prev = e
    return "\n".join(lines)


# ----------------------------------------------------------------------------- the load FMUs alone
def test_load_fmus_are_exact(loads):
    from scipy.integrate import solve_ivp
    # Mass: affine force over each step, integrated exactly (to rounding).
    m, k, c, y0, ys = 3.0, 4e4, 50.0, 0.05, 0.07
    load = Slave(loads["mass"], "mass")
    try:
        load.set({"m": m, "k": k, "c": c, "y0": y0, "y_start": ys})
        load.fmu.exitInitializationMode()
        h, f0, f1, rows = 2e-3, 300.0, 4e4, []
        for i in range(100):
            t = i * h
            load.set({"F_rod": f0 + f1 * t, "F_rod_der": f1})
            load.fmu.doStep(t, h)
            rows.append(load.get(["y", "v", "a"]))
        state = load.fmu.getFMUstate()
        load.fmu.doStep(0.2, h)
        once = load.get(["y", "v"])
        load.fmu.setFMUstate(state)
        load.fmu.doStep(0.2, h)
        assert load.get(["y", "v"]) == once, "mass load: set/get FMU state does not repeat the step"
    finally:
        load.close()
    ref = solve_ivp(lambda t, x: [x[1], (f0 + f1 * t - k * (x[0] - y0) - c * x[1]) / m], (0, 0.2), [ys, 0.0],
                    method="DOP853", rtol=1e-13, atol=1e-15, t_eval=h * np.arange(1, 101))
    rows = np.array(rows)
    a_ref = (f0 + f1 * ref.t - k * (ref.y[0] - y0) - c * ref.y[1]) / m
    assert np.max(np.abs(rows[:, 0] - ref.y[0])) < 1e-12, np.max(np.abs(rows[:, 0] - ref.y[0]))
    assert np.max(np.abs(rows[:, 1] - ref.y[1])) < 1e-10 * np.max(np.abs(ref.y[1]))
    assert np.max(np.abs(rows[:, 2] - a_ref)) < 1e-9 * np.max(np.abs(a_ref))
    # Spring-damper: F = k (y - y0) + c v, the inputs moving with their slopes over the step.
    sd = Slave(loads["spring_damper"], "sd")
    try:
        sd.set({"k": K, "c": C, "y0": Y0})
        sd.fmu.exitInitializationMode()
        sd.set({"y": 0.13, "v": -0.2})
        assert sd.get(["F"])[0] == K * (0.13 - Y0) + C * -0.2
        sd.set({"y_der": 0.5, "v_der": 3.0})
        sd.fmu.doStep(0.0, 1e-3)
        F, F_der = sd.get(["F", "F_der"])
        assert F == pytest.approx(K * (0.13 + 0.5e-3 - Y0) + C * (-0.2 + 3e-3), rel=1e-14)
        assert F_der == K * 0.5 + C * 3.0
    finally:
        sd.close()


def test_monolithic_reference_is_converged(servo_fmu, reference):
    tighter = monolithic(servo_fmu, STOP, REF_DT, rtol=1e-10)
    dy = np.max(np.abs(tighter["y"] - reference["smooth"]["y"]))
    dp = np.max(np.abs(tighter["p_A"] - reference["smooth"]["p_A"]))
    print(f"\nreference rtol 1e-9 vs 1e-10: max|dy| = {dy:.2e} m, max|dp_A| = {dp:.3g} Pa")
    # Far below the smallest coupling error measured below (~5e-8 m, ~300 Pa).
    assert dy < 1e-9 and dp < 20.0, (dy, dp)
    r = reference["smooth"]
    assert 0.17 < r["y"][-1] < 0.2 and np.max(r["p_A"]) > 100e5, "the scenario moves the load"


# ----------------------------------------------------------------------------- convergence
@pytest.mark.parametrize("cname", list(CAUSALITIES))
def test_zero_order_hold_error_is_first_order(tables, cname):
    row = tables[(cname, "jacobi", "zoh")]
    print(f"\n{cname}, Jacobi, zero-order hold:\n{_fmt(row)}")
    done = {h: e for h, e in row.items() if not isinstance(e, str)}
    if cname == "force_input":
        assert len(done) == len(row), row
        ey = [e[0] for e in done.values()]
        ep = [e[1] for e in done.values()]
        assert min(orders(ey)) >= 0.8, orders(ey)
        # p_A is pre-asymptotic between 4 and 2 ms (order ~0.5 there); asserted from 2 ms down.
        assert min(orders(ep[1:])) >= 0.8, orders(ep)
        assert ey[-1] < 2e-5 and ep[-1] < 6e4, (ey[-1], ep[-1])
    else:
        # The stiff hydraulic force on an external mass: Jacobi/ZOH goes unstable for h >= ~1 ms
        # (diverges or ends in fmi2Discard); the order is taken where it is stable, h <= 0.25 ms.
        small = [h for h in done if h <= 2.5e-4]
        assert small == [h for h in H_LIST_MOTION if h <= 2.5e-4], row
        ey = [done[h][0] for h in small]
        ep = [done[h][1] for h in small]
        assert min(orders(ey)) >= 0.8 and min(orders(ep)) >= 0.8, (orders(ey), orders(ep))
        assert ey[-1] < 5e-5, ey


@pytest.mark.parametrize("cname", list(CAUSALITIES))
def test_interpolation_and_output_derivatives_beat_zero_order_hold(tables, cname):
    zoh = tables[(cname, "jacobi", "zoh")]
    lines = [f"{'h [ms]':>8} {'zoh dy':>10} {'extrap dy':>10} {'ratio':>7} {'order':>6} "
             f"{'deriv dy':>10} {'ratio':>7} {'order':>6}"]
    ratios = {"extrap": {}, "deriv": {}}
    for h in zoh:
        cells = [f"{h * 1e3:8.4g}", f"{zoh[h][0]:10.3e}" if not isinstance(zoh[h], str) else f"{'failed':>10}"]
        for sig in ("extrap", "deriv"):
            row = tables[(cname, "jacobi", sig)]
            e, prev = row[h], row.get(2 * h)
            order = ""
            if not isinstance(e, str) and prev is not None and not isinstance(prev, str):
                order = f"{math.log2(prev[0] / e[0]):6.2f}"
            if isinstance(e, str):
                cells += [f"{'failed':>10}", "", ""]
                continue
            ratio = zoh[h][0] / e[0] if not isinstance(zoh[h], str) else math.inf
            ratios[sig][h] = ratio
            cells += [f"{e[0]:10.3e}", f"{ratio:7.2f}", f"{order:>6}"]
        lines.append(" ".join(cells))
    print(f"\n{cname}, Jacobi: extrap = linear extrapolation of the last two exchanged values; "
          "deriv = slopes from fmi2GetRealOutputDerivatives and the load's derivative outputs; "
          "ratio = error(zoh) / error(variant)\n" + "\n".join(lines))
    for sig in ("extrap", "deriv"):
        row = tables[(cname, "jacobi", sig)]
        # Asserted from 2 ms down. At 4 ms (force_input) extrapolation is worse than ZOH (its
        # stability region is smaller: ratio 0.01) and deriv gains only 1.4x; in motion_input
        # extrap fails at 4 ms (ZOH fails from 1 ms up). Printed above, not asserted.
        # motion_input: from 2 ms up every variant is unstable (errors ~0.1 m), so the
        # comparison starts where the coupling is stable.
        hs = [h for h in row if h <= (2e-3 if cname == "force_input" else 1e-3)]
        assert all(not isinstance(row[h], str) for h in hs), row
        assert min(ratios[sig][h] for h in hs) > 1.5, ratios[sig]
        ey = [row[h][0] for h in hs if h <= 1e-3]
        assert min(orders(ey)) >= 1.6, (sig, orders(ey))


def test_gauss_seidel_is_more_accurate_and_stable_than_jacobi(tables):
    lines = []
    for cname in CAUSALITIES:
        gs = tables[(cname, "gauss-seidel", "zoh")]
        lines.append(f"{cname}, Gauss-Seidel (ServoCylinder first), ZOH:\n{_fmt(gs)}")
    print("\n" + "\n".join(lines))
    for cname in CAUSALITIES:
        gs, jac = tables[(cname, "gauss-seidel", "zoh")], tables[(cname, "jacobi", "zoh")]
        assert all(not isinstance(e, str) for e in gs.values()), gs
        ey = [e[0] for e in gs.values()]
        assert min(orders(ey[1:])) >= 0.8, orders(ey)
        if cname == "force_input":
            # Jacobi sees F_ext one step older: about 3x the error of Gauss-Seidel.
            assert all(jac[h][0] / gs[h][0] > 2.0 for h in gs), [(jac[h][0] / gs[h][0]) for h in gs]


def test_default_tustin_friction_force_input(servo_fmu, loads, reference):
    rows = {}
    for h in H_LIST:
        run = _run(servo_fmu, loads, FORCE_INPUT, h, friction={})
        rows[h] = coupling_error(run, reference["tustin"], REF_DT)
    print(f"\nforce_input, default Tustin friction (F_s = 400 N, F_c = 250 N), Jacobi, ZOH:\n{_fmt(rows)}")
    ey = [e[0] for e in rows.values()]
    assert min(orders(ey)) >= 0.8, orders(ey)
    assert ey[-1] < 2e-5, ey


# ----------------------------------------------------------------------------- libcosim
@pytest.mark.parametrize("cname,h", [("force_input", 1e-3), ("motion_input", 2.5e-4)])
def test_libcosim_agrees_with_the_fmpy_jacobi_master(servo_fmu, loads, cname, h):
    caus = CAUSALITIES[cname]
    key, s_start, l_start = setup_for(caus)
    # No tolerance: libcosim does not pass one either (fmi2SetupExperiment toleranceDefined=false).
    lc = couple_libcosim_isolated(servo_fmu, loads[key], caus, h, STOP, s_start, l_start, u_of_t)
    fp = couple_fmpy(servo_fmu, loads[key], caus, h, STOP, s_start, l_start, u_of_t)
    assert np.array_equal(lc["time"], fp["time"])
    worst, bitwise = {}, True
    for name in lc:
        if name == "time":
            continue
        d = np.max(np.abs(lc[name] - fp[name]))
        worst[name] = d / max(np.max(np.abs(fp[name])), 1e-300)
        bitwise &= bool(np.array_equal(lc[name], fp[name]))
    print(f"\n{cname} h = {h * 1e3:g} ms: libcosim vs fmpy Jacobi, max relative difference "
          f"{max(worst.values()):.1e} (bit-identical: {bitwise})")
    # Same FMUs, same call sequence, same time arithmetic: agreement to rounding of the data path.
    assert max(worst.values()) <= 1e-12, worst


# ----------------------------------------------------------------------------- stiff coupling
STIFF_M, STIFF_K = 1.0, 1e7
STIFF_TU, STIFF_STOP, STIFF_DT = 0.02, 0.1, 1e-5
STIFF_OK = 1e-3     # [m] "bounded": max |y - y_ref| below this (the response is ~6.5 mm)


def test_stiff_motion_input_stable_step_range(servo_fmu, loads):
    """1 kg on 1e7 N/m in motion_input: the load mass sees the hydraulic stiffness
    (~2e7 N/m) through one communication step of delay. Bisect (10 us resolution, Jacobi, ZOH)
    the largest h whose run stays accurate (max |y - y_ref| < 1 mm) and the smallest h at which
    it diverges (|y| > 1 m, non-finite, or fmi2Discard)."""
    ref = monolithic(servo_fmu, STIFF_STOP + 1e-3, STIFF_DT, m=STIFF_M, k=STIFF_K, t_u=STIFF_TU)
    response = float(np.max(np.abs(ref["y"] - Y0)))
    key, s_start, l_start = setup_for(MOTION_INPUT, m=STIFF_M, k=STIFF_K)

    def u_stiff(t):
        return 0.0 if t < STIFF_TU - 1e-12 else U_ON

    cache = {}

    def trial(h_us: int):
        if h_us not in cache:
            n = math.ceil(STIFF_STOP / (h_us * 1e-6) - 1e-9)
            try:
                r = couple_fmpy(servo_fmu, loads[key], MOTION_INPUT, h_us * 1e-6, n * h_us * 1e-6, s_start,
                                l_start, u_stiff, bound=1.0)
                err = coupling_error(r, ref, STIFF_DT, y_key="load.y")[0]
                cache[h_us] = ("bounded" if err < STIFF_OK else "limit cycle", err)
            except CouplingDiscard as e:
                cache[h_us] = ("diverged" if e.detail == "diverged" else "fmi2Discard", e.time)
        return cache[h_us]

    def bisect(lo, hi, bad):
        """lo is good, hi is bad (bad(trial)); returns the last good, first bad to 10 us."""
        assert not bad(trial(lo)) and bad(trial(hi)), (trial(lo), trial(hi))
        while hi - lo > 10:
            mid = (lo + hi) // 20 * 10
            lo, hi = (mid, hi) if not bad(trial(mid)) else (lo, mid)
        return lo, hi

    ok_max, not_ok = bisect(20, 640, lambda r: r[0] != "bounded")
    no_div, div_min = bisect(ok_max, 640, lambda r: r[0] in ("diverged", "fmi2Discard"))
    inside = max(10, ok_max // 5 // 10 * 10)
    outside = 2 * div_min
    for h in (inside, outside):
        trial(h)
    print(f"\nstiff load (1 kg, 1e7 N/m, c = 2e3 N.s/m) in motion_input, Jacobi, ZOH; response {response * 1e3:.2f} mm")
    for h in sorted(cache):
        kind, val = cache[h]
        what = f"max|dy| = {val:.3e} m" if kind in ("bounded", "limit cycle") else f"at t = {val:g} s"
        print(f"  h = {h:4d} us: {kind:12s} {what}")
    print(f"  accurate up to h = {ok_max} us (fails at {not_ok} us); diverges from h = {div_min} us "
          f"(still bounded at {no_div} us)")
    assert 20 <= ok_max < div_min <= 1000, (ok_max, div_min)
    assert cache[inside][0] == "bounded" and cache[inside][1] < 2e-3 * response, cache[inside]
    # Beyond the stable range the coupling is wrong by the order of the stroke: it diverges
    # (caught: NaN-free, fmi2Discard or the master's bound) or, since the FMU pins an imposed
    # motion at the stroke ends, slams between the stops in a bounded limit cycle.
    assert cache[outside][0] in ("diverged", "fmi2Discard") or cache[outside][1] > 10 * response, cache[outside]


# ----------------------------------------------------------------------------- rollback
@pytest.mark.parametrize("corrector", ["hold", "interp"])
@pytest.mark.parametrize("cname,h", [("force_input", 1e-3), ("motion_input", 5e-4)])
def test_iterative_master_with_rollback_is_bit_identical_to_a_direct_run(servo_fmu, loads, cname, h, corrector):
    caus = CAUSALITIES[cname]
    key, s_start, l_start = setup_for(caus)
    stop = 0.2
    it = couple_fmpy(servo_fmu, loads[key], caus, h, stop, s_start, l_start, u_of_t, iterate=corrector)
    direct = couple_fmpy(servo_fmu, loads[key], caus, h, stop, s_start, l_start, u_of_t, replay=it["applied"])
    plain = couple_fmpy(servo_fmu, loads[key], caus, h, stop, s_start, l_start, u_of_t)
    names = [n for n in it if n not in ("applied",)]
    differing = [n for n in names if not np.array_equal(it[n], direct[n])]
    assert not differing, {n: float(np.max(np.abs(it[n] - direct[n]))) for n in differing}
    # The rollback mattered: the corrected run is not the plain Jacobi run.
    assert np.max(np.abs(it["servo.y"] - plain["servo.y"])) > 1e-7


# ----------------------------------------------------------------------------- direct feedthrough
# Outputs depend directly on the inputs (ModelStructure declares no dependencies, i.e. on all of
# them): after fmi2SetReal between steps a master iterating on the coupling must read outputs of
# the new inputs. (Found by this suite and fixed in the FMU.)
def test_motion_input_outputs_follow_newly_set_inputs(servo_fmu):
    s = Slave(servo_fmu, "feedthrough")
    try:
        s.set({**SMOOTH, "friction.b": B_CYL, "load.causality": MOTION_INPUT, "y_in": Y0, "v_in": 0.01, "u": 0.0})
        s.fmu.exitInitializationMode()
        s.fmu.doStep(0.0, 1e-3)
        s.set({"y_in": 0.15, "v_in": 0.5})
        y, v, f_f = s.get(["y", "v", "F_f"])
    finally:
        s.close()
    assert (y, v) == (0.15, 0.5) and f_f == pytest.approx(B_CYL * 0.5), (y, v, f_f)
