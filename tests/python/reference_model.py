"""Independent high-accuracy reference implementation of docs/model.md.

This module re-implements, in plain Python + SciPy, exactly the equations that
``docs/model.md`` states for the ServoCylinder FMU, so that the tests can check the
FMU against it.  It deliberately shares no code with the Rust implementation.

Integration
-----------
* ``scipy.integrate.solve_ivp(method="Radau")`` (implicit, order 5, L-stable), with
  SciPy's finite-difference Jacobian (6 states, so it is cheap; the rhs uses scalar
  ``math`` calls to keep per-call overhead low).  The 2 s default run takes about 1 s.
* Tolerances: ``rtol`` (default 1e-10) and an absolute tolerance per state that is
  ``rtol`` times a characteristic scale of that state:

  ======  =====================  ======================================
  state   scale                   atol at rtol = 1e-10
  ======  =====================  ======================================
  x_v     valve.x_max             1e-13 m (default)
  v_v     valve.x_max * omega     5e-11 m/s
  p_A     1e5 Pa (= p_0)          1e-5 Pa
  p_B     1e5 Pa                  1e-5 Pa
  y       cylinder.stroke         3e-11 m
  v       0.1 m/s                 1e-11 m/s (far below friction.v_s)
  ======  =====================  ======================================

  The pressure scale is p_0 rather than p_S so that the low pressures of the
  cavitation floor (p -> 0, see the chamber section) are still resolved by atol.
* Hybrid modes (spool: free / at +x_max / at -x_max; piston: sliding+, sliding-, stuck,
  at retracted stop, at extended stop) are handled by *terminal events*: integrate in the
  current mode until the zero-crossing function of a rule that leaves the mode fires,
  apply the transition of the model.md table exactly (v = 0 at stick and impact, y = 0 or
  stroke at impact, x_v = +-x_max and v_v = 0 at a spool limit), re-decide the mode at the
  event point and restart a fresh solve_ivp.  Each segment has its own dense output.

Restart guards (no event may fire again at the restart point):
* every event function has a direction, so a function that is exactly 0 at the restart
  point and moves away from 0 in the non-triggering direction does not fire;
* the transitions set the switching quantity exactly (v = 0, y = stop, x_v = +-x_max);
* for the force-threshold exits (stuck -> sliding, stop -> sliding) the located root is
  moved forward by a few ulps of t (along the segment's dense output) until the threshold
  is *strictly* exceeded, so the re-decision (the same rule as at t = 0) gives sliding and
  the initial acceleration in the new sliding mode points strictly in the sliding direction;
* one consistent re-decision rule (``_Model.decide_rest``) is used at t = 0 and after every
  piston event; a consistency pass also catches crossings that coincided with another
  event (e.g. a missed impact);
* backstop: if an event fires with no progress in time and the re-decision returns the
  same modes, the offending event is disabled for a tiny interval (1e-9 s) and the run
  records that in ``result["warnings"]`` (not expected to happen; it never triggered in the
  self-checks, including a 132-event stick-slip run); more than 100 consecutive
  no-progress events raise RuntimeError.

API
---
``DEFAULTS``  dict of parameter/input names (FMU variable names) -> default value.
``simulate(params, t_out, rtol=1e-10)`` -> dict with arrays sampled at ``t_out``
(``t_out[0]`` must be 0, increasing): "time", "y", "v", "p_A", "p_B", "q_A", "q_B",
"x_v", "F_f" (plus "v_v", "F_app" for convenience), "events" (list of (t, description)
of the mode switches at t > 0; the t = 0 decision is not an event), "initial_mode" (str),
"warnings" (list of str), "stats" (dict: segments, nfev).
At a sample time that coincides with an event, the value *after* the event is returned.

Interpretations of model.md (where it is silent or ambiguous)
------------------------------------------------------------
* u is not clamped to [-1, 1] (model.md writes u in [-1, 1] as the input range); with
  |u| >= 1 the spool simply runs into the stroke limit and stays there.
* The spool leaves a limit when its free acceleration points inward, i.e. x_ref strictly
  inside the stroke.  Inputs are constant, so this is decided when the limit is reached
  (an impact with x_ref inside the stroke is an inelastic impact followed by immediate
  release with v_v = 0, reported as one event).
* Piston re-decision at rest (v = 0), used at t = 0 and after every piston event:
  y <= 0: sliding+ if F_app > F_s else at retracted stop;
  y >= stroke: sliding- if F_app < -F_s else at extended stop;
  between: sliding+ if F_app > F_s, sliding- if F_app < -F_s, else stuck.
  This is model.md's table ("stuck if |F_app| <= F_s, else sliding -" after v falls to 0 in
  sliding+, etc.), which only differs from it in the physically impossible branch.
* F_s == 0 (in particular F_s == F_c == 0): a piston at rest with F_app == 0 exactly is
  sliding with v = 0 (sliding+), not stuck (a stuck mode with threshold 0 would be left
  immediately).  With F_s == F_c == 0 there are no velocity events at all (one sliding
  mode; its direction d does not enter F_f = b v).
* F_f output: sliding: Tustin formula with the direction d of the mode; stuck: F_app;
  at the retracted stop max(F_app, 0); at the extended stop min(F_app, 0) (the part of
  F_app pointing away from the stop is held by stiction, the rest by the stop).
* y_start outside [0, stroke] is clamped to the nearest stop at t = 0.
* beta_e(p) is evaluated in the algebraically identical form
  p (eps p_0 + E p) / (eps p_0 + E p^2 / beta), E = (1 - eps) exp(-(p - p_0)/beta),
  which is smooth through p = 0 (trial points of the implicit solver may go there) and
  equals beta exactly for eps = 0.  Note: the formula, not model.md's prose, is
  implemented.  The prose says beta_e -> p for p << sqrt(eps p_0 beta) (3.2e4 Pa by
  default).  In fact beta_e ~ p^2/(eps p_0) for eps p_0 << p << sqrt(eps p_0 beta), and
  beta_e -> p only for p << eps p_0 (1 Pa by default).
"""

