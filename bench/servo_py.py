"""The ServoCylinder equations written in plain Python for scipy's solve_ivp: the peer a Python
user would write, and an independent solution for the benchmark's reference check.

Written from docs/model.md and src/components/*.rs (shares no code with the FMU): spool
(second order, inelastic stroke limits), four metering edges with laps and radial clearance
and the flow-number law C_q = C_d tanh(2 lambda / lambda_crit), chambers with the entrained-air
bulk modulus, piston with Tustin friction, true stick-slip and inelastic end stops, load
spring; supply = ideal source or fixed pump (volumetric leakage) into a supply volume with a
relief valve of first-order opening; control = open loop or the PI spool controller clipped
to +-x_max with conditional-integration anti-windup.

Modes are handled the way a scipy user does it: terminal events (direction +1, "the mode is
left when its event function becomes positive"), apply the switching rule at the event,
restart solve_ivp. Force-threshold exits are moved forward (explicit Euler over a growing
nudge from 1e-13 s, a few ulps of t) until the threshold is strictly exceeded, so the new
mode does not fire back at once. Inputs are piecewise constant: `simulate` takes the
breakpoints (t_k, inputs) and restarts at each (as at FMI communication points).
"""
from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import BDF, LSODA, RK45, DOP853, Radau, solve_ivp

P0 = 1e5  # reference pressure of the entrained air [Pa]


def _counting(cls):
    """The solver class with a counter of accepted steps (solve_ivp does not report them)."""
    class Counting(cls):
        steps = 0

        def step(self):
            msg = super().step()
            if self.status != "failed":
                type(self).steps += 1
            return msg
    Counting.__name__ = cls.__name__
    return Counting


METHODS = {"Radau": Radau, "BDF": BDF, "LSODA": LSODA, "RK45": RK45, "DOP853": DOP853}

DEFAULTS = {
    "u": 0.5, "F_ext": 1000.0, "p_S": 21e6, "p_T": 1e5, "y_ref": 0.1,
    "valve.w_A": 0.012, "valve.w_B": 0.008, "valve.overlap_PA": 0.0, "valve.overlap_AT": 0.0,
    "valve.overlap_PB": 0.0, "valve.overlap_BT": 0.0, "valve.c_r": 3e-6, "valve.Cd": 0.61,
    "valve.lambda_crit": 100.0, "valve.x_max": 1e-3, "valve.omega": 500.0, "valve.zeta": 0.7,
    "cylinder.A_A": 3.117e-3, "cylinder.A_B": 2.099e-3, "cylinder.stroke": 0.3,
    "cylinder.V_A0": 2e-4, "cylinder.V_B0": 2e-4, "cylinder.y_start": 0.1,
    "cylinder.p_A_start": 1e5, "cylinder.p_B_start": 1e5, "cylinder.C_leak": 2e-13,
    "load.m": 100.0, "load.k": 0.0, "friction.F_s": 400.0, "friction.F_c": 250.0,
    "friction.v_s": 0.02, "friction.b": 2000.0, "fluid.beta": 1e9, "fluid.rho": 870.0,
    "fluid.nu": 4.6e-5, "fluid.air_fraction": 1e-5,
    "supply.V": 1e-3, "supply.p_start": 1e5, "pump.D": 50e-6, "pump.n": 25.0,
    "pump.C_leak": 1e-12, "pump.p_cut_off": 21e6, "relief.p_crack": 22e6,
    "relief.k": 1.25e-9, "relief.tau": 1e-3, "control.kp_spool": 0.02, "control.ki_spool": 0.0,
    "supply.model": 1, "control.mode": 1,
}

SLIDE_P, SLIDE_M, STUCK, AT_R, AT_E = "sliding+", "sliding-", "stuck", "at 0", "at stroke"


