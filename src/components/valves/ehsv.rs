//! Two-stage two-spool flow-control servovalve with a flapper-nozzle pressure-control pilot
//! and no feedback wire (seed 001, after Anderson & Li, ASME JDSMC 124 (2002) 420–427).
//!
//! Chain: current Δi → torque motor T_d = K_i Δi + K_m θ (3.1, K_m the magnetic negative
//! stiffness) → armature/flapper J_a θ̈ = T_d − K_a θ − B_a θ̇ − T_f (3.5), x_f = r θ →
//! nozzle gaps x_f0 ∓ x_f → pilot chambers a, b fed through fixed restrictors, drained by
//! the nozzles, compressible (3.6, 3.7) → both spools m_s ẍ = (P_a − P_b) a_s − 2k_s x −
//! B_s ẋ − f_x (3.9) → spool A meters P→A (x_a > 0) and A→T, spool B meters B→T (x_b > 0)
//! and P→B (3.14, 3.15). Spool motion displaces pilot oil (a_s ẋ out of chamber a's supply,
//! into chamber b): the only feedback to the flapper is this pressure feedback.
//!
//! Choices where the seed is fragmentary (seed-models.md §1.2, §4 pitfalls 25–29):
//! - the nozzle reaction torque keeps the full (x_f0 ∓ x_f)² of (3.2)–(3.3), so its
//!   x_f-dependent part carries (P_a + P_b − 2P_c), the negative stiffness at the null that
//!   the printed (3.4) loses (pitfall 25); the pressure force on each nozzle uses the gauge
//!   pressure P − P_c (the seed's P·a_n, the same for P_c = 0);
//! - each spool's steady flow force uses the edge that is open, with its own drop (pitfall
//!   27), as ρ|Q| V_j cos θ_f (= 2 C_q C_v w x ΔP cos θ_f when turbulent, C_q²/C_c = C_q C_v);
//!   the transient force keeps the ρ L_s C_q w √(2ΔP/ρ) ẋ damping term of (3.10) and drops its
//!   Ṗ_L term and the fluid-inertia fragment (port-pressure rates are not valve inputs);
//! - restrictor and nozzle flows use the flow-number orifice of seed 002 (orifice.rs), so the
//!   chamber equations stay smooth as a drop passes zero;
//! - the flapper must not reach a nozzle: states with |x_f| ≥ x_f0 are not admissible.
//!
//! States: θ \[rad\], θ̇ [rad/s], P_a, P_b \[Pa\], x_a \[m\], ẋ_a [m/s], x_b \[m\], ẋ_b [m/s].
//!
//! Default parameters (seed 001 gives only P_s = 75 bar and the 3 mA rated current; no
//! datasheet gives a pilot's inner figures): a small servovalve sized here by design rules —
//! nozzle Ø 0.5 mm at a 40 µm null gap (curtain area π d_n x_f0 below the nozzle area);
//! fixed restrictors sized so the null pressure is P_s/2 (d_o² = 4 d_n x_f0 at C_qo = C_qn,
//! from C26's formula), C_q = 0.61 (seed 003's π/(π + 2)); a 10 mm flapper; flexure
//! K_a = 4 N·m/rad against a magnetic K_m = 2 N·m/rad (K_a > K_m, C29); J_a = 4·10⁻⁷ kg·m²
//! and B_a = 1.25·10⁻³ N·m·s/rad (armature resonance 356 Hz, ζ ≈ 0.7); K_i = 2 N·m/A so the
//! 3 mA rated current holds the flapper at a quarter of its gap; 0.5 cm³ pilot chambers;
//! Ø 5 mm spools of 5 g on 2 × 50 kN/m springs, B_s = 20 N·s/m, 6 mm port widths (7.4 L/min
//! at rated current on an unloaded actuator), ±0.5 mm stops, jet angle 69°, damping length
//! 10 mm.

use super::solenoid_valve::sqrt_cusp;
use super::{bisect, stop_events, stop_settle, Ports, ValveDynamics, ValveModel};
use crate::ad::Real;
use crate::components::chamber::Fluid;
use crate::components::orifice::Orifice;
use crate::components::spool_dynamics::SpoolMode;
use crate::components::spool_valve::{PortFlows, SpoolValve};
use fmu_derive::Variables;

pub const THETA: usize = 0;
pub const OMEGA: usize = 1;
pub const P_A: usize = 2;
pub const P_B: usize = 3;
pub const X_A: usize = 4;
pub const V_A: usize = 5;
pub const X_B: usize = 6;
pub const V_B: usize = 7;

