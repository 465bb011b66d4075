//! The servo-cylinder system: assembles the components into states, derivatives, events and
//! outputs (equations in docs/model.md). Knows no FMI beyond the variable table.

pub mod params;
pub mod valve;
pub mod variables;

use crate::components::chamber::Fluid;
use crate::components::controller::saturate_with_anti_windup;
use crate::components::piston::PistonMode;
use crate::components::spool_dynamics::SpoolMode;
use crate::components::spool_valve::SpoolValve;
use crate::components::valves::{Ports, ValveModel};
use crate::fmi2::state_blob::{Reader, Writer};
use crate::fmi2::{EnumVariable, EventSink, Model, StateVariable, StepFailure, Variable, Variant};
use crate::solver::{HybridSystem, Rosenbrock, Stats};
use params::{Control, Params, Supply};
use valve::{gather, scatter, with_member, Valve};
use variables::{indicator, state, vr};

// State indices, from the state table of modelDescription/variables.txt (units there).
/// Spool position [m] and velocity [m/s].
pub const X_V: usize = state::SPOOL_X;
pub const V_V: usize = state::SPOOL_V;
/// Chamber states s = ln ϑ(p) (the mixture's log specific volume, see chamber.rs).
pub const S_A: usize = state::CHAMBER_A_S;
pub const S_B: usize = state::CHAMBER_B_S;
/// Piston position [m] and velocity [m/s].
pub const Y: usize = state::PISTON_Y;
pub const V: usize = state::PISTON_V;
/// Supply-volume state s = ln ϑ(p), relief-valve opening [Pa], pump stroke fraction [1].
pub const S_SUP: usize = state::SUPPLY_S;
pub const X_REL: usize = state::RELIEF_X;
pub const STROKE: usize = state::PUMP_STROKE;
/// Controller integrator ∫e [m·s], filtered demand y_d [m] and its rate v_d [m/s].
pub const E_INT: usize = state::CONTROL_E_INT;
pub const Y_D: usize = state::CONTROL_Y_D;
pub const V_D: usize = state::CONTROL_V_D;
pub const N_STATES: usize = variables::N_STATES;
/// Event indicators of model exchange (their meaning: modelDescription/variables.txt).
pub const N_INDICATORS: usize = variables::N_EVENT_INDICATORS;
/// How far past the master's event point [s, per second of model time] model exchange looks
/// for a switching surface it has reached: far above CVODE's root tolerance (~1e-14 s),
/// far below any time scale of the model.
const EVENT_LOOKAHEAD_S: f64 = 1e-9;

/// Input values at one instant.
#[derive(Clone, Copy, Debug, Default)]
pub struct Inputs {
    /// Valve command [1].
    pub u: f64,
    /// External force, positive pushing the rod in [N].
    pub f_ext: f64,
    /// Supply and tank pressure [Pa].
    pub p_s: f64,
    pub p_t: f64,
    /// Position demand [m].
    pub y_ref: f64,
    /// Imposed rod position [m] and velocity [m/s] (motion_input causality).
    pub y_in: f64,
    pub v_in: f64,
}

/// The inputs over a communication step: the values the master set at t0, moving at the
/// rates it gave with fmi2SetRealInputDerivatives (held where it gave none). Unless its own
/// rate was given, the imposed position moves with the imposed velocity:
/// y_in + v_in τ + ½ v̇_in τ².
#[derive(Clone, Copy, Debug, Default)]
pub struct InputTrack {
    pub t0: f64,
    pub value: Inputs,
    pub rate: Inputs,
    /// y_in integrates the imposed velocity (no rate of its own was given).
    pub y_follows_v: bool,
}

impl InputTrack {
    /// `d` holds the rates by value reference, NaN where the master gave none.
    fn from_values(t0: f64, r: &[f64], d: &[f64]) -> Self {
        let pick = |a: &[f64]| {
            let g = |vr: usize| if a[vr].is_nan() { 0.0 } else { a[vr] };
            Inputs {
                u: g(vr::U),
                f_ext: g(vr::F_EXT),
                p_s: g(vr::P_S),
                p_t: g(vr::P_T),
                y_ref: g(vr::Y_REF),
                y_in: g(vr::Y_IN),
                v_in: g(vr::V_IN),
            }
        };
        InputTrack {
            t0,
            value: pick(r),
            rate: pick(d),
            y_follows_v: d[vr::Y_IN].is_nan(),
        }
    }

    /// The inputs at time t (linear in t: exact for the first-order interpolation of FMI).
    pub fn at(&self, t: f64) -> Inputs {
        let (v, r, dt) = (&self.value, &self.rate, t - self.t0);
        let y_in = if self.y_follows_v {
            v.y_in + (v.v_in + 0.5 * r.v_in * dt) * dt
        } else {
            v.y_in + r.y_in * dt
        };
        Inputs {
            u: v.u + r.u * dt,
            f_ext: v.f_ext + r.f_ext * dt,
            p_s: v.p_s + r.p_s * dt,
            p_t: v.p_t + r.p_t * dt,
            y_ref: v.y_ref + r.y_ref * dt,
            y_in,
            v_in: v.v_in + r.v_in * dt,
        }
    }

