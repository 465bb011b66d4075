"""The FMU under fmpy: packaging, model description vs binary, default experiment, inputs.

Physics and protocol are asserted with numbers; see docs/model.md for the equations and
the declared variables (`servo-fmu variables`).  Runtime: a few seconds (the plot test
starts plotly's Kaleido renderer, ~1 s).
"""

from __future__ import annotations

import math
import pathlib
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

import fmpy
from fmpy.fmi1 import FMICallException
from fmpy.simulation import instantiate_fmu
from fmpy.validation import validate_fmu

OUTPUTS = ["y", "v", "p_A", "p_B", "q_A", "q_B", "x_v", "F_f",
           "u_valve", "y_d", "p_supply", "q_pump", "q_relief", "P_hyd", "q_P", "F_rod",
           "i_coil_a", "i_coil_b", "x_pilot"]
STROKE = 0.3        # cylinder.stroke start value [m]
P_S = 21e6          # p_S start value [Pa]
P_T = 1e5           # p_T start value [Pa]
X_MAX = 1e-3        # valve.x_max start value [m]
A_A, A_B = 3.117e-3, 2.099e-3   # cylinder areas [m^2]
F_S = 400.0         # friction.F_s [N]


# ----------------------------------------------------------------------------- helpers
class _Probe:
    """A bare FMU2Slave (fmpy.fmi2) instance that records what the FMU logs."""

    def __init__(self, unzipdir, md):
        self.messages: list[tuple[int, str, str]] = []

        def logger(_env, _inst, status, category, message):
            dec = lambda s: s.decode("utf-8", "replace") if isinstance(s, bytes) else str(s)
            self.messages.append((int(status), dec(category), dec(message)))

        self._logger = logger
        self.fmu = instantiate_fmu(unzipdir, md, "CoSimulation", logger=logger)

    def __enter__(self):
        return self.fmu

    def __exit__(self, *exc):
        self.fmu.freeInstance()
        return False


def _declared_bounds(var):
    lo = float(var.min) if var.min is not None else None
    hi = float(var.max) if var.max is not None else None
    return lo, hi


def _variables_txt(repo_root):
    """The declared variables (`servo-fmu variables`) as name -> dict(vr, causality, unit,
    start, min, max) in the old table's text form: "(0" marks an exclusive 0, an enumeration's
    unit is "enum <Type>" and its start the item's name."""
    from declared import declarations

    def num(x):
        return "" if x is None else repr(float(x))

    rows = {}
    for d in declarations():
        if d["type"] == "Integer":
            rows[d["name"]] = dict(vr=d["vr"], causality=d["causality"], unit=f"enum {d['enumeration']}",
                                   start=d["items"][d["start"] - 1], min="", max="")
            continue
        lo = num(d["min"])
        if d["min_exclusive"]:
            lo = "(" + ("0" if d["min"] == 0 else lo)
        elif d["min"] == 0:
            lo = "0"
        rows[d["name"]] = dict(vr=d["vr"], causality=d["causality"], unit=d["unit"],
                               start=num(d["start"]), min=lo, max=num(d["max"]))
    return rows


# ----------------------------------------------------------------------------- packaging
def test_validate_fmu_reports_no_problems(fmu_path):
    problems = validate_fmu(fmu_path)
    assert problems == [], "fmpy.validation.validate_fmu found problems:\n" + "\n".join(problems)


def test_default_experiment_is_declared(model_description):
    de = model_description.defaultExperiment
    assert de is not None, "no DefaultExperiment in modelDescription.xml"
    assert float(de.startTime) == 0.0
    assert float(de.stopTime) == 2.0
    assert float(de.tolerance) == 1e-6
    assert float(de.stepSize) == 1e-3