/// Torque motor and armature/flapper (3.1, 3.5).
#[derive(Clone, Copy, Debug, Variables)]
pub struct TorqueMotor {
    /// Torque constant K_i [N·m/A].
    #[variable(
        vr = 161,
        name = "valve.ehsv.K_i",
        unit = "N.m/A",
        start = 2.0,
        min = 0.0,
        exclusive_min,
        max = 1e6,
        description = "ehsv: torque constant of the torque motor (seed 001 eq. 3.1)"
    )]
    pub k_i: f64,
    /// Magnetic (negative) stiffness K_m [N·m/rad].
    #[variable(
        vr = 162,
        name = "valve.ehsv.K_m",
        unit = "N.m/rad",
        start = 2.0,
        min = 0.0,
        max = 1e6,
        description = "ehsv: magnetic (negative) stiffness of the torque motor (below valve.ehsv.K_a)"
    )]
    pub k_m: f64,
    /// Flexure-tube stiffness K_a [N·m/rad].
    #[variable(
        vr = 163,
        name = "valve.ehsv.K_a",
        unit = "N.m/rad",
        start = 4.0,
        min = 0.0,
        exclusive_min,
        max = 1e6,
        description = "ehsv: flexure-tube stiffness"
    )]
    pub k_a: f64,
    /// Armature-flapper inertia J_a [kg·m²].
    #[variable(
        vr = 164,
        name = "valve.ehsv.J_a",
        unit = "kg.m2",
        start = 4e-7,
        min = 0.0,
        exclusive_min,
        max = 1.0,
        description = "ehsv: armature-flapper inertia"
    )]
    pub j_a: f64,
    /// Armature damping B_a [N·m·s/rad].
    #[variable(
        vr = 165,
        name = "valve.ehsv.B_a",
        unit = "N.m.s/rad",
        start = 1.25e-3,
        min = 0.0,
        max = 1e3,
        description = "ehsv: armature damping"
    )]
    pub b_a: f64,
    /// Pivot-to-nozzle length r \[m\].
    #[internal]
    pub r: f64,
    /// Rated current \[A\]: u = Δi / i_rated.
    #[variable(
        vr = 160,
        name = "valve.ehsv.i_rated",
        unit = "A",
        start = 3e-3,
        min = 0.0,
        exclusive_min,
        max = 100.0,
        description = "ehsv: rated current; the torque-motor current is u * i_rated"
    )]
    pub i_rated: f64,
}

/// Flapper-nozzle pilot stage and its two chambers.
#[derive(Clone, Copy, Debug)]
pub struct Pilot {
    /// Nozzle diameter d_n \[m\].
    pub d_n: f64,
    /// Flapper-nozzle null gap x_f0 \[m\].
    pub x_f0: f64,
    /// Fixed-restrictor diameter d_o \[m\].
    pub d_o: f64,
    /// Nozzle and restrictor edges (C_qn = C_qo = orifice.cd here).
    pub orifice: Orifice,
    /// Nozzle return pressure P_c \[Pa\].
    pub p_c: f64,
    /// Chamber volumes ∀_a, ∀_b \[m³\].
    pub v_a: f64,
    pub v_b: f64,
    /// Bulk modulus β \[Pa\].
    pub beta: f64,
}

/// One boost spool (both are alike).
#[derive(Clone, Copy, Debug, Variables)]
pub struct BoostSpool {
    /// End area a_s \[m²\].
    #[internal]
    pub a_s: f64,
    /// Mass m_s \[kg\].
    #[variable(
        vr = 167,
        name = "valve.ehsv.m_s",
        unit = "kg",
        start = 5e-3,
        min = 0.0,
        exclusive_min,
        max = 100.0,
        description = "ehsv: mass of each spool"
    )]
    pub m_s: f64,
    /// Each of the two centring springs k_s [N/m].
    #[variable(
        vr = 166,
        name = "valve.ehsv.k_s",
        unit = "N/m",
        start = 50e3,
        min = 0.0,
        exclusive_min,
        max = 1e9,
        description = "ehsv: each spool's centring spring (2 k_s per spool, seed 001 eq. 3.9)"
    )]
    pub k_s: f64,
    /// Viscous damping B_s [N·s/m].
    #[variable(
        vr = 168,
        name = "valve.ehsv.b_s",
        unit = "N.s/m",
        start = 20.0,
        min = 0.0,
        max = 1e9,
        description = "ehsv: viscous damping of each spool"
    )]
    pub b_s: f64,
    /// Stop \[m\].
    #[variable(
        vr = 169,
        name = "valve.ehsv.x_max",
        unit = "m",
        start = 5e-4,
        min = 0.0,
        exclusive_min,
        max = 0.1,
        description = "ehsv: stop of each spool"
    )]
    pub x_max: f64,
    /// Jet angle θ_f \[rad\].
    #[internal]
    pub jet_angle: f64,
    /// Velocity coefficient C_v = C_q/C_c \[1\].
    #[internal]
    pub c_vel: f64,
    /// Damping length L_s \[m\] (positive: stabilising).
    #[internal]
    pub l_s: f64,
}

