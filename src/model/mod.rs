//! The servo-cylinder system: assembles the components into states, derivatives, events and
//! outputs (equations in docs/model.md). Knows no FMI beyond the variable table.

pub mod params;
pub mod valve;
pub mod variables;

use std::cell::Cell;

use crate::ad::{Dual, Real};
use crate::components::chamber::Fluid;
use crate::components::controller::saturate_with_anti_windup;
use crate::components::piston::PistonMode;
use crate::components::spool_dynamics::SpoolMode;
use crate::components::spool_valve::SpoolValve;
use crate::components::valves::{Ports, ValveDynamics, ValveModel};
use crate::fmi2::instance::DO_STEP_WORK_BOUND;
use crate::fmi2::state_blob::{Reader, Writer};
use crate::fmi2::{
    EnumVariable, EventSink, Guid, Model, StateVariable, StepFailure, Variable, Variant,
};
use crate::solver::{HybridSystem, Rosenbrock, Stats};
use fmu_derive::Variables;
use params::{Control, Params, Supply};
use std::sync::LazyLock;
use valve::{gather, scatter, with_member, Valve};
use variables::{indicator, state};

// State indices, from the state table of variables.rs (units there).
/// Spool position \[m\] and velocity [m/s].
pub const X_V: usize = state::SPOOL_X;
pub const V_V: usize = state::SPOOL_V;
/// Chamber states s = ln ϑ(p) (the mixture's log specific volume, see chamber.rs).
pub const S_A: usize = state::CHAMBER_A_S;
pub const S_B: usize = state::CHAMBER_B_S;
/// Piston position \[m\] and velocity [m/s].
pub const Y: usize = state::PISTON_Y;
pub const V: usize = state::PISTON_V;
/// Supply-volume state s = ln ϑ(p), relief-valve opening \[Pa\], pump stroke fraction \[1\].
pub const S_SUP: usize = state::SUPPLY_S;
pub const X_REL: usize = state::RELIEF_X;
pub const STROKE: usize = state::PUMP_STROKE;
/// Controller integrator ∫e [m·s], filtered demand y_d \[m\] and its rate v_d [m/s].
pub const E_INT: usize = state::CONTROL_E_INT;
pub const Y_D: usize = state::CONTROL_Y_D;
pub const V_D: usize = state::CONTROL_V_D;
pub const N_STATES: usize = variables::N_STATES;
/// Event indicators of model exchange (their meaning: variables.rs).
pub const N_INDICATORS: usize = variables::N_EVENT_INDICATORS;
/// Derivative lanes of the dual numbers the integrator's Jacobian is formed with: one
/// evaluation covers the at most 12 moving states of the ideal servovalve's configurations;
/// the valve members with more states take two.
pub const JACOBIAN_LANES: usize = 12;
/// How far past the master's event point [s, per second of model time] model exchange looks
/// for a switching surface it has reached: far above CVODE's root tolerance (~1e-14 s),
/// far below any time scale of the model.
const EVENT_LOOKAHEAD_S: f64 = 1e-9;

/// Input values at one instant (on f64, or on dual numbers moving with input seeds).
#[derive(Clone, Copy, Debug, Default, PartialEq, Variables)]
pub struct Inputs<T = f64> {
    /// Valve command \[1\].
    #[variable(vr = 0, name = "u", causality = input, unit = "1", start = 0.5, min = -1.0, max = 1.0,
        description = "valve command; +1 fully opens P->A and B->T (extending), -1 fully opens P->B and A->T")]
    pub u: T,
    /// External force, positive pushing the rod in \[N\].
    #[variable(vr = 1, name = "F_ext", causality = input, unit = "N", start = 1000.0,
        description = "external force on the rod; positive pushes the rod in (opposes extension), F_L of seed 000 eq. 2.1d")]
    pub f_ext: T,
    /// Supply and tank pressure \[Pa\].
    #[variable(vr = 2, name = "p_S", causality = input, unit = "Pa", start = 21e6, min = 0.0, exclusive_min, max = 1e9,
        description = "supply pressure at port P (absolute)")]
    pub p_s: T,
    #[variable(vr = 3, name = "p_T", causality = input, unit = "Pa", start = 1e5, min = 0.0, exclusive_min, max = 1e9,
        description = "tank pressure at port T (absolute)")]
    pub p_t: T,
    /// Position demand \[m\].
    #[variable(vr = 42, name = "y_ref", causality = input, unit = "m", start = 0.1,
        description = "position demand of the controller (control.mode pid_feedforward or pi_spool); ignored in open_loop")]
    pub y_ref: T,
    /// Imposed rod position \[m\] and velocity [m/s] (motion_input causality).
    #[variable(vr = 72, name = "y_in", causality = input, unit = "m", start = 0.1,
        description = "motion_input: rod position imposed by the external model (clamped to 0 ... cylinder.stroke)")]
    pub y_in: T,
    #[variable(vr = 73, name = "v_in", causality = input, unit = "m/s", start = 0.0,
        description = "motion_input: rod velocity imposed by the external model; also the rate of y_in within a step unless its own derivative is given")]
    pub v_in: T,
}

