"""Co-simulation of the ServoCylinder FMU coupled to a separate load FMU.

The load FMUs are built with pythonfmu from ``tests/python/loads/*.py`` (:func:`build_load_fmus`):

* ``SpringDamperLoad``  (ServoCylinder ``load.causality = 1``, force_input): inputs y, v (and
  their slopes y_der, v_der), output F = k (y - y0) + c v -> ServoCylinder F_ext.
* ``MassSpringDamperLoad`` (``load.causality = 2``, motion_input): input F_rod (and its slope
  F_rod_der) from the ServoCylinder, outputs y, v, a -> ServoCylinder y_in, v_in.

Two masters:

* :func:`couple_fmpy` -- a plain fmpy loop (``fmpy.fmi2.FMU2Slave`` for both FMUs) with
  libcosim's time arithmetic ``t_k = (k * step_ns) / 1e9``, ``h = t_{k+1} - t_k``:

  - ``scheme="jacobi"`` (default): every FMU steps [t_k, t_k+1] with the inputs taken from the
    other FMU's outputs read at t_k, right after the previous step -- exactly libcosim's
    fixed-step algorithm (which also does not re-read a direct-feedthrough output after its
    inputs change, so the spring-damper's F at t_k is evaluated from the y, v set at t_k-1,
    extrapolated over the step by the load's y_der, v_der).
  - ``scheme="gauss-seidel"``: the ServoCylinder steps first (inputs from the load at t_k),
    then the load steps [t_k, t_k+1] with the ServoCylinder's new outputs: held at their
    t_k+1 values ("zoh") or linearly interpolated between t_k and t_k+1 ("extrap"/"deriv").
  - ``signals="zoh"`` (default): zero-order hold, no input slopes.
    ``signals="extrap"``: every exchanged signal is extrapolated linearly from its last two
    values ((s_k - s_k-1) / h), handed to the ServoCylinder through fmi2SetRealInputDerivatives
    (order 1) and to the load through its slope inputs.
    ``signals="deriv"``: the slopes come from the models themselves: the ServoCylinder's
    fmi2GetRealOutputDerivatives (order 1) and the load's derivative outputs (F_der = k y_der +
    c v_der; v and a of the mass).
  - ``iterate="hold"`` or ``"interp"``: a two-pass iterative master with rollback (Jacobi): at
    each step both FMUs' states are saved (fmi2GetFMUstate), a predictor step is taken with the
    ZOH inputs, the states are restored (fmi2SetFMUstate) and the step is taken again with
    corrected inputs: ``"hold"`` the mean ``(s_k + s_pred)/2`` held, ``"interp"`` the linear
    interpolation from s_k to the predicted s_pred (through fmi2SetRealInputDerivatives and the
    load's slope inputs). The applied corrected inputs are recorded (``result["applied"]``) so
    that ``replay=`` re-runs them directly, without rollback, in fresh instances.

* :func:`couple_libcosim` -- libcosim (libcosimpy 0.0.6) with both FMUs as slaves and the
  signals connected with ``execution.connect_real_variables``; the valve command through the
  override manipulator (set before each step, like cosim_util.run_libcosim). Fixed-step = Jacobi
  with zero-order hold.

Results: ``{"time": t (n+1,), "<fmu>.<var>": values ...}`` for the ServoCylinder variables in
``SERVO_OUT`` (prefix ``servo.``) and the load outputs (prefix ``load.``), t[0] = 0 being the
post-initialization values.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Callable, Mapping, Optional

import numpy as np

HERE = Path(__file__).resolve().parent
LOAD_SOURCES = {
    "spring_damper": HERE / "loads" / "SpringDamperLoad.py",
    "mass": HERE / "loads" / "MassSpringDamperLoad.py",
}
NS = 1_000_000_000
FORCE_INPUT, MOTION_INPUT = 1, 2
SERVO_OUT = ["y", "v", "p_A", "p_B", "x_v", "F_f"]


def build_load_fmus(dest: Path) -> dict[str, str]:
    """Build both load FMUs into ``dest`` with ``python -m pythonfmu build`` of this interpreter."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = {}
    for key, src in LOAD_SOURCES.items():
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d", str(dest), "--handle-state"]
        proc = subprocess.run(cmd, cwd=dest, capture_output=True, text=True)
        fmu = dest / f"{src.stem}.fmu"
        if proc.returncode != 0 or not fmu.is_file():
            raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
        out[key] = str(fmu)
    return out