    fn moving(&self) -> bool {
        let r = &self.rate;
        let v_moves = self.y_follows_v && self.value.v_in != 0.0;
        v_moves
            || [r.u, r.f_ext, r.p_s, r.p_t, r.y_ref, r.y_in, r.v_in]
                .iter()
                .any(|&v| v != 0.0)
    }
}

/// Everything the right-hand side needs besides the state: parameters, inputs, modes.
#[derive(Clone, Debug)]
pub struct Dynamics {
    pub p: Params,
    pub inputs: InputTrack,
    pub spool_mode: SpoolMode,
    pub piston_mode: PistonMode,
    /// The valve member in use with its own modes (valve.model).
    pub valve: Valve,
}

/// A mode switch, described only when someone listens (no allocation on the hot path).
#[derive(Clone, Copy, Debug)]
pub struct ModeSwitch {
    spool: (SpoolMode, SpoolMode),
    /// A valve member other than the ideal servovalve switched (a stop or a drive phase).
    valve: bool,
    piston: (PistonMode, PistonMode),
    /// Piston position [m] and applied force [N] at the switch.
    y: f64,
    f_app: f64,
}

impl std::fmt::Display for ModeSwitch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ((s0, s1), (p0, p1)) = (self.spool, self.piston);
        if self.valve {
            write!(f, "valve stop or drive phase")?;
            if s0 != s1 || p0 != p1 {
                write!(f, ", ")?;
            }
        }
        if s0 != s1 {
            write!(f, "spool {s0:?} -> {s1:?}")?;
            if p0 != p1 {
                write!(f, ", ")?;
            }
        }
        if p0 != p1 {
            write!(
                f,
                "piston {p0:?} -> {p1:?} (y = {:.6} m, F_app = {:.1} N)",
                self.y, self.f_app
            )?;
        }
        Ok(())
    }
}

/// Algebraic quantities at a state, shared by the derivatives, events and outputs.
struct Point {
    /// The inputs at this instant.
    i: Inputs,
    /// Chamber pressures [Pa].
    p_a: f64,
    p_b: f64,
    /// Piston position [m] and velocity [m/s]: the states, or the imposed motion.
    y: f64,
    v: f64,
    /// Pressure at port P [Pa].
    p_sup: f64,
    /// The valve's four port pressures [Pa].
    ports: Ports,
    /// Valve command applied [1] and the integrator rate of the controller [m].
    u: f64,
    e_rate: f64,
    /// Closed loop: the controller output before its limit, in units of the limit [1], and
    /// the position error it integrates [m] (0 in open loop).
    u_raw: f64,
    e: f64,
    /// Demand acceleration of the reference filter [m/s²].
    a_d: f64,
    q_a: f64,
    q_b: f64,
    /// Flow drawn from port P [m³/s].
    q_p: f64,
    /// Net hydraulic minus external force on the piston, + extending [N].
    f_app: f64,
}

impl Dynamics {
    fn point(&self, t: f64, x: &[f64; N_STATES]) -> Point {
        let p = &self.p;
        let i = self.inputs.at(t);
        let (y, v) = if p.motion_input {
            // An imposed motion beyond a stop is held there: the stop takes the velocity.
            let stroke = p.piston.stroke;
            let at_stop = (i.y_in <= 0.0 && i.v_in < 0.0) || (i.y_in >= stroke && i.v_in > 0.0);
            (
                i.y_in.clamp(0.0, stroke),
                if at_stop { 0.0 } else { i.v_in },
            )
        } else {
            (x[Y], x[V])
        };
        let p_sup = if p.supply == Supply::IdealSource {
            i.p_s
        } else {
            p.fluid.pressure(x[S_SUP])
        };
        let (u, e_rate, a_d, u_raw, e) = match p.control {
            Control::OpenLoop => (i.u, 0.0, 0.0, 0.0, 0.0),
            Control::PidFeedforward => {
                let (y_d, v_d) = (x[Y_D], x[V_D]);
                let a_d = p.filter.acceleration(i.y_ref, y_d, v_d);
                // The load the feedforward expects: the external force and the spring (k_s y_d).
                let f_l = i.f_ext + p.k_load * y_d;
                let v_f = p.ff_gain * p.feedforward.command(v_d, a_d, p_sup, i.p_t, f_l);
                let e = y_d - y;
                let raw = p.pid.raw(v_f, e, x[E_INT], v_d - v);
                let (u, rate) = saturate_with_anti_windup(raw, 1.0, e, p.pid.ki != 0.0);
                (u, rate, a_d, raw, e)
            }
            Control::PiSpool => {
                let e = i.y_ref - y;
                let x_max = p.spool.x_max;
                let raw = p.kp_spool * e + p.ki_spool * x[E_INT];
                let (x_ref, rate) = saturate_with_anti_windup(raw, x_max, e, p.ki_spool != 0.0);
                (x_ref / x_max, rate, 0.0, raw / x_max, e)
            }
        };
        let (p_a, p_b) = (p.fluid.pressure(x[S_A]), p.fluid.pressure(x[S_B]));
        let ports = Ports {
            p_s: p_sup,
            p_t: i.p_t,
            p_a,
            p_b,
        };
        let f = with_member!(&self.valve, m, slots => m.flows(&gather(x, slots), &ports),
            ideal => p.valve.flows(x[X_V], p_sup, i.p_t, p_a, p_b));
        Point {
            i,
            p_a,
            p_b,
            y,
            v,
            p_sup,
            ports,
            u,
            e_rate,
            u_raw,
            e,
            a_d,
            q_a: f.q_a,
            q_b: f.q_b,
            q_p: f.q_p,
            f_app: p_a * p.a_a - p_b * p.a_b - i.f_ext - p.k_load * y,
        }
    }