#[derive(Clone, Copy, Debug, Variables)]
pub struct Ehsv {
    #[nested]
    pub motor: TorqueMotor,
    #[internal]
    pub pilot: Pilot,
    #[nested]
    pub spool: BoostSpool,
    /// Metering edges of both spools: w_a is each spool's width; the laps and c_r apply to
    /// both (w_b is not used).
    #[variable(
        vr = 170,
        name = "valve.ehsv.w",
        unit = "m",
        start = 6e-3,
        min = 0.0,
        exclusive_min,
        max = 10.0,
        targets(w_a, w_b),
        description = "ehsv: port width of each spool's edges"
    )]
    pub stage: SpoolValve,
    /// Stop modes of spool A and spool B.
    #[internal]
    pub mode: (SpoolMode, SpoolMode),
}

impl Default for Ehsv {
    fn default() -> Self {
        let orifice = Orifice {
            cd: 0.61,
            lambda_crit: 100.0,
            rho: Fluid::RHO_START,
            nu: Fluid::NU_START,
        };
        let (d_n, x_f0) = (0.5e-3, 40e-6);
        Ehsv {
            motor: TorqueMotor {
                k_i: TorqueMotor::K_I_START,
                k_m: TorqueMotor::K_M_START,
                k_a: TorqueMotor::K_A_START,
                j_a: TorqueMotor::J_A_START,
                b_a: TorqueMotor::B_A_START,
                r: 0.01,
                i_rated: TorqueMotor::I_RATED_START,
            },
            pilot: Pilot {
                d_n,
                x_f0,
                d_o: (4.0 * d_n * x_f0).sqrt(),
                orifice,
                p_c: 0.0,
                v_a: 0.5e-6,
                v_b: 0.5e-6,
                beta: Fluid::BETA_START,
            },
            spool: BoostSpool {
                a_s: std::f64::consts::PI * 0.25 * 5e-3 * 5e-3,
                m_s: BoostSpool::M_S_START,
                k_s: BoostSpool::K_S_START,
                b_s: BoostSpool::B_S_START,
                x_max: BoostSpool::X_MAX_START,
                jet_angle: 69f64.to_radians(),
                c_vel: 0.98,
                l_s: 0.01,
            },
            stage: SpoolValve {
                w_a: Self::W_START,
                w_b: Self::W_START,
                overlap_pa: 0.0,
                overlap_at: 0.0,
                overlap_pb: 0.0,
                overlap_bt: 0.0,
                c_r: 1e-6,
                orifice,
            },
            mode: (SpoolMode::Free, SpoolMode::Free),
        }
    }
}

/// A metering edge of one spool: its opening past the lap \[m\] and its drop \[Pa\].
struct Metering<T> {
    opening: T,
    dp: T,
}

impl Pilot {
    /// Restrictor area a_o = π d_o²/4 \[m²\].
    pub fn a_o(&self) -> f64 {
        std::f64::consts::PI * 0.25 * self.d_o * self.d_o
    }
    /// Nozzle area a_n = π d_n²/4 \[m²\].
    pub fn a_n(&self) -> f64 {
        std::f64::consts::PI * 0.25 * self.d_n * self.d_n
    }
    /// Inflow through a fixed restrictor from P_s into a chamber at `p` [m³/s].
    pub fn restrictor_flow<T: Real>(&self, p_s: T, p: T) -> T {
        self.orifice
            .flow(T::cst(self.a_o()), T::cst(self.d_o), p_s - p)
    }
    /// Outflow through a nozzle with curtain gap `gap` \[m\] from a chamber at `p` [m³/s]:
    /// area π d_n·gap, hydraulic diameter 2·gap (an annular slit).
    pub fn nozzle_flow<T: Real>(&self, gap: T, p: T) -> T {
        let gap = gap.max(T::cst(0.0));
        self.orifice.flow(
            gap * (std::f64::consts::PI * self.d_n),
            gap * 2.0,
            p - self.p_c,
        )
    }
    /// Null pressure of seed 001 with constant coefficients, C26:
    /// P_ao = P_s / [1 + (C_qn/C_qo)² (4 d_n x_f0 / d_o²)²] (for P_c = 0).
    pub fn null_pressure_formula(&self, p_s: f64) -> f64 {
        let k = 4.0 * self.d_n * self.x_f0 / (self.d_o * self.d_o);
        p_s / (1.0 + k * k)
    }
    /// Chamber pressure \[Pa\] where restrictor inflow equals nozzle outflow at gap `gap`.
    pub fn balance_pressure(&self, p_s: f64, gap: f64) -> f64 {
        let net = |p: f64| self.nozzle_flow(gap, p) - self.restrictor_flow(p_s, p);
        bisect(self.p_c, p_s, net).unwrap_or(p_s)
    }
}

