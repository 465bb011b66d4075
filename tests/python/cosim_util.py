"""Run one FMI 2.0 co-simulation FMU under libcosim (Open Simulation Platform).

This is a small test helper around the PyPI package ``libcosimpy`` (written
against 0.0.6, which bundles ``libcosimc``/``libcosim``).  It exists so that the
test-suite can check that an FMU works not only under fmpy but also under a
second, independent master.

Usage::

    from cosim_util import run_libcosim

    res = run_libcosim("model.fmu", step=0.1, stop=1.0,
                       start_values={"k": 2.0, "u": 3.0},
                       outputs=["y"])
    res["time"]   # array([0. , 0.1, ..., 1. ])  -- includes t = 0
    res["y"]      # same length as res["time"]

How the run is done (all verified against libcosimpy 0.0.6):

* ``CosimExecution.from_step_size(step_ns)`` -> fixed-step algorithm, start
  time 0.  libcosim counts time in **integer nanoseconds**; ``step`` and
  ``stop`` are converted here and must be whole numbers of nanoseconds, and
  ``stop`` must be a whole number of steps (otherwise ``ValueError``).
* ``CosimLocalSlave(path, name)`` + ``execution.add_local_slave`` loads the FMU
  (libcosim unzips it into ``/tmp/libcosim_<uuid>/`` and removes that again;
  relative paths and paths containing spaces work).
* Variable names are resolved to value references with
  ``execution.slave_variables(index)`` (libcosim's own view of the
  modelDescription).  Only Real variables are supported.
* ``start_values`` are applied with ``execution.real_initial_value``.  libcosim
  writes non-input start values right after instantiation, *before*
  ``fmi2SetupExperiment``; start values of *inputs* are written during
  initialization mode (between fmi2EnterInitializationMode and
  fmi2ExitInitializationMode).
* Outputs are recorded with a time-series observer
  (``CosimObserver.create_time_series(buffer_size)``).  It records one sample
  right after initialization (step 0, t = 0) and one after every completed
  communication step, so ``len(result["time"]) == n_steps + 1``.
* Without ``real_inputs_at`` the whole run is one ``execution.step(n_steps)``
  call.  With ``real_inputs_at`` the run is a Python step-by-step loop: before
  the step that starts at ``t_k = k * step`` the values ``real_inputs_at(t_k)``
  are written with the **override manipulator**
  (``CosimManipulator.create_override().slave_real_values``), then
  ``execution.step(1)`` is called.  The override is applied by libcosim at
  "step commencing", i.e. ``fmi2SetReal`` right before ``fmi2DoStep(t_k, h)``,
  so the FMU sees the inputs held constant over [t_k, t_k + h) (zero-order
  hold).  Because the first ``step()`` also performs initialization *before*
  the manipulator runs, ``real_inputs_at(0.0)`` is additionally applied as an
  initial value (on top of ``start_values``), so the t = 0 sample and the
  initialization already see the t = 0 inputs.  Overrides persist: an input
  that ``real_inputs_at`` stops returning keeps its last value.

Pitfalls / libcosim behaviour worth knowing:

* libcosim calls ``fmi2SetupExperiment(toleranceDefined=false, startTime=0,
  stopTimeDefined=false)`` -- the FMU never learns the stop time or a
  tolerance when the execution is created this way.
* ``fmi2DoStep`` is called with ``noSetFMUStatePriorToCurrentPoint = true``.
* A step returning ``fmi2Discard`` or ``fmi2Error``/``fmi2Fatal`` makes
  ``execution.step()`` return ``False`` (no exception from libcosimpy; the text
  is only available via ``cosim_last_error_message``).  Discard is *not*
  retried with a smaller step by the fixed-step algorithm.  This helper turns
  that into :class:`LibcosimStepError`, which carries the failing time, the
  libcosim message and the samples recorded before the failure.  The failed
  step is not recorded and libcosim's clock is not advanced.
* libcosimpy 0.0.6's ``time_series_real_samples`` trims its result by counting
  zero step numbers, so when reading from step 0 it silently drops the *last*
  sample.  This helper works around it (see :func:`_read_real_series`).
* The default (unbuffered) time-series observer keeps only the last 10000
  samples; this helper sizes the buffer to ``n_steps + 1``.
* libcosim's default log level is ``debug`` (very chatty on stderr).  This
  helper sets the *process-global* libcosim log level (default "warning").
* An FMU failure during *initialization* (fmi2SetupExperiment,
  fmi2EnterInitializationMode, fmi2ExitInitializationMode returning
  Error/Fatal, or a failing fmi2SetReal of an initial value) is NOT reported:
  libcosim throws inside a worker thread of its thread pool and the C++
  runtime calls ``std::terminate`` -> the whole Python process dies with
  SIGABRT ("terminate called after throwing an instance of 'cosim::error'").
  Pass ``isolate=True`` to run the simulation in a forked child process; then
  such a crash becomes a :class:`LibcosimCrash` in the caller.
* The fixed-step algorithm runs slaves on a thread pool, so FMU callbacks may
  come from a thread other than the Python main thread.
"""