/// The outputs at one instant, written by value reference (on f64, or on dual numbers for
/// directional derivatives).
#[derive(Clone, Copy, Debug, Variables)]
pub struct Outputs<T = f64> {
    #[variable(vr = 4, name = "y", causality = output, unit = "m",
        description = "piston position; 0 = fully retracted, cylinder.stroke = fully extended")]
    pub y: T,
    #[variable(vr = 5, name = "v", causality = output, unit = "m/s",
        description = "piston velocity, positive extending")]
    pub v: T,
    #[variable(vr = 6, name = "p_A", causality = output, unit = "Pa",
        description = "pressure in chamber A (cap end), absolute")]
    pub p_a: T,
    #[variable(vr = 7, name = "p_B", causality = output, unit = "Pa",
        description = "pressure in chamber B (rod end), absolute")]
    pub p_b: T,
    #[variable(vr = 8, name = "q_A", causality = output, unit = "m3/s",
        description = "valve flow into chamber A")]
    pub q_a: T,
    #[variable(vr = 9, name = "q_B", causality = output, unit = "m3/s",
        description = "valve flow into chamber B")]
    pub q_b: T,
    #[variable(vr = 10, name = "x_v", causality = output, unit = "m",
        description = "spool position; positive opens P->A and B->T")]
    pub x_v: T,
    #[variable(vr = 11, name = "F_f", causality = output, unit = "N",
        description = "friction force on the piston, opposing motion (while stuck: the static friction that holds the load)")]
    pub f_f: T,
    #[variable(vr = 43, name = "u_valve", causality = output, unit = "1",
        description = "valve command actually applied: u in open_loop, the controller output otherwise")]
    pub u_valve: T,
    #[variable(vr = 44, name = "y_d", causality = output, unit = "m",
        description = "filtered position demand of the pid_feedforward controller (y_ref itself in pi_spool; y in open_loop)")]
    pub y_d: T,
    #[variable(vr = 45, name = "p_supply", causality = output, unit = "Pa",
        description = "pressure at port P: the input p_S for ideal_source, the supply-volume pressure for the pumps")]
    pub p_supply: T,
    #[variable(vr = 46, name = "q_pump", causality = output, unit = "m3/s",
        description = "flow delivered by the supply: pump flow, or the flow drawn from the ideal source")]
    pub q_pump: T,
    #[variable(vr = 47, name = "q_relief", causality = output, unit = "m3/s",
        description = "flow through the relief valve to tank")]
    pub q_relief: T,
    #[variable(vr = 48, name = "P_hyd", causality = output, unit = "W",
        description = "hydraulic power drawn from the supply: (p_supply - p_T) q_pump")]
    pub p_hyd: T,
    #[variable(vr = 70, name = "q_P", causality = output, unit = "m3/s",
        description = "valve flow drawn from port P (through P->A and P->B)")]
    pub q_p: T,
    #[variable(vr = 74, name = "F_rod", causality = output, unit = "N",
        description = "force the cylinder exerts on the load, positive pushing the rod out: p_A A_A - p_B A_B - F_f")]
    pub f_rod: T,
    #[variable(vr = 137, name = "i_coil_a", causality = output, unit = "A",
        description = "coil current: coil 1 (solenoid), the torque-motor current (ehsv), solenoid a (pilot_operated); 0 for ideal_servo and proportional (no coil modelled)")]
    pub i_coil_a: T,
    #[variable(vr = 138, name = "i_coil_b", causality = output, unit = "A",
        description = "coil current: coil 2 (solenoid), solenoid b (pilot_operated); 0 otherwise")]
    pub i_coil_b: T,
    #[variable(vr = 139, name = "x_pilot", causality = output, unit = "m",
        description = "pilot stage: flapper displacement at the nozzles (ehsv), pilot spool position (pilot_operated); 0 otherwise")]
    pub x_pilot: T,
}

impl Inputs {
    /// The values in value-reference order (u, F_ext, p_S, p_T, y_ref, y_in, v_in).
    fn to_array(self) -> [f64; 7] {
        [
            self.u, self.f_ext, self.p_s, self.p_t, self.y_ref, self.y_in, self.v_in,
        ]
    }

    fn from_array([u, f_ext, p_s, p_t, y_ref, y_in, v_in]: [f64; 7]) -> Self {
        Inputs {
            u,
            f_ext,
            p_s,
            p_t,
            y_ref,
            y_in,
            v_in,
        }
    }

    /// `f(value, d)` of each input with its counterpart in `d`.
    fn zip<T>(&self, d: &Inputs, f: impl Fn(f64, f64) -> T) -> Inputs<T> {
        Inputs {
            u: f(self.u, d.u),
            f_ext: f(self.f_ext, d.f_ext),
            p_s: f(self.p_s, d.p_s),
            p_t: f(self.p_t, d.p_t),
            y_ref: f(self.y_ref, d.y_ref),
            y_in: f(self.y_in, d.y_in),
            v_in: f(self.v_in, d.v_in),
        }
    }