from __future__ import annotations

import math
import time as _time

import numpy as np
from scipy.integrate import solve_ivp

P_0 = 1e5  # reference pressure of the entrained air [Pa] (model.md: constant)

DEFAULTS: dict[str, float] = {
    # inputs (constant over a run)
    "u": 0.5,
    "F_ext": 1000.0,
    "p_S": 21e6,
    "p_T": 1e5,
    # valve
    "valve.w_A": 0.012,
    "valve.w_B": 0.008,
    "valve.overlap_PA": 0.0,
    "valve.overlap_AT": 0.0,
    "valve.overlap_PB": 0.0,
    "valve.overlap_BT": 0.0,
    "valve.c_r": 3e-6,
    "valve.Cd": 0.61,
    "valve.lambda_crit": 100.0,
    "valve.x_max": 1e-3,
    "valve.omega": 500.0,
    "valve.zeta": 0.7,
    # cylinder
    "cylinder.A_A": 3.117e-3,
    "cylinder.A_B": 2.099e-3,
    "cylinder.stroke": 0.3,
    "cylinder.V_A0": 2e-4,
    "cylinder.V_B0": 2e-4,
    "cylinder.y_start": 0.1,
    "cylinder.p_A_start": 1e5,
    "cylinder.p_B_start": 1e5,
    "cylinder.C_leak": 2e-13,
    # load and friction
    "load.m": 100.0,
    "friction.F_s": 400.0,
    "friction.F_c": 250.0,
    "friction.v_s": 0.02,
    "friction.b": 2000.0,
    # fluid
    "fluid.beta": 1e9,
    "fluid.rho": 870.0,
    "fluid.nu": 4.6e-5,
    "fluid.air_fraction": 1e-5,
}

# state indices
IXV, IVV, IPA, IPB, IY, IV = range(6)

# piston modes
SLIDE_P = "sliding+"
SLIDE_M = "sliding-"
STUCK = "stuck"
STOP_R = "at retracted stop"
STOP_E = "at extended stop"
# spool modes: 0 free, +1 at +x_max, -1 at -x_max
_SPOOL_NAME = {0: "free", 1: "at +x_max", -1: "at -x_max"}


