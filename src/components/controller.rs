//! Position controllers (seed 000 §2.4–2.5): the seed's feedforward + PID on the LVDT
//! position, and a plain PI whose output is a spool-position demand (the Hopsan-style loop).
//!
//! Commands are normalised valve commands u ∈ [−1, 1] (the seed's voltage V scaled so that
//! u = 1 is full opening). Both loops clamp their integrator while the output is saturated
//! and the error would drive it further (anti-windup by conditional integration).

use crate::ad::Real;
/// Second-order, critically damped state-variable filter on the position demand: gives the
/// smooth y_d, v_d = ẏ_d (2.14a) and a_d = ÿ_d (2.14b) the feedforward needs.
use fmu_derive::Variables;

#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct ReferenceFilter {
    /// Natural frequency ω_f [rad/s].
    #[variable(
        vr = 64,
        name = "control.omega_ref",
        unit = "rad/s",
        start = 20.0,
        min = 0.0,
        exclusive_min,
        max = 1e5,
        description = "pid_feedforward: natural frequency of the critically damped demand filter giving y_d, v_d, a_d"
    )]
    pub omega: f64,
}

impl ReferenceFilter {
    /// a_d = ω_f² (y_ref − y_d) − 2 ω_f v_d [m/s²].
    pub fn acceleration<T: Real>(&self, y_ref: T, y_d: T, v_d: T) -> T {
        (y_ref - y_d) * (self.omega * self.omega) - v_d * (2.0 * self.omega)
    }
}

/// The feedforward of seed 000 eq. 2.21a,b: the command that moves the piston at v_d with
/// acceleration a_d for incompressible oil and an ideal valve, given a model of the load.
#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct Feedforward {
    /// Piston areas A_a1 (cap), A_a2 (rod) \[m²\].
    #[internal]
    pub a_a: f64,
    #[internal]
    pub a_b: f64,
    /// Valve gains C_vA, C_vB: Q = C_v u sqrt(Δp) [m³/(s·Pa^½)].
    #[internal]
    pub cv_a: f64,
    #[internal]
    pub cv_b: f64,
    /// The controller's model of the moving mass \[kg\], viscous friction [N·s/m] and
    /// friction level F0 \[N\] (eq. 2.17).
    #[variable(
        vr = 65,
        name = "control.ff_m",
        unit = "kg",
        start = 100.0,
        min = 0.0,
        max = 1e9,
        description = "pid_feedforward: the feedforward's model of the moving mass"
    )]
    pub m: f64,
    #[variable(
        vr = 66,
        name = "control.ff_b",
        unit = "N.s/m",
        start = 2000.0,
        min = 0.0,
        max = 1e9,
        description = "pid_feedforward: the feedforward's model of the viscous friction"
    )]
    pub b: f64,
    #[variable(
        vr = 67,
        name = "control.ff_F0",
        unit = "N",
        start = 400.0,
        min = 0.0,
        max = 1e9,
        description = "pid_feedforward: the feedforward's friction level F0 (seed 000 eq. 2.17)"
    )]
    pub f0: f64,
}

impl Feedforward {
    /// S = A_a1³/C_vA² + A_a2³/C_vB² (seed 000 §2.4).
    pub fn s(&self) -> f64 {
        self.a_a.powi(3) / (self.cv_a * self.cv_a) + self.a_b.powi(3) / (self.cv_b * self.cv_b)
    }

    /// V_f \[1\] for demand velocity v_d [m/s] and acceleration a_d [m/s²] against supply p_p,
    /// tank p_t \[Pa\] and the load f_l \[N\] (+ opposing extension; the seed's k_s y_d). Eq. 2.21a
    /// for v_d ≥ 0, eq. 2.21b (with the "+" of seed-models.md pitfall 9) for v_d < 0. A demand
    /// the supply cannot drive saturates at full opening in the direction of v_d.
    pub fn command<T: Real>(&self, v_d: T, a_d: T, p_p: T, p_t: T, f_l: T) -> T {
        if v_d == 0.0 {
            return T::cst(0.0);
        }
        let load = a_d * self.m + v_d * self.b + f_l;
        let den = if v_d > 0.0 {
            p_p * self.a_a - p_t * self.a_b - (load + self.f0)
        } else {
            p_p * self.a_b - p_t * self.a_a + (load - self.f0)
        };
        if den <= 0.0 {
            return v_d.signum();
        }
        (v_d * (T::cst(self.s()) / den).sqrt()).clamp(-1.0, 1.0)
    }
}