    /// The inputs as constants of a dual-number evaluation.
    fn constant<T: Real>(&self) -> Inputs<T> {
        self.zip(self, |v, _| T::cst(v))
    }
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
        let (value, rate) = (Inputs::gather(r), Inputs::gather(d));
        let given = |i: Inputs| i.zip(&i, |v, _| if v.is_nan() { 0.0 } else { v });
        InputTrack {
            t0,
            value: given(value),
            rate: given(rate),
            y_follows_v: rate.y_in.is_nan(),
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
    /// The last step end's evaluation, for the outputs at the state an integration ends on
    /// and the first derivative of the next one; cleared whenever the modes may change, and
    /// used only at the same time, state and inputs (a pure cache, not FMU state).
    end: Option<EndPoint>,
    /// The states that move in this configuration (see [`Self::active`]).
    moving: [bool; N_STATES],
    /// The last root of each chamber's p(s) (A, B, supply) with the bits of its s: the end of
    /// a step and the start of the next, or a derivative and the Jacobian, evaluate at the
    /// same state (a pure cache: the root is a function of s).
    roots: [Cell<(u64, (f64, f64))>; 3],
    /// The state scales with the bits of the pressure level they were worked out for.
    scales: Cell<(u64, [f64; N_STATES])>,
    /// The knee of the fluid's p(s) and its width (see [`Fluid::knee`]), the chambers' kinks.
    knee: Option<(f64, f64)>,
}

/// The algebraic quantities and derivatives at (t, x), as [`HybridSystem::rhs_and_max_event`]
/// found them.
#[derive(Clone, Copy, Debug)]
struct EndPoint {
    t: f64,
    x: [f64; N_STATES],
    pt: Point,
    dx: [f64; N_STATES],
}

/// A mode switch, described only when someone listens (no allocation on the hot path).
#[derive(Clone, Copy, Debug)]
pub struct ModeSwitch {
    spool: (SpoolMode, SpoolMode),
    /// A valve member other than the ideal servovalve switched (a stop or a drive phase).
    valve: bool,
    piston: (PistonMode, PistonMode),
    /// Piston position \[m\] and applied force \[N\] at the switch.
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
#[derive(Clone, Copy, Debug)]
struct Point<T = f64> {
    /// The inputs at this instant.
    i: Inputs<T>,
    /// Chamber pressures \[Pa\].
    p_a: T,
    p_b: T,
    /// Piston position \[m\] and velocity [m/s]: the states, or the imposed motion.
    y: T,
    v: T,
    /// Pressure at port P \[Pa\].
    p_sup: T,
    /// The valve's four port pressures \[Pa\].
    ports: Ports<T>,
    /// Valve command applied \[1\] and the integrator rate of the controller \[m\].
    u: T,
    e_rate: T,
    /// Closed loop: the controller output before its limit, in units of the limit \[1\], and
    /// the position error it integrates \[m\] (0 in open loop).
    u_raw: T,
    e: T,
    /// Demand acceleration of the reference filter [m/s²].
    a_d: T,
    q_a: T,
    q_b: T,
    /// Flow drawn from port P [m³/s].
    q_p: T,
    /// Net hydraulic minus external force on the piston, + extending \[N\].
    f_app: T,
}

impl Dynamics {
    /// The last step end's evaluation if it was at (t, x) with the inputs the track gives at
    /// t now (the master may have set new ones since).
    fn end_at(&self, t: f64, x: &[f64; N_STATES]) -> Option<&EndPoint> {
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(u, v)| u.to_bits() == v.to_bits());
        self.end.as_ref().filter(|e| {
            e.t.to_bits() == t.to_bits()
                && same(&e.pt.i.to_array(), &self.inputs.at(t).to_array())
                && same(&e.x, x)
        })
    }

    /// Chamber k's pressure (0: A, 1: B, 2: supply) at log volume s, solving for it only
    /// when s differs from the last one seen.
    fn chamber_pressure<T: Real>(&self, k: usize, s: T) -> T {
        let (fluid, key) = (&self.p.fluid, s.re().to_bits());
        let (last, root) = self.roots[k].get();
        let root = if last == key {
            root
        } else {
            let r = fluid.root(s.re());
            self.roots[k].set((key, r));
            r
        };
        fluid.pressure_at_root(s, root)
    }

    fn point(&self, t: f64, x: &[f64; N_STATES]) -> Point {
        self.point_t(self.inputs.at(t), x)
    }

    /// The algebraic quantities at inputs `i` and state `x`, on any [`Real`].
    fn point_t<T: Real>(&self, i: Inputs<T>, x: &[T; N_STATES]) -> Point<T> {
        let p = &self.p;
        let (y, v) = if p.motion_input() {
            // An imposed motion beyond a stop is held there: the stop takes the velocity.
            let stroke = p.piston.stroke;
            let at_stop = (i.y_in <= 0.0 && i.v_in < 0.0) || (i.y_in >= stroke && i.v_in > 0.0);
            (
                i.y_in.clamp(0.0, stroke),
                if at_stop { T::cst(0.0) } else { i.v_in },
            )
        } else {
            (x[Y], x[V])
        };
        let p_sup = if p.supply == Supply::IdealSource {
            i.p_s
        } else {
            self.chamber_pressure(2, x[S_SUP])
        };
        let zero = T::cst(0.0);
        let (u, e_rate, a_d, u_raw, e) = match p.control {
            Control::OpenLoop => (i.u, zero, zero, zero, zero),
            Control::PidFeedforward => {
                let (y_d, v_d) = (x[Y_D], x[V_D]);
                let a_d = p.filter.acceleration(i.y_ref, y_d, v_d);
                // The load the feedforward expects: the external force and the spring (k_s y_d).
                let f_l = i.f_ext + y_d * p.k_load;
                let v_f = p.feedforward.command(v_d, a_d, p_sup, i.p_t, f_l) * p.ff_gain;
                let e = y_d - y;
                let raw = p.pid.raw(v_f, e, x[E_INT], v_d - v);
                let (u, rate) = saturate_with_anti_windup(raw, 1.0, e, p.pid.ki != 0.0);
                (u, rate, a_d, raw, e)
            }
            Control::PiSpool => {
                let e = i.y_ref - y;
                let x_max = p.spool.x_max;
                let raw = e * p.kp_spool + x[E_INT] * p.ki_spool;
                let (x_ref, rate) = saturate_with_anti_windup(raw, x_max, e, p.ki_spool != 0.0);
                (x_ref / x_max, rate, zero, raw / x_max, e)
            }
        };
        let (p_a, p_b) = (
            self.chamber_pressure(0, x[S_A]),
            self.chamber_pressure(1, x[S_B]),
        );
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
            f_app: p_a * p.a_a - p_b * p.a_b - i.f_ext - y * p.k_load,
        }
    }

