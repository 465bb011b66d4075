//! The servo-cylinder system: assembles the components into states, derivatives, events and
//! outputs (equations in docs/model.md). Knows no FMI beyond the variable table.

pub mod params;
pub mod variables;

use crate::components::controller::saturate_with_anti_windup;
use crate::components::piston::PistonMode;
use crate::components::spool_dynamics::SpoolMode;
use crate::fmi2::state_blob::{Reader, Writer};
use crate::fmi2::{EnumVariable, EventSink, Model, StepFailure, Variable};
use crate::solver::{HybridSystem, Rosenbrock, Stats};
use params::{Control, Params, Supply};
use variables::vr;

/// State indices.
pub const X_V: usize = 0;
pub const V_V: usize = 1;
pub const P_A: usize = 2;
pub const P_B: usize = 3;
pub const Y: usize = 4;
pub const V: usize = 5;
/// Supply-volume pressure [Pa], relief-valve opening [Pa], pump stroke fraction [1].
pub const P_SUP: usize = 6;
pub const X_REL: usize = 7;
pub const STROKE: usize = 8;
/// Controller integrator ∫e [m·s], filtered demand y_d [m] and its rate v_d [m/s].
pub const E_INT: usize = 9;
pub const Y_D: usize = 10;
pub const V_D: usize = 11;
pub const N_STATES: usize = 12;

/// Inputs, held constant over a communication step.
#[derive(Clone, Copy, Debug)]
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
}

impl Inputs {
    fn from_values(r: &[f64]) -> Self {
        Inputs {
            u: r[vr::U],
            f_ext: r[vr::F_EXT],
            p_s: r[vr::P_S],
            p_t: r[vr::P_T],
            y_ref: r[vr::Y_REF],
        }
    }
}

/// Everything the right-hand side needs besides the state: parameters, inputs, modes.
#[derive(Clone, Debug)]
pub struct Dynamics {
    pub p: Params,
    pub inputs: Inputs,
    pub spool_mode: SpoolMode,
    pub piston_mode: PistonMode,
}

/// Algebraic quantities at a state, shared by the derivatives, events and outputs.
struct Point {
    /// Pressure at port P [Pa].
    p_sup: f64,
    /// Valve command applied [1] and the integrator rate of the controller [m].
    u: f64,
    e_rate: f64,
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
    fn point(&self, x: &[f64; N_STATES]) -> Point {
        let (i, p) = (&self.inputs, &self.p);
        let p_sup = if p.supply == Supply::IdealSource {
            i.p_s
        } else {
            x[P_SUP]
        };
        let (u, e_rate, a_d) = match p.control {
            Control::OpenLoop => (i.u, 0.0, 0.0),
            Control::PidFeedforward => {
                let (y_d, v_d) = (x[Y_D], x[V_D]);
                let a_d = p.filter.acceleration(i.y_ref, y_d, v_d);
                // The load the feedforward expects: the external force and the spring (k_s y_d).
                let f_l = i.f_ext + p.k_load * y_d;
                let v_f = p.ff_gain * p.feedforward.command(v_d, a_d, p_sup, i.p_t, f_l);
                let (u, rate) = p.pid.command(v_f, y_d - x[Y], x[E_INT], v_d - x[V]);
                (u, rate, a_d)
            }
            Control::PiSpool => {
                let e = i.y_ref - x[Y];
                let x_max = p.spool.x_max;
                let raw = p.kp_spool * e + p.ki_spool * x[E_INT];
                let (x_ref, rate) = saturate_with_anti_windup(raw, x_max, e, p.ki_spool != 0.0);
                (x_ref / x_max, rate, 0.0)
            }
        };
        let f = p.valve.flows(x[X_V], p_sup, i.p_t, x[P_A], x[P_B]);
        Point {
            p_sup,
            u,
            e_rate,
            a_d,
            q_a: f.q_a,
            q_b: f.q_b,
            q_p: f.q_p,
            f_app: x[P_A] * p.a_a - x[P_B] * p.a_b - i.f_ext - p.k_load * x[Y],
        }
    }

