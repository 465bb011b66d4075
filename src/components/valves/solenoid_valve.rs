//! The physical single-stage (direct-operated) valve of seed 000 §2.2–2.3: two coils driven by
//! voltages through their RL circuits (2.13a), the solenoid forces on the armature (2.10–2.12),
//! centring springs, the steady flow force with its jet angle (2.4) and the transient flow
//! force of the damping lengths (2.6–2.7), the spool mass and viscous damping, and inelastic
//! stops at ±x_max.
//!
//! Conventions: +x pulls the armature towards solenoid 1 (gap g0 − x) and opens P→A and B→T
//! (seed 000 Fig. 2.5a: s1 extends); solenoid 2 pulls towards −x (gap g0 + x). Forces are
//! positive along +x. The coil inductance is constant, as (2.13a) has it (the air-gap value
//! N²μ0A/g0 is the natural choice).
//!
//! States: coil currents i1, i2 \[A\], spool position x \[m\], velocity v [m/s].
//!
//! Default parameters (plausible for a small direct-operated 4/3 valve, chosen here, not from
//! a datasheet): 1500 turns on a Ø 14 mm pole (1.5 cm²), 3 mm gaps, so k_sol = 2.1·10⁻⁴ N·m²/A²
//! and L ≈ 0.14 H; a 24 Ω coil on a 24 V amplifier; 50 g spool and armature; 20 kN/m springs;
//! 4 mm port widths (35 bar/land gives a flow-force stiffness of 12 kN/m); the jet angle 69°
//! that seed-models.md §2 C13 calls usual; damping lengths of opposite sign and equal size, so
//! (2.7c) holds and the transient flow force cancels at equal drops.

use super::{bisect, main_stage_flows, stop_events, stop_settle, Ports, ValveDynamics, ValveModel};
use crate::ad::Real;
use crate::components::chamber::Fluid;
use crate::components::orifice::Orifice;
use crate::components::spool_dynamics::SpoolMode;
use crate::components::spool_valve::{PortFlows, SpoolValve};
use fmu_derive::Variables;

/// Permeability of air μ_a ≈ μ0 [H/m].
pub const MU_0: f64 = 4e-7 * std::f64::consts::PI;

/// One solenoid of the pair (both are alike) and its coil.
#[derive(Clone, Copy, Debug, Variables)]
pub struct Solenoid {
    /// Coil turns N \[1\].
    #[variable(
        vr = 150,
        name = "valve.solenoid.N",
        unit = "1",
        start = 1500.0,
        min = 0.0,
        exclusive_min,
        max = 1e6,
        description = "solenoid: coil turns"
    )]
    pub turns: f64,
    /// Air-gap area A_a \[m²\].
    #[variable(
        vr = 151,
        name = "valve.solenoid.A",
        unit = "m2",
        start = 1.5e-4,
        min = 0.0,
        exclusive_min,
        max = 1.0,
        description = "solenoid: air-gap (pole) area"
    )]
    pub area: f64,
    /// Gap at the centred armature g0 \[m\].
    #[variable(
        vr = 152,
        name = "valve.solenoid.g0",
        unit = "m",
        start = 3e-3,
        min = 0.0,
        exclusive_min,
        max = 0.1,
        description = "solenoid: air gap at the centred armature (above valve.solenoid.x_max)"
    )]
    pub g0: f64,
    /// Coil resistance R \[Ω\].
    #[variable(
        vr = 148,
        name = "valve.solenoid.R",
        unit = "Ohm",
        start = 24.0,
        min = 0.0,
        exclusive_min,
        max = 1e6,
        description = "solenoid: coil resistance (each coil)"
    )]
    pub r_coil: f64,
    /// Coil inductance L \[H\].
    #[variable(
        vr = 149,
        name = "valve.solenoid.L",
        unit = "H",
        start = 0.14,
        min = 0.0,
        exclusive_min,
        max = 1e3,
        description = "solenoid: coil inductance, constant (seed 000 eq. 2.13a)"
    )]
    pub l_coil: f64,
}