class Servo:
    def __init__(self, params: dict):
        p = dict(DEFAULTS)
        p.update(params)
        self.p = p
        g = p.__getitem__
        self.pump = int(g("supply.model")) == 2
        if int(g("supply.model")) not in (1, 2) or int(g("control.mode")) not in (1, 3):
            raise ValueError("this Python model covers supply.model 1, 2 and control.mode 1, 3")
        self.pi = int(g("control.mode")) == 3
        # state layout: the moving states of this configuration only
        names = ["x_v", "v_v", "p_A", "p_B", "y", "v"]
        if self.pump:
            names += ["p_sup", "x_rel"]
        if self.pi:
            names += ["e_int"]
        self.names = names
        self.n = len(names)
        self.x_max = g("valve.x_max")
        self.stroke = g("cylinder.stroke")
        self.F_s, self.F_c = g("friction.F_s"), g("friction.F_c")
        self.stiction = self.F_s > 0.0 or self.F_c > 0.0
        # absolute-tolerance scales (as the FMU's: spool stroke and speed, 1 Pa for pressures,
        # stroke, the full-opening piston speed, the pressure level for the relief opening)
        P = max(g("relief.p_crack"), g("pump.p_cut_off")) if self.pump else g("p_S")
        P = max(P, 1e5)
        v_scale = max(g("valve.Cd") * g("valve.w_A") * self.x_max * math.sqrt(2 * P / g("fluid.rho"))
                      / g("cylinder.A_A"), 1e-6)
        sc = {"x_v": self.x_max, "v_v": self.x_max * g("valve.omega"), "p_A": 1.0, "p_B": 1.0,
              "y": self.stroke, "v": v_scale, "p_sup": 1.0, "x_rel": P, "e_int": self.stroke}
        self.scale = np.array([sc[n] for n in names])
        self.dF = 1e-9 * P * g("cylinder.A_A")   # event hysteresis on forces [N]

    # ------------------------------------------------------------------ algebra
    def make(self, inp: dict, sm: int, pm: str):
        """rhs(t, x), F_app(x), x_ref(x) for inputs `inp` and modes (spool sm, piston pm)."""
        p = self.p
        x_max, omega, zeta = self.x_max, p["valve.omega"], p["valve.zeta"]
        w_a, w_b, c_r = p["valve.w_A"], p["valve.w_B"], p["valve.c_r"]
        o_pa, o_at, o_pb, o_bt = (p["valve.overlap_PA"], p["valve.overlap_AT"],
                                  p["valve.overlap_PB"], p["valve.overlap_BT"])
        cd, lcrit, rho, nu = p["valve.Cd"], p["valve.lambda_crit"], p["fluid.rho"], p["fluid.nu"]
        beta, eps = p["fluid.beta"], p["fluid.air_fraction"]
        A_A, A_B, stroke = p["cylinder.A_A"], p["cylinder.A_B"], self.stroke
        V_A0, V_B0, C_leak = p["cylinder.V_A0"], p["cylinder.V_B0"], p["cylinder.C_leak"]
        m, k_load = p["load.m"], p["load.k"]
        F_s, F_c, v_s, b = self.F_s, self.F_c, p["friction.v_s"], p["friction.b"]
        pump, pi = self.pump, self.pi
        V_sup, Q_pump, C_pump = p["supply.V"], p["pump.D"] * p["pump.n"], p["pump.C_leak"]
        p_crack, k_rel, tau_rel = p["relief.p_crack"], p["relief.k"], p["relief.tau"]
        kp, ki = p["control.kp_spool"], p["control.ki_spool"]
        u_in, F_ext, p_S_in, p_T, y_ref = inp["u"], inp["F_ext"], inp["p_S"], inp["p_T"], inp["y_ref"]
        sqrt, tanh, exp = math.sqrt, math.tanh, math.exp
        two_over_rho = 2.0 / rho
        if pm == SLIDE_P or pm == SLIDE_M:
            d = 0.0 if not self.stiction else (1.0 if pm == SLIDE_P else -1.0)
            sliding = True
        else:
            d, sliding = 0.0, False
        spool_free = sm == 0

        def edge(w, s, dp):
            # gap height with radial clearance (eq. 2.2a), slot hydraulic diameter, eq. 27-28
            s = s if s > 0.0 else 0.0
            h = sqrt(s * s + c_r * c_r)
            area = w * h
            if area <= 0.0:
                return 0.0
            vel = sqrt(two_over_rho * abs(dp))
            lam = (2.0 * w * h / (w + h)) * vel / nu
            q = cd * tanh(2.0 * lam / lcrit) * area * vel
            return q if dp >= 0.0 else -q

        def beta_e(pp):
            pp = pp if pp > 1e-6 else 1e-6
            liquid = (1.0 - eps) * exp(-(pp - P0) / beta)
            air = eps * P0 / pp
            return (liquid + air) / (liquid / beta + air / pp)

        def x_ref_rate(y, e_int):
            if not pi:
                return u_in * x_max, 0.0
            e = y_ref - y
            raw = kp * e + ki * e_int
            xr = -x_max if raw < -x_max else (x_max if raw > x_max else raw)
            winding = (raw > x_max and e * math.copysign(1.0, raw) > 0.0) or \
                      (raw < -x_max and e * math.copysign(1.0, raw) > 0.0)
            return xr, (e if (ki != 0.0 and not winding) else 0.0)

        def rhs(t, x):
            x = x.tolist()
            x_v, v_v, p_a, p_b, y, v = x[0], x[1], x[2], x[3], x[4], x[5]
            p_s = x[6] if pump else p_S_in
            e_int = x[-1] if pi else 0.0
            xr, e_rate = x_ref_rate(y, e_int)
            q_pa = edge(w_a, x_v - o_pa, p_s - p_a)
            q_at = edge(w_a, -x_v - o_at, p_a - p_T)
            q_pb = edge(w_b, -x_v - o_pb, p_s - p_b)
            q_bt = edge(w_b, x_v - o_bt, p_b - p_T)
            if spool_free:
                dxv, dvv = v_v, omega * omega * (xr - x_v) - 2.0 * zeta * omega * v_v
            else:
                dxv = dvv = 0.0
            V_A = V_A0 + A_A * y
            V_B = V_B0 + A_B * (stroke - y)
            q_l = C_leak * (p_a - p_b)
            dpa = beta_e(p_a) * (q_pa - q_at - A_A * v - q_l) / V_A
            dpb = beta_e(p_b) * (q_pb - q_bt + A_B * v + q_l) / V_B
            if sliding:
                F = p_a * A_A - p_b * A_B - F_ext - k_load * y
                r = v / v_s
                F_f = d * (F_c + (F_s - F_c) * exp(-r * r)) + b * v
                dy, dv = v, (F - F_f) / m
            else:
                dy = dv = 0.0
            out = [dxv, dvv, dpa, dpb, dy, dv]
            if pump:
                x_rel = x[7]
                q_pump = Q_pump - C_pump * (p_s - p_T)
                q_rel = 0.0 if p_s <= p_T else k_rel * (x_rel if x_rel > 0.0 else 0.0)
                over = p_s - p_crack
                out.append(beta_e(p_s) * (q_pump - q_rel - (q_pa + q_pb)) / V_sup)
                out.append(((over if over > 0.0 else 0.0) - x_rel) / tau_rel)
            if pi:
                out.append(e_rate)
            return out

        def F_app(x):
            return x[2] * A_A - x[3] * A_B - F_ext - k_load * x[4]

        def x_ref(x):
            return x_ref_rate(x[4], x[-1] if pi else 0.0)[0]

        return rhs, F_app, x_ref

    def events(self, sm, pm, F_app, x_ref):
        """(name, g) of the current modes; the mode is left when g crosses zero upwards."""
        x_max, stroke, F_s = self.x_max, self.stroke, self.F_s
        # thresholds that can sit exactly at 0 for a while (a force balance held at rest, a
        # clipped demand at the limit) get a tiny hysteresis: scipy counts g = 0 -> 0 as a
        # crossing and would fire at once, forever
        dF, dX = self.dF, 1e-12 * x_max
        ev = []
        if sm == 0:
            ev += [("spool+", lambda t, x: x[0] - x_max), ("spool-", lambda t, x: -x_max - x[0])]
        elif sm == 1:
            ev += [("spool leaves +", lambda t, x: x_max - x_ref(x) - dX)]
        else:
            ev += [("spool leaves -", lambda t, x: x_ref(x) + x_max - dX)]
        if pm in (SLIDE_P, SLIDE_M):
            ev += [("hit 0", lambda t, x: -x[4]), ("hit stroke", lambda t, x: x[4] - stroke)]
            if self.stiction:
                ev += [("v = 0", (lambda t, x: -x[5]) if pm == SLIDE_P else (lambda t, x: x[5]))]
        elif pm == STUCK:
            ev += [("breakaway", lambda t, x: abs(F_app(x)) - F_s - dF)]
        elif pm == AT_R:
            ev += [("leave 0", lambda t, x: F_app(x) - F_s - dF)]
        else:
            ev += [("leave stroke", lambda t, x: -F_app(x) - F_s - dF)]
        fs = []
        for _, g in ev:
            g.terminal, g.direction = True, 1.0
            fs.append(g)
        return [n for n, _ in ev], fs

    def settle(self, sm, pm, x, F_app, x_ref):
        """The switching rules (model.md tables) at x, until the modes are consistent."""
        x_max, stroke, F_s = self.x_max, self.stroke, self.F_s
        for _ in range(3):
            xr = x_ref(x)
            if sm == 0 and x[0] > x_max:
                sm, x[0], x[1] = 1, x_max, 0.0
            elif sm == 0 and x[0] < -x_max:
                sm, x[0], x[1] = -1, -x_max, 0.0
            elif sm == 1 and xr < x_max:
                sm = 0
            elif sm == -1 and xr > -x_max:
                sm = 0
            else:
                break
        for _ in range(4):
            F = F_app(x)
            y, v = x[4], x[5]
            if pm in (SLIDE_P, SLIDE_M) and y < 0.0:
                pm, x[4], x[5] = AT_R, 0.0, 0.0
            elif pm in (SLIDE_P, SLIDE_M) and y > stroke:
                pm, x[4], x[5] = AT_E, stroke, 0.0
            elif pm == SLIDE_P and self.stiction and v < 0.0:
                x[5] = 0.0
                pm = SLIDE_M if F < -F_s else STUCK
            elif pm == SLIDE_M and self.stiction and v > 0.0:
                x[5] = 0.0
                pm = SLIDE_P if F > F_s else STUCK
            elif pm == STUCK and F > F_s:
                pm = SLIDE_P
            elif pm == STUCK and F < -F_s:
                pm = SLIDE_M
            elif pm == AT_R and F > F_s:
                pm = SLIDE_P
            elif pm == AT_E and F < -F_s:
                pm = SLIDE_M
            else:
                break
        return sm, pm

    def initial(self):
        p = self.p
        x = [0.0, 0.0, p["cylinder.p_A_start"], p["cylinder.p_B_start"], p["cylinder.y_start"], 0.0]
        if self.pump:
            x += [p["supply.p_start"], 0.0]
        if self.pi:
            x += [0.0]
        y = x[4]
        if y <= 0.0:
            pm = AT_R
        elif y >= self.stroke:
            pm = AT_E
        else:
            pm = STUCK if self.stiction else SLIDE_P
        return np.array(x), 0, pm