# ----------------------------------------------------------------------------- default run
def test_default_experiment_run(fmu_path):
    """simulate_fmu with no options runs the DefaultExperiment (0..2 s, tol 1e-6).

    Default scenario (u = 0.5, F_ext = 1000 N, y_start = 0.1 m): the piston first slides
    in (F_app = -898 N), reverses at ~2.3 ms, extends and hits the extended stop at
    ~1.0236 s, where the bridge settles at p_A -> p_S and p_B -> p_T (+ leakage).
    """
    r = fmpy.simulate_fmu(fmu_path)
    t = r["time"]
    for n in OUTPUTS:
        assert np.all(np.isfinite(r[n])), f"non-finite values in {n}"
    # grid: stop time 2 s; fmpy doubles the 1e-3 stepSize until there are <= 1000 intervals
    assert t[0] == 0.0 and t[-1] == pytest.approx(2.0, abs=1e-12)
    assert len(t) == 1001
    assert np.allclose(np.diff(t), 2e-3, rtol=0, atol=1e-12)

    y, v, p_A, p_B = r["y"], r["v"], r["p_A"], r["p_B"]
    assert y[-1] == STROKE, f"final y = {y[-1]!r}, expected exactly the stroke {STROKE}"
    assert v[-1] == 0.0, f"final v = {v[-1]!r}, expected exactly 0 at the stop"
    assert abs(p_A[-1] - P_S) <= 1e-3 * P_S, f"final p_A = {p_A[-1]:.1f} Pa"
    assert abs(p_B[-1] - P_T) <= 0.1 * P_T, f"final p_B = {p_B[-1]:.1f} Pa"
    assert np.all(p_A > 0.0) and np.all(p_B > 0.0), "absolute pressure at or below 0 Pa"
    assert np.all(y >= 0.0) and np.all(y <= STROKE), f"y outside [0, stroke]: {y.min()}..{y.max()}"
    # once at the stop it stays there, held exactly (inelastic impact, F_app > -F_s)
    i_hit = int(np.argmax(y == STROKE))
    assert 1.0 < t[i_hit] < 1.1, f"impact sample at t = {t[i_hit]}"
    assert np.all(y[i_hit:] == STROKE) and np.all(v[i_hit:] == 0.0)
    # the spool settles at u * x_max = 0.5 mm
    assert abs(r["x_v"][-1] - 0.5 * X_MAX) <= 1e-12


def test_default_run_uses_the_declared_tolerance(fmu_path):
    """The tolerance fmpy passes in fmi2SetupExperiment reaches the integrator: the default
    run is bit-identical to an explicit 1e-6 run and differs from a 1e-4 run."""
    base = fmpy.simulate_fmu(fmu_path)
    same = fmpy.simulate_fmu(fmu_path, relative_tolerance=1e-6, output_interval=2e-3)
    loose = fmpy.simulate_fmu(fmu_path, relative_tolerance=1e-4, output_interval=2e-3)
    for n in OUTPUTS:
        assert np.array_equal(base[n], same[n]), f"{n}: default run != explicit tol 1e-6 run"
    assert np.max(np.abs(loose["y"] - base["y"])) > 1e-7, "tolerance 1e-4 changed nothing"


def test_debug_logging_does_not_change_results(fmu_path, simulate_logged):
    plain = fmpy.simulate_fmu(fmu_path)
    logged, events, _ = simulate_logged()
    for n in OUTPUTS:
        assert np.array_equal(plain[n], logged[n]), f"{n} differs with debug logging on"
    assert [e[1:] for e in events] == [("sliding-", "sliding+"),
                                       ("sliding+", "at extended stop")], events


