//! The servo-cylinder system: assembles the components into states, derivatives, events and
//! outputs (equations in docs/model.md). Knows no FMI beyond the variable table.

pub mod params;
pub mod variables;

use crate::components::piston::PistonMode;
use crate::components::spool_dynamics::SpoolMode;
use crate::fmi2::state_blob::{Reader, Writer};
use crate::fmi2::{EnumVariable, EventSink, Model, StepFailure, Variable};
use crate::solver::{HybridSystem, Rosenbrock, Stats};
use params::Params;
use variables::vr;

/// State indices.
pub const X_V: usize = 0;
pub const V_V: usize = 1;
pub const P_A: usize = 2;
pub const P_B: usize = 3;
pub const Y: usize = 4;
pub const V: usize = 5;
pub const N_STATES: usize = 6;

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
}

impl Inputs {
    fn from_values(r: &[f64]) -> Self {
        Inputs {
            u: r[vr::U],
            f_ext: r[vr::F_EXT],
            p_s: r[vr::P_S],
            p_t: r[vr::P_T],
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

/// Algebraic quantities at a state, shared by the derivatives and the outputs.
struct Point {
    q_a: f64,
    q_b: f64,
    /// Net hydraulic minus external force on the piston, + extending [N].
    f_app: f64,
}

impl Dynamics {
    fn point(&self, x: &[f64; N_STATES]) -> Point {
        let i = &self.inputs;
        let f = self.p.valve.flows(x[X_V], i.p_s, i.p_t, x[P_A], x[P_B]);
        Point {
            q_a: f.q_a,
            q_b: f.q_b,
            f_app: x[P_A] * self.p.a_a - x[P_B] * self.p.a_b - i.f_ext,
        }
    }

    /// Applied force on the piston at `x` [N].
    pub fn applied_force(&self, x: &[f64; N_STATES]) -> f64 {
        self.point(x).f_app
    }

    /// (q_A, q_B, F_f) at `x`.
    pub fn flows_and_friction(&self, x: &[f64; N_STATES]) -> (f64, f64, f64) {
        let pt = self.point(x);
        let (_, _, f_f) = self.p.piston.motion(self.piston_mode, x[V], pt.f_app);
        (pt.q_a, pt.q_b, f_f)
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
                    .acceleration(p.spool.reference(self.inputs.u), x[X_V], x[V_V]),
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
    }

    fn events(&self, x: &[f64; N_STATES], g: &mut dyn FnMut(f64)) {
        let x_ref = self.p.spool.reference(self.inputs.u);
        self.p
            .spool
            .events(self.spool_mode, x[X_V], x_ref, &mut |v| {
                g(v / self.p.spool.x_max)
            });
        let f_app = self.applied_force(x);
        let piston = &self.p.piston;
        // Normalised so that the Illinois iteration sees comparable magnitudes.
        let f_scale = (self.inputs.p_s * self.p.a_a).max(1.0);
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
        let x_ref = self.p.spool.reference(self.inputs.u);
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
        x[P_A] > 0.0 && x[P_B] > 0.0
    }

    fn scale(&self) -> [f64; N_STATES] {
        let s = &self.p.spool;
        let p_scale = self.inputs.p_s.max(1e5);
        [
            s.x_max,
            s.x_max * s.omega,
            p_scale,
            p_scale,
            self.p.piston.stroke,
            self.velocity_scale(),
        ]
    }
}

impl Dynamics {
    /// Piston speed at full opening and full supply drop [m/s]: the natural velocity scale.
    fn velocity_scale(&self) -> f64 {
        let p = &self.p;
        let o = p.valve.orifice;
        let q_max = o.cd * p.valve.w_a * p.spool.x_max * (2.0 * self.inputs.p_s / o.rho).sqrt();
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
        _enums: &[i32],
        start_time: f64,
        tolerance: f64,
    ) -> Result<Self, String> {
        let p = Params::from_values(reals)?;
        let mut x = [0.0; N_STATES];
        (x[P_A], x[P_B], x[Y]) = (p.p_a_start, p.p_b_start, p.y_start);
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
        let (q_a, q_b, f_f) = self.sys.flows_and_friction(&self.x);
        r[vr::Y] = self.x[Y];
        r[vr::V] = self.x[V];
        r[vr::P_A] = self.x[P_A];
        r[vr::P_B] = self.x[P_B];
        r[vr::Q_A] = q_a;
        r[vr::Q_B] = q_b;
        r[vr::X_V] = self.x[X_V];
        r[vr::F_F] = f_f;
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