def simulate(params: dict, breakpoints: list, t_end: float, t_out: np.ndarray,
             method: str = "Radau", rtol: float = 1e-6, max_seg_events: int = 10000) -> dict:
    """Integrates from 0 to t_end with solve_ivp(method). `breakpoints`: [(t_k, {input: value})]
    sorted, t_0 = 0 (inputs held from t_k to t_k+1). Returns y at t_out and statistics."""
    S = Servo(params)
    cls = _counting(METHODS[method])
    inputs = {k: S.p[k] for k in ("u", "F_ext", "p_S", "p_T", "y_ref")}
    x, sm, pm = S.initial()
    atol = rtol * S.scale
    t_out = np.asarray(t_out, float)
    Y = np.full(t_out.size, np.nan)
    nfev = njev = nlu = events = restarts = 0
    t = 0.0
    k_out = 0
    bps = list(breakpoints) + [(t_end, None)]
    thresholds = ("breakaway", "leave 0", "leave stroke", "spool leaves +", "spool leaves -")
    t0_wall = time.perf_counter()
    for (tb, change), (tn, _) in zip(bps[:-1], bps[1:]):
        inputs.update(change or {})
        rhs, F_app, x_ref = S.make(inputs, sm, pm)
        xl = x.tolist()
        sm, pm = S.settle(sm, pm, xl, F_app, x_ref)
        x = np.array(xl)
        while k_out < t_out.size and t_out[k_out] <= t:
            Y[k_out] = x[4]
            k_out += 1
        n_ev = 0
        while t < tn - 1e-14 * max(1.0, tn):
            rhs, F_app, x_ref = S.make(inputs, sm, pm)
            names, evs = S.events(sm, pm, F_app, x_ref)
            j = int(np.searchsorted(t_out, tn, side="right"))
            te = t_out[k_out:j]
            while te.size and te[0] <= t:          # passed by a nudge: the state there
                Y[k_out] = x[4]
                k_out += 1
                te = te[1:]
            teval = te if (te.size and te[-1] == tn) else np.append(te, tn)
            sol = solve_ivp(rhs, (t, tn), x, method=cls, rtol=rtol, atol=atol,
                            t_eval=teval, events=evs)
            restarts += 1
            nfev += sol.nfev
            njev += sol.njev
            nlu += sol.nlu
            if sol.status < 0:
                raise RuntimeError(f"{method} failed at t = {t}: {sol.message}")
            held = pm not in (SLIDE_P, SLIDE_M)
            n_pts = min(len(sol.t), te.size)
            if n_pts:
                Y[k_out:k_out + n_pts] = x[4] if held else sol.y[4][:n_pts]
                k_out += n_pts
            if sol.status == 0:
                x = sol.y[:, -1].copy()
                if held:
                    x[5] = 0.0
                t = tn
                break
            # terminal event
            fired = [n for n, te_ in zip(names, sol.t_events) if len(te_)]
            f = fired[0]
            t_ev = float(sol.t_events[names.index(f)][-1])
            xe = sol.y_events[names.index(f)][-1].tolist()
            events += 1
            n_ev += 1
            if n_ev > max_seg_events:
                raise RuntimeError(f"more than {max_seg_events} events in one segment at t = {t_ev}")
            if held:                     # held components stay exact
                xe[4], xe[5] = x[4], 0.0
            if sm != 0:
                xe[0], xe[1] = x[0], 0.0
            if f in thresholds:
                # nudge forward until the threshold is strictly exceeded (explicit Euler over a
                # growing step from 1e-13 s; the held states do not move in these modes)
                g = evs[names.index(f)]
                base, t_base, dt = list(xe), t_ev, 1e-13 * max(1.0, t_ev)
                d = rhs(t_base, np.array(base))
                for _ in range(24):               # up to ~1.7 us
                    if g(t_ev, xe) > 0.0:
                        break
                    xe = [b_ + dt * d_ for b_, d_ in zip(base, d)]
                    t_ev = t_base + dt
                    dt *= 2.0
            # the rule of the event that fired, then the general rules
            F = F_app(xe)
            if f == "spool+":
                sm, xe[0], xe[1] = 1, S.x_max, 0.0
            elif f == "spool-":
                sm, xe[0], xe[1] = -1, -S.x_max, 0.0
            elif f in ("spool leaves +", "spool leaves -"):
                sm = 0
            elif f == "hit 0":
                pm, xe[4], xe[5] = AT_R, 0.0, 0.0
            elif f == "hit stroke":
                pm, xe[4], xe[5] = AT_E, S.stroke, 0.0
            elif f == "v = 0":
                xe[5] = 0.0
                if pm == SLIDE_P:
                    pm = SLIDE_M if F < -S.F_s else STUCK
                else:
                    pm = SLIDE_P if F > S.F_s else STUCK
            elif f == "breakaway":
                pm = SLIDE_P if F > 0.0 else SLIDE_M
            elif f == "leave 0":
                pm = SLIDE_P
            elif f == "leave stroke":
                pm = SLIDE_M
            rhs, F_app, x_ref = S.make(inputs, sm, pm)
            sm, pm = S.settle(sm, pm, xe, F_app, x_ref)
            x = np.array(xe)
            t = t_ev
    wall = time.perf_counter() - t0_wall
    while k_out < t_out.size:
        Y[k_out] = x[4]
        k_out += 1
    return {"y": Y, "wall_s": wall, "steps": cls.steps, "nfev": nfev, "njev": njev, "nlu": nlu,
            "events": events, "restarts": restarts, "x_end": x}