def test_plot_result_renders_to_file(fmu_path, tmp_path):
    """fmpy.util.plot_result(result, filename=...) renders the result to an image file.

    fmpy 0.3.32's plot_result does not use matplotlib: it builds a plotly figure and
    writes it with ``figure.write_image`` (Kaleido).  It therefore needs the ``plotly`` and
    ``kaleido`` packages; kaleido 0.2.1 ships its own headless Chromium, so it works
    offline (kaleido >= 1 needs a separately installed Chrome).  Verified with
    plotly 5.24.1 + kaleido 0.2.1.
    """
    import fmpy.util

    missing = []
    for mod in ("plotly", "kaleido"):
        try:
            __import__(mod)
        except ImportError:
            missing.append(mod)
    if missing:
        pytest.fail(
            f"fmpy.util.plot_result (fmpy {fmpy.__version__}) renders with plotly + Kaleido, "
            f"not matplotlib; missing: {', '.join(missing)}. Install plotly==5.24.1 and "
            "kaleido==0.2.1 (add them to tests/python/requirements.txt).", pytrace=False)

    r = fmpy.simulate_fmu(fmu_path)
    out = tmp_path / "servo_default.png"
    # plot_result stacks one subplot per output with plotly's default spacing, which allows at
    # most 18 rows; the FMU has 19 outputs (the valve family's coil currents and pilot
    # position among them, 0 with the default valve): plot the cylinder's.
    names = [n for n in r.dtype.names[1:] if n not in ("i_coil_a", "i_coil_b", "x_pilot")]
    fmpy.util.plot_result(r, names=names, filename=str(out))
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG file"
    assert len(data) > 10_000, f"suspiciously small plot ({len(data)} bytes)"


# ----------------------------------------------------------------------------- model description vs binary
def test_start_values_and_limits_match_the_binary(unzipdir, model_description):
    """For every parameter and input: in initialization mode fmi2GetReal returns the XML
    start value exactly; fmi2SetReal refuses a value below the declared min (far below
    and the next double below) and above the declared max, leaves the value unchanged
    when it refuses, and accepts the start value itself."""
    md = model_description
    settable = [v for v in md.modelVariables if v.causality in ("parameter", "input") and v.type == "Real"]
    rows = _variables_txt(pathlib.Path(__file__).resolve().parents[2])
    expected = [n for n, r in rows.items() if r["causality"] in ("parameter", "input") and not r["unit"].startswith("enum")]
    assert [v.name for v in settable] == expected, "Real parameters+inputs differ from the declarations"
    problems = []
    for var in settable:
        start = float(var.start)
        lo, hi = _declared_bounds(var)
        probe = _Probe(unzipdir, md)
        with probe as fmu:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            got = fmu.getReal([var.valueReference])[0]
            if got != start:
                problems.append(f"{var.name}: getReal = {got!r}, XML start = {var.start}")
            bad_values = []
            if lo is not None:
                bad_values += [lo - max(1.0, abs(lo)), math.nextafter(lo, -math.inf)]
            if hi is not None:
                bad_values += [hi + max(1.0, abs(hi)), math.nextafter(hi, math.inf)]
            for bad in bad_values:
                n_msg = len(probe.messages)
                try:
                    fmu.setReal([var.valueReference], [bad])
                    problems.append(f"{var.name}: setReal({bad!r}) outside [{var.min}, {var.max}] accepted")
                except FMICallException as exc:
                    if exc.status < 3:
                        problems.append(f"{var.name}: setReal({bad!r}) returned status {exc.status}, expected error")
                    logged = " ".join(m for _, _, m in probe.messages[n_msg:])
                    if var.name not in logged:
                        problems.append(f"{var.name}: refusal message does not name the variable: {logged!r}")
                after = fmu.getReal([var.valueReference])[0]
                if after != start:
                    problems.append(f"{var.name}: value changed to {after!r} by a refused setReal")
            try:
                fmu.setReal([var.valueReference], [start])
            except FMICallException as exc:
                problems.append(f"{var.name}: setReal(start = {start!r}) refused: {exc}")
    assert not problems, "\n".join(problems)