    /// Friction force \[N\] at a point: the piston's mode decides (stuck, stop, sliding); an
    /// imposed motion slides in the direction of its velocity.
    fn friction<T: Real>(&self, pt: &Point<T>) -> T {
        if self.p.motion_input() {
            let fr = &self.p.piston.friction;
            if pt.v == 0.0 {
                // Imposed rest: static friction takes the hydraulic force up to F_s.
                let f_hyd = pt.p_a * self.p.a_a - pt.p_b * self.p.a_b;
                return f_hyd.clamp(-fr.f_s, fr.f_s);
            }
            return fr.sliding(pt.v, pt.v.re().signum());
        }
        self.p.piston.motion(self.piston_mode, pt.v, pt.f_app).2
    }

    /// (pump flow, relief flow) [m³/s] at supply pressure p_sup.
    fn supply_flows<T: Real>(&self, x: &[T; N_STATES], pt: &Point<T>) -> (T, T) {
        let p = &self.p;
        let p_t = pt.i.p_t;
        let dp = pt.p_sup - p_t;
        match p.supply {
            Supply::IdealSource => (pt.q_p, T::cst(0.0)),
            Supply::FixedPump => (
                p.pump.flow(T::cst(1.0), dp),
                p.relief.flow(x[X_REL], pt.p_sup, p_t),
            ),
            Supply::CompensatedPump => (
                p.pump.flow(x[STROKE].clamp(0.0, 1.0), dp),
                p.relief.flow(x[X_REL], pt.p_sup, p_t),
            ),
        }
    }

    /// True when the right-hand side depends on neither the time nor moving inputs: no input
    /// rates, no imposed motion in progress, no switching PWM drive (its edges are events of
    /// the time).
    fn autonomous(&self) -> bool {
        let pwm = matches!(&self.valve, Valve::PilotOperated(v) if !v.drive_a.averaged());
        !self.inputs.moving() && !pwm
    }

    /// Which states move in this configuration; the others are constants of the run.
    pub fn active(&self) -> [bool; N_STATES] {
        self.moving
    }

    /// [`Self::active`] worked out from the parameters and the valve member (both fixed for
    /// the life of the instance).
    fn moving_states(&self) -> [bool; N_STATES] {
        let pump = self.p.supply != Supply::IdealSource;
        let ctrl = self.p.control;
        let own_motion = !self.p.motion_input();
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
    /// spool's stroke \[m\].
    fn main_stage(&self) -> (SpoolValve, f64) {
        match &self.valve {
            Valve::IdealServo => (self.p.valve, self.p.spool.x_max),
            Valve::Proportional(v) => (v.stage, v.spool.x_max),
            Valve::Solenoid(v) => (v.stage, v.x_max),
            Valve::Ehsv(v) => (v.stage, v.spool.x_max),
            Valve::PilotOperated(v) => (v.main.stage, v.main.x_max),
        }
    }

    /// The pressure level of this configuration \[Pa\], for scales.
    fn pressure_scale(&self) -> f64 {
        let p = &self.p;
        match p.supply {
            Supply::IdealSource => self.inputs.value.p_s,
            _ => p.relief.p_crack.max(p.compensator.p_cut_off),
        }
        .max(1e5)
    }
}

impl Dynamics {
    /// dx/dt at inputs `i` and state `x` in the current modes, on any [`Real`]: on f64 the
    /// simulation, on dual numbers its Jacobian (automatic differentiation).
    pub fn rhs_t<T: Real>(&self, i: Inputs<T>, x: &[T; N_STATES], dx: &mut [T; N_STATES]) {
        self.rhs_at(&self.point_t(i, x), x, dx);
    }

    /// dx/dt at state `x` whose algebraic quantities are `pt`.
    fn rhs_at<T: Real>(&self, pt: &Point<T>, x: &[T; N_STATES], dx: &mut [T; N_STATES]) {
        let p = &self.p;
        let zero = T::cst(0.0);
        // Spool, second order with stroke limits; or the valve member's own dynamics.
        with_member!(&self.valve, m, slots => {
            let xm = gather(x, slots);
            let mut dm = xm.map(|_| zero);
            m.rhs(pt.u, &pt.ports, &xm, &mut dm);
            scatter(dx, slots, &dm);
        }, ideal => {
            (dx[X_V], dx[V_V]) = match self.spool_mode {
                SpoolMode::Free => (
                    x[V_V],
                    p.spool
                        .acceleration(p.spool.reference(pt.u), x[X_V], x[V_V]),
                ),
                _ => (zero, zero),
            };
        });
        // Chambers, eq. 2.1b,c; leakage A → B.
        let v_a = pt.y * p.a_a + p.v_a0;
        let v_b = (-pt.y + p.piston.stroke) * p.a_b + p.v_b0;
        let q_leak = (pt.p_a - pt.p_b) * p.c_leak;
        dx[S_A] = Fluid::log_volume_rate(v_a, pt.q_a - pt.v * p.a_a - q_leak);
        dx[S_B] = Fluid::log_volume_rate(v_b, pt.q_b + pt.v * p.a_b + q_leak);
        // Piston, eq. 2.1d with friction and stops; or the motion the master imposes.
        (dx[Y], dx[V]) = if p.motion_input() {
            (zero, zero)
        } else {
            let (dy, dv, _) = p.piston.motion(self.piston_mode, x[V], pt.f_app);
            (dy, dv)
        };
        // Supply: pump and relief valve into the supply volume (seed 000 §2.6).
        let (q_pump, q_relief) = self.supply_flows(x, pt);
        (dx[S_SUP], dx[X_REL], dx[STROKE]) = match p.supply {
            Supply::IdealSource => (zero, zero, zero),
            _ => (
                Fluid::log_volume_rate(T::cst(p.v_supply), q_pump - q_relief - pt.q_p),
                p.relief.opening_rate(x[X_REL], pt.p_sup),
                if p.supply == Supply::CompensatedPump {
                    p.compensator.stroke_rate(x[STROKE], pt.p_sup)
                } else {
                    zero
                },
            ),
        };
        // Controller: integrator and demand filter.
        dx[E_INT] = pt.e_rate;
        (dx[Y_D], dx[V_D]) = match p.control {
            Control::PidFeedforward => (x[V_D], pt.a_d),
            _ => (zero, zero),
        };
    }