    /// Friction force [N] at a point: the piston's mode decides (stuck, stop, sliding); an
    /// imposed motion slides in the direction of its velocity.
    fn friction(&self, pt: &Point) -> f64 {
        if self.p.motion_input {
            let fr = &self.p.piston.friction;
            if pt.v == 0.0 {
                // Imposed rest: static friction takes the hydraulic force up to F_s.
                let f_hyd = pt.p_a * self.p.a_a - pt.p_b * self.p.a_b;
                return f_hyd.clamp(-fr.f_s, fr.f_s);
            }
            return fr.sliding(pt.v, pt.v.signum());
        }
        self.p.piston.motion(self.piston_mode, pt.v, pt.f_app).2
    }

    /// (pump flow, relief flow) [m³/s] at supply pressure p_sup.
    fn supply_flows(&self, x: &[f64; N_STATES], pt: &Point) -> (f64, f64) {
        let p = &self.p;
        let p_t = pt.i.p_t;
        let dp = pt.p_sup - p_t;
        match p.supply {
            Supply::IdealSource => (pt.q_p, 0.0),
            Supply::FixedPump => (p.pump.flow(1.0, dp), p.relief.flow(x[X_REL], pt.p_sup, p_t)),
            Supply::CompensatedPump => (
                p.pump.flow(x[STROKE].clamp(0.0, 1.0), dp),
                p.relief.flow(x[X_REL], pt.p_sup, p_t),
            ),
        }
    }

    /// Which states move in this configuration; the others are constants of the run.
    pub fn active(&self) -> [bool; N_STATES] {
        let pump = self.p.supply != Supply::IdealSource;
        let ctrl = self.p.control;
        let own_motion = !self.p.motion_input;
        let pid = ctrl == Control::PidFeedforward;
        // The valve's slots (the main spool's included) are set below.
        let mut active = [false; N_STATES];
        for (k, on) in [
            (S_A, true),
            (S_B, true),
            (Y, own_motion),
            (V, own_motion),
            (S_SUP, pump),
            (X_REL, pump),
            (STROKE, self.p.supply == Supply::CompensatedPump),
            (E_INT, ctrl != Control::OpenLoop),
            (Y_D, pid),
            (V_D, pid),
        ] {
            active[k] = on;
        }
        for &k in self.valve.slots() {
            active[k] = true;
        }
        active
    }

    /// The main stage of the valve in use (its edges meter the cylinder's flows) and its
    /// spool's stroke [m].
    fn main_stage(&self) -> (SpoolValve, f64) {
        match &self.valve {
            Valve::IdealServo => (self.p.valve, self.p.spool.x_max),
            Valve::Proportional(v) => (v.stage, v.spool.x_max),
            Valve::Solenoid(v) => (v.stage, v.x_max),
            Valve::Ehsv(v) => (v.stage, v.spool.x_max),
            Valve::PilotOperated(v) => (v.main.stage, v.main.x_max),
        }
    }

    /// The pressure level of this configuration [Pa], for scales.
    fn pressure_scale(&self) -> f64 {
        let p = &self.p;
        match p.supply {
            Supply::IdealSource => self.inputs.value.p_s,
            _ => p.relief.p_crack.max(p.compensator.p_cut_off),
        }
        .max(1e5)
    }
}

