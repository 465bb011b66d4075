"""Mass-spring-damper load owning the moving mass: a load FMU for the ServoCylinder's
motion_input causality (built with pythonfmu by the test session, tests/python/loads/build.py).

    m y'' = F_rod - k (y - y0) - c y'        F_rod [N] pushes the mass out (positive y)

Outputs the position ``y`` [m], velocity ``v`` [m/s] (the ServoCylinder's y_in, v_in) and the
acceleration ``a`` [m/s^2] (at the current time, with the current input: direct feedthrough).

Each fmi2DoStep is integrated EXACTLY (to rounding): the ODE is linear and the input over the
step is affine, F(t) = F_rod + F_rod_der (t - t_in), so the augmented state
z = [y - y0, v, F, dF/dt] obeys z' = M z and z(t + h) = expm(M h) z(t). expm is evaluated by
scaling and squaring with a degree-18 Taylor polynomial (pure Python, no numpy), cached per h.

pythonfmu 0.7.0 implements neither fmi2SetRealInputDerivatives nor
fmi2GetRealOutputDerivatives, so the input slope is an explicit input ``F_rod_der`` [N/s]
(default 0 = zero-order hold; never reset by the FMU); ``t_in`` is the time at which F_rod or
F_rod_der was last written. FMU state (get/set, for rollback): states, inputs, parameters, t, t_in.
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


def _matmul(a, b):
    n = len(a)
    return [[sum(a[i][l] * b[l][j] for l in range(n)) for j in range(n)] for i in range(n)]


def _expm(m):
    """exp(m) of a small dense matrix: scaling and squaring, Taylor degree 18 (||m/2^s|| <= 0.5)."""
    n = len(m)
    norm = max(sum(abs(x) for x in row) for row in m)
    s = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    scale = 2.0 ** -s
    a = [[x * scale for x in row] for row in m]
    result = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    for q in range(1, 19):
        term = _matmul(term, a)
        term = [[x / q for x in row] for row in term]
        result = [[result[i][j] + term[i][j] for j in range(n)] for i in range(n)]
    for _ in range(s):
        result = _matmul(result, result)
    return result


class MassSpringDamperLoad(Fmi2Slave):
    author = "ServoCylinder tests"
    description = "mass-spring-damper load driven by the rod force: m y'' = F_rod - k (y - y0) - c y'"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m = 100.0
        self.k = 2e5
        self.c = 2e3
        self.y0 = 0.1
        self.y_start = 0.1
        self.v_start = 0.0
        self.F_rod = 0.0
        self.F_rod_der = 0.0
        self.y = 0.1
        self.v = 0.0
        self._t = 0.0
        self._t_in = 0.0
        self._cache = {}
        par = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.register_variable(Real("m", description="moving mass [kg]", **par))
        self.register_variable(Real("k", description="spring stiffness [N/m]", **par))
        self.register_variable(Real("c", description="damping coefficient [N.s/m]", **par))
        self.register_variable(Real("y0", description="position at which the spring is relaxed [m]", **par))
        self.register_variable(Real("y_start", description="initial position [m]",
                                    setter=self._start_setter("y_start", "y"), **par))
        self.register_variable(Real("v_start", description="initial velocity [m/s]",
                                    setter=self._start_setter("v_start", "v"), **par))
        for name, desc in [("F_rod", "force on the mass [N], positive pushes it out (ServoCylinder F_rod)"),
                           ("F_rod_der", "slope of F_rod over the step [N/s] (input interpolation; 0 = hold)")]:
            self.register_variable(Real(name, description=desc, causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous,
                                        setter=self._input_setter(name)))
        out = dict(causality=Fmi2Causality.output, variability=Fmi2Variability.continuous)
        self.register_variable(Real("y", description="position [m]", **out))
        self.register_variable(Real("v", description="velocity [m/s]", **out))
        self.register_variable(Real("a", description="acceleration [m/s2] at the current time",
                                    getter=self._acceleration, **out))

    def _start_setter(self, name, state):
        def setter(value):
            setattr(self, name, float(value))
            setattr(self, state, float(value))
        return setter

    def _input_setter(self, name):
        def setter(value):
            setattr(self, name, float(value))
            self._t_in = self._t
        return setter

    def _force_now(self):
        return self.F_rod + self.F_rod_der * (self._t - self._t_in)

    def _acceleration(self):
        return (self._force_now() - self.k * (self.y - self.y0) - self.c * self.v) / self.m

    def setup_experiment(self, start_time, stop_time, tolerance):
        self._t = self._t_in = float(start_time)

    def _transition(self, h):
        key = (self.m, self.k, self.c, h)
        phi = self._cache.get(key)
        if phi is None:
            m, k, c = self.m, self.k, self.c
            mat = [[0.0, 1.0, 0.0, 0.0],
                   [-k / m, -c / m, 1.0 / m, 0.0],
                   [0.0, 0.0, 0.0, 1.0],
                   [0.0, 0.0, 0.0, 0.0]]
            phi = _expm([[x * h for x in row] for row in mat])
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = phi
        return phi

    def do_step(self, current_time, step_size):
        phi = self._transition(step_size)
        z = [self.y - self.y0, self.v, self._force_now(), self.F_rod_der]
        x = sum(phi[0][j] * z[j] for j in range(4))
        v = sum(phi[1][j] * z[j] for j in range(4))
        if not (math.isfinite(x) and math.isfinite(v)):
            return False
        self.y = self.y0 + x
        self.v = v
        self._t = current_time + step_size
        return True

    _STATE = ("m", "k", "c", "y0", "y_start", "v_start", "F_rod", "F_rod_der", "y", "v", "_t", "_t_in")

    def _get_fmu_state(self):
        return {name: getattr(self, name) for name in self._STATE}

    def _set_fmu_state(self, state):
        for name in self._STATE:
            setattr(self, name, state[name])
