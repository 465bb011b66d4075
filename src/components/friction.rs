//! Piston friction: Tustin/Stribeck law (seed 000 eq. 2.1e) while sliding, and the
//! set-valued static friction of a stuck piston (seed 003 eq. 3,3: −F_s ≤ F ≤ F_s at ẏ = 0).

use crate::ad::Real;
use fmu_derive::Variables;

#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct Friction {
    /// Static (breakaway) friction F0 \[N\].
    #[variable(
        vr = 34,
        name = "friction.F_s",
        unit = "N",
        start = 400.0,
        min = 0.0,
        max = 1e9,
        description = "static (breakaway) friction F0 of seed 000 eq. 2.1e; the piston sticks while the net force stays within it"
    )]
    pub f_s: f64,
    /// Coulomb friction F_c ≤ F_s \[N\].
    #[variable(
        vr = 35,
        name = "friction.F_c",
        unit = "N",
        start = 250.0,
        min = 0.0,
        max = 1e9,
        description = "Coulomb friction (at most friction.F_s)"
    )]
    pub f_c: f64,
    /// Stribeck velocity v_s [m/s].
    #[variable(
        vr = 36,
        name = "friction.v_s",
        unit = "m/s",
        start = 0.02,
        min = 1e-5,
        max = 100.0,
        description = "Stribeck velocity (at least 10 um/s: below that the Stribeck curve is a step, resolved only at enormous cost)"
    )]
    pub v_s: f64,
    /// Viscous coefficient α_v [N·s/m].
    #[variable(
        vr = 37,
        name = "friction.b",
        unit = "N.s/m",
        start = 2000.0,
        min = 0.0,
        max = 1e9,
        description = "viscous friction coefficient"
    )]
    pub b: f64,
}

impl Friction {
    /// True when there is a friction discontinuity at v = 0 (and so stick-slip).
    pub fn has_stiction(&self) -> bool {
        self.f_s > 0.0 || self.f_c > 0.0
    }

    /// Sliding friction \[N\] opposing motion in direction `dir` (±1; the sign of v except at
    /// the instant of breakaway, where v = 0): F = dir (F_c + (F_s − F_c) e^{−(v/v_s)²}) + b v.
    pub fn sliding<T: Real>(&self, v: T, dir: f64) -> T {
        let r = v / self.v_s;
        let r2 = r * r;
        // No Stribeck term, or one below e^{−50} ≈ 2e-22 of F_s − F_c: no exponential.
        if self.f_s == self.f_c || r2.re() > 50.0 {
            return T::cst(self.f_c * dir) + v * self.b;
        }
        (Real::exp(-r2) * (self.f_s - self.f_c) + self.f_c) * dir + v * self.b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c4_tustin_friction() {
        let f = Friction {
            f_s: 400.0,
            f_c: 250.0,
            v_s: 0.02,
            b: 2000.0,
        };
        // F(0+) = F0, odd in v.
        assert_eq!(f.sliding(0.0, 1.0), 400.0);
        for v in [1e-4, 0.01, 0.3] {
            assert_eq!(f.sliding(-v, -1.0), -f.sliding(v, 1.0));
        }
        // F(v_s) = F_c + (F0 − F_c)/e + α_v v_s.
        let e = std::f64::consts::E;
        assert!((f.sliding(0.02, 1.0) - (250.0 + 150.0 / e + 2000.0 * 0.02)).abs() < 1e-9);
        // v ≫ v_s: F → F_c + α_v v.
        assert!((f.sliding(1.0, 1.0) - (250.0 + 2000.0)).abs() < 1e-9);
        // Stribeck dip with small viscous friction: decreasing between 0 and ~v_s.
        let dry = Friction { b: 10.0, ..f };
        assert!(dry.sliding(0.01, 1.0) < dry.sliding(0.001, 1.0));
        assert!(dry.sliding(0.02, 1.0) < dry.sliding(0.01, 1.0));
    }
}