impl Ehsv {
    /// Torque-motor current \[A\] for the command u.
    pub fn current<T: Real>(&self, u: T) -> T {
        u.clamp(-1.0, 1.0) * self.motor.i_rated
    }

    /// Flapper displacement x_f = r θ \[m\].
    pub fn flapper<T: Real>(&self, theta: T) -> T {
        theta * self.motor.r
    }

    /// Net nozzle reaction torque T_f [N·m] on the flapper (F_x − F_y)·r from (3.2)–(3.3)
    /// unexpanded: F = (P − P_c)[a_n + 4π C_qn² gap²] on each side.
    pub fn nozzle_torque<T: Real>(&self, theta: T, p_a: T, p_b: T) -> T {
        let pl = &self.pilot;
        let x_f = self.flapper(theta);
        let c = 4.0 * std::f64::consts::PI * pl.orifice.cd * pl.orifice.cd;
        let f_x = (p_a - pl.p_c) * ((T::cst(pl.x_f0) - x_f).powi(2) * c + pl.a_n());
        let f_y = (p_b - pl.p_c) * ((x_f + pl.x_f0).powi(2) * c + pl.a_n());
        (f_x - f_y) * self.motor.r
    }

    /// The metering edge open for a spool at `x` \[m\] on work port pressure `p_w` \[Pa\]:
    /// `inlet_positive` = the spool feeds the port from P for x > 0 (spool A), else drains it
    /// to T for x > 0 (spool B).
    fn metering<T: Real>(
        &self,
        x: T,
        p_w: T,
        inlet_positive: bool,
        p: &Ports<T>,
    ) -> [Metering<T>; 2] {
        let v = &self.stage;
        let (inlet, outlet) = if inlet_positive {
            (x - v.overlap_pa, -x - v.overlap_at)
        } else {
            (-x - v.overlap_pb, x - v.overlap_bt)
        };
        [
            Metering {
                opening: inlet,
                dp: p.p_s - p_w,
            },
            Metering {
                opening: outlet,
                dp: p_w - p.p_t,
            },
        ]
    }

    /// Flow into the work port through one spool: inlet minus outlet edge [m³/s], and the
    /// inlet flow alone (drawn from P).
    fn spool_flow<T: Real>(&self, x: T, p_w: T, inlet_positive: bool, p: &Ports<T>) -> (T, T) {
        let [i, o] = self.metering(x, p_w, inlet_positive, p).map(|m| {
            let (area, d_h) = self.stage.edge(self.stage.w_a, m.opening);
            self.stage.orifice.flow(area, d_h, m.dp)
        });
        (i - o, i)
    }

    /// Flow force on a spool along +x \[N\]: steady jet momentum of each edge, closing it
    /// (3.10), and the transient damping ρ L_s dQ/dt of the open edges.
    pub fn spool_flow_force<T: Real>(
        &self,
        x: T,
        v: T,
        p_w: T,
        inlet_positive: bool,
        p: &Ports<T>,
    ) -> T {
        let (o, s, c_r) = (&self.stage.orifice, &self.spool, self.stage.c_r);
        let w = self.stage.w_a;
        let edges = self.metering(x, p_w, inlet_positive, p);
        // The inlet of spool A and the outlet of spool B open for x > 0.
        let dirs = if inlet_positive {
            [1.0, -1.0]
        } else {
            [-1.0, 1.0]
        };
        edges
            .iter()
            .zip(dirs)
            .map(|(m, dir)| {
                let (area, d_h) = self.stage.edge(w, m.opening);
                let q = o.flow(area, d_h, m.dp).abs();
                let v_jet = sqrt_cusp(m.dp.abs() * 2.0 / o.rho) * s.c_vel;
                let steady = q * (-dir * o.rho) * v_jet * Real::cos(s.jet_angle);
                let da_dx = if m.opening > 0.0 {
                    m.opening * w / Real::hypot(m.opening, T::cst(c_r))
                } else {
                    T::cst(0.0)
                };
                steady - da_dx * (o.cd * s.l_s) * sqrt_cusp(m.dp.abs() * (2.0 * o.rho)) * v
            })
            .fold(T::cst(-0.0), |sum, f| sum + f) // −0.0: where f64's Sum starts
    }