    /// ∂f/∂x at (t, x) over the moving states, by forward-mode automatic differentiation:
    /// [`JACOBIAN_LANES`] columns per evaluation of [`Self::rhs_t`] on dual numbers. The
    /// columns of the states held constant stay 0.
    pub fn state_jacobian(
        &self,
        t: f64,
        x: &[f64; N_STATES],
        jac: &mut [[f64; N_STATES]; N_STATES],
    ) {
        type D = Dual<JACOBIAN_LANES>;
        let i = self.inputs.at(t).constant::<D>();
        // The moving states' indices, packed (no allocation on the integrator's path).
        let (mut columns, mut n) = ([0; N_STATES], 0);
        for (j, _) in self.active().iter().enumerate().filter(|(_, &a)| a) {
            columns[n] = j;
            n += 1;
        }
        for chunk in columns[..n].chunks(JACOBIAN_LANES) {
            let mut xd = x.map(D::cst);
            for (lane, &j) in chunk.iter().enumerate() {
                xd[j] = D::seed(x[j], lane);
            }
            let mut dx = [D::cst(0.0); N_STATES];
            self.rhs_t(i, &xd, &mut dx);
            for (row, d) in jac.iter_mut().zip(&dx) {
                for (lane, &j) in chunk.iter().enumerate() {
                    row[j] = d.eps[lane];
                }
            }
        }
    }