impl Solenoid {
    /// k_sol = N² μ_a A_a / 2 [N·m²/A²] (2.12d).
    pub fn k_sol(&self) -> f64 {
        self.turns * self.turns * MU_0 * self.area / 2.0
    }
    /// Pull across a gap `gap` \[m\] at current `i` \[A\]: F = M_a² μ_a A_a/(2 g²) = k_sol i²/g²
    /// \[N\] (2.10, iron reluctance neglected).
    pub fn force<T: Real>(&self, i: T, gap: T) -> T {
        i * self.k_sol() * i / (gap * gap)
    }
    /// Force constant k_f = 2N² I μ_a A_a / g0² [N/A] of the pair at bias current `i_bias` (2.11).
    pub fn k_f(&self, i_bias: f64) -> f64 {
        4.0 * self.k_sol() * i_bias / (self.g0 * self.g0)
    }
    /// Magnetic elastance k_m = k_f I / g0 [N/m], a negative spring (2.11; the seed's
    /// "k_s I/g0" is a typo, pitfall 20).
    pub fn k_m(&self, i_bias: f64) -> f64 {
        self.k_f(i_bias) * i_bias / self.g0
    }
    /// di/dt [A/s] of L di/dt + R i = V (2.13a).
    pub fn current_rate<T: Real>(&self, v: T, i: T) -> T {
        (v - i * self.r_coil) / self.l_coil
    }
    /// Largest current \[A\] at which one solenoid alone, against a spring `k_s` [N/m] and no
    /// other force, has a steady position: i_c² = 4 k_s g0³ / (27 k_sol), reached at x = g0/3
    /// (from 2.12e; beyond it the armature snaps shut, C17).
    pub fn pull_in_current(&self, k_s: f64) -> f64 {
        (4.0 * k_s * self.g0.powi(3) / (27.0 * self.k_sol())).sqrt()
    }
}

/// How the amplifier drives the two coils from the command u ∈ [−1, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Both coils biased (Fig. 2.6a): V1,2 = V_bias ± u·V_max, currents I ± i (2.11), with
    /// the valve's `v_bias`.
    BiSolenoid,
    /// One solenoid at a time (seed 000 end of §2.3, no bias heating): V1 = max(u, 0)·V_max,
    /// V2 = max(−u, 0)·V_max.
    SingleActive,
}

/// Flow-force constants (2.4, 2.6).
#[derive(Clone, Copy, Debug)]
pub struct FlowForce {
    /// Velocity coefficient C_vp of the jet (seed 000: 0.98 for rectangular ports) \[1\].
    pub c_vel: f64,
    /// Jet angle α to the spool axis \[rad\].
    pub jet_angle: f64,
    /// Damping lengths of P→A, A→T, P→B, B→T \[m\], signed: positive stabilises (fluid in the
    /// valve chamber accelerated against the spool motion). Seed 000 (2.7b): P→A negative
    /// (−x_pa), B→T positive (+x_bt); A→T and P→B likewise (2.7c).
    pub l_pa: f64,
    pub l_at: f64,
    pub l_pb: f64,
    pub l_bt: f64,
}

