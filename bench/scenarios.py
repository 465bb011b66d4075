"""The three benchmark scenarios, as FMU start values and input plans (shared by the harness
command lines, fmpy and the Python model)."""
from __future__ import annotations

import math
import pathlib
import sys

import numpy as np

# Scenario 2: the closed-loop "position servo": the parameters of the shipped scenario
# scenarios/closed-loop-step.toml (as tests/python/test_closed_loop.py uses them); y_ref 0.2 -> 0.7
# at 1 s; the FMU's own fixed pump and PI spool controller.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests" / "python"))
from servo_scenarios import start_values  # noqa: E402

SERVO_PARAMS = start_values("closed-loop-step")
INTEGERS = ("supply.model", "control.mode", "load.causality")

H = 1e-3  # communication step [s]


class Scenario:
    def __init__(self, key, title, params, t_end, plan):
        self.key, self.title, self.params, self.t_end, self.plan = key, title, params, t_end, plan

    def with_t_end(self, t_end):
        return Scenario(self.key, self.title, self.params, t_end, self.plan)

    def n_steps(self):
        return int(round(self.t_end / H))

    def t_grid(self):
        return np.arange(self.n_steps() + 1) * H

    def harness_args(self):
        a = []
        for k, v in self.params.items():
            a += ["--int" if k in INTEGERS else "--set", f"{k}={v!r}"]
        a += ["--tend", repr(self.t_end), "--h", repr(H)]
        kind = self.plan[0]
        if kind == "step":
            _, name, ts, before, after = self.plan
            a += ["--input", f"step:{name}:{ts!r}:{before!r}:{after!r}"]
        elif kind == "sine":
            _, name, amp, freq = self.plan
            a += ["--input", f"sine:{name}:{amp!r}:{freq!r}"]
        return a

    def input_at(self, t):
        """(name, value) the master sets before the step from t (zero-order hold), or None."""
        kind = self.plan[0]
        if kind == "step":
            _, name, ts, before, after = self.plan
            return name, (before if t < ts - 1e-9 else after)
        if kind == "sine":
            _, name, amp, freq = self.plan
            return name, amp * math.sin(2 * math.pi * freq * t)
        return None

    def breakpoints(self):
        """[(t_k, {input: value})] for the Python model: the inputs as the FMU sees them."""
        kind = self.plan[0]
        if kind == "const":
            return [(0.0, {})]
        if kind == "step":
            _, name, ts, before, after = self.plan
            return [(0.0, {name: before}), (ts, {name: after})]
        ts = self.t_grid()[:-1]
        return [(float(t), {self.input_at(t)[0]: self.input_at(t)[1]}) for t in ts]

    def fmpy_input(self):
        """The input signal for fmpy.simulate_fmu (values at the communication points)."""
        kind = self.plan[0]
        if kind == "const":
            return None
        if kind == "step":
            _, name, ts, before, after = self.plan
            return np.array([(0.0, before), (ts, before), (ts, after), (self.t_end, after)],
                            dtype=[("time", float), (name, float)])
        _, name, amp, freq = self.plan
        t = self.t_grid()
        return np.array(list(zip(t, amp * np.sin(2 * np.pi * freq * t))),
                        dtype=[("time", float), (name, float)])


S1 = Scenario("S1", "open-loop valve step u = 0.5 into the extended end stop, F_ext = 1 kN, "
              "Tustin friction with stick-slip (the DefaultExperiment, 2 s)", {}, 2.0, ("const",))
S2 = Scenario("S2", "closed-loop position servo: fixed pump + relief, PI spool controller, "
              "y_ref 0.2 -> 0.7 m at 1 s (3 s)", SERVO_PARAMS, 3.0, ("step", "y_ref", 1.0, 0.2, 0.7))
S3 = Scenario("S3", "real-time use: 1 ms communication steps of u = 0.3 sin(2 pi 1 Hz t), "
              "defaults otherwise (60 s)", {}, 60.0, ("sine", "u", 0.3, 1.0))
SCENARIOS = {"S1": S1, "S2": S2, "S3": S3}