def test_exclusive_minimums_are_enforced(unzipdir, model_description, repo_root):
    """Exclusive minimums ("(0") mean strictly > 0 (the XML can only say min="0"): the
    binary refuses exactly 0 for those and accepts exactly 0 where the min is inclusive."""
    limits = {n: row["min"] for n, row in _variables_txt(repo_root).items()}
    md = model_description
    by_name = {v.name: v for v in md.modelVariables}
    exclusive = [n for n, lim in limits.items() if lim == "(0"]
    inclusive0 = [n for n, lim in limits.items() if lim == "0"]
    assert len(exclusive) >= 20 and len(inclusive0) >= 5, (exclusive, inclusive0)
    problems = []
    probe = _Probe(unzipdir, md)
    with probe as fmu:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for name in exclusive:
            var = by_name[name]
            assert float(var.min) == 0.0, f"{name}: XML min {var.min}, declared exclusive"
            try:
                fmu.setReal([var.valueReference], [0.0])
                problems.append(f"{name} = 0 accepted, but its limit is exclusive")
            except FMICallException:
                pass
            tiny = math.nextafter(0.0, 1.0)
            try:
                fmu.setReal([var.valueReference], [tiny])       # > 0: allowed by the limit
                fmu.setReal([var.valueReference], [float(var.start)])
            except FMICallException as exc:
                problems.append(f"{name} = {tiny!r} refused: {exc}")
        for name in inclusive0:
            var = by_name[name]
            try:
                fmu.setReal([var.valueReference], [0.0])
                fmu.setReal([var.valueReference], [float(var.start)])
            except FMICallException as exc:
                problems.append(f"{name} = 0 refused although its min is inclusive: {exc}")
    assert not problems, "\n".join(problems)


def test_initial_outputs_follow_the_start_values(unzipdir, model_description, vr):
    """Outputs read in initialization mode describe the initial state: y = y_start,
    p = p_start, spool centred, piston at rest, and (since F_app = -898.2 N < -F_s) the
    piston starts sliding in with F_f = -F_s."""
    with _Probe(unzipdir, model_description) as fmu:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        got = dict(zip(OUTPUTS, fmu.getReal([vr[n] for n in OUTPUTS])))
        assert got["y"] == 0.1 and got["v"] == 0.0 and got["x_v"] == 0.0
        # chamber states are ln ϑ(p): the start pressure comes back to within a few ulps
        assert got["p_A"] == pytest.approx(1e5, rel=1e-13) and got["p_B"] == pytest.approx(1e5, rel=1e-13)
        assert got["F_f"] == -F_S
        # closed zero-lap valve: only the radial-clearance leak flows, P -> A and P -> B
        assert 0.0 < got["q_A"] < 1e-5 and 0.0 < got["q_B"] < 1e-5
        # changing a parameter in initialization mode updates the outputs
        fmu.setReal([vr["cylinder.y_start"]], [0.25])
        assert fmu.getReal([vr["y"]])[0] == 0.25
        fmu.exitInitializationMode()
        assert fmu.getReal([vr["y"]])[0] == 0.25


def test_inconsistent_parameters_are_refused_at_initialization(unzipdir, model_description, vr):
    """F_c > F_s passes each variable's own limits but not the cross-check: fmi2ExitInitializationMode
    returns an error naming it, the instance stays in initialization mode and can be fixed."""
    probe = _Probe(unzipdir, model_description)
    with probe as fmu:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr["friction.F_c"]], [500.0])
        with pytest.raises(FMICallException) as exc:
            fmu.exitInitializationMode()
        assert exc.value.status >= 3
        assert any("friction.F_c" in m for _, _, m in probe.messages), probe.messages
        fmu.setReal([vr["friction.F_c"]], [250.0])
        fmu.exitInitializationMode()
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
        assert 0.0 < fmu.getReal([vr["y"]])[0] < 0.1   # sliding in during the first ms