#[derive(Clone, Copy, Debug, Variables)]
pub struct SolenoidValve {
    #[variable(
        vr = 159,
        name = "valve.solenoid.w",
        unit = "m",
        start = 4e-3,
        min = 0.0,
        exclusive_min,
        max = 10.0,
        targets(w_a, w_b),
        description = "solenoid: port width of all four edges"
    )]
    pub stage: SpoolValve,
    #[nested]
    pub solenoid: Solenoid,
    #[internal]
    pub drive: Drive,
    /// Bias voltage on both coils of the bi-solenoid drive \[V\].
    #[variable(
        vr = 154,
        name = "valve.solenoid.V_bias",
        unit = "V",
        start = 12.0,
        min = 0.0,
        max = 1e4,
        description = "solenoid: bias voltage on both coils (seed 000 Fig. 2.6a)"
    )]
    pub v_bias: f64,
    /// Amplifier voltage at full command \[V\].
    #[variable(
        vr = 153,
        name = "valve.solenoid.V_max",
        unit = "V",
        start = 12.0,
        min = 0.0,
        exclusive_min,
        max = 1e4,
        description = "solenoid: amplifier voltage swing at full command, V_1,2 = V_bias +- u V_max"
    )]
    pub v_max: f64,
    /// Spool and armature mass m_a \[kg\].
    #[variable(
        vr = 155,
        name = "valve.solenoid.m",
        unit = "kg",
        start = 0.05,
        min = 0.0,
        exclusive_min,
        max = 100.0,
        description = "solenoid: spool and armature mass"
    )]
    pub mass: f64,
    /// Both centring springs together k_s [N/m].
    #[variable(
        vr = 156,
        name = "valve.solenoid.k_s",
        unit = "N/m",
        start = 20e3,
        min = 0.0,
        exclusive_min,
        max = 1e9,
        description = "solenoid: both centring springs together"
    )]
    pub k_s: f64,
    /// Viscous damping [N·s/m].
    #[variable(
        vr = 157,
        name = "valve.solenoid.b",
        unit = "N.s/m",
        start = 40.0,
        min = 0.0,
        max = 1e9,
        description = "solenoid: viscous damping of the spool"
    )]
    pub b: f64,
    /// Stop \[m\]; below g0 so a gap never closes.
    #[variable(
        vr = 158,
        name = "valve.solenoid.x_max",
        unit = "m",
        start = 1e-3,
        min = 0.0,
        exclusive_min,
        max = 0.1,
        description = "solenoid: spool stop (below valve.solenoid.g0)"
    )]
    pub x_max: f64,
    #[internal]
    pub flow_force: FlowForce,
    #[internal]
    pub mode: SpoolMode,
}

/// One metering edge at a state: width \[m\], opening past its lap \[m\], drop \[Pa\], the sign of
/// x that opens it, its damping length \[m\].
struct Edge<T> {
    w: f64,
    opening: T,
    dp: T,
    dir: f64,
    l_damp: f64,
}

impl Default for SolenoidValve {
    fn default() -> Self {
        SolenoidValve {
            stage: SpoolValve {
                w_a: Self::W_START,
                w_b: Self::W_START,
                overlap_pa: 0.0,
                overlap_at: 0.0,
                overlap_pb: 0.0,
                overlap_bt: 0.0,
                c_r: 3e-6,
                orifice: Orifice {
                    cd: 0.60,
                    lambda_crit: 100.0,
                    rho: Fluid::RHO_START,
                    nu: Fluid::NU_START,
                },
            },
            solenoid: Solenoid {
                turns: Solenoid::N_START,
                area: Solenoid::A_START,
                g0: Solenoid::G0_START,
                r_coil: Solenoid::R_START,
                l_coil: Solenoid::L_START,
            },
            drive: Drive::BiSolenoid,
            v_bias: Self::V_BIAS_START,
            v_max: Self::V_MAX_START,
            mass: Self::M_START,
            k_s: Self::K_S_START,
            b: Self::B_START,
            x_max: Self::X_MAX_START,
            flow_force: FlowForce {
                c_vel: 0.98,
                jet_angle: 69f64.to_radians(),
                l_pa: -0.01,
                l_at: -0.01,
                l_pb: 0.01,
                l_bt: 0.01,
            },
            mode: SpoolMode::Free,
        }
    }
}

impl SolenoidValve {
    /// Coil voltages V1, V2 \[V\] for the command u.
    pub fn voltages<T: Real>(&self, u: T) -> (T, T) {
        let u = u.clamp(-1.0, 1.0);
        let zero = T::cst(0.0);
        match self.drive {
            Drive::BiSolenoid => {
                let v_bias = self.v_bias;
                (u * self.v_max + v_bias, T::cst(v_bias) - u * self.v_max)
            }
            Drive::SingleActive => (u.max(zero) * self.v_max, (-u).max(zero) * self.v_max),
        }
    }

    /// Steady coil currents \[A\] for the command u (di/dt = 0 in 2.13a).
    pub fn steady_currents(&self, u: f64) -> (f64, f64) {
        let (v1, v2) = self.voltages(u);
        (v1 / self.solenoid.r_coil, v2 / self.solenoid.r_coil)
    }