impl HybridSystem<N_STATES> for Dynamics {
    fn rhs(&self, t: f64, x: &[f64; N_STATES], dx: &mut [f64; N_STATES]) {
        let p = &self.p;
        let pt = self.point(t, x);
        // Spool, second order with stroke limits; or the valve member's own dynamics.
        with_member!(&self.valve, m, slots => {
            let xm = gather(x, slots);
            let mut dm = xm.map(|_| 0.0);
            m.rhs(pt.u, &pt.ports, &xm, &mut dm);
            scatter(dx, slots, &dm);
        }, ideal => {
            (dx[X_V], dx[V_V]) = match self.spool_mode {
                SpoolMode::Free => (
                    x[V_V],
                    p.spool
                        .acceleration(p.spool.reference(pt.u), x[X_V], x[V_V]),
                ),
                _ => (0.0, 0.0),
            };
        });
        // Chambers, eq. 2.1b,c; leakage A → B.
        let v_a = p.v_a0 + p.a_a * pt.y;
        let v_b = p.v_b0 + p.a_b * (p.piston.stroke - pt.y);
        let q_leak = p.c_leak * (pt.p_a - pt.p_b);
        dx[S_A] = Fluid::log_volume_rate(v_a, pt.q_a - p.a_a * pt.v - q_leak);
        dx[S_B] = Fluid::log_volume_rate(v_b, pt.q_b + p.a_b * pt.v + q_leak);
        // Piston, eq. 2.1d with friction and stops; or the motion the master imposes.
        (dx[Y], dx[V]) = if p.motion_input {
            (0.0, 0.0)
        } else {
            let (dy, dv, _) = p.piston.motion(self.piston_mode, x[V], pt.f_app);
            (dy, dv)
        };
        // Supply: pump and relief valve into the supply volume (seed 000 §2.6).
        let (q_pump, q_relief) = self.supply_flows(x, &pt);
        (dx[S_SUP], dx[X_REL], dx[STROKE]) = match p.supply {
            Supply::IdealSource => (0.0, 0.0, 0.0),
            _ => (
                Fluid::log_volume_rate(p.v_supply, q_pump - q_relief - pt.q_p),
                p.relief.opening_rate(x[X_REL], pt.p_sup),
                if p.supply == Supply::CompensatedPump {
                    p.compensator.stroke_rate(x[STROKE], pt.p_sup)
                } else {
                    0.0
                },
            ),
        };
        // Controller: integrator and demand filter.
        dx[E_INT] = pt.e_rate;
        (dx[Y_D], dx[V_D]) = match p.control {
            Control::PidFeedforward => (x[V_D], pt.a_d),
            _ => (0.0, 0.0),
        };
    }

    fn time_dependent(&self) -> bool {
        self.inputs.moving()
    }

    fn events(&self, t: f64, x: &[f64; N_STATES], g: &mut dyn FnMut(f64)) {
        let pt = self.point(t, x);
        with_member!(&self.valve, m, slots => m.events(t, pt.u, &pt.ports, &gather(x, slots), g),
        ideal => {
            let x_ref = self.p.spool.reference(pt.u);
            self.p
                .spool
                .events(self.spool_mode, x[X_V], x_ref, &mut |v| {
                    g(v / self.p.spool.x_max)
                });
        });
        if self.p.motion_input {
            return;
        }
        let f_app = pt.f_app;
        let piston = &self.p.piston;
        // Normalised so that the Illinois iteration sees comparable magnitudes.
        let f_scale = self.pressure_scale() * self.p.a_a;
        let v_scale = self.velocity_scale();
        match self.piston_mode {
            PistonMode::SlidingPos | PistonMode::SlidingNeg => {
                let mut k = 0;
                piston.events(self.piston_mode, x[Y], x[V], f_app, &mut |v| {
                    g(if k < 2 {
                        v / piston.stroke
                    } else {
                        v / v_scale
                    });
                    k += 1;
                })
            }
            _ => piston.events(self.piston_mode, x[Y], x[V], f_app, &mut |v| g(v / f_scale)),
        }
    }

    type Switch = ModeSwitch;

    fn settle(&mut self, t: f64, x: &mut [f64; N_STATES]) -> Option<ModeSwitch> {
        let (spool0, piston0) = (self.spool_mode, self.piston_mode);
        let pt = self.point(t, x);
        let valve_switched = with_member!(&mut self.valve, m, slots => {
            let mut xm = gather(x, slots);
            let switched = m.settle(t, pt.u, &pt.ports, &mut xm);
            scatter(x, slots, &xm);
            switched
        }, ideal => {
            let x_ref = self.p.spool.reference(pt.u);
            let (mut xv, mut vv) = (x[X_V], x[V_V]);
            self.spool_mode = self
                .p
                .spool
                .settle(self.spool_mode, &mut xv, &mut vv, x_ref);
            (x[X_V], x[V_V]) = (xv, vv);
            false
        });
        let f_app = self.point(t, x).f_app;
        let (mut y, mut v) = (x[Y], x[V]);
        if !self.p.motion_input {
            self.piston_mode = self
                .p
                .piston
                .settle(self.piston_mode, &mut y, &mut v, f_app);
            (x[Y], x[V]) = (y, v);
        }
        let switch = ModeSwitch {
            spool: (spool0, self.spool_mode),
            valve: valve_switched,
            piston: (piston0, self.piston_mode),
            y,
            f_app,
        };
        (valve_switched || spool0 != self.spool_mode || piston0 != self.piston_mode)
            .then_some(switch)
    }

    fn admissible(&self, x: &[f64; N_STATES]) -> bool {
        // Every finite log volume is a positive pressure: nothing to exclude but what the
        // valve member excludes (a flapper at a nozzle, a non-positive pilot pressure).
        x.iter().all(|v| v.is_finite())
            && with_member!(&self.valve, m, slots => m.admissible(&gather(x, slots)), ideal => true)
    }