/// PID feedback (eq. 2.15b) V_b = k_p e + k_i ∫e + k_d ė on e = y_d − y (2.15c).
#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct Pid {
    /// Gains [1/m], [1/(m·s)], [s/m].
    #[variable(
        vr = 60,
        name = "control.kp",
        unit = "1/m",
        start = 20.0,
        description = "pid_feedforward: proportional gain, valve command per metre of error"
    )]
    pub kp: f64,
    #[variable(
        vr = 61,
        name = "control.ki",
        unit = "1/(m.s)",
        start = 0.0,
        description = "pid_feedforward: integral gain"
    )]
    pub ki: f64,
    #[variable(
        vr = 62,
        name = "control.kd",
        unit = "s/m",
        start = 0.0,
        description = "pid_feedforward: derivative gain, on the error rate v_d - v"
    )]
    pub kd: f64,
}

/// A saturating output u = clip(raw, −limit, limit) and the integrator rate that keeps it
/// from winding up: de_int/dt = e, except 0 while saturated with e pushing further out.
pub fn saturate_with_anti_windup<T: Real>(raw: T, limit: f64, e: T, integrating: bool) -> (T, T) {
    let u = raw.clamp(-limit, limit);
    let pushing_out = e.re() * raw.re().signum() > 0.0;
    let winding = (raw > limit || raw < -limit) && pushing_out;
    let rate = if integrating && !winding {
        e
    } else {
        T::cst(0.0)
    };
    (u, rate)
}

impl Pid {
    /// The unsaturated command V_f + V_b \[1\]; the model clips it to ±1 with
    /// [`saturate_with_anti_windup`] (and watches the limit as an event indicator).
    pub fn raw<T: Real>(&self, v_f: T, e: T, e_int: T, e_dot: T) -> T {
        v_f + e * self.kp + e_int * self.ki + e_dot * self.kd
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ff() -> Feedforward {
        Feedforward {
            a_a: 3e-3,
            a_b: 2e-3,
            cv_a: 1e-5,
            cv_b: 0.7e-5,
            m: 100.0,
            b: 2000.0,
            f0: 300.0,
        }
    }

    #[test]
    fn c21_feedforward_reproduces_the_steady_orifice_flows() {
        // Apply V_f and check the force balance of the turbulent valve (2.16a, 2.5a).
        let f = ff();
        let (pp, pt, fl) = (21e6, 1e5, 4000.0);
        for v_d in [0.05, 0.2, -0.05, -0.2] {
            let v = f.command(v_d, 0.0, pp, pt, fl);
            assert!(v * v_d > 0.0 && v.abs() < 1.0);
            let (p1, p2) = if v_d > 0.0 {
                (
                    pp - (v_d * f.a_a / (f.cv_a * v)).powi(2),
                    pt + (v_d * f.a_b / (f.cv_b * v)).powi(2),
                )
            } else {
                (
                    pt + (v_d * f.a_a / (f.cv_a * v)).powi(2),
                    pp - (v_d * f.a_b / (f.cv_b * v)).powi(2),
                )
            };
            let force = p1 * f.a_a - p2 * f.a_b;
            let needed = f.b * v_d + fl + f.f0 * v_d.signum();
            assert!(
                (force - needed).abs() < 1e-6 * pp * f.a_a,
                "v_d {v_d}: {force} vs {needed}"
            );
        }
        // Faster than full opening can drive, or a load the supply cannot move: saturated.
        assert_eq!(f.command(20.0, 0.0, pp, pt, fl), 1.0);
        assert_eq!(f.command(0.01, 0.0, pp, pt, 1e5), 1.0);
        assert_eq!(f.command(-0.01, 0.0, pp, pt, -1e5), -1.0);
    }

    #[test]
    fn anti_windup_holds_the_integrator_only_when_pushing_outward() {
        assert_eq!(saturate_with_anti_windup(1.5, 1.0, 0.1, true), (1.0, 0.0));
        assert_eq!(saturate_with_anti_windup(1.5, 1.0, -0.1, true), (1.0, -0.1));
        assert_eq!(
            saturate_with_anti_windup(-2.0, 1.0, -0.1, true),
            (-1.0, 0.0)
        );
        assert_eq!(saturate_with_anti_windup(0.5, 1.0, 0.1, true), (0.5, 0.1));
    }
}