    /// Net solenoid force \[N\]: solenoid 1 across g0 − x minus solenoid 2 across g0 + x (2.11).
    pub fn magnetic_force<T: Real>(&self, i1: T, i2: T, x: T) -> T {
        let s = &self.solenoid;
        s.force(i1, T::cst(s.g0) - x) - s.force(i2, x + s.g0)
    }

    /// Steady flow force \[N\] along +x of this valve's edges ([`steady_flow_force`]).
    pub fn steady_flow_force<T: Real>(&self, x: T, p: &Ports<T>) -> T {
        steady_flow_force(&self.stage, &self.flow_force, x, p)
    }

    /// Transient flow-force damping [N·s/m] of this valve's edges ([`transient_damping`]).
    pub fn transient_damping<T: Real>(&self, x: T, p: &Ports<T>) -> T {
        transient_damping(&self.stage, &self.flow_force, x, p)
    }

    /// Net force on the spool \[N\] at currents i1, i2, position x, velocity v (2.12a with the
    /// flow forces as F_e).
    pub fn net_force<T: Real>(&self, i1: T, i2: T, x: T, v: T, p: &Ports<T>) -> T {
        let damping = self.transient_damping(x, p) + self.b;
        self.magnetic_force(i1, i2, x) - x * self.k_s - damping * v + self.steady_flow_force(x, p)
    }

    /// Steady spool position \[m\] for the command u once the coil and spool transients have
    /// died out: the first root of the static force balance met going out from the centre
    /// (the stable branch; a single solenoid has a second, unstable one, 2.12e), or the stop
    /// if the force pushes all the way there.
    pub fn static_position(&self, u: f64, p: &Ports) -> f64 {
        let (i1, i2) = self.steady_currents(u);
        let f = |x: f64| self.net_force(i1, i2, x, 0.0, p);
        let f0 = f(0.0);
        if f0 == 0.0 {
            return 0.0;
        }
        let end = self.x_max.copysign(f0);
        // −f·sign(f0) starts negative at the centre: scan for its first sign change.
        let g = |s: f64| -f(s * end) * f0.signum();
        const SCAN: usize = 256;
        (1..=SCAN)
            .map(|k| k as f64 / SCAN as f64)
            .find(|&s| g(s) >= 0.0)
            .and_then(|s| bisect(s - 1.0 / SCAN as f64, s, g))
            .map_or(end, |s| s * end)
    }

    /// Linearised flow gain C_v [m³/(s·V·√Pa)] of (2.13b) for the biased pair at equal land
    /// drops `dp_land`: C_v = √(2/ρ) C_dp w_A k_f / [R (k_s + K_sf − k_m)] with
    /// K_sf = 2 C_dp C_vp (w_A + w_B) Δp cos α (2.4c over the two metering edges); Q_A =
    /// C_v (u V_max) √Δp.
    pub fn linear_flow_gain(&self, dp_land: f64) -> Option<f64> {
        let Drive::BiSolenoid = self.drive else {
            return None;
        };
        let v_bias = self.v_bias;
        let s = &self.solenoid;
        let i_bias = v_bias / s.r_coil;
        let (o, f) = (&self.stage.orifice, &self.flow_force);
        let k_sf = 2.0
            * o.cd
            * f.c_vel
            * (self.stage.w_a + self.stage.w_b)
            * dp_land
            * Real::cos(f.jet_angle);
        let stiffness = self.k_s + k_sf - s.k_m(i_bias);
        Some((2.0 / o.rho).sqrt() * o.cd * self.stage.w_a * s.k_f(i_bias) / (s.r_coil * stiffness))
    }
}

/// The four metering edges of `v` at spool position `x` (flow-force damping lengths from `f`).
fn edges<T: Real>(v: &SpoolValve, f: &FlowForce, x: T, p: &Ports<T>) -> [Edge<T>; 4] {
    let e = |w, opening, dp, dir, l_damp| Edge {
        w,
        opening,
        dp,
        dir,
        l_damp,
    };
    [
        e(v.w_a, x - v.overlap_pa, p.p_s - p.p_a, 1.0, f.l_pa),
        e(v.w_a, -x - v.overlap_at, p.p_a - p.p_t, -1.0, f.l_at),
        e(v.w_b, -x - v.overlap_pb, p.p_s - p.p_b, -1.0, f.l_pb),
        e(v.w_b, x - v.overlap_bt, p.p_b - p.p_t, 1.0, f.l_bt),
    ]
}