def servo_has(fmu_path: str, *names: str) -> bool:
    from fmpy import read_model_description
    md = read_model_description(fmu_path)
    known = {v.name for v in md.modelVariables}
    return all(n in known for n in names)


def servo_can_interpolate(fmu_path: str) -> bool:
    from fmpy import read_model_description
    cs = read_model_description(fmu_path).coSimulation
    return bool(cs.canInterpolateInputs) and int(cs.maxOutputDerivativeOrder or 0) >= 1


# ----------------------------------------------------------------------------- fmpy side
class Slave:
    """One FMU2Slave with name -> (vr, type) lookup and start values applied in init mode."""

    _extracted: dict[str, str] = {}

    def __init__(self, fmu_path: str, name: str, tolerance: Optional[float] = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        self.md = read_model_description(fmu_path)
        if fmu_path not in Slave._extracted:
            Slave._extracted[fmu_path] = extract(fmu_path)
        self.vars = {v.name: (v.valueReference, v.type) for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=Slave._extracted[fmu_path],
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(tolerance=tolerance, startTime=0.0)
        self.fmu.enterInitializationMode()

    def vr(self, names):
        return [self.vars[n][0] for n in names]

    def set(self, values: Mapping[str, float]):
        reals = {n: v for n, v in values.items() if self.vars[n][1] == "Real"}
        ints = {n: v for n, v in values.items() if self.vars[n][1] in ("Integer", "Enumeration")}
        if reals:
            self.fmu.setReal(self.vr(reals), [float(v) for v in reals.values()])
        if ints:
            self.fmu.setInteger(self.vr(ints), [int(v) for v in ints.values()])

    def get(self, names) -> list[float]:
        return self.fmu.getReal(self.vr(names))

    def set_der(self, values: Mapping[str, float]):
        """fmi2SetRealInputDerivatives, order 1."""
        if values:
            self.fmu.setRealInputDerivatives(self.vr(values), [1] * len(values), [float(v) for v in values.values()])

    def get_der(self, names) -> list[float]:
        """fmi2GetRealOutputDerivatives, order 1."""
        return self.fmu.getRealOutputDerivatives(self.vr(names), [1] * len(names))

    def close(self):
        try:
            self.fmu.terminate()
        except Exception:  # noqa: BLE001 - after a Discard terminate may be refused
            pass
        self.fmu.freeInstance()


def _links(causality: int):
    """(servo output -> load input), (load output -> servo input), slope names."""
    if causality == FORCE_INPUT:
        to_load = {"y": "y", "v": "v"}            # servo output -> load input
        to_servo = {"F": "F_ext"}                 # load output -> servo input
        load_slope = {"y": "y_der", "v": "v_der"}  # load input -> its slope input
        load_deriv = {"F_ext": "F_der"}           # servo input -> load output giving its slope
        load_out = ["F", "F_der"]
    else:
        to_load = {"F_rod": "F_rod"}
        to_servo = {"y": "y_in", "v": "v_in"}
        load_slope = {"F_rod": "F_rod_der"}
        load_deriv = {"y_in": "v", "v_in": "a"}
        load_out = ["y", "v", "a"]
    return to_load, to_servo, load_slope, load_deriv, load_out


class CouplingDiscard(RuntimeError):
    """A communication step returned fmi2Discard / fmi2Error (or produced non-finite values)."""

    def __init__(self, t: float, who: str, detail: str, partial: dict):
        super().__init__(f"{who}: step at t={t:g} s failed: {detail}")
        self.time, self.who, self.detail, self.partial = t, who, detail, partial


def couple_fmpy(servo_fmu: str, load_fmu: str, causality: int, h: float, stop: float,
                servo_start: Mapping[str, float], load_start: Mapping[str, float],
                u_of_t: Callable[[float], float], *, scheme: str = "jacobi", signals: str = "zoh",
                tolerance: Optional[float] = None, iterate=False,
                replay: Optional[list] = None, servo_out=SERVO_OUT, bound: float = 1e3) -> dict:
    """Couple ServoCylinder and a load FMU with fmpy; see the module docstring.

    ``bound``: a run whose |y| (ServoCylinder's or the load's) exceeds it [m] (or that yields non-finite values) is stopped
    with :class:`CouplingDiscard` (detail "diverged").
    """
    assert scheme in ("jacobi", "gauss-seidel") and signals in ("zoh", "extrap", "deriv")
    assert iterate in (False, "hold", "interp") and not (iterate and (scheme != "jacobi" or signals != "zoh"))
    step_ns = round(h * NS)
    n = round(stop * NS) // step_ns
    assert n * step_ns == round(stop * NS)
    to_load, to_servo, load_slope, load_deriv, load_out = _links(causality)
    servo_out = list(dict.fromkeys(list(servo_out) + list(to_load)))
    servo = Slave(servo_fmu, "servo", tolerance)
    load = Slave(load_fmu, "load")
    rows, applied = [], []
    try:
        servo.set({**servo_start, "u": u_of_t(0.0)})
        load.set(dict(load_start))
        # initialization exchange, as libcosim's (N = 2 iterations of get outputs / set inputs)
        for _ in range(2):
            s_vals = dict(zip(servo_out, servo.get(servo_out)))
            l_vals = dict(zip(load_out, load.get(load_out)))
            load.set({dst: s_vals[src] for src, dst in to_load.items()})
            servo.set({dst: l_vals[src] for src, dst in to_servo.items()})
        servo.fmu.exitInitializationMode()
        load.fmu.exitInitializationMode()

        def read():
            return dict(zip(servo_out, servo.get(servo_out))), dict(zip(load_out, load.get(load_out)))

        s_vals, l_vals = read()
        rows.append((s_vals, l_vals))
        prev_servo_in = prev_load_in = None
        t = 0.0
        for k in range(n):
            t = k * step_ns / NS
            t_next = (k + 1) * step_ns / NS
            hk = t_next - t
            servo_in = {dst: l_vals[src] for src, dst in to_servo.items()}
            load_in = {dst: s_vals[src] for src, dst in to_load.items()}
            servo_der, load_der = {}, {}
            if signals == "extrap" and prev_servo_in is not None:
                h_prev = t - (k - 1) * step_ns / NS
                servo_der = {n_: (servo_in[n_] - prev_servo_in[n_]) / h_prev for n_ in servo_in}
                load_der = {load_slope[n_]: (load_in[n_] - prev_load_in[n_]) / h_prev for n_ in load_in}
            elif signals == "deriv":
                servo_der = {n_: l_vals[load_deriv[n_]] for n_ in servo_in}
                src_names = list(to_load)
                ders = servo.get_der(src_names)
                load_der = {load_slope[to_load[s]]: d for s, d in zip(src_names, ders)}
            prev_servo_in, prev_load_in = servo_in, load_in

            try:
                if replay is not None:  # the recorded inputs, applied directly
                    rec = replay[k]
                    servo.set({"u": rec["u"], **rec["servo"]})
                    servo.set_der(rec["servo_der"])
                    load.set(rec["load"])
                    servo.fmu.doStep(t, hk)
                    load.fmu.doStep(t, hk)
                elif iterate:
                    s_state, l_state = servo.fmu.getFMUstate(), load.fmu.getFMUstate()
                    zero = {v: 0.0 for v in load_slope.values()}
                    servo.set({"u": u_of_t(t), **servo_in})          # predictor: ZOH
                    load.set({**load_in, **zero})
                    servo.fmu.doStep(t, hk, noSetFMUStatePriorToCurrentPoint=False)
                    load.fmu.doStep(t, hk, noSetFMUStatePriorToCurrentPoint=False)
                    s_pred, l_pred = read()
                    servo.fmu.setFMUstate(s_state)                    # roll back
                    load.fmu.setFMUstate(l_state)
                    servo.fmu.freeFMUstate(s_state)
                    load.fmu.freeFMUstate(l_state)
                    if iterate == "interp":  # corrector: linear between t_k and the prediction
                        c_servo = servo_in
                        c_servo_der = {dst: (l_pred[src] - l_vals[src]) / hk for src, dst in to_servo.items()}
                        c_load = {**load_in, **{load_slope[dst]: (s_pred[src] - s_vals[src]) / hk
                                                for src, dst in to_load.items()}}
                    else:  # "hold": the mean of t_k and the prediction, held
                        c_servo = {dst: 0.5 * (l_vals[src] + l_pred[src]) for src, dst in to_servo.items()}
                        c_servo_der = {}
                        c_load = {**{dst: 0.5 * (s_vals[src] + s_pred[src]) for src, dst in to_load.items()}, **zero}
                    applied.append({"u": u_of_t(t), "servo": c_servo, "servo_der": c_servo_der, "load": c_load})
                    servo.set({"u": u_of_t(t), **c_servo})
                    servo.set_der(c_servo_der)
                    load.set(c_load)
                    servo.fmu.doStep(t, hk, noSetFMUStatePriorToCurrentPoint=False)
                    load.fmu.doStep(t, hk, noSetFMUStatePriorToCurrentPoint=False)
                elif scheme == "jacobi":
                    servo.set({"u": u_of_t(t), **servo_in})
                    servo.set_der(servo_der)
                    load.set({**load_in, **{v: 0.0 for v in load_slope.values()}, **load_der})
                    servo.fmu.doStep(t, hk)
                    load.fmu.doStep(t, hk)
                else:  # Gauss-Seidel, ServoCylinder first
                    servo.set({"u": u_of_t(t), **servo_in})
                    servo.set_der(servo_der)
                    servo.fmu.doStep(t, hk)
                    s_new = dict(zip(servo_out, servo.get(servo_out)))
                    new_in = {dst: s_new[src] for src, dst in to_load.items()}
                    if signals == "zoh":
                        load.set({**new_in, **{v: 0.0 for v in load_slope.values()}})
                    else:  # linear interpolation between t_k and t_k+1
                        load.set({**load_in, **{load_slope[n_]: (new_in[n_] - load_in[n_]) / hk for n_ in load_in}})
                    load.fmu.doStep(t, hk)
            except Exception as exc:  # fmpy raises FMICallException on Discard/Error
                raise CouplingDiscard(t, "fmpy", str(exc), _collect(rows, step_ns, applied)) from None
            s_vals, l_vals = read()
            rows.append((s_vals, l_vals))
            if not np.all(np.isfinite(list(s_vals.values()) + list(l_vals.values()))) or \
                    max(abs(s_vals["y"]), abs(l_vals.get("y", 0.0))) > bound:
                raise CouplingDiscard(t, "fmpy", "diverged", _collect(rows, step_ns, applied))
    finally:
        servo.close()
        load.close()
    return _collect(rows, step_ns, applied)


def _collect(rows, step_ns, applied) -> dict:
    out = {"time": np.arange(len(rows)) * step_ns / NS, "applied": applied}
    if rows:
        for name in rows[0][0]:
            out["servo." + name] = np.array([r[0][name] for r in rows])
        for name in rows[0][1]:
            out["load." + name] = np.array([r[1][name] for r in rows])
    return out


# ----------------------------------------------------------------------------- libcosim side
def couple_libcosim(servo_fmu: str, load_fmu: str, causality: int, h: float, stop: float,
                    servo_start: Mapping[str, float], load_start: Mapping[str, float],
                    u_of_t: Callable[[float], float], servo_out=SERVO_OUT) -> dict:
    """Both FMUs in one libcosim execution (fixed-step = Jacobi, ZOH), signals connected with
    ``connect_real_variables``; u through the override manipulator before every step."""
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    from cosim_util import _read_real_series

    log_output_level(CosimLogLevel.WARNING)
    step_ns = round(h * NS)
    n = round(stop * NS) // step_ns
    to_load, to_servo, _, _, load_out = _links(causality)
    servo_out = list(dict.fromkeys(list(servo_out) + list(to_load)))
    ex = CosimExecution.from_step_size(step_size=step_ns)
    idx, variables = {}, {}
    for name, path in (("servo", servo_fmu), ("load", load_fmu)):
        sl = CosimLocalSlave(fmu_path=str(path), instance_name=name)
        idx[name] = ex.add_local_slave(local_slave=sl)
        if idx[name] < 0:
            raise RuntimeError(f"cannot add {path}: {get_last_error_message()}")
        variables[name] = {v.name.decode(): v for v in ex.slave_variables(idx[name])}

    def vr(who, name):
        return int(variables[who][name].reference)

    for src, dst in to_load.items():
        rc = ex.connect_real_variables(idx["servo"], vr("servo", src), idx["load"], vr("load", dst))
        assert rc == 0, f"connect servo.{src} -> load.{dst}: {get_last_error_message()}"  # 0 = success
    for src, dst in to_servo.items():
        rc = ex.connect_real_variables(idx["load"], vr("load", src), idx["servo"], vr("servo", dst))
        assert rc == 0, f"connect load.{src} -> servo.{dst}: {get_last_error_message()}"
    for who, start in (("servo", {**servo_start, "u": u_of_t(0.0)}), ("load", load_start)):
        for name, value in start.items():
            v = variables[who][name]
            if v.type == CosimVariableType.INTEGER.value:
                ok = ex.integer_initial_value(idx[who], int(v.reference), int(value))
            else:
                ok = ex.real_initial_value(idx[who], int(v.reference), float(value))
            assert ok, f"{who}.{name}: {get_last_error_message()}"
    obs = CosimObserver.create_time_series(buffer_size=n + 1)
    assert ex.add_observer(observer=obs)
    watched = [("servo", s) for s in servo_out] + [("load", s) for s in load_out]
    for who, name in watched:
        assert obs.start_time_series(idx[who], value_reference=vr(who, name), variable_type=CosimVariableType.REAL)
    man = CosimManipulator.create_override()
    assert ex.add_manipulator(manipulator=man)
    u_vr = vr("servo", "u")
    for k in range(n):
        t = k * step_ns / NS
        assert man.slave_real_values(idx["servo"], [u_vr], [float(u_of_t(t))])
        if not ex.step(step_count=1):
            raise RuntimeError(f"libcosim step at t={t:g} failed: {get_last_error_message()}")
    out = {}
    for who, name in watched:
        t_ns, vals = _read_real_series(obs, idx[who], vr(who, name), n + 1)
        out[f"{who}.{name}"] = vals
    out["time"] = t_ns.astype(float) / NS
    return out


def couple_libcosim_isolated(*args, **kwargs) -> dict:
    """:func:`couple_libcosim` in a forked child process (cosim_util.run_forked), so that a
    libcosim std::terminate fails the test instead of killing pytest."""
    from cosim_util import run_forked
    return run_forked(couple_libcosim, *args, **kwargs)