def test_outputs_are_exactly_the_model_structure_outputs(fmu_path, model_description):
    md = model_description
    declared = [v.name for v in md.modelVariables if v.causality == "output"]
    structure = [u.variable.name for u in md.outputs]
    assert structure == declared, f"ModelStructure/Outputs {structure} != causality=output {declared}"
    assert declared == OUTPUTS
    # FMI 2.0: calculated outputs are initial unknowns too, and so are the calculated states
    # and derivatives of model exchange (the local variables), in variable order
    calculated = [v.name for v in md.modelVariables if v.causality in ("output", "local")]
    assert [u.variable.name for u in md.initialUnknowns] == calculated
    # the raw 1-based indices in the XML point at exactly the output variables
    with zipfile.ZipFile(fmu_path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    svs = root.find("ModelVariables").findall("ScalarVariable")
    want = [i + 1 for i, sv in enumerate(svs) if sv.get("causality") == "output"]
    got = [int(u.get("index")) for u in root.find("ModelStructure/Outputs").findall("Unknown")]
    assert got == want, f"ModelStructure/Outputs indices {got}, output variables are at {want}"


def test_model_description_matches_the_declarations(model_description, repo_root):
    """fmpy's reading of the packaged XML is, variable for variable, what the Rust sources
    declare: same variables in the same order, value references, causalities, units, start
    values and limits (an exclusive 0 -> min="0")."""
    rows = _variables_txt(repo_root)
    md = model_description
    assert [v.name for v in md.modelVariables] == list(rows), "variable list/order differs"
    problems = []
    for v in md.modelVariables:
        row = rows[v.name]
        if v.type == "Integer":
            # an "enum <Type>" row: an Integer 1..n whose description names the items
            if (not row["unit"].startswith("enum ") or v.valueReference != row["vr"]
                    or f"{v.start} = {row['start']} (" not in v.description or v.causality != row["causality"]
                    or int(v.min) != 1):
                problems.append(f"{v.name}: Integer {v.start} [{v.min}, {v.max}] vs {row}")
            continue
        if v.valueReference != row["vr"] or v.causality != row["causality"] or v.unit != row["unit"]:
            problems.append(f"{v.name}: vr/causality/unit {v.valueReference}/{v.causality}/{v.unit} vs {row}")
        if row["start"] and float(v.start) != float(row["start"]):
            problems.append(f"{v.name}: start {v.start} vs {row['start']}")
        lo = row["min"].lstrip("(")
        if (float(v.min) if v.min is not None else None) != (float(lo) if lo else None):
            problems.append(f"{v.name}: min {v.min} vs {row['min']}")
        if (float(v.max) if v.max is not None else None) != (float(row["max"]) if row["max"] else None):
            problems.append(f"{v.name}: max {v.max} vs {row['max']}")
    assert not problems, "\n".join(problems)


def test_outputs_cannot_be_set(unzipdir, model_description, vr):
    with _Probe(unzipdir, model_description) as fmu:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        for n in OUTPUTS:
            with pytest.raises(FMICallException):
                fmu.setReal([vr[n]], [0.2])


def test_display_units(model_description):
    """Every Pa variable is shown in bar, every m variable in mm, every m3/s in L/min,
    with the right factors in UnitDefinitions."""
    md = model_description
    want = {"Pa": ("bar", 1e-5), "m": ("mm", 1e3), "m3/s": ("L/min", 6e4)}
    units = {u.name: {d.name: d for d in u.displayUnits} for u in md.unitDefinitions}
    for unit, (disp, factor) in want.items():
        assert disp in units.get(unit, {}), f"unit {unit} has no display unit {disp}"
        d = units[unit][disp]
        assert d.factor == pytest.approx(factor, rel=1e-15) and d.offset == 0.0
    counts = {u: 0 for u in want}
    for v in (v for v in md.modelVariables if v.type == "Real"):
        assert v.unit is not None, f"{v.name} has no unit"
        assert v.unit in units, f"{v.name}: unit {v.unit} not in UnitDefinitions"
        if v.unit in want:
            counts[v.unit] += 1
            assert v.displayUnit == want[v.unit][0], f"{v.name} [{v.unit}] displayUnit {v.displayUnit!r}"
    # as many as are declared with these units
    units_txt = [r["unit"] for r in _variables_txt(pathlib.Path(__file__).resolve().parents[2]).values()]
    assert counts == {u: units_txt.count(u) for u in want}, counts


# ----------------------------------------------------------------------------- inputs
def test_input_steps_drive_the_piston(fmu_path):
    """u steps 0 -> 0.5 at 0.2 s -> -0.5 at 1.0 s (fmpy `input`), stop 1.5 s, F_ext = 100 N.

    With u = 0 and F_ext = 100 N the applied force is F_app = 1e5 (A_A - A_B) - 100 =
    1.8 N, inside +-F_s.  With the default radial clearance valve.c_r = 3e-6 m the null
    leakage pressurises both chambers and the piston breaks away already at
    t = 0.04373 s (reference_model and the FMU agree; see test_reference.py), so this
    scenario uses a leak-tight valve, valve.c_r = 0: then nothing at all flows while
    x_v = 0 and the state is exactly constant until the step.
    """
    sig = np.array([(0.0, 0.0), (0.2, 0.0), (0.2, 0.5), (1.0, 0.5), (1.0, -0.5), (1.5, -0.5)],
                   dtype=[("time", float), ("u", float)])
    r = fmpy.simulate_fmu(fmu_path, start_values={"F_ext": 100.0, "valve.c_r": 0.0},
                          input=sig, stop_time=1.5, output_interval=1e-3)
    t, y, v, x_v = r["time"], r["y"], r["v"], r["x_v"]
    assert len(t) == 1501 and t[-1] == pytest.approx(1.5, abs=1e-12)
    for n in OUTPUTS:
        assert np.all(np.isfinite(r[n])), n

    hold = t <= 0.2 + 1e-12             # samples up to and including t = 0.2 s (u = 0)
    assert np.all(v[hold] == 0.0) and np.all(y[hold] == 0.1), "piston moved while u = 0"
    # exactly held; the pressures to within a few ulps (chamber states are ln ϑ(p))
    assert np.all(x_v[hold] == 0.0)
    assert np.all(np.abs(np.asarray(r["p_A"])[hold] / 1e5 - 1) < 1e-13)
    assert np.all(np.abs(np.asarray(r["p_B"])[hold] / 1e5 - 1) < 1e-13)
    f_app = 1e5 * A_A - 1e5 * A_B - 100.0
    assert np.allclose(r["F_f"][hold], f_app, rtol=1e-12, atol=0), "static friction != F_app"
    assert abs(f_app) < F_S
    # the step acts from t = 0.2 s on: the spool has moved at the next sample
    i02 = int(np.searchsorted(t, 0.2 - 1e-12))
    assert t[i02] == pytest.approx(0.2) and x_v[i02 + 1] > 1e-5

    ext = (t >= 0.3) & (t <= 1.0 + 1e-12)
    assert np.all(np.abs(x_v[ext] - 0.5 * X_MAX) <= 1e-12), "x_v did not settle at +0.5 x_max"
    assert np.all(v[ext] > 0.15), f"not extending: v in {v[ext].min()}..{v[ext].max()}"
    i10 = int(np.searchsorted(t, 1.0 - 1e-12))
    assert y[i10] > 0.25 and np.all(np.diff(y[ext]) > 0)

    ret = t >= 1.1
    assert np.all(np.abs(x_v[ret] + 0.5 * X_MAX) <= 1e-12), "x_v did not settle at -0.5 x_max"
    assert np.all(v[ret] < -0.12), f"not retracting: v in {v[ret].min()}..{v[ret].max()}"
    assert np.all(np.diff(y[ret]) < 0) and y[-1] < y[i10] - 0.05
    # no end stop is reached in this scenario
    assert 0.1 <= y.min() and y.max() < STROKE