/// Steady flow force \[N\] along +x on a four-edge spool: each edge's jet momentum ρ|Q| V_j cos α
/// with V_j = C_vp √(2|Δp|/ρ) pushes towards closing that edge (2.4a); in the turbulent limit
/// 2 C_dp C_vp A Δp cos α with A = w √(s² + c_r²).
pub fn steady_flow_force<T: Real>(v: &SpoolValve, f: &FlowForce, x: T, p: &Ports<T>) -> T {
    let o = &v.orifice;
    edges(v, f, x, p)
        .iter()
        .map(|e| {
            let (area, d_h) = v.edge(e.w, e.opening);
            let q = o.flow(area, d_h, e.dp).abs();
            let v_jet = sqrt_cusp(e.dp.abs() * 2.0 / o.rho) * f.c_vel;
            q * (-e.dir * o.rho) * v_jet * Real::cos(f.jet_angle)
        })
        .fold(T::cst(-0.0), |sum, f_e| sum + f_e) // −0.0: where f64's Sum starts
}

/// Transient flow-force damping coefficient C_tf [N·s/m] of a four-edge spool, the force being
/// −C_tf·ẋ: ρL dQ/dt of each edge with dQ/dt = C_dp (dA/dx) √(2Δp/ρ) ẋ (2.6, 2.7a–b),
/// dA/dx = w s/√(s² + c_r²) of the area law (2.2a) so a closed edge adds nothing.
pub fn transient_damping<T: Real>(v: &SpoolValve, f: &FlowForce, x: T, p: &Ports<T>) -> T {
    let (o, c_r) = (&v.orifice, v.c_r);
    edges(v, f, x, p)
        .iter()
        .filter(|e| e.opening > 0.0)
        .map(|e| {
            let da_dx = e.opening * e.w / Real::hypot(e.opening, T::cst(c_r));
            da_dx * (o.cd * e.l_damp) * sqrt_cusp(e.dp.abs() * (2.0 * o.rho))
        })
        .fold(T::cst(-0.0), |sum, c| sum + c) // −0.0: where f64's Sum starts
}

/// √r of a radicand `r` ∝ |Δp| ≥ 0, its infinite slope at r = 0 taken as 0 (by hand, as the
/// chain rule would give ∞, and ∞·0 = NaN even in unseeded directions): a jet speed multiplies
/// a flow that vanishes there, so the product's true slope is 0; a damping coefficient ∝ √|Δp|
/// has a cusp there (one-sided slopes ±∞ in Δp), and 0 is what a central difference sees.
pub(super) fn sqrt_cusp<T: Real>(r: T) -> T {
    let root = r.re().sqrt();
    r.chain(root, if root > 0.0 { 0.5 / root } else { 0.0 })
}

/// The coils' RL circuits always; the spool's force balance while free, at rest on a stop.
impl ValveDynamics<4> for SolenoidValve {
    fn rhs<T: Real>(&self, u: T, p: &Ports<T>, x: &[T; 4], dx: &mut [T; 4]) {
        let (v1, v2) = self.voltages(u);
        dx[0] = self.solenoid.current_rate(v1, x[0]);
        dx[1] = self.solenoid.current_rate(v2, x[1]);
        (dx[2], dx[3]) = match self.mode {
            SpoolMode::Free => (x[3], self.net_force(x[0], x[1], x[2], x[3], p) / self.mass),
            SpoolMode::AtMax | SpoolMode::AtMin => (T::cst(0.0), T::cst(0.0)),
        };
    }
    fn flows<T: Real>(&self, x: &[T; 4], p: &Ports<T>) -> PortFlows<T> {
        main_stage_flows(&self.stage, x[2], p)
    }
}