    /// The event functions of the current modes at state `x` whose algebraic quantities are
    /// `pt` (see [`HybridSystem::events`]).
    fn events_at(&self, t: f64, pt: &Point, x: &[f64; N_STATES], g: &mut dyn FnMut(f64)) {
        with_member!(&self.valve, m, slots => m.events(t, pt.u, &pt.ports, &gather(x, slots), g),
        ideal => {
            let x_ref = self.p.spool.reference(pt.u);
            self.p
                .spool
                .events(self.spool_mode, x[X_V], x_ref, &mut |v| {
                    g(v / self.p.spool.x_max)
                });
        });
        if self.p.motion_input() {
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

    /// The switching rules at (t, x) whose algebraic quantities are `pt`.
    fn settle_at(&mut self, t: f64, x: &mut [f64; N_STATES], pt: &Point) -> Option<ModeSwitch> {
        self.end = None; // the modes may change
        let (spool0, piston0) = (self.spool_mode, self.piston_mode);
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
        // The valve's rules move only the valve's own states; the piston force (pressures,
        // position, inputs) is the one before them.
        let f_app = pt.f_app;
        let (mut y, mut v) = (x[Y], x[V]);
        if !self.p.motion_input() {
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
}

impl HybridSystem<N_STATES> for Dynamics {
    fn rhs(&self, t: f64, x: &[f64; N_STATES], dx: &mut [f64; N_STATES]) {
        self.rhs_t(self.inputs.at(t), x, dx);
    }

    fn jacobian(&self, t: f64, x: &[f64; N_STATES], jac: &mut [[f64; N_STATES]; N_STATES]) -> bool {
        self.state_jacobian(t, x, jac);
        true
    }

    fn time_dependent(&self) -> bool {
        self.inputs.moving()
    }

    fn events(&self, t: f64, x: &[f64; N_STATES], g: &mut dyn FnMut(f64)) {
        self.events_at(t, &self.point(t, x), x, g);
    }

    fn rhs_and_max_event(&mut self, t: f64, x: &[f64; N_STATES], dx: &mut [f64; N_STATES]) -> f64 {
        // One evaluation of the algebraic quantities (pressures, flows) for both, kept for the
        // outputs in case the integration ends here.
        let pt = self.point(t, x);
        self.rhs_at(&pt, x, dx);
        self.end = Some(EndPoint {
            t,
            x: *x,
            pt,
            dx: *dx,
        });
        crate::solver::largest(|g| self.events_at(t, &pt, x, g))
    }

    fn kinks(&self, x: &[f64; N_STATES], g: &mut dyn FnMut(f64)) {
        // Each moving chamber's cavitation knee, in knee widths: a step across one would see
        // the pressure, the piston force and the flows turn within a microsecond.
        if let Some((s_k, width)) = self.knee {
            for k in [S_A, S_B, S_SUP] {
                if self.moving[k] {
                    g((x[k] - s_k) / width);
                }
            }
        }
    }

    type Switch = ModeSwitch;

    fn settle(&mut self, t: f64, x: &mut [f64; N_STATES]) -> Option<ModeSwitch> {
        let pt = self.point(t, x);
        self.settle_at(t, x, &pt)
    }

    fn settle_and_rhs(
        &mut self,
        t: f64,
        x: &mut [f64; N_STATES],
        dx: &mut [f64; N_STATES],
    ) -> Option<ModeSwitch> {
        // Where the last integration ended, with the same inputs: its final evaluation.
        let (pt, known_dx) = match self.end_at(t, x) {
            Some(e) => (e.pt, Some(e.dx)),
            None => (self.point(t, x), None),
        };
        let before = *x;
        let switch = self.settle_at(t, x, &pt);
        let unchanged = x
            .iter()
            .zip(&before)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        if switch.is_none() && unchanged {
            // Same modes, same state: the point of the rules is that of the derivative.
            match known_dx {
                Some(d) => *dx = d,
                None => self.rhs_at(&pt, x, dx),
            }
        } else {
            self.rhs(t, x, dx);
        }
        switch
    }

    fn admissible(&self, x: &[f64; N_STATES]) -> bool {
        // Every finite log volume is a positive pressure: nothing to exclude but what the
        // valve member excludes (a flapper at a nozzle, a non-positive pilot pressure).
        x.iter().all(|v| v.is_finite())
            && with_member!(&self.valve, m, slots => m.admissible(&gather(x, slots)), ideal => true)
    }

    fn scale(&self) -> [f64; N_STATES] {
        // A function of the pressure level alone (the parameters are fixed): worked out once
        // per level.
        let key = self.pressure_scale().to_bits();
        let (last, scale) = self.scales.get();
        if last == key {
            return scale;
        }
        let scale = self.scale_at_level();
        self.scales.set((key, scale));
        scale
    }

    fn active(&self) -> [bool; N_STATES] {
        Dynamics::active(self)
    }
}

impl Dynamics {
    /// [`HybridSystem::scale`] at the current pressure level.
    fn scale_at_level(&self) -> [f64; N_STATES] {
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
        if !p.motion_input() {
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
    /// The last communication step, if it left every state as it was (the system at rest).
    rest: Option<Rest>,
    /// The last communication step was skipped as a repetition of `rest`.
    skipped: bool,
}

/// A communication step that changed nothing: nothing switched and no state moved by more
/// than [`REST_FRACTION`] of its absolute tolerance. The next step of the same length with the
/// same inputs integrates the same problem of an autonomous system from the same state, so it
/// would move the state as little: it is skipped, and a system at rest costs a comparison
/// instead of an integration. Every [`REST_SKIPS`] skipped steps one is integrated again, which
/// re-checks the rest; the drift neglected meanwhile is below REST_FRACTION · REST_SKIPS =
/// 1e-6 of the absolute tolerance.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Rest {
    /// Its length \[s\].
    h: f64,
    inputs: Inputs,
    /// Steps skipped since it was integrated.
    skipped: u32,
}

/// Largest move of a state over a step at rest, in units of its absolute tolerance rtol·scale.
const REST_FRACTION: f64 = 1e-9;
/// Steps skipped at rest before one is integrated again.
const REST_SKIPS: u32 = 1000;

impl Rest {
    /// A step of length `h` \[s\] with `inputs` repeats this one (the length to 1e-9: t_end − t
    /// of equal steps differs in its last bits).
    fn repeated_by(&self, h: f64, inputs: &Inputs) -> bool {
        (h - self.h).abs() <= 1e-9 * self.h && *inputs == self.inputs && self.skipped < REST_SKIPS
    }
}

/// Steps longer than this \[s\] of an autonomous system are integrated in pieces, each checked
/// for rest ([`ServoCylinder::integrate_bounded`]): ten times the longest step a test or a
/// shipped scenario takes, whose steps are so integrated whole.
const LONG_STEP: f64 = 10.0;
/// The first piece of a long step \[s\]; each next one is twice as long.
const REST_PROBE: f64 = 1e-2;

impl ServoCylinder {
    /// Integrates to `t_end` within the solver's step budget for the span, at most
    /// [`DO_STEP_WORK_BOUND`] step attempts. A long step of an autonomous system goes in pieces
    /// of doubling length, and the first piece that leaves it at rest (no switch, no kink, no
    /// state moved by more than [`REST_FRACTION`] of its tolerance) ends the step: an
    /// autonomous system at rest stays there, so simulated time at rest costs one short piece,
    /// however long the step.
    fn integrate_bounded(
        &mut self,
        t_end: f64,
        autonomous: bool,
        event: &mut EventSink,
    ) -> Result<(), StepFailure> {
        let h = t_end - self.t;
        let long = autonomous && h > LONG_STEP;
        let bound = self.solver.budget(h).min(DO_STEP_WORK_BOUND);
        let (mut piece, mut used) = (REST_PROBE, 0);
        loop {
            let to = if long {
                (self.t + piece).min(t_end)
            } else {
                t_end
            };
            let (x0, before) = (self.x, self.solver.stats);
            let budget = bound.saturating_sub(used);
            let result = (self.solver).integrate_within(
                &mut self.sys,
                &mut self.t,
                &mut self.x,
                to,
                event,
                budget,
            );
            used += self.solver.attempts;
            match result {
                Err(f) if f.over_budget => {
                    return Err(StepFailure {
                        message: format!(
                        "the work bound of a {h} s step, {bound} internal step attempts, is spent"
                    ),
                        resumable: true,
                    })
                }
                Err(f) => return Err(StepFailure::terminal(f.message)),
                Ok(()) if to == t_end => return Ok(()),
                Ok(()) => {}
            }
            let after = self.solver.stats;
            if after.events == before.events && after.kinks == before.kinks && self.still_since(&x0)
            {
                self.t = t_end;
                return Ok(());
            }
            piece *= 2.0;
        }
    }

    /// No state moved from `x0` by more than [`REST_FRACTION`] of its absolute tolerance.
    fn still_since(&self, x0: &[f64; N_STATES]) -> bool {
        let rtol = self.solver.rtol;
        (0..N_STATES).all(|i| {
            let atol = rtol * (self.nominals[i] + x0[i].abs());
            (self.x[i] - x0[i]).abs() <= REST_FRACTION * atol
        })
    }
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
        match self.sys.end_at(t, x) {
            // Where the integration ended: its last evaluation, for the same inputs and modes.
            Some(e) => self.outputs_from(&e.pt, &e.dx, x, r),
            None => self.outputs_t(self.sys.inputs.at(t), x, r),
        }
    }

    /// The outputs (with the state and derivative variables) at inputs `i` and state `x`, by
    /// value reference, on any [`Real`].
    fn outputs_t<T: Real>(&self, i: Inputs<T>, x: &[T; N_STATES], r: &mut [T]) {
        let pt = self.sys.point_t(i, x);
        let mut dx = [T::cst(0.0); N_STATES];
        self.sys.rhs_at(&pt, x, &mut dx);
        self.outputs_from(&pt, &dx, x, r);
    }

    /// [`Self::outputs_t`] from the algebraic quantities `pt` and the derivatives `dx` at `x`.
    fn outputs_from<T: Real>(
        &self,
        pt: &Point<T>,
        dx: &[T; N_STATES],
        x: &[T; N_STATES],
        r: &mut [T],
    ) {
        let sys = &self.sys;
        let f_f = sys.friction(pt);
        let (q_pump, q_relief) = sys.supply_flows(x, pt);
        let zero = T::cst(0.0);
        let (i_coil_a, i_coil_b, x_pilot) = match &sys.valve {
            Valve::IdealServo | Valve::Proportional(_) => (zero, zero, zero),
            Valve::Solenoid(_) => (x[state::SOLENOID_I_1], x[state::SOLENOID_I_2], zero),
            Valve::Ehsv(v) => (v.current(pt.u), zero, v.flapper(x[state::EHSV_THETA])),
            Valve::PilotOperated(v) => {
                let (i_a, i_b) = v.currents(&gather(x, &valve::PILOT_STATES));
                (i_a, i_b, x[state::PILOT_X_P])
            }
        };
        Outputs {
            y: pt.y,
            v: pt.v,
            p_a: pt.p_a,
            p_b: pt.p_b,
            q_a: pt.q_a,
            q_b: pt.q_b,
            x_v: x[X_V],
            f_f,
            f_rod: pt.p_a * sys.p.a_a - pt.p_b * sys.p.a_b - f_f,
            u_valve: pt.u,
            y_d: match sys.p.control {
                Control::OpenLoop => pt.y,
                Control::PidFeedforward => x[Y_D],
                Control::PiSpool => pt.i.y_ref,
            },
            p_supply: pt.p_sup,
            q_pump,
            q_relief,
            p_hyd: (pt.p_sup - pt.i.p_t) * q_pump,
            q_p: pt.q_p,
            i_coil_a,
            i_coil_b,
            x_pilot,
        }
        .scatter(r);
        let active = sys.active();
        for (k, s) in variables::STATES.iter().enumerate() {
            let d = if active[k] { dx[k] } else { zero };
            (r[s.vr as usize], r[s.der_vr as usize]) = (x[k], d);
        }
    }

    /// The derivative of every real variable [`Self::outputs_t`] writes, by value reference,
    /// along the states moving at `dx` and the inputs at `d_inputs`: one evaluation on dual
    /// numbers at the current (t, x).
    fn tangent(&self, dx: &[f64], d_inputs: &Inputs, out: &mut [f64]) {
        let x: [Dual<1>; N_STATES] = std::array::from_fn(|k| Dual::new(self.x[k], [dx[k]]));
        let i = self
            .sys
            .inputs
            .at(self.t)
            .zip(d_inputs, |v, d| Dual::new(v, [d]));
        let mut r = vec![Dual::cst(0.0); out.len()];
        self.outputs_t(i, &x, &mut r);
        for (o, d) in out.iter_mut().zip(&r) {
            *o = d.eps[0];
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
    const INSTANTIATION_TOKEN: &'static LazyLock<Guid> = &variables::INSTANTIATION_TOKEN;
    fn variables() -> &'static [Variable] {
        &variables::VARIABLES
    }
    fn enum_variables() -> &'static [EnumVariable] {
        &variables::ENUM_VARIABLES
    }
    const DEFAULT_TOLERANCE: f64 = variables::DEFAULT_TOLERANCE;
    const STATES: &'static [StateVariable] = variables::STATES;
    const EVENT_INDICATORS: &'static [(&'static str, &'static str)] = variables::EVENT_INDICATORS;
    fn variants() -> &'static [Variant] {
        &variables::VARIANTS
    }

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
            end: None,
            moving: [false; N_STATES],
            roots: std::array::from_fn(|_| Cell::new((u64::MAX, (f64::NAN, f64::NAN)))), // no s has these bits
            scales: Cell::new((u64::MAX, [f64::NAN; N_STATES])), // nor a pressure level
            knee: p.fluid.knee(),
            piston_mode: if p.motion_input() {
                PistonMode::SlidingPos
            } else {
                p.piston.initial_mode(p.y_start, 0.0)
            },
        };
        sys.moving = sys.moving_states();
        if p.motion_input() {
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
            solver: Rosenbrock::new(tolerance).switching(),
            rest: None,
            skipped: false,
        })
    }