    /// Net force on a spool \[N\] at rest or moving (3.9).
    fn spool_force<T: Real>(
        &self,
        x: T,
        v: T,
        dp_pilot: T,
        p_w: T,
        inlet: bool,
        p: &Ports<T>,
    ) -> T {
        let s = &self.spool;
        dp_pilot * s.a_s - x * (2.0 * s.k_s) - v * s.b_s
            + self.spool_flow_force(x, v, p_w, inlet, p)
    }
}

/// The armature, the pilot chambers, and each spool's force balance while free (at rest on a
/// stop).
impl ValveDynamics<8> for Ehsv {
    fn rhs<T: Real>(&self, u: T, p: &Ports<T>, x: &[T; 8], dx: &mut [T; 8]) {
        let (m, pl) = (&self.motor, &self.pilot);
        let (theta, omega, p_a, p_b) = (x[THETA], x[OMEGA], x[P_A], x[P_B]);
        let x_f = self.flapper(theta);
        // (3.1), (3.5)
        let t_d = self.current(u) * m.k_i + theta * m.k_m;
        dx[THETA] = omega;
        dx[OMEGA] =
            (t_d - theta * m.k_a - omega * m.b_a - self.nozzle_torque(theta, p_a, p_b)) / m.j_a;
        // (3.6), (3.7): spools moving up enlarge chamber a and shrink chamber b.
        let displaced = (x[V_A] + x[V_B]) * self.spool.a_s;
        let q_a = pl.restrictor_flow(p.p_s, p_a) - pl.nozzle_flow(T::cst(pl.x_f0) - x_f, p_a);
        let q_b = pl.restrictor_flow(p.p_s, p_b) - pl.nozzle_flow(x_f + pl.x_f0, p_b);
        dx[P_A] = (q_a - displaced) * (pl.beta / pl.v_a);
        dx[P_B] = (q_b + displaced) * (pl.beta / pl.v_b);
        // (3.9), (3.9a)
        let dp = p_a - p_b;
        let spools = [
            (X_A, V_A, p.p_a, true, self.mode.0),
            (X_B, V_B, p.p_b, false, self.mode.1),
        ];
        for (ix, iv, p_w, inlet, mode) in spools {
            (dx[ix], dx[iv]) = match mode {
                SpoolMode::Free => (
                    x[iv],
                    self.spool_force(x[ix], x[iv], dp, p_w, inlet, p) / self.spool.m_s,
                ),
                SpoolMode::AtMax | SpoolMode::AtMin => (T::cst(0.0), T::cst(0.0)),
            };
        }
    }
    fn flows<T: Real>(&self, x: &[T; 8], p: &Ports<T>) -> PortFlows<T> {
        // (3.14), (3.15) with both branches: spool A feeds A, spool B drains B for x > 0.
        let (q_a, in_a) = self.spool_flow(x[X_A], p.p_a, true, p);
        let (q_b, in_b) = self.spool_flow(x[X_B], p.p_b, false, p);
        PortFlows {
            q_a,
            q_b,
            q_p: in_a + in_b,
        }
    }
}