    /// Applied force on the piston at `x` [N].
    pub fn applied_force(&self, x: &[f64; N_STATES]) -> f64 {
        self.point(x).f_app
    }

    /// (pump flow, relief flow) [m³/s] at supply pressure p_sup.
    fn supply_flows(&self, x: &[f64; N_STATES], pt: &Point) -> (f64, f64) {
        let p = &self.p;
        let dp = pt.p_sup - self.inputs.p_t;
        match p.supply {
            Supply::IdealSource => (pt.q_p, 0.0),
            Supply::FixedPump => (
                p.pump.flow(1.0, dp),
                p.relief.flow(x[X_REL], pt.p_sup, self.inputs.p_t),
            ),
            Supply::CompensatedPump => (
                p.pump.flow(x[STROKE].clamp(0.0, 1.0), dp),
                p.relief.flow(x[X_REL], pt.p_sup, self.inputs.p_t),
            ),
        }
    }

    /// Which states move in this configuration; the others are constants of the run.
    pub fn active(&self) -> [bool; N_STATES] {
        let pump = self.p.supply != Supply::IdealSource;
        let ctrl = self.p.control;
        [
            true,
            true,
            true,
            true,
            true,
            true,
            pump,
            pump,
            self.p.supply == Supply::CompensatedPump,
            ctrl != Control::OpenLoop,
            ctrl == Control::PidFeedforward,
            ctrl == Control::PidFeedforward,
        ]
    }

    /// The pressure level of this configuration [Pa], for scales.
    fn pressure_scale(&self) -> f64 {
        let p = &self.p;
        match p.supply {
            Supply::IdealSource => self.inputs.p_s,
            _ => p.relief.p_crack.max(p.compensator.p_cut_off),
        }
        .max(1e5)
    }
}