from __future__ import annotations

import multiprocessing
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from libcosimpy._internal import get_last_error_message
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

__all__ = ["run_libcosim", "LibcosimStepError", "LibcosimCrash"]

_NS_PER_S = 1_000_000_000


class LibcosimStepError(RuntimeError):
    """A communication step failed: fmi2DoStep returned fmi2Discard
    (``message`` is then just "...: Step not complete"), fmi2Error or fmi2Fatal
    (``message`` contains "Model error: <last message the FMU logged>"), or
    an fmi2SetReal/fmi2GetReal around the step failed.

    Attributes:
        time: simulation time in seconds at the start of the failed step.
        message: libcosim's last error message.
        partial: result dict (same layout as :func:`run_libcosim` returns)
            with the samples recorded before the failure (may be empty arrays
            if initialization itself failed).
    """

    def __init__(self, time: float, message: str, partial: dict[str, np.ndarray]):
        super().__init__(f"libcosim step starting at t={time:g} s failed: {message}")
        self.time = time
        self.message = message
        self.partial = partial

    def __reduce__(self):  # picklable, so it can cross the isolate=True process boundary
        return (type(self), (self.time, self.message, self.partial))


class LibcosimCrash(RuntimeError):
    """The isolated (``isolate=True``) libcosim child process died without
    returning a result -- typically std::terminate/SIGABRT caused by an FMU
    error during initialization.  ``exitcode`` is the child's exit code
    (negative = killed by that signal, e.g. -6 for SIGABRT)."""

    def __init__(self, exitcode: Optional[int]):
        super().__init__(
            f"libcosim child process died (exitcode {exitcode}); most likely the FMU failed during "
            "initialization and libcosim called std::terminate -- see its stderr output"
        )
        self.exitcode = exitcode

    def __reduce__(self):
        return (type(self), (self.exitcode,))


def _to_ns(seconds: float, what: str) -> int:
    ns = round(seconds * _NS_PER_S)
    if abs(ns - seconds * _NS_PER_S) > 1e-3:
        raise ValueError(f"{what}={seconds!r} s is not a whole number of nanoseconds (libcosim time resolution)")
    return int(ns)