    fn scale(&self) -> [f64; N_STATES] {
        let s = &self.p.spool;
        let (ps, stroke, vs) = (
            self.pressure_scale(),
            self.p.piston.stroke,
            self.velocity_scale(),
        );
        // Log-volume states: a change of s by ps/β is a change of p by ps in the liquid; near
        // the cavitation floor the same change of s is a small relative change of p.
        let pf = ps / self.p.fluid.beta;
        let mut scale = [1.0; N_STATES];
        for (k, v) in [
            (S_A, pf),
            (S_B, pf),
            (Y, stroke),
            (V, vs),
            (S_SUP, pf),
            (X_REL, ps),
            (STROKE, 1.0),
            (E_INT, stroke),
            (Y_D, stroke),
            (V_D, vs),
        ] {
            scale[k] = v;
        }
        // Every member's own states at their scales, also of the members not in use (their
        // nominals then need no valve.model); the main spool's from the member in use.
        let p = &self.p;
        scatter(&mut scale, &valve::SOLENOID_STATES, &p.solenoid.scale());
        scatter(&mut scale, &valve::EHSV_STATES, &p.ehsv.scale());
        scatter(&mut scale, &valve::PILOT_STATES, &p.pilot.scale());
        let main = with_member!(&self.valve, m, slots => {
            let sm = m.scale();
            let k = slots.iter().position(|&i| i == X_V).expect("every member has a main spool");
            [sm[k], sm[k + 1]]
        }, ideal => [s.x_max, s.x_max * s.omega]);
        (scale[X_V], scale[V_V]) = (main[0], main[1]);
        scale
    }

    fn active(&self) -> [bool; N_STATES] {
        Dynamics::active(self)
    }
}

impl Dynamics {
    /// The event indicators of model exchange at (t, x), in the order of the indicator table:
    /// the mode switches of [`HybridSystem::events`] (each in the slot of its meaning, so a
    /// slot keeps its meaning within a mode) and the kinks of the right-hand side. A slot
    /// that cannot cross in this mode or configuration holds −1.
    pub fn indicators(&self, t: f64, x: &[f64; N_STATES], z: &mut [f64; N_INDICATORS]) {
        use indicator::*;
        z.fill(-1.0);
        let (p, pt) = (&self.p, self.point(t, x));
        let (stage, x_max) = self.main_stage();
        with_member!(&self.valve, m, slots => {
            // The member's event functions in their order (fixed within its modes).
            let mut k = 0;
            m.events(t, pt.u, &pt.ports, &gather(x, slots), &mut |g| {
                z[VALVE_G1 + k] = g;
                k += 1;
            });
        }, ideal => {
            let x_ref = p.spool.reference(pt.u);
            let spool_slots: &[usize] = match self.spool_mode {
                SpoolMode::Free => &[SPOOL_UPPER, SPOOL_LOWER],
                SpoolMode::AtMax => &[SPOOL_UPPER],
                SpoolMode::AtMin => &[SPOOL_LOWER],
            };
            let mut k = 0;
            p.spool.events(self.spool_mode, x[X_V], x_ref, &mut |g| {
                z[spool_slots[k]] = g / x_max;
                k += 1;
            });
        });
        if !p.motion_input {
            let piston = &p.piston;
            let f_scale = self.pressure_scale() * p.a_a;
            let v_scale = self.velocity_scale();
            // Positions are scaled by the stroke, velocities by v_scale, forces by f_scale,
            // as the integrator's own event functions.
            let slots: &[(usize, f64)] = match self.piston_mode {
                PistonMode::SlidingPos | PistonMode::SlidingNeg => &[
                    (PISTON_RETRACTED, piston.stroke),
                    (PISTON_EXTENDED, piston.stroke),
                    (PISTON_STICK, v_scale),
                ],
                PistonMode::Stuck => &[(PISTON_STICK, f_scale)],
                PistonMode::AtRetracted => &[(PISTON_RETRACTED, f_scale)],
                PistonMode::AtExtended => &[(PISTON_EXTENDED, f_scale)],
            };
            let mut k = 0;
            piston.events(self.piston_mode, x[Y], x[V], pt.f_app, &mut |g| {
                let (slot, scale) = slots[k];
                z[slot] = g / scale;
                k += 1;
            });
        }
        // The EHSV's spool B meters the B side; every other main stage is one spool.
        let x_b = match self.valve {
            Valve::Ehsv(_) => x[state::EHSV_X_B],
            _ => x[X_V],
        };
        z[VALVE_EDGE_PA] = (x[X_V] - stage.overlap_pa) / x_max;
        z[VALVE_EDGE_AT] = (-x[X_V] - stage.overlap_at) / x_max;
        z[VALVE_EDGE_PB] = (-x_b - stage.overlap_pb) / x_max;
        z[VALVE_EDGE_BT] = (x_b - stage.overlap_bt) / x_max;
        let integrating = match p.control {
            Control::OpenLoop => false,
            Control::PidFeedforward => p.pid.ki != 0.0,
            Control::PiSpool => p.ki_spool != 0.0,
        };
        if p.control != Control::OpenLoop {
            z[CONTROL_SATURATION] = pt.u_raw.abs() - 1.0;
        }
        if integrating {
            z[CONTROL_ERROR] = pt.e / p.piston.stroke;
        }
        if p.control == Control::PidFeedforward {
            z[CONTROL_V_D] = x[V_D] / self.velocity_scale();
        }
        if p.supply != Supply::IdealSource {
            let ps = self.pressure_scale();
            z[RELIEF_CRACK] = (pt.p_sup - p.relief.p_crack) / ps;
            z[RELIEF_DROP] = (x[X_REL] - (pt.p_sup - pt.i.p_t)) / ps;
            if p.supply == Supply::CompensatedPump {
                z[PUMP_CUT_IN] = (pt.p_sup - p.compensator.p_cut_in) / ps;
                z[PUMP_CUT_OFF] = (pt.p_sup - p.compensator.p_cut_off) / ps;
            }
        }
    }