impl HybridSystem<N_STATES> for Dynamics {
    fn rhs(&self, x: &[f64; N_STATES], dx: &mut [f64; N_STATES]) {
        let p = &self.p;
        let pt = self.point(x);
        // Spool, second order with stroke limits.
        (dx[X_V], dx[V_V]) = match self.spool_mode {
            SpoolMode::Free => (
                x[V_V],
                p.spool
                    .acceleration(p.spool.reference(pt.u), x[X_V], x[V_V]),
            ),
            _ => (0.0, 0.0),
        };
        // Chambers, eq. 2.1b,c; leakage A → B.
        let v_a = p.v_a0 + p.a_a * x[Y];
        let v_b = p.v_b0 + p.a_b * (p.piston.stroke - x[Y]);
        let q_leak = p.c_leak * (x[P_A] - x[P_B]);
        dx[P_A] = p
            .fluid
            .pressure_rate(x[P_A], v_a, pt.q_a - p.a_a * x[V] - q_leak);
        dx[P_B] = p
            .fluid
            .pressure_rate(x[P_B], v_b, pt.q_b + p.a_b * x[V] + q_leak);
        // Piston, eq. 2.1d with friction and stops.
        let (dy, dv, _) = p.piston.motion(self.piston_mode, x[V], pt.f_app);
        (dx[Y], dx[V]) = (dy, dv);
        // Supply: pump and relief valve into the supply volume (seed 000 §2.6).
        let (q_pump, q_relief) = self.supply_flows(x, &pt);
        (dx[P_SUP], dx[X_REL], dx[STROKE]) = match p.supply {
            Supply::IdealSource => (0.0, 0.0, 0.0),
            _ => (
                p.fluid
                    .pressure_rate(pt.p_sup, p.v_supply, q_pump - q_relief - pt.q_p),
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

    fn events(&self, x: &[f64; N_STATES], g: &mut dyn FnMut(f64)) {
        let pt = self.point(x);
        let x_ref = self.p.spool.reference(pt.u);
        self.p
            .spool
            .events(self.spool_mode, x[X_V], x_ref, &mut |v| {
                g(v / self.p.spool.x_max)
            });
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

    fn settle(&mut self, x: &mut [f64; N_STATES]) -> Option<String> {
        let (spool0, piston0) = (self.spool_mode, self.piston_mode);
        let x_ref = self.p.spool.reference(self.point(x).u);
        let (mut xv, mut vv) = (x[X_V], x[V_V]);
        self.spool_mode = self
            .p
            .spool
            .settle(self.spool_mode, &mut xv, &mut vv, x_ref);
        (x[X_V], x[V_V]) = (xv, vv);
        let f_app = self.applied_force(x);
        let (mut y, mut v) = (x[Y], x[V]);
        self.piston_mode = self
            .p
            .piston
            .settle(self.piston_mode, &mut y, &mut v, f_app);
        (x[Y], x[V]) = (y, v);
        let mut what = Vec::new();
        if spool0 != self.spool_mode {
            what.push(format!("spool {spool0:?} -> {:?}", self.spool_mode));
        }
        if piston0 != self.piston_mode {
            what.push(format!(
                "piston {piston0:?} -> {:?} (y = {y:.6} m, F_app = {f_app:.1} N)",
                self.piston_mode
            ));
        }
        (!what.is_empty()).then(|| what.join(", "))
    }

    fn admissible(&self, x: &[f64; N_STATES]) -> bool {
        x[P_A] > 0.0 && x[P_B] > 0.0 && (self.p.supply == Supply::IdealSource || x[P_SUP] > 0.0)
    }

    fn scale(&self) -> [f64; N_STATES] {
        let s = &self.p.spool;
        let (ps, stroke, vs) = (
            self.pressure_scale(),
            self.p.piston.stroke,
            self.velocity_scale(),
        );
        [
            s.x_max,
            s.x_max * s.omega,
            ps,
            ps,
            stroke,
            vs,
            ps,
            ps,
            1.0,
            stroke,
            stroke,
            vs,
        ]
    }

    fn active(&self) -> [bool; N_STATES] {
        Dynamics::active(self)
    }
}

impl Dynamics {
    /// Piston speed at full opening and full supply drop [m/s]: the natural velocity scale.
    fn velocity_scale(&self) -> f64 {
        let p = &self.p;
        let o = p.valve.orifice;
        let q_max =
            o.cd * p.valve.w_a * p.spool.x_max * (2.0 * self.pressure_scale() / o.rho).sqrt();
        (q_max / p.a_a).max(1e-6)
    }
}

/// The FMU's model: servovalve, cylinder and load.
pub struct ServoCylinder {
    pub sys: Dynamics,
    pub x: [f64; N_STATES],
    pub t: f64,
    pub solver: Rosenbrock,
}

impl ServoCylinder {
    pub fn stats(&self) -> Stats {
        self.solver.stats
    }

    /// Derivatives at the current state (for tests of the equations).
    pub fn derivatives(&self) -> [f64; N_STATES] {
        let mut dx = [0.0; N_STATES];
        self.sys.rhs(&self.x, &mut dx);
        dx
    }
}

impl Model for ServoCylinder {
    const MODEL_IDENTIFIER: &'static str = variables::MODEL_IDENTIFIER;
    const INSTANTIATION_TOKEN: &'static str = variables::INSTANTIATION_TOKEN;
    const VARIABLES: &'static [Variable] = variables::VARIABLES;
    const ENUM_VARIABLES: &'static [EnumVariable] = variables::ENUM_VARIABLES;
    const DEFAULT_TOLERANCE: f64 = variables::DEFAULT_TOLERANCE;

    fn initialize(
        reals: &[f64],
        enums: &[i32],
        start_time: f64,
        tolerance: f64,
    ) -> Result<Self, String> {
        let p = Params::from_values(reals, enums)?;
        let mut x = [0.0; N_STATES];
        (x[P_A], x[P_B], x[Y]) = (p.p_a_start, p.p_b_start, p.y_start);
        x[P_SUP] = if p.supply == Supply::IdealSource {
            reals[vr::P_S]
        } else {
            p.p_supply_start
        };
        (x[STROKE], x[Y_D]) = (1.0, p.y_start);
        let mut sys = Dynamics {
            p,
            inputs: Inputs::from_values(reals),
            spool_mode: SpoolMode::Free,
            piston_mode: p.piston.initial_mode(p.y_start, 0.0),
        };
        sys.settle(&mut x);
        Ok(ServoCylinder {
            sys,
            x,
            t: start_time,
            solver: Rosenbrock::new(tolerance),
        })
    }

    fn outputs(&self, r: &mut [f64]) {
        let (sys, x) = (&self.sys, &self.x);
        let pt = sys.point(x);
        let (_, _, f_f) = sys.p.piston.motion(sys.piston_mode, x[V], pt.f_app);
        let (q_pump, q_relief) = sys.supply_flows(x, &pt);
        r[vr::Y] = x[Y];
        r[vr::V] = x[V];
        r[vr::P_A] = x[P_A];
        r[vr::P_B] = x[P_B];
        r[vr::Q_A] = pt.q_a;
        r[vr::Q_B] = pt.q_b;
        r[vr::X_V] = x[X_V];
        r[vr::F_F] = f_f;
        r[vr::U_VALVE] = pt.u;
        r[vr::Y_D] = match sys.p.control {
            Control::OpenLoop => x[Y],
            Control::PidFeedforward => x[Y_D],
            Control::PiSpool => sys.inputs.y_ref,
        };
        r[vr::P_SUPPLY] = pt.p_sup;
        r[vr::Q_PUMP] = q_pump;
        r[vr::Q_RELIEF] = q_relief;
        r[vr::P_HYD] = (pt.p_sup - sys.inputs.p_t) * q_pump;
        r[vr::Q_P] = pt.q_p;
    }

    fn time(&self) -> f64 {
        self.t
    }

    fn do_step(
        &mut self,
        reals: &[f64],
        t_end: f64,
        mut event: EventSink,
    ) -> Result<(), StepFailure> {
        self.sys.inputs = Inputs::from_values(reals);
        self.solver
            .integrate(&mut self.sys, &mut self.t, &mut self.x, t_end, &mut event)
            .map_err(|f| StepFailure(f.message))
    }

    fn save(&self, w: &mut Writer) {
        w.f64(self.t);
        w.f64s(&self.x);
        w.u8(self.sys.spool_mode as u8);
        w.u8(self.sys.piston_mode as u8);
        w.f64(self.solver.h);
    }

    fn restore(&mut self, r: &mut Reader) -> Result<(), String> {
        let t = r.finite("model time")?;
        let xs = r.f64s(N_STATES)?;
        let spool = SpoolMode::from_u8(r.u8()?).ok_or("state blob holds an unknown spool mode")?;
        let piston =
            PistonMode::from_u8(r.u8()?).ok_or("state blob holds an unknown piston mode")?;
        let h = r.finite("step size")?;
        let x: [f64; N_STATES] = xs
            .try_into()
            .map_err(|_| "state blob: state vector length")?;
        let p = &self.sys.p;
        let bad = |what: &str| Err(format!("state blob: {what}"));
        if x.iter().any(|v| !v.is_finite()) {
            return bad("a non-finite state");
        }
        if !(x[P_A] > 0.0 && x[P_B] > 0.0) {
            return bad("a chamber pressure at or below 0 Pa");
        }
        if !(0.0..=p.piston.stroke).contains(&x[Y]) || x[X_V].abs() > p.spool.x_max {
            return bad("a piston or spool position outside its stroke");
        }
        if (!piston.is_sliding() && x[V] != 0.0) || (spool != SpoolMode::Free && x[V_V] != 0.0) {
            return bad("a velocity that contradicts its stuck or stopped mode");
        }
        if h.is_nan() || h <= 0.0 {
            return bad("a non-positive step size");
        }
        self.t = t;
        self.x = x;
        self.sys.spool_mode = spool;
        self.sys.piston_mode = piston;
        self.solver.h = h;
        Ok(())
    }
}