def _read_real_series(observer: CosimObserver, slave: int, vr: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Return (times_ns, values) for steps 0..n-1 of one real variable.

    libcosimpy 0.0.6 trims ``time_series_real_samples`` output to
    ``sample_count - count(step_number == 0)``, which drops one genuine sample
    whenever step 0 is included.  We therefore read twice -- from step 0 (to get
    step 0) and from step 1 (no zero step numbers, so trimming is exact) -- and
    merge by step number.  This is also correct if the bug gets fixed.
    """
    by_step: dict[int, tuple[int, float]] = {}
    reads = [(0, n)] + ([(1, n - 1)] if n > 1 else [])
    for from_step, count in reads:
        times, steps, values = observer.time_series_real_samples(
            slave_index=slave, value_reference=vr, from_step=from_step, sample_count=count
        )
        for t, s, v in zip(times, steps, values):
            if 0 <= s < n:
                by_step[int(s)] = (int(t), float(v))
    if sorted(by_step) != list(range(n)):
        raise RuntimeError(f"libcosim observer returned steps {sorted(by_step)} for vr={vr}, expected 0..{n - 1}")
    t_ns = np.array([by_step[s][0] for s in range(n)], dtype=np.int64)
    vals = np.array([by_step[s][1] for s in range(n)], dtype=float)
    return t_ns, vals


def run_libcosim(
    fmu_path: str,
    step: float,
    stop: float,
    start_values: Mapping[str, float],
    outputs: Sequence[str],
    real_inputs_at: Optional[Callable[[float], Mapping[str, float]]] = None,
    *,
    instance_name: str = "fmu",
    log_level: str = "warning",
    isolate: bool = False,
) -> dict[str, np.ndarray]:
    """Simulate one FMI 2.0 CS FMU with libcosim's fixed-step master.

    Args:
        fmu_path: path to the ``.fmu`` file.
        step: communication step size in seconds (whole number of ns).
        stop: stop time in seconds; must be a whole number of steps, > 0.
            Start time is always 0.
        start_values: ``{name: value}`` for Real (or Integer/Enumeration) parameters/inputs (or any Real
            variable libcosim accepts), applied as initial values before
            initialization.
        outputs: names of Real variables to record at every communication point.
        real_inputs_at: optional ``f(t) -> {input_name: value}``; called with
            ``t_k = k*step`` for k = 0..n_steps-1 and applied (override
            manipulator) before the step starting at ``t_k``.  ``f(0.0)`` is also
            applied as initial values.  See module docstring.
        instance_name: libcosim instance name (passed to fmi2Instantiate).
        log_level: libcosim log level ("trace", "debug", "info", "warning",
            "error", "fatal") or "" to leave it unchanged.  Process-global.
        isolate: run in a child process created with ``fork`` (POSIX only), so
            that a libcosim abort cannot take the calling process (e.g. pytest)
            down.  ``real_inputs_at`` may be any callable (it is not pickled);
            results and exceptions are sent back through a pipe.

    Returns:
        ``{"time": t, name: values, ...}`` -- float arrays of length
        ``n_steps + 1``; ``t[0] == 0.0`` is the post-initialization sample and
        ``t[-1] == stop``.

    Raises:
        KeyError: unknown variable name.
        TypeError: variable is not of type Real.
        ValueError: bad step/stop.
        RuntimeError: FMU could not be loaded / value could not be set.
        LibcosimStepError: a communication step failed.
        LibcosimCrash: (only with ``isolate=True``) the child process died.
    """
    if isolate:
        return _run_isolated(
            fmu_path, step, stop, start_values, outputs, real_inputs_at,
            instance_name=instance_name, log_level=log_level,
        )

    if log_level:
        log_output_level(CosimLogLevel[log_level.upper()])

    if not step > 0:
        raise ValueError(f"step must be > 0, got {step!r}")
    step_ns = _to_ns(step, "step")
    stop_ns = _to_ns(stop, "stop")
    if stop_ns <= 0 or stop_ns % step_ns != 0:
        raise ValueError(f"stop={stop!r} must be a positive whole multiple of step={step!r}")
    n_steps = stop_ns // step_ns

    execution = CosimExecution.from_step_size(step_size=step_ns)
    slave = CosimLocalSlave(fmu_path=str(fmu_path), instance_name=instance_name)
    if not slave.ptr():
        raise RuntimeError(f"libcosim could not load {fmu_path!r}: {get_last_error_message()}")
    index = execution.add_local_slave(local_slave=slave)
    if index < 0:
        raise RuntimeError(f"libcosim could not add {fmu_path!r}: {get_last_error_message()}")

    variables = {v.name.decode(): v for v in execution.slave_variables(index)}

    def vr_of(name: str) -> int:
        try:
            v = variables[name]
        except KeyError:
            raise KeyError(f"{name!r} not in FMU; known variables: {sorted(variables)}") from None
        if v.type != CosimVariableType.REAL.value:
            raise TypeError(f"{name!r} is {CosimVariableType(v.type).name}, only REAL is supported")
        return int(v.reference)

    output_vrs = [vr_of(name) for name in outputs]

    observer = CosimObserver.create_time_series(buffer_size=n_steps + 1)
    if not execution.add_observer(observer=observer):
        raise RuntimeError(f"add_observer failed: {get_last_error_message()}")
    for name, vr in zip(outputs, output_vrs):
        if not observer.start_time_series(index, value_reference=vr, variable_type=CosimVariableType.REAL):
            raise RuntimeError(f"cannot observe {name!r}: {get_last_error_message()}")

    initial = dict(start_values)
    if real_inputs_at is not None:
        initial.update(real_inputs_at(0.0))
    for name, value in initial.items():
        v = variables.get(name)
        if v is not None and v.type == CosimVariableType.INTEGER.value:
            # Enumerations arrive as Integer variables in libcosim.
            ok = execution.integer_initial_value(index, int(v.reference), int(value))
        else:
            ok = execution.real_initial_value(index, vr_of(name), float(value))
        if not ok:
            raise RuntimeError(f"cannot set initial value {name}={value!r}: {get_last_error_message()}")

    def collect(n_samples: int) -> dict[str, np.ndarray]:
        result: dict[str, np.ndarray] = {}
        time_ns = np.arange(n_samples, dtype=np.int64) * step_ns
        for i, (name, vr) in enumerate(zip(outputs, output_vrs)):
            if n_samples == 0:
                result[name] = np.empty(0)
                continue
            t_ns, vals = _read_real_series(observer, index, vr, n_samples)
            if i == 0:
                time_ns = t_ns
            elif not np.array_equal(t_ns, time_ns):
                raise RuntimeError("libcosim observer returned inconsistent time vectors")
            result[name] = vals
        return {"time": time_ns.astype(float) / _NS_PER_S, **result}

    def fail(t_ns: int) -> LibcosimStepError:
        message = get_last_error_message()
        done = execution.status().current_time // step_ns
        # The failed step is not recorded and does not advance the clock, so
        # steps 0..done are available.  Be defensive in case nothing was.
        try:
            partial = collect(int(done) + 1)
        except Exception:
            partial = collect(0)
        return LibcosimStepError(t_ns / _NS_PER_S, message, partial)

    if real_inputs_at is None:
        if not execution.step(step_count=n_steps):
            raise fail(execution.status().current_time)
    else:
        manipulator = CosimManipulator.create_override()
        if not execution.add_manipulator(manipulator=manipulator):
            raise RuntimeError(f"add_manipulator failed: {get_last_error_message()}")
        for k in range(n_steps):
            t_ns = k * step_ns
            values = real_inputs_at(t_ns / _NS_PER_S)
            if values:
                names = list(values)
                ok = manipulator.slave_real_values(
                    index, [vr_of(n) for n in names], [float(values[n]) for n in names]
                )
                if not ok:
                    raise RuntimeError(f"override of {names} at t={t_ns / _NS_PER_S:g} failed: {get_last_error_message()}")
            if not execution.step(step_count=1):
                raise fail(t_ns)

    return collect(n_steps + 1)


def _forked_child(conn, fn, args, kwargs) -> None:
    try:
        conn.send(("ok", fn(*args, **kwargs)))
    except BaseException as exc:  # noqa: BLE001 - everything goes back to the parent
        try:
            conn.send(("err", exc))
        except Exception:  # unpicklable exception
            conn.send(("err", RuntimeError(f"{type(exc).__name__}: {exc}")))
    finally:
        conn.close()


def run_forked(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` in a forked child process: its result or exception comes back;
    if the child dies (libcosim aborts the process when an FMU fails during initialization)
    :class:`LibcosimCrash` is raised with its exit code instead of pytest being killed."""
    ctx = multiprocessing.get_context("fork")
    receiver, sender = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_forked_child, args=(sender, fn, args, kwargs), daemon=True)
    proc.start()
    sender.close()
    try:
        kind, payload = receiver.recv()
    except EOFError:
        proc.join()
        raise LibcosimCrash(proc.exitcode) from None
    finally:
        receiver.close()
    proc.join()
    if kind == "err":
        raise payload
    return payload


def _run_isolated(*args, **kwargs) -> dict[str, np.ndarray]:
    return run_forked(run_libcosim, *args, **kwargs)