class _Model:
    """Parameters and the (mode-dependent) right-hand side of model.md."""

    def __init__(self, params: dict[str, float]):
        unknown = set(params) - set(DEFAULTS)
        if unknown:
            raise KeyError(f"unknown parameter(s): {sorted(unknown)}")
        p = dict(DEFAULTS)
        p.update({k: float(v) for k, v in params.items()})
        self.p = p
        # inputs
        self.u, self.F_ext, self.p_S, self.p_T = p["u"], p["F_ext"], p["p_S"], p["p_T"]
        # valve
        self.w_A, self.w_B = p["valve.w_A"], p["valve.w_B"]
        self.o_PA, self.o_AT = p["valve.overlap_PA"], p["valve.overlap_AT"]
        self.o_PB, self.o_BT = p["valve.overlap_PB"], p["valve.overlap_BT"]
        self.c_r, self.Cd = p["valve.c_r"], p["valve.Cd"]
        self.lam_crit = p["valve.lambda_crit"]
        self.x_max, self.omega, self.zeta = p["valve.x_max"], p["valve.omega"], p["valve.zeta"]
        # cylinder
        self.A_A, self.A_B, self.stroke = p["cylinder.A_A"], p["cylinder.A_B"], p["cylinder.stroke"]
        self.V_A0, self.V_B0 = p["cylinder.V_A0"], p["cylinder.V_B0"]
        self.C_leak = p["cylinder.C_leak"]
        # load / friction
        self.m = p["load.m"]
        self.F_s, self.F_c = p["friction.F_s"], p["friction.F_c"]
        self.v_s, self.b = p["friction.v_s"], p["friction.b"]
        # fluid
        self.beta, self.rho, self.nu = p["fluid.beta"], p["fluid.rho"], p["fluid.nu"]
        self.eps = p["fluid.air_fraction"]

        # derived constants
        self.x_ref = self.u * self.x_max                     # x_ref = u x_max
        self.w2 = self.omega ** 2
        self.two_zw = 2.0 * self.zeta * self.omega
        self.sqrt_2_rho = math.sqrt(2.0 / self.rho)          # V = sqrt(2|dp|/rho)
        self.k_lam = 2.0 / (self.nu * self.lam_crit)         # 2 lambda/lambda_crit = k_lam d_h V
        # "no friction discontinuity": no velocity events at all (model.md last line)
        self.frictionless = (self.F_s == 0.0 and self.F_c == 0.0)

    # ---------------------------------------------------------------- valve
    def _edge(self, s: float, w: float):
        """Metering edge of opening s, width w -> (flow area, hydraulic diameter)."""
        so = s if s > 0.0 else 0.0
        h = math.sqrt(so * so + self.c_r * self.c_r)  # gap height, c_r when closed (seed 000 eq. 2.2a)
        A = w * h                                     # flow area
        d_h = 2.0 * w * h / (w + h)                   # hydraulic diameter of the slot
        return A, d_h

    def _orifice(self, A: float, d_h: float, dp: float) -> float:
        """Orifice flow (seed 002 eq. 27-28; seed 000 eq. 2.2d), dp = p_up - p_down."""
        if dp == 0.0:
            return 0.0
        V = self.sqrt_2_rho * math.sqrt(abs(dp))              # Bernoulli velocity
        # lambda = d_h V / nu (eq. 27); C_q = C_d tanh(2 lambda / lambda_crit) (eq. 28)
        Cq = self.Cd * math.tanh(self.k_lam * d_h * V)
        Q = Cq * A * V
        return Q if dp > 0.0 else -Q                          # Q = C_q A V sign(dp)

    def valve_flows(self, x_v: float, p_A: float, p_B: float):
        """q_A, q_B: valve flows into chambers A and B (seed 000 eq. 2.2d)."""
        # openings (seed 002 eq. 27-28 / model.md): overlap o > 0 closes |x_v| < o
        A_PA, d_PA = self._edge(x_v - self.o_PA, self.w_A)
        A_AT, d_AT = self._edge(-x_v - self.o_AT, self.w_A)
        A_PB, d_PB = self._edge(-x_v - self.o_PB, self.w_B)
        A_BT, d_BT = self._edge(x_v - self.o_BT, self.w_B)
        q_A = self._orifice(A_PA, d_PA, self.p_S - p_A) - self._orifice(A_AT, d_AT, p_A - self.p_T)
        q_B = self._orifice(A_PB, d_PB, self.p_S - p_B) - self._orifice(A_BT, d_BT, p_B - self.p_T)
        return q_A, q_B

    # ---------------------------------------------------------------- fluid
    def beta_e(self, p: float) -> float:
        """Effective bulk modulus with entrained air (isothermal), model.md chambers.

        theta(p) = (1-eps) exp(-(p-p0)/beta) + eps p0/p,  beta_e = -theta / theta'(p),
        written as p (eps p0 + E p) / (eps p0 + E p^2/beta) with E = (1-eps) exp(-(p-p0)/beta)
        (multiply numerator and denominator by p^2: identical, smooth through p = 0).
        """
        if self.eps == 0.0:
            return self.beta                                   # seed 000 eq. 2.1b,c
        E = (1.0 - self.eps) * math.exp(-(p - P_0) / self.beta)
        a = self.eps * P_0
        return p * (a + E * p) / (a + E * p * p / self.beta)

    # ---------------------------------------------------------------- piston
    def F_app(self, p_A: float, p_B: float) -> float:
        """Applied force, + extends (seed 000 eq. 2.1d)."""
        return p_A * self.A_A - p_B * self.A_B - self.F_ext

    def F_tustin(self, v: float, d: float) -> float:
        """Tustin friction while sliding in direction d (seed 000 eq. 2.1e)."""
        if self.v_s > 0.0:
            ex = math.exp(-(v / self.v_s) ** 2)
        else:
            ex = 1.0 if v == 0.0 else 0.0
        return d * (self.F_c + (self.F_s - self.F_c) * ex) + self.b * v

    def F_f(self, pm: str, v: float, F_app: float) -> float:
        """Friction force output per model.md for piston mode pm."""
        if pm == SLIDE_P:
            return self.F_tustin(v, 1.0)
        if pm == SLIDE_M:
            return self.F_tustin(v, -1.0)
        if pm == STUCK:
            return F_app                       # static friction balances the load
        if pm == STOP_R:
            return F_app if F_app > 0.0 else 0.0   # part pointing away from y = 0
        if pm == STOP_E:
            return F_app if F_app < 0.0 else 0.0   # part pointing away from y = stroke
        raise ValueError(pm)

    def decide_rest(self, y: float, F: float) -> str:
        """Piston mode of a piston at rest (v = 0) at position y under applied force F."""
        Fs = self.F_s
        if y <= 0.0:
            return SLIDE_P if F > Fs else STOP_R
        if y >= self.stroke:
            return SLIDE_M if F < -Fs else STOP_E
        if F > Fs:
            return SLIDE_P
        if F < -Fs:
            return SLIDE_M
        if Fs == 0.0:
            return SLIDE_P   # F == 0 exactly and no static friction: sliding with v = 0
        return STUCK

    def name(self, pm: str) -> str:
        """Display name of a piston mode (one sliding mode when F_s == F_c == 0)."""
        return "sliding" if (self.frictionless and pm in (SLIDE_P, SLIDE_M)) else pm

    def decide_spool_at_limit(self, side: int) -> int:
        """Spool just arrived (v_v = 0) at the limit side*x_max: stay (side) or free (0).

        Free acceleration at the limit with v_v = 0 is omega^2 (x_ref - side x_max); the
        spool stays while it does not point inward.
        """
        a_free = self.w2 * (self.x_ref - side * self.x_max)
        return side if side * a_free >= 0.0 else 0

    # ---------------------------------------------------------------- rhs
    def make_rhs(self, sm: int, pm: str, hold: np.ndarray):
        """Right-hand side for fixed modes.  hold: state at segment start (held values)."""
        x_hold = float(hold[IXV])
        y_hold = float(hold[IY])
        spool_free = (sm == 0)
        if pm == SLIDE_P:
            sliding, d = True, 1.0
        elif pm == SLIDE_M:
            sliding, d = True, -1.0
        else:
            sliding, d = False, 0.0
        A_A, A_B, V_A0, V_B0, stroke = self.A_A, self.A_B, self.V_A0, self.V_B0, self.stroke
        C_leak, m, w2, two_zw, x_ref = self.C_leak, self.m, self.w2, self.two_zw, self.x_ref
        valve_flows, beta_e, F_app, F_tustin = self.valve_flows, self.beta_e, self.F_app, self.F_tustin

        def rhs(t, x):
            # spool: dx_v/dt = v_v, dv_v/dt = omega^2 (x_ref - x_v) - 2 zeta omega v_v (free)
            if spool_free:
                x_v = x[0]
                v_v = x[1]
                dxv = v_v
                dvv = w2 * (x_ref - x_v) - two_zw * v_v
            else:  # at a stroke limit: x_v = +-x_max, v_v = 0 held
                x_v = x_hold
                dxv = 0.0
                dvv = 0.0
            p_A = x[2]
            p_B = x[3]
            if sliding:
                y = x[4]
                v = x[5]
            else:  # stuck / at a stop: y held, v = 0
                y = y_hold
                v = 0.0
            q_A, q_B = valve_flows(x_v, p_A, p_B)
            # chambers (seed 000 eq. 2.1b,c), leakage A -> B (seed 003 eq. 3, 8)
            V_A = V_A0 + A_A * y
            V_B = V_B0 + A_B * (stroke - y)
            Q_L = C_leak * (p_A - p_B)
            dpA = beta_e(p_A) * (q_A - A_A * v - Q_L) / V_A
            dpB = beta_e(p_B) * (q_B + A_B * v + Q_L) / V_B
            # piston (seed 000 eq. 2.1d) with Tustin friction (eq. 2.1e)
            if sliding:
                dy = v
                dv = (F_app(p_A, p_B) - F_tustin(v, d)) / m
            else:
                dy = 0.0
                dv = 0.0
            return [dxv, dvv, dpA, dpB, dy, dv]

        return rhs

    def make_events(self, sm: int, pm: str, suppress: frozenset = frozenset()):
        """Terminal event functions (name, func) that leave the current modes."""
        evs = []
        xm, Fs, A_A, A_B, F_ext, stroke = self.x_max, self.F_s, self.A_A, self.A_B, self.F_ext, self.stroke

        def add(name, fun, direction):
            if name in suppress:
                return
            fun.terminal = True
            fun.direction = direction
            evs.append((name, fun))

        if sm == 0:
            add("spool+", lambda t, x: x[0] - xm, 1.0)      # x_v reaches +x_max
            add("spool-", lambda t, x: x[0] + xm, -1.0)     # x_v reaches -x_max
        # (at a limit the release condition is constant because inputs are constant)

        def fapp(x):
            return x[2] * A_A - x[3] * A_B - F_ext

        if pm in (SLIDE_P, SLIDE_M):
            if not self.frictionless:
                # sliding+: v falls to 0 (direction -1); sliding-: v rises to 0 (+1)
                add("v0", lambda t, x: x[5], -1.0 if pm == SLIDE_P else 1.0)
            add("hitE", lambda t, x: x[4] - stroke, 1.0)    # y reaches stroke
            add("hitR", lambda t, x: x[4], -1.0)            # y reaches 0
        elif pm == STUCK:
            add("exit+", lambda t, x: fapp(x) - Fs, 1.0)    # F_app > F_s
            add("exit-", lambda t, x: fapp(x) + Fs, -1.0)   # F_app < -F_s
        elif pm == STOP_R:
            add("exit+", lambda t, x: fapp(x) - Fs, 1.0)
        elif pm == STOP_E:
            add("exit-", lambda t, x: fapp(x) + Fs, -1.0)
        return evs

    def atol(self, rtol: float) -> np.ndarray:
        return rtol * np.array([self.x_max, self.x_max * self.omega, P_0, P_0,
                                self.stroke, 0.1])