    fn outputs(&self, r: &mut [f64]) {
        self.outputs_at(self.t, &self.x, r);
    }

    /// d/dt of every output: its derivative along the state derivative and the input rates
    /// (forward-mode automatic differentiation, exact).
    fn output_derivatives(&self, r: &mut [f64]) {
        let track = &self.sys.inputs;
        let mut rate = track.rate;
        if track.y_follows_v {
            rate.y_in = track.at(self.t).v_in;
        }
        self.tangent(&self.derivatives(), &rate, r);
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn set_inputs(&mut self, reals: &[f64], input_rates: &[f64]) {
        self.sys.inputs = InputTrack::from_values(self.t, reals, input_rates);
        if self.sys.p.motion_input() {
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
        let h = t_end - self.t;
        let inputs = self.sys.inputs.value;
        let autonomous = self.sys.autonomous();
        self.skipped = autonomous && self.rest.is_some_and(|r| r.repeated_by(h, &inputs));
        if let (true, Some(r)) = (self.skipped, self.rest.as_mut()) {
            r.skipped += 1;
            self.t = t_end;
            return Ok(());
        }
        let (x0, events0) = (self.x, self.solver.stats.events);
        let result = self.integrate_bounded(t_end, autonomous, &mut event);
        if self.sys.p.motion_input() {
            // Keep the piston states equal to the imposed motion (for outputs and FMU state).
            let pt = self.sys.point(self.t, &self.x);
            (self.x[Y], self.x[V]) = (pt.y, pt.v);
        }
        let still = self.still_since(&x0);
        let at_rest = result.is_ok() && autonomous && still && self.solver.stats.events == events0;
        self.rest = at_rest.then_some(Rest {
            h,
            inputs,
            skipped: 0,
        });
        result
    }

    fn outputs_unchanged(&self) -> bool {
        self.skipped
    }

    fn set_time(&mut self, t: f64) {
        self.t = t;
        self.rest = None;
    }

    fn continuous_states(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.x);
    }

    fn set_continuous_states(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
        self.rest = None;
        if self.sys.p.motion_input() {
            // The piston follows the imposed motion whatever the master integrated.
            let pt = self.sys.point(self.t, &self.x);
            (self.x[Y], self.x[V]) = (pt.y, pt.v);
        }
    }

    fn state_derivatives(&self, dx: &mut [f64]) {
        dx.copy_from_slice(&self.derivatives_at(self.t, &self.x));
    }

    fn directional_derivative(&self, dx_states: &[f64], d_reals: &[f64], out: &mut [f64]) {
        self.tangent(dx_states, &Inputs::gather(d_reals), out);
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
        self.rest = None;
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
        w.f64(self.solver.h_w);
        w.u32(self.solver.w_age);
        w.u8(u8::from(self.solver.explicit));
        w.u32(self.solver.implicit_votes);
        w.u32(self.solver.calm_steps);
        // A Jacobian that overflowed is never used again (the next step recomputes it at the
        // same point): store it as absent so that the blob stays finite and restorable.
        let jac_ok = self.solver.jac().iter().flatten().all(|v| v.is_finite());
        w.u32(if jac_ok { self.solver.jac_age } else { 0 });
        let zero = [[0.0; N_STATES]; N_STATES];
        let jac = if jac_ok { self.solver.jac() } else { &zero };
        jac.iter().for_each(|row| w.f64s(row));
        // The rest memo, so that a restored run skips (or integrates) exactly the steps the
        // original does.
        match &self.rest {
            Some(r) => {
                w.u8(1);
                w.f64(r.h);
                w.f64s(&r.inputs.to_array());
                w.u32(r.skipped);
            }
            None => w.u8(0),
        }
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
        // NaN (no W yet) or the step size of the W in use.
        let h_w = r.f64()?;
        if !(h_w.is_nan() || (h_w.is_finite() && h_w > 0.0)) {
            return Err(format!("state blob holds an invalid W step size {h_w}"));
        }
        let w_age = r.u32()?;
        let explicit = match r.u8()? {
            0 => false,
            1 => true,
            _ => return Err("state blob holds an unknown integration method".into()),
        };
        let (implicit_votes, calm_steps) = (r.u32()?, r.u32()?);
        let jac_age = r.u32()?;
        let mut jac = [[0.0; N_STATES]; N_STATES];
        for row in jac.iter_mut() {
            let v = r.f64s(N_STATES)?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err("state blob holds a non-finite Jacobian".into());
            }
            row.copy_from_slice(&v);
        }
        let rest = match r.u8()? {
            0 => None,
            1 => {
                let h = r.finite("rest step length")?;
                let v = r.f64s(7)?;
                if v.iter().any(|x| !x.is_finite()) || h <= 0.0 {
                    return Err("state blob holds a corrupt rest memo".into());
                }
                let a: [f64; 7] = v.try_into().map_err(|_| "state blob: rest memo length")?;
                Some(Rest {
                    h,
                    inputs: Inputs::from_array(a),
                    skipped: r.u32()?.min(REST_SKIPS),
                })
            }
            _ => return Err("state blob holds an unknown rest flag".into()),
        };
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
        self.sys.end = None;
        self.solver.h = h;
        self.solver.h_w = h_w;
        self.solver.w_age = w_age;
        (self.solver.explicit, self.solver.implicit_votes) = (explicit, implicit_votes);
        self.solver.calm_steps = calm_steps;
        self.solver.set_jac(jac);
        self.solver.jac_age = jac_age;
        (self.rest, self.skipped) = (rest, false);
        Ok(())
    }
}
