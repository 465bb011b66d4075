"""The valve-model variant FMUs: ServoCylinder_<Variant>.fmu beside ServoCylinder.fmu,
packaged by `cargo fmu` from the same binary.

Each variant: passes fmpy.validate_fmu; lists only its valve's parameters (and not valve.model,
which its GUID presets at fmi2Instantiate); runs its own DefaultExperiment in fmpy with no
options and gives bit for bit what the full FMU gives with valve.model set to it; runs in
libcosim (which cannot set Integer parameters at all, so the variant is how a libcosim user
picks a valve) and agrees with fmpy; integrates as model exchange under CVODE close to
co-simulation.  Also: the datasheet parameterisation's rated-flow law through fmpy.
Run `pytest -s` for the figures.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

import fmpy
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim_util import run_libcosim

# variant -> (valve.model item, a parameter it lists, parameters it leaves out)
VARIANTS = {
    "IdealServo": (1, "valve.f_90", ["valve.proportional.deadband", "valve.solenoid.R", "x_pilot"]),
    "Proportional": (2, "valve.proportional.deadband", ["valve.overlap_PA", "valve.ehsv.K_i"]),
    "Solenoid": (3, "valve.solenoid.R", ["valve.w_A", "valve.Q_nom", "valve.pilot.f_pwm"]),
    "EHSV": (4, "valve.ehsv.K_i", ["valve.omega", "valve.solenoid.L", "i_coil_b"]),
    "PilotOperated": (5, "valve.pilot.f_pwm", ["valve.x_max", "valve.ehsv.w"]),
}
OUTS = ["y", "v", "p_A", "p_B", "q_A", "x_v"]
STROKE = 0.3


@pytest.fixture(scope="module", params=list(VARIANTS))
def variant(request, fmu_path):
    path = Path(fmu_path).with_name(f"ServoCylinder_{request.param}.fmu")
    assert path.is_file(), f"{path} missing: `cargo fmu --package-only` packages every variant"
    return request.param, str(path)


def test_variant_validates_and_lists_only_its_valve(variant):
    name, path = variant
    item, listed, left_out = VARIANTS[name]
    assert validate_fmu(path) == []
    md = read_model_description(path)
    assert md.modelName == f"ServoCylinder_{name}"
    assert md.coSimulation.modelIdentifier == md.modelExchange.modelIdentifier == "ServoCylinder"
    names = {v.name for v in md.modelVariables}
    assert "valve.model" not in names and listed in names
    assert not names & set(left_out), names & set(left_out)
    assert md.numberOfContinuousStates == 31
    full = read_model_description(Path(path).with_name("ServoCylinder.fmu"))
    assert md.guid != full.guid
    # Value references are the full FMU's.
    full_vr = {v.name: v.valueReference for v in full.modelVariables}
    assert all(full_vr[v.name] == v.valueReference for v in md.modelVariables)
    # Its documentation/index.html has a row for each variable it declares and for no other.
    with zipfile.ZipFile(path) as z:
        html = z.read("documentation/index.html").decode("utf-8")
    rows = set(re.findall(r'<tr id="var-[^"]*"><td class="name"><code>([^<]*)</code>', html))
    assert rows == {v.name for v in md.modelVariables}, rows ^ {v.name for v in md.modelVariables}
    assert f"<h1>ServoCylinder_{name}</h1>" in html


def test_variant_default_experiment_is_the_full_fmu_with_its_valve_model(variant, fmu_path):
    name, path = variant
    md = read_model_description(path)
    stop = float(md.defaultExperiment.stopTime)
    own = fmpy.simulate_fmu(path, output=OUTS)
    full = fmpy.simulate_fmu(fmu_path, stop_time=stop, output=OUTS,
                             start_values={"valve.model": VARIANTS[name][0]})
    assert own["time"][-1] == pytest.approx(stop)
    for o in OUTS:
        assert np.array_equal(own[o], full[o]), o
    print(f"\n{name}: DefaultExperiment 0..{stop} s, y {own['y'][0]:.4f} -> {own['y'][-1]:.4f} m, "
          f"x_v at the end {own['x_v'][-1]:.4e} m")
    # The valve opened and the piston extended (u = 0.5 from t = 0).
    assert own["y"][-1] > own["y"][0] + 0.01 and own["x_v"][-1] > 0


def test_variant_runs_in_libcosim_as_in_fmpy(variant):
    name, path = variant
    stop = 0.3
    lc = run_libcosim(path, 1e-3, stop, {}, OUTS, isolate=True)
    fp = fmpy.simulate_fmu(path, stop_time=stop, step_size=1e-3, output_interval=1e-3,
                           relative_tolerance=1e-6, output=OUTS)
    assert len(lc["time"]) == len(fp["time"])
    worst = max(np.max(np.abs(lc[o] - fp[o])) / max(np.max(np.abs(fp[o])), 1e-300) for o in OUTS)
    print(f"\n{name}: libcosim vs fmpy over 0..{stop} s, largest difference / peak {worst:.1e}")
    # The two masters' communication times differ in the last bits (5.6e-17 s measured: each
    # sums its own steps). A smooth variant carries that into its outputs at rounding level; the
    # pilot-operated valve's two 2 kHz PWM drives switch on and off in each of 600 periods, at
    # instants located to 1e-10 of a step, and the perturbation grows to the level of the
    # integration tolerance: 1.8e-6 of the peak measured at rtol 1e-6, below each run's own
    # error against rtol 1e-9 (up to 7.5e-6, in v). Which of the step-size and Jacobian
    # decisions such a perturbation flips is what sets the figure (3e-11 with an earlier
    # Jacobian policy, at 3× that error).
    assert worst < (1e-5 if name == "PilotOperated" else 1e-12)


def test_variant_model_exchange_follows_co_simulation(variant):
    name, path = variant
    stop = 0.2
    cs = fmpy.simulate_fmu(path, stop_time=stop, output_interval=1e-3, output=OUTS)
    # The PWM valve's switchings (several per ms, each a root CVODE locates and restarts from) and
    # its main spool's smoothed preload band exceed fmpy's 500 CVODE steps per output interval
    # of 1 ms: it is sampled every 0.1 ms.
    pwm = name == "PilotOperated"
    rtol, dt = (1e-6, 1e-4) if pwm else (1e-8, 1e-3)
    me = fmpy.simulate_fmu(path, fmi_type="ModelExchange", stop_time=stop, output_interval=dt,
                           relative_tolerance=rtol, output=OUTS)
    dy = np.max(np.abs(np.interp(cs["time"], me["time"], me["y"]) - cs["y"])) / STROKE
    print(f"\n{name}: model exchange (CVODE, rtol {rtol:g}) vs co-simulation over 0..{stop} s: "
          f"max |dy| / stroke {dy:.1e}")
    assert dy < 1e-3


def test_datasheet_rated_flow_law_through_fmpy(fmu_path):
    # Full command, the spool on its stop: Q_A = Q_N sqrt((p_S - p_A) / (dp_N / 2)) on the
    # P->A land while the piston extends against three loads.
    path = str(Path(fmu_path).with_name("ServoCylinder_IdealServo.fmu"))
    q_nom, dp_nom = 38.0 / 60_000.0, 70e5
    for f_ext in [0.0, 10e3, 30e3]:
        r = fmpy.simulate_fmu(path, stop_time=0.3, output=["q_A", "p_A", "x_v"],
                              start_values={"valve.parameterisation": 2, "u": 1.0,
                                            "F_ext": f_ext, "valve.Q_nom": q_nom,
                                            "valve.dp_nom": dp_nom})
        assert r["x_v"][-1] == 1e-3
        law = q_nom * np.sqrt((21e6 - r["p_A"][-1]) / (dp_nom / 2))
        err = r["q_A"][-1] / law - 1
        print(f"\nF_ext {f_ext:.0f} N: q_A {r['q_A'][-1] * 6e4:.3f} L/min, law {law * 6e4:.3f} "
              f"L/min ({err:+.1e})")
        # The closed A->T edge's clearance leak (the datasheet's null leakage) and the laminar
        # part of the orifice law make the rest.
        assert abs(err) < 1e-2


def test_averaged_pwm_drive_through_fmpy_both_interfaces(fmu_path):
    # valve.pilot.drive = 2 (averaged): no PWM events, yet the main spool's smoothed preload
    # band (5 um wide) still takes CVODE more than 500 steps in some 1 ms intervals at rtol
    # 1e-8: 0.1 ms output points. It follows co-simulation and holds the switching drive's
    # main spool.
    path = str(Path(fmu_path).with_name("ServoCylinder_PilotOperated.fmu"))
    stop = 0.2
    averaged = {"valve.pilot.drive": 2}
    cs = fmpy.simulate_fmu(path, stop_time=stop, output_interval=1e-3, output=OUTS,
                           start_values=averaged)
    me = fmpy.simulate_fmu(path, fmi_type="ModelExchange", stop_time=stop, output_interval=1e-4,
                           relative_tolerance=1e-8, output=OUTS, start_values=averaged)
    sw = fmpy.simulate_fmu(path, stop_time=stop, output_interval=1e-3, output=OUTS)
    dy = np.max(np.abs(np.interp(cs["time"], me["time"], me["y"]) - cs["y"])) / STROKE
    dx = np.max(np.abs(cs["x_v"][-50:] - sw["x_v"][-50:])) / 3e-3
    print(f"\naveraged PWM: model exchange vs co-simulation max |dy| / stroke {dy:.1e}; "
          f"main spool against the switching drive over the last 50 ms: max {dx:.1e} of stroke")
    assert dy < 1e-3
    assert dx < 0.05