def _hold(x: np.ndarray, sm: int, pm: str, hold: np.ndarray) -> None:
    """Overwrite held components in place (exactly constant in that mode)."""
    if sm != 0:
        x[IXV] = hold[IXV]
        x[IVV] = 0.0
    if pm not in (SLIDE_P, SLIDE_M):
        x[IY] = hold[IY]
        x[IV] = 0.0


def simulate(params: dict[str, float], t_out: np.ndarray, rtol: float = 1e-10) -> dict:
    """Simulate model.md with constant inputs; sample at t_out (t_out[0] == 0)."""
    M = _Model(params or {})
    t_out = np.asarray(t_out, dtype=float)
    if t_out.ndim != 1 or t_out.size == 0 or t_out[0] != 0.0 or np.any(np.diff(t_out) < 0):
        raise ValueError("t_out must be a non-empty increasing 1-D array starting at 0")
    t_end = float(t_out[-1])
    atol = M.atol(rtol)
    n_out = t_out.size
    X = np.empty((6, n_out))
    SM = np.empty(n_out, dtype=int)
    PM = np.empty(n_out, dtype=object)
    events: list[tuple[float, str]] = []
    warnings: list[str] = []

    # ---------------- initial state and modes
    x = np.array([0.0, 0.0, M.p["cylinder.p_A_start"], M.p["cylinder.p_B_start"],
                  min(max(M.p["cylinder.y_start"], 0.0), M.stroke), 0.0])
    if x[IXV] >= M.x_max:
        x[IXV], sm = M.x_max, M.decide_spool_at_limit(1)
    elif x[IXV] <= -M.x_max:
        x[IXV], sm = -M.x_max, M.decide_spool_at_limit(-1)
    else:
        sm = 0
    pm = M.decide_rest(x[IY], M.F_app(x[IPA], x[IPB]))
    initial_mode = f"spool {_SPOOL_NAME[sm]}, piston {M.name(pm)}"

    t = 0.0
    k = 0                        # next output index to fill
    suppress: frozenset = frozenset()
    suppress_until = -1.0
    no_progress = 0
    nfev = 0
    nseg = 0

    def fill(sol_fun, t_hi, inclusive):
        """Sample outputs in [t, t_hi) (or [t, t_hi]) from the segment's dense output."""
        nonlocal k
        j = int(np.searchsorted(t_out, t_hi, side="right" if inclusive else "left"))
        if j > k:
            ts = t_out[k:j]
            if sol_fun is None:
                X[:, k:j] = x[:, None]
            else:
                X[:, k:j] = sol_fun(ts)
            # held components are exactly constant in their mode (x = segment start state)
            if sm != 0:
                X[IXV, k:j] = x[IXV]
                X[IVV, k:j] = 0.0
            if pm not in (SLIDE_P, SLIDE_M):
                X[IY, k:j] = x[IY]
                X[IV, k:j] = 0.0
            SM[k:j] = sm
            PM[k:j] = pm
            k = j

    while True:
        if t >= t_end:
            fill(None, t_end, True)
            break
        seg_end = t_end
        sup = frozenset()
        if t < suppress_until:
            seg_end = min(suppress_until, t_end)
            sup = suppress
        rhs = M.make_rhs(sm, pm, x)
        named = M.make_events(sm, pm, sup)
        sol = solve_ivp(rhs, (t, seg_end), x, method="Radau", rtol=rtol, atol=atol,
                        events=[f for _, f in named] or None, dense_output=True)
        nseg += 1
        nfev += sol.nfev
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t={sol.t[-1]}: {sol.message}")
        t_seg0 = t
        if sol.status == 0:                      # reached seg_end without an event
            t_new = float(sol.t[-1])
            fill(sol.sol, t_new, t_new >= t_end)
            t = t_new
            x = sol.y[:, -1].copy()
            _hold(x, sm, pm, sol.y[:, 0])
            if t >= t_end:
                break
            continue

        # ---------------- terminal event
        t_ev = float(sol.t[-1])
        fired = [name for (name, _), te in zip(named, sol.t_events)
                 if len(te) and te[-1] == t_ev]
        fill(sol.sol, t_ev, False)               # samples strictly before the event
        x_new = sol.y[:, -1].copy()
        hold0 = sol.y[:, 0].copy()
        _hold(x_new, sm, pm, hold0)
        sm_old, pm_old = sm, pm

        # force-threshold exits: move forward (a few ulps) until strictly past the threshold
        if "exit+" in fired or "exit-" in fired:
            plus = "exit+" in fired
            thr = M.F_s
            tt = t_ev
            step = 4.0 * float(np.finfo(float).eps) * max(1.0, abs(t_ev))
            for _ in range(60):
                F = M.F_app(x_new[IPA], x_new[IPB])
                if (F > thr) if plus else (F < -thr):
                    break
                tt = t_ev + step
                step *= 2.0
                x_new = sol.sol(tt).copy()
                _hold(x_new, sm, pm, hold0)
            t_ev = float(tt)

        x = x_new
        t = t_ev
        desc = []
        # ---- spool transitions
        for side, name in ((1, "spool+"), (-1, "spool-")):
            if sm == 0 and (name in fired or side * x[IXV] > M.x_max
                            or (side * x[IXV] >= M.x_max and side * x[IVV] > 0.0)):
                x[IXV] = side * M.x_max          # inelastic stop
                x[IVV] = 0.0
                sm = M.decide_spool_at_limit(side)
                lim = "+x_max" if side > 0 else "-x_max"
                desc.append(f"spool: free -> at {lim} (impact, v_v=0)" if sm != 0 else
                            f"spool: impact at {lim} (v_v=0), released at once (x_ref inside)")
        # ---- piston transitions (loop: at most a couple of passes)
        for _ in range(4):
            F = M.F_app(x[IPA], x[IPB])
            y, v = x[IY], x[IV]
            before = pm
            if pm in (SLIDE_P, SLIDE_M):
                d = 1.0 if pm == SLIDE_P else -1.0
                if "hitE" in fired or y > M.stroke or (y >= M.stroke and v > 0.0):
                    x[IY], x[IV] = M.stroke, 0.0         # inelastic impact
                    pm = M.decide_rest(M.stroke, M.F_app(x[IPA], x[IPB]))
                    desc.append(f"piston: {M.name(before)} -> impact at extended stop -> {M.name(pm)}")
                elif "hitR" in fired or y < 0.0 or (y <= 0.0 and v < 0.0):
                    x[IY], x[IV] = 0.0, 0.0
                    pm = M.decide_rest(0.0, M.F_app(x[IPA], x[IPB]))
                    desc.append(f"piston: {M.name(before)} -> impact at retracted stop -> {M.name(pm)}")
                elif not M.frictionless and ("v0" in fired or d * v < 0.0):
                    x[IV] = 0.0                          # v reached 0
                    pm = M.decide_rest(y, F)
                    desc.append(f"piston: {before} -> v=0 -> {pm}")
            elif pm == STUCK:
                if "exit+" in fired or "exit-" in fired or abs(F) > M.F_s:
                    pm = M.decide_rest(y, F)
                    desc.append(f"piston: stuck -> {M.name(pm)} (|F_app| > F_s)")
            elif pm == STOP_R:
                if "exit+" in fired or F > M.F_s:
                    pm = M.decide_rest(0.0, F)
                    desc.append(f"piston: at retracted stop -> {M.name(pm)} (F_app > F_s)")
            elif pm == STOP_E:
                if "exit-" in fired or F < -M.F_s:
                    pm = M.decide_rest(M.stroke, F)
                    desc.append(f"piston: at extended stop -> {M.name(pm)} (F_app < -F_s)")
            fired = []                                   # further passes: state checks only
            if pm == before:
                break
        for dsc in desc:
            events.append((t, dsc))

        # ---- progress guard
        if t - t_seg0 <= 1e-13 * max(1.0, abs(t)) and sm == sm_old and pm == pm_old:
            no_progress += 1
            if no_progress > 100:
                raise RuntimeError(f"event loop without progress at t={t}")
            names = [n for (n, _), te in zip(named, sol.t_events) if len(te)]
            suppress = frozenset(names)
            suppress_until = t + 1e-9
            warnings.append(f"t={t!r}: event(s) {names} re-fired without progress; "
                            f"suppressed until t+1e-9")
        else:
            no_progress = 0

    if k != n_out:
        raise RuntimeError("internal error: not all output samples filled")

    # ---------------- outputs
    q = np.array([M.valve_flows(X[IXV, i], X[IPA, i], X[IPB, i]) for i in range(n_out)])
    F_app = X[IPA] * M.A_A - X[IPB] * M.A_B - M.F_ext
    F_f = np.array([M.F_f(PM[i], X[IV, i], F_app[i]) for i in range(n_out)])
    return {
        "time": t_out.copy(),
        "y": X[IY].copy(), "v": X[IV].copy(),
        "p_A": X[IPA].copy(), "p_B": X[IPB].copy(),
        "q_A": q[:, 0].copy(), "q_B": q[:, 1].copy(),
        "x_v": X[IXV].copy(), "v_v": X[IVV].copy(),
        "F_f": F_f, "F_app": F_app,
        "events": events,
        "initial_mode": initial_mode,
        "warnings": warnings,
        "stats": {"segments": nseg, "nfev": nfev},
    }