    /// Piston speed at full opening and full supply drop [m/s]: the natural velocity scale.
    fn velocity_scale(&self) -> f64 {
        let (stage, x_max) = self.main_stage();
        let o = stage.orifice;
        let q_max = o.cd * stage.w_a * x_max * (2.0 * self.pressure_scale() / o.rho).sqrt();
        (q_max / self.p.a_a).max(1e-6)
    }
}

/// The FMU's model: servovalve, cylinder and load.
pub struct ServoCylinder {
    pub sys: Dynamics,
    pub x: [f64; N_STATES],
    pub t: f64,
    pub solver: Rosenbrock<N_STATES>,
    /// Model exchange: the state scales of this run's parameters, fixed at initialization so
    /// that an input change (p_S) never changes them.
    nominals: [f64; N_STATES],
}

impl ServoCylinder {
    pub fn stats(&self) -> Stats {
        self.solver.stats
    }

    /// Derivatives at the current state (for tests of the equations).
    pub fn derivatives(&self) -> [f64; N_STATES] {
        self.derivatives_at(self.t, &self.x)
    }

    /// The outputs at (t, x), by value reference.
    fn outputs_at(&self, t: f64, x: &[f64; N_STATES], r: &mut [f64]) {
        let sys = &self.sys;
        let pt = sys.point(t, x);
        let f_f = sys.friction(&pt);
        let (q_pump, q_relief) = sys.supply_flows(x, &pt);
        r[vr::Y] = pt.y;
        r[vr::V] = pt.v;
        r[vr::P_A] = pt.p_a;
        r[vr::P_B] = pt.p_b;
        r[vr::Q_A] = pt.q_a;
        r[vr::Q_B] = pt.q_b;
        r[vr::X_V] = x[X_V];
        r[vr::F_F] = f_f;
        r[vr::F_ROD] = pt.p_a * sys.p.a_a - pt.p_b * sys.p.a_b - f_f;
        r[vr::U_VALVE] = pt.u;
        r[vr::Y_D] = match sys.p.control {
            Control::OpenLoop => pt.y,
            Control::PidFeedforward => x[Y_D],
            Control::PiSpool => pt.i.y_ref,
        };
        r[vr::P_SUPPLY] = pt.p_sup;
        r[vr::Q_PUMP] = q_pump;
        r[vr::Q_RELIEF] = q_relief;
        r[vr::P_HYD] = (pt.p_sup - pt.i.p_t) * q_pump;
        r[vr::Q_P] = pt.q_p;
        (r[vr::I_COIL_A], r[vr::I_COIL_B], r[vr::X_PILOT]) = match &sys.valve {
            Valve::IdealServo | Valve::Proportional(_) => (0.0, 0.0, 0.0),
            Valve::Solenoid(_) => (x[state::SOLENOID_I_1], x[state::SOLENOID_I_2], 0.0),
            Valve::Ehsv(v) => (v.current(pt.u), 0.0, v.flapper(x[state::EHSV_THETA])),
            Valve::PilotOperated(v) => {
                let (i_a, i_b) = v.currents(&gather(x, &valve::PILOT_STATES));
                (i_a, i_b, x[state::PILOT_X_P])
            }
        };
        let dx = self.derivatives_at(t, x);
        for (k, s) in variables::STATES.iter().enumerate() {
            (r[s.vr as usize], r[s.der_vr as usize]) = (x[k], dx[k]);
        }
    }

    /// dx/dt at (t, x) in the current modes, exactly 0 for the states this configuration
    /// holds constant.
    fn derivatives_at(&self, t: f64, x: &[f64; N_STATES]) -> [f64; N_STATES] {
        let mut dx = [0.0; N_STATES];
        self.sys.rhs(t, x, &mut dx);
        for (d, active) in dx.iter_mut().zip(self.sys.active()) {
            if !active {
                *d = 0.0;
            }
        }
        dx
    }
}