impl ValveModel<8> for Ehsv {
    type Mode = (SpoolMode, SpoolMode);
    fn mode(&self) -> Self::Mode {
        self.mode
    }
    fn rest(&self, p: &Ports) -> [f64; 8] {
        let p0 = self.pilot.balance_pressure(p.p_s, self.pilot.x_f0);
        [0.0, 0.0, p0, p0, 0.0, 0.0, 0.0, 0.0]
    }
    fn scale(&self) -> [f64; 8] {
        let m = &self.motor;
        let theta = self.pilot.x_f0 / m.r;
        let w_a = ((m.k_a - m.k_m).abs() / m.j_a).sqrt();
        let s = &self.spool;
        let w_s = (2.0 * s.k_s / s.m_s).sqrt();
        let p = 1e5;
        [
            theta,
            theta * w_a,
            p,
            p,
            s.x_max,
            s.x_max * w_s,
            s.x_max,
            s.x_max * w_s,
        ]
    }
    fn events(&self, _: f64, _: f64, p: &Ports, x: &[f64; 8], g: &mut dyn FnMut(f64)) {
        let dp = x[P_A] - x[P_B];
        let x_max = self.spool.x_max;
        stop_events(
            self.mode.0,
            x[X_A],
            x_max,
            |s| self.spool_force(s, 0.0, dp, p.p_a, true, p),
            g,
        );
        stop_events(
            self.mode.1,
            x[X_B],
            x_max,
            |s| self.spool_force(s, 0.0, dp, p.p_b, false, p),
            g,
        );
    }
    fn settle(&mut self, _: f64, _: f64, p: &Ports, x: &mut [f64; 8]) -> bool {
        let before = self.mode;
        let dp = x[P_A] - x[P_B];
        let x_max = self.spool.x_max;
        let me = *self;
        let (mut xa, mut va, mut xb, mut vb) = (x[X_A], x[V_A], x[X_B], x[V_B]);
        self.mode.0 = stop_settle(self.mode.0, &mut xa, &mut va, x_max, |s| {
            me.spool_force(s, 0.0, dp, p.p_a, true, p)
        });
        self.mode.1 = stop_settle(self.mode.1, &mut xb, &mut vb, x_max, |s| {
            me.spool_force(s, 0.0, dp, p.p_b, false, p)
        });
        (x[X_A], x[V_A], x[X_B], x[V_B]) = (xa, va, xb, vb);
        self.mode != before
    }
    fn admissible(&self, x: &[f64; 8]) -> bool {
        x.iter().all(|v| v.is_finite()) && self.flapper(x[THETA]).abs() < self.pilot.x_f0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::valves::ad_check::check_jacobian;

    #[test]
    fn dual_jacobian_matches_central_differences() {
        // Smooth pieces (no point within a step of a kink): the differences' truncation and
        // rounding set the bound, 1e-6 of the row's largest entry.
        const TOL: f64 = 1e-6;
        // At Δp = 0 the orifice law has a Δp·|Δp| term, whose central difference is off by
        // O(step): the bound there is the differences'.
        const TOL_ZERO_DROP: f64 = 1e-4;
        let ports = |p_a, p_b| Ports {
            p_s: 7.5e6,
            p_t: 1e5,
            p_a,
            p_b,
        };
        let mut v = Ehsv::default();
        let scale = v.scale();
        let check = |v: &Ehsv, label, u, p, x, tol| {
            check_jacobian::<_, 8, 13>(v, label, u, p, x, scale, tol);
        };
        // θ, θ̇, P_a, P_b, x_a, ẋ_a, x_b, ẋ_b
        let x = [1e-3, 0.5, 4.2e6, 3.3e6, 0.2e-3, 0.01, 0.25e-3, -0.02];
        check(&v, "free mid-stroke", 0.5, ports(4e6, 3e6), x, TOL);
        // Both spools within their 1 µm clearance of the edges: the laminar region.
        let x = [-2e-4, -0.1, 3.7e6, 3.8e6, 1e-6, 0.002, -0.5e-6, 0.001];
        check(&v, "at the edges", -0.05, ports(4e6, 3e6), x, TOL);
        // Chamber a above supply (its restrictor flows back), p_A above supply and p_B below
        // tank (both spools' open edges flow back).
        let x = [-2e-3, -1.0, 7.6e6, 1.2e6, 0.3e-3, 0.02, 0.1e-3, -0.01];
        check(&v, "reversed", -0.8, ports(7.8e6, 0.5e5), x, TOL);
        // Spool B open to tank at zero drop, where its flow reverses (the flow forces' √|Δp|
        // cusp, slope taken as 0); chamber b at supply, its restrictor at zero drop.
        let x = [-2e-3, -1.0, 6e6, 7.5e6, 0.3e-3, 0.02, 0.1e-3, -0.01];
        check(&v, "zero drop", -0.8, ports(7.8e6, 1e5), x, TOL_ZERO_DROP);
        v.mode = (SpoolMode::AtMax, SpoolMode::AtMin);
        let (x_max, p0) = (v.spool.x_max, 3.75e6);
        let x = [3e-3, 0.0, p0 + 1e5, p0 - 1e5, x_max, 0.0, -x_max, 0.0];
        check(&v, "on the stops", 0.9, ports(5e6, 2e6), x, TOL);
    }
}