# ------------------------------------------------------------------------------ self-check
def _bridge_at_extended_stop(M: _Model):
    """Steady chamber pressures with the piston held at a stop and x_v = x_ref:
    q_A = Q_L and q_B = -Q_L (dp/dt = 0 with v = 0), solved by Newton on both balances."""
    from scipy.optimize import fsolve

    def res(p):
        q_A, q_B = M.valve_flows(M.x_ref, p[0], p[1])
        Q_L = M.C_leak * (p[0] - p[1])
        return [(q_A - Q_L) * 1e6, (q_B + Q_L) * 1e6]
    sol = fsolve(res, [M.p_S, M.p_T], xtol=1e-14)
    return float(sol[0]), float(sol[1])


def _main() -> None:
    t_out = np.linspace(0.0, 2.0, 2001)           # 1 ms sampling

    t0 = _time.perf_counter()
    r = simulate({}, t_out)
    wall = _time.perf_counter() - t0
    print("default run, 2 s, rtol 1e-10")
    print(f"  initial mode: {r['initial_mode']}")
    print(f"  final y = {r['y'][-1]!r} m, v = {r['v'][-1]!r} m/s")
    print(f"  final p_A = {r['p_A'][-1]!r} Pa, p_B = {r['p_B'][-1]!r} Pa")
    print(f"  final q_A = {r['q_A'][-1]!r}, q_B = {r['q_B'][-1]!r} m^3/s, F_f = {r['F_f'][-1]!r} N")
    print("  events:")
    for te, d in r["events"]:
        print(f"    t = {te:.12f}  {d}")
    print(f"  warnings: {r['warnings']}")
    print(f"  stats: {r['stats']}, wall time {wall:.2f} s")

    # (a) tolerance convergence
    t0 = _time.perf_counter()
    r8 = simulate({}, t_out, rtol=1e-8)
    w8 = _time.perf_counter() - t0
    dy = float(np.max(np.abs(r8["y"] - r["y"])))
    dpA = float(np.max(np.abs(r8["p_A"] - r["p_A"])))
    dpB = float(np.max(np.abs(r8["p_B"] - r["p_B"])))
    same = [d for _, d in r8["events"]] == [d for _, d in r["events"]]
    dte = max((abs(a[0] - b[0]) for a, b in zip(r8["events"], r["events"])), default=0.0)
    print(f"(a) rtol 1e-8 vs 1e-10: max|dy| = {dy:.3e} m, max|dp_A| = {dpA:.3e} Pa, "
          f"max|dp_B| = {dpB:.3e} Pa, same events: {same}, max event-time shift = {dte:.3e} s "
          f"(rtol 1e-8 run {w8:.2f} s)")
    assert same and dy < 1e-8, dy

    # (b) at the extended end stop: p_A -> p_S, p_B -> p_T (bridge value with leakage)
    M = _Model({})
    assert r["y"][-1] == M.stroke and r["v"][-1] == 0.0
    pA_ss, pB_ss = _bridge_at_extended_stop(M)
    print(f"(b) at extended stop: p_A = {r['p_A'][-1]:.6f} Pa (bridge {pA_ss:.6f}, p_S {M.p_S:.0f}), "
          f"p_B = {r['p_B'][-1]:.6f} Pa (bridge {pB_ss:.6f}, p_T {M.p_T:.0f})")
    assert abs(r["p_A"][-1] - pA_ss) < 1e-3 and abs(r["p_B"][-1] - pB_ss) < 1e-3

    # (c) friction keeps the piston stuck: u = 0, F_ext = 300 < F_s, from rest.
    # With the default valve (radial clearance c_r) the null leakage pressurises both
    # chambers towards ~(p_S+p_T)/2, F_app grows to ~ +10 kN and the piston breaks away,
    # so the literal case is reported, and the check is run with a leak-tight valve
    # (c_r = 0: pressures stay 1e5 Pa, F_app = -198.2 N) and with a case where the
    # pressures do evolve while F_app stays inside +-F_s.
    rl = simulate({"u": 0.0, "F_ext": 300.0}, t_out)
    print(f"(c) literal u=0, F_ext=300 (c_r=3e-6): initial {rl['initial_mode']}, events {rl['events']}")
    cases = {"u=0, F_ext=300, c_r=0": {"u": 0.0, "F_ext": 300.0, "valve.c_r": 0.0},
             "u=0, F_ext=10400, p_A,B(0)=10 MPa": {"u": 0.0, "F_ext": 10400.0,
                                                   "cylinder.p_A_start": 10e6,
                                                   "cylinder.p_B_start": 10e6}}
    for name, p in cases.items():
        rc = simulate(p, t_out)
        stuck = bool(np.all(rc["v"] == 0.0) and np.all(rc["y"] == rc["y"][0])
                     and np.all(rc["F_f"] == rc["F_app"]) and not rc["events"])
        print(f"    {name}: initial {rc['initial_mode']}, events {rc['events']}, exactly stuck "
              f"(v == 0, y == y_start, F_f == F_app at all samples): {stuck}; F_app "
              f"{rc['F_app'][0]:.3f} -> {rc['F_app'][-1]:.3f} N, p_A {rc['p_A'][0]:.0f} -> "
              f"{rc['p_A'][-1]:.0f} Pa")
        assert stuck


if __name__ == "__main__":
    _main()