impl ValveModel<4> for SolenoidValve {
    type Mode = SpoolMode;
    fn mode(&self) -> SpoolMode {
        self.mode
    }
    fn rest(&self, p: &Ports) -> [f64; 4] {
        let (i1, i2) = self.steady_currents(0.0);
        [i1, i2, self.static_position(0.0, p), 0.0]
    }
    fn scale(&self) -> [f64; 4] {
        let i = self.v_max / self.solenoid.r_coil;
        let omega = (self.k_s / self.mass).sqrt();
        [i, i, self.x_max, self.x_max * omega]
    }
    fn events(&self, _: f64, _: f64, p: &Ports, x: &[f64; 4], g: &mut dyn FnMut(f64)) {
        let force_at = |x_s: f64| self.net_force(x[0], x[1], x_s, 0.0, p);
        stop_events(self.mode, x[2], self.x_max, force_at, g);
    }
    fn settle(&mut self, _: f64, _: f64, p: &Ports, x: &mut [f64; 4]) -> bool {
        let before = self.mode;
        let (i_1, i_2) = (x[0], x[1]);
        let (mut x_s, mut v_s) = (x[2], x[3]);
        self.mode = stop_settle(self.mode, &mut x_s, &mut v_s, self.x_max, |s| {
            self.net_force(i_1, i_2, s, 0.0, p)
        });
        (x[2], x[3]) = (x_s, v_s);
        self.mode != before
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::valves::ad_check::check_jacobian;

    #[test]
    fn c15_force_law_scales_with_current_squared_and_inverse_gap_squared() {
        let s = SolenoidValve::default().solenoid;
        let k = s.turns * s.turns * MU_0 * s.area / 2.0;
        assert!((s.k_sol() / k - 1.0).abs() < 1e-15);
        let f = s.force(0.3, 2e-3);
        // M_a = N i across the gap: F = M_a² μ A /(2 g²) (2.10).
        let m_a = s.turns * 0.3;
        assert!((f / (m_a * m_a * MU_0 * s.area / (2.0 * 4e-6)) - 1.0).abs() < 1e-12);
        assert!((s.force(0.6, 2e-3) / f - 4.0).abs() < 1e-12);
        assert!((s.force(0.3, 1e-3) / f - 4.0).abs() < 1e-12);
    }

    #[test]
    fn dual_jacobian_matches_central_differences() {
        // Smooth pieces (no point within a step of a kink): the differences' truncation and
        // rounding set the bound, 1e-6 of the row's largest entry.
        const TOL: f64 = 1e-6;
        // At Δp = 0 the orifice law has a Δp·|Δp| term, whose central difference is off by
        // O(step) (≈ 5e-5 here with a 1 Pa step): the bound there is the differences'.
        const TOL_ZERO_DROP: f64 = 1e-4;
        let ports = |p_a, p_b| Ports {
            p_s: 21e6,
            p_t: 1e5,
            p_a,
            p_b,
        };
        let mut v = SolenoidValve::default();
        let scale = v.scale();
        let check = |v: &SolenoidValve, label, u, p, x, tol| {
            check_jacobian::<_, 4, 9>(v, label, u, p, x, scale, tol);
        };
        let x = [0.7, 0.3, 0.4e-3, 0.05];
        check(&v, "free mid-stroke", 0.3, ports(9e6, 7e6), x, TOL);
        // 2 µm open with a 3 µm clearance: the edges' laminar region.
        let x = [0.51, 0.49, 2e-6, -0.01];
        check(&v, "at an edge", 0.02, ports(9e6, 7e6), x, TOL);
        // Overrunning load: P→A and B→T, both open, flow backwards.
        let x = [0.2, 0.8, 0.3e-3, -0.1];
        check(&v, "reversed", -0.5, ports(22e6, 0.5e5), x, TOL);
        // P→A open at zero drop, where its flow reverses: the flow forces' √|Δp| cusp (slope
        // taken as 0, as the symmetric difference sees it) must not make the Jacobian NaN.
        check(&v, "zero drop", -0.5, ports(21e6, 0.5e5), x, TOL_ZERO_DROP);
        v.mode = SpoolMode::AtMin;
        v.drive = Drive::SingleActive;
        let x = [0.0, 0.4, -1e-3, 0.0];
        check(&v, "on the stop", -0.8, ports(9e6, 7e6), x, TOL);
    }
}