impl Model for ServoCylinder {
    const MODEL_IDENTIFIER: &'static str = variables::MODEL_IDENTIFIER;
    const INSTANTIATION_TOKEN: &'static str = variables::INSTANTIATION_TOKEN;
    const VARIABLES: &'static [Variable] = variables::VARIABLES;
    const ENUM_VARIABLES: &'static [EnumVariable] = variables::ENUM_VARIABLES;
    const DEFAULT_TOLERANCE: f64 = variables::DEFAULT_TOLERANCE;
    const STATES: &'static [StateVariable] = variables::STATES;
    const EVENT_INDICATORS: &'static [(&'static str, &'static str)] = variables::EVENT_INDICATORS;
    const VARIANTS: &'static [Variant] = variables::VARIANTS;

    fn initialize(
        reals: &[f64],
        enums: &[i32],
        start_time: f64,
        tolerance: f64,
    ) -> Result<Self, String> {
        let p = Params::from_values(reals, enums)?;
        let mut x = [0.0; N_STATES];
        x[S_A] = p.fluid.log_volume(p.p_a_start);
        x[S_B] = p.fluid.log_volume(p.p_b_start);
        x[Y] = p.y_start;
        // The supply state moves only with a pump; with the ideal source p_S is the input.
        x[S_SUP] = p.fluid.log_volume(p.p_supply_start);
        (x[STROKE], x[Y_D]) = (1.0, p.y_start);
        let imposed = |sys: &Dynamics, x: &[f64; N_STATES]| {
            let pt = sys.point(start_time, x);
            (pt.y, pt.v)
        };
        let mut sys = Dynamics {
            p,
            valve: Valve::from_params(&p),
            inputs: InputTrack::from_values(start_time, reals, &vec![f64::NAN; reals.len()]),
            spool_mode: SpoolMode::Free,
            piston_mode: if p.motion_input {
                PistonMode::SlidingPos
            } else {
                p.piston.initial_mode(p.y_start, 0.0)
            },
        };
        if p.motion_input {
            (x[Y], x[V]) = imposed(&sys, &x);
        }
        if let Valve::PilotOperated(v) = &mut sys.valve {
            v.start_at(start_time)?;
        }
        // The valve member at rest with zero command at the initial port pressures.
        let ports = sys.point(start_time, &x).ports;
        with_member!(&sys.valve, m, slots => scatter(&mut x, slots, &m.rest(&ports)), ideal => ());
        sys.settle(start_time, &mut x);
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "the initial state is not finite (state {i}): check the start values"
            ));
        }
        Ok(ServoCylinder {
            nominals: sys.scale(),
            sys,
            x,
            t: start_time,
            solver: Rosenbrock::new(tolerance),
        })
    }

    fn outputs(&self, r: &mut [f64]) {
        self.outputs_at(self.t, &self.x, r);
    }

    /// d/dt of every output: along the state derivative and the input rates (from the
    /// model, exact for y and v; a directional difference of the output map for the rest).
    fn output_derivatives(&self, r: &mut [f64]) {
        let dx = self.derivatives();
        let (t, x) = (self.t, &self.x);
        let scale = self.sys.scale();
        // A step of the state of about 1e-7 of its scales along dx.
        let tau = (0..N_STATES)
            .filter(|&i| dx[i] != 0.0)
            .map(|i| 1e-7 * (scale[i] + x[i].abs()) / dx[i].abs())
            .fold(1e-6, f64::min);
        let mut xp = *x;
        for i in 0..N_STATES {
            xp[i] += tau * dx[i];
        }
        let mut here = vec![0.0; r.len()];
        self.outputs_at(t, x, &mut here);
        self.outputs_at(t + tau, &xp, r);
        for (d, h0) in r.iter_mut().zip(&here) {
            *d = (*d - h0) / tau;
        }
        if self.sys.p.motion_input {
            let track = &self.sys.inputs;
            let i = track.at(t);
            let dy = if track.y_follows_v {
                i.v_in
            } else {
                track.rate.y_in
            };
            (r[vr::Y], r[vr::V]) = (dy, track.rate.v_in);
        } else {
            (r[vr::Y], r[vr::V]) = (dx[Y], dx[V]);
        }
        r[vr::X_V] = dx[X_V];
        // ds = −dp/β_e: the pressure rates from the log-volume rates.
        let fluid = &self.sys.p.fluid;
        for (out, s) in [(vr::P_A, S_A), (vr::P_B, S_B)] {
            r[out] = -fluid.effective_bulk_modulus(fluid.pressure(x[s])) * dx[s];
        }
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn set_inputs(&mut self, reals: &[f64], input_rates: &[f64]) {
        self.sys.inputs = InputTrack::from_values(self.t, reals, input_rates);
        if self.sys.p.motion_input {
            let pt = self.sys.point(self.t, &self.x);
            (self.x[Y], self.x[V]) = (pt.y, pt.v);
        }
    }

    fn do_step(
        &mut self,
        reals: &[f64],
        input_rates: &[f64],
        t_end: f64,
        mut event: EventSink,
    ) -> Result<(), StepFailure> {
        self.set_inputs(reals, input_rates);
        let result = self
            .solver
            .integrate(&mut self.sys, &mut self.t, &mut self.x, t_end, &mut event)
            .map_err(|f| StepFailure(f.message));
        if self.sys.p.motion_input {
            // Keep the piston states equal to the imposed motion (for outputs and FMU state).
            let pt = self.sys.point(self.t, &self.x);
            (self.x[Y], self.x[V]) = (pt.y, pt.v);
        }
        result
    }

    fn set_time(&mut self, t: f64) {
        self.t = t;
    }

    fn continuous_states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }

    fn set_continuous_states(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
        if self.sys.p.motion_input {
            // The piston follows the imposed motion whatever the master integrated.
            let pt = self.sys.point(self.t, &self.x);
            (self.x[Y], self.x[V]) = (pt.y, pt.v);
        }
    }

    fn state_derivatives(&self, dx: &mut [f64]) {
        dx.copy_from_slice(&self.derivatives_at(self.t, &self.x));
    }

    fn event_indicators(&self, z: &mut [f64]) {
        let mut all = [0.0; N_INDICATORS];
        self.sys.indicators(self.t, &self.x, &mut all);
        z.copy_from_slice(&all);
    }

    fn state_nominals(&self, nominals: &mut [f64]) {
        nominals.copy_from_slice(&self.nominals);
    }

    fn update_discrete_states(&mut self, event: EventSink) -> bool {
        let before = self.x;
        let mut switch = self.sys.settle(self.t, &mut self.x);
        if switch.is_none() {
            // The master locates a crossing to within its own tolerance and may stop on either
            // side of it (CVODE stopped with y = stroke to the last digit): look a moment ahead
            // along the trajectory, so that a surface reached is switched now and not left to
            // be crossed unseen from an indicator that starts at zero. The states move by
            // dt·dx, about 1e-9 of their change per second.
            let dt = EVENT_LOOKAHEAD_S * (1.0 + self.t.abs());
            let dx = self.derivatives_at(self.t, &self.x);
            let mut ahead = self.x;
            for (a, d) in ahead.iter_mut().zip(&dx) {
                *a += dt * d;
            }
            let mut sys = self.sys.clone();
            if let Some(s) = sys.settle(self.t + dt, &mut ahead) {
                (self.sys, self.x, switch) = (sys, ahead, Some(s));
            }
        }
        if let (Some(s), Some(e)) = (switch, event) {
            e(self.t, &s.to_string());
        }
        self.x
            .iter()
            .zip(&before)
            .any(|(a, b)| a.to_bits() != b.to_bits())
    }

    fn save(&self, w: &mut Writer) {
        w.f64(self.t);
        w.f64s(&self.x);
        w.u8(self.sys.spool_mode as u8);
        w.u8(self.sys.piston_mode as u8);
        self.sys.valve.save(w);
        w.f64(self.solver.h);
        // A Jacobian that overflowed is never used again (the next step recomputes it at the
        // same point): store it as absent so that the blob stays finite and restorable.
        let jac_ok = self.solver.jac.iter().flatten().all(|v| v.is_finite());
        w.u32(if jac_ok { self.solver.jac_age } else { 0 });
        let zero = [[0.0; N_STATES]; N_STATES];
        let jac = if jac_ok { &self.solver.jac } else { &zero };
        jac.iter().for_each(|row| w.f64s(row));
    }

    fn restore(&mut self, r: &mut Reader) -> Result<(), String> {
        let t = r.finite("model time")?;
        let xs = r.f64s(N_STATES)?;
        let spool = SpoolMode::from_u8(r.u8()?).ok_or("state blob holds an unknown spool mode")?;
        let piston =
            PistonMode::from_u8(r.u8()?).ok_or("state blob holds an unknown piston mode")?;
        let mut valve = self.sys.valve;
        valve.restore(r)?;
        let h = r.finite("step size")?;
        let jac_age = r.u32()?;
        let mut jac = [[0.0; N_STATES]; N_STATES];
        for row in jac.iter_mut() {
            let v = r.f64s(N_STATES)?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err("state blob holds a non-finite Jacobian".into());
            }
            row.copy_from_slice(&v);
        }
        let x: [f64; N_STATES] = xs
            .try_into()
            .map_err(|_| "state blob: state vector length")?;
        let bad = |what: &str| Err(format!("state blob: {what}"));
        // Any finite state in any mode: in model exchange the master sets the states, past a
        // stop until the event that stops them, and perturbed in a held mode for its own
        // Jacobian; an FMU state taken then must restore.
        if x.iter().any(|v| !v.is_finite()) {
            return bad("a non-finite state");
        }
        if h.is_nan() || h <= 0.0 {
            return bad("a non-positive step size");
        }
        self.t = t;
        self.x = x;
        self.sys.spool_mode = spool;
        self.sys.piston_mode = piston;
        self.sys.valve = valve;
        self.solver.h = h;
        self.solver.jac = jac;
        self.solver.jac_age = jac_age;
        Ok(())
    }
}
