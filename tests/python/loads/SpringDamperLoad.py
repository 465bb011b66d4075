"""Spring-damper to ground acting on the cylinder rod: a load FMU for the ServoCylinder's
force_input causality (built with pythonfmu by the test session, tests/python/loads/build.py).

    F = k (y - y0) + c v          [N], positive pushes the rod in (for y > y0), i.e. it is the
                                  ServoCylinder's F_ext.

The output is algebraic in the inputs (direct feedthrough) and evaluated lazily at the FMU's
current time. pythonfmu 0.7.0 implements neither fmi2SetRealInputDerivatives nor
fmi2GetRealOutputDerivatives, so input interpolation is offered through explicit inputs
``y_der`` and ``v_der`` (slopes [m/s], [m/s^2], default 0, never reset by the FMU): between the
time ``t_in`` at which an input was last written and the current time t the inputs are taken as
``y + y_der (t - t_in)`` and ``v + v_der (t - t_in)``. With both slopes 0 this is a zero-order
hold and ``F`` is exactly ``k (y - y0) + c v``. ``F_der`` = k y_der + c v_der is dF/dt.

FMU state (get/set, for rollback): the inputs, the parameters, t and t_in.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class SpringDamperLoad(Fmi2Slave):
    author = "ServoCylinder tests"
    description = "spring-damper to ground on the rod: F = k (y - y0) + c v, pushes the rod in"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 2e5
        self.c = 2e3
        self.y0 = 0.1
        self.y = 0.1
        self.v = 0.0
        self.y_der = 0.0
        self.v_der = 0.0
        self._t = 0.0
        self._t_in = 0.0
        par = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        self.register_variable(Real("k", description="spring stiffness [N/m]", **par))
        self.register_variable(Real("c", description="damping coefficient [N.s/m]", **par))
        self.register_variable(Real("y0", description="rod position at which the spring is relaxed [m]", **par))
        for name, desc in [("y", "rod position [m] (ServoCylinder y)"),
                           ("v", "rod velocity [m/s] (ServoCylinder v)"),
                           ("y_der", "slope of the input y over the step [m/s] (input interpolation; 0 = hold)"),
                           ("v_der", "slope of the input v over the step [m/s2] (input interpolation; 0 = hold)")]:
            self.register_variable(Real(name, description=desc, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous,
                                        setter=self._input_setter(name)))
        self.register_variable(Real("F", description="force on the rod [N], positive pushes it in",
                                    causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=self._force))
        self.register_variable(Real("F_der", description="dF/dt of the interpolated inputs [N/s]",
                                    causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=lambda: self.k * self.y_der + self.c * self.v_der))

    def _input_setter(self, name):
        def setter(value):
            setattr(self, name, float(value))
            self._t_in = self._t
        return setter

    def _force(self):
        dt = self._t - self._t_in
        return self.k * (self.y + self.y_der * dt - self.y0) + self.c * (self.v + self.v_der * dt)

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t = self._t_in = float(start_time)

    def do_step(self, current_time, step_size):
        self._t = current_time + step_size
        return True

    _STATE = ("k", "c", "y0", "y", "v", "y_der", "v_der", "_t", "_t_in")

    def _get_fmu_state(self):
        return {name: getattr(self, name) for name in self._STATE}

    def _set_fmu_state(self, state):
        for name in self._STATE:
            setattr(self, name, state[name])
