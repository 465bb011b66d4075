//! Sharp-edged orifice with a flow-number discharge coefficient (seed 002 eq. 26–28).
//!
//! The turbulent law Q = C_d A sqrt(2 Δp / ρ) has an infinite slope at Δp = 0. Seed 002 makes
//! the discharge coefficient a function of the flow number λ = d_h sqrt(2|Δp|/ρ) / ν:
//! C_q = C_d tanh(2 λ / λ_crit). Below λ_crit the flow is laminar (Q ∝ Δp), above it turbulent,
//! so dQ/dΔp stays finite and the transition follows the physics of the edge, not a fixed
//! pressure.

use crate::ad::Real;
use fmu_derive::Variables;

/// Fluid and edge constants of an orifice.
#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct Orifice {
    /// Turbulent discharge coefficient C_d (seed 002 C_tu = 0.7, seed 000 C_dp = 0.60) \[1\].
    #[variable(
        vr = 19,
        name = "valve.Cd",
        unit = "1",
        start = 0.61,
        min = 0.0,
        exclusive_min,
        max = 1.0,
        description = "turbulent discharge coefficient (seed 002 eq. 28 C_tu)"
    )]
    pub cd: f64,
    /// Critical flow number λ_crit (seed 002: 100) \[1\].
    #[variable(
        vr = 20,
        name = "valve.lambda_crit",
        unit = "1",
        start = 100.0,
        min = 0.0,
        exclusive_min,
        max = 1e6,
        description = "critical flow number of the laminar-turbulent transition (seed 002 eq. 28)"
    )]
    pub lambda_crit: f64,
    /// Density ρ [kg/m³].
    #[internal]
    pub rho: f64,
    /// Kinematic viscosity ν [m²/s] (seed 002's "η"; pitfall 16 of seed-models.md).
    #[internal]
    pub nu: f64,
}

impl Orifice {
    /// Volume flow [m³/s] from upstream to downstream through `area` \[m²\] with hydraulic
    /// diameter `d_h` \[m\] under `dp` = p_up − p_down \[Pa\]; negative when the flow reverses.
    /// Its partial derivatives are formed by hand: through √|Δp| the chain rule would give
    /// 0·∞ at Δp = 0, where the true slope is the finite laminar conductance.
    pub fn flow<T: Real>(&self, area_m2: T, d_h_m: T, dp_pa: T) -> T {
        self.law().flow(area_m2, d_h_m, dp_pa)
    }

    /// The constants of [`Self::flow`] formed once, for a valve whose edges share them.
    pub fn law(&self) -> OrificeLaw {
        let sqrt_2_over_rho = (2.0 / self.rho).sqrt();
        OrificeLaw {
            o: *self,
            sqrt_2_over_rho,
            z_per_dh: 2.0 * sqrt_2_over_rho / (self.nu * self.lambda_crit),
        }
    }

    /// dQ/dΔp at Δp → 0 [m³/(s·Pa)]: the laminar limit C_d (2 d_h / (ν λ_crit)) A (2/ρ).
    pub fn laminar_conductance(&self, area_m2: f64, d_h_m: f64) -> f64 {
        self.cd * 2.0 * d_h_m / (self.nu * self.lambda_crit) * area_m2 * 2.0 / self.rho
    }
}

/// An [`Orifice`] with the constants of its flow law formed: the flow then divides only
/// inside the tanh (the divisions' latency lay on the path of every edge's flow).
#[derive(Clone, Copy, Debug)]
pub struct OrificeLaw {
    o: Orifice,
    /// sqrt(2/ρ): the Bernoulli velocity per sqrt(Pa) [m/s/√Pa].
    sqrt_2_over_rho: f64,
    /// 2 λ/λ_crit per d_h sqrt|Δp|: 2 sqrt(2/ρ)/(ν λ_crit) [1/(m √Pa)].
    z_per_dh: f64,
}

impl OrificeLaw {
    /// [`Orifice::flow`].
    pub fn flow<T: Real>(&self, area_m2: T, d_h_m: T, dp_pa: T) -> T {
        let o = &self.o;
        let (area, d_h, dp) = (area_m2.re(), d_h_m.re(), dp_pa.re());
        if area <= 0.0 {
            return T::cst(0.0);
        }
        let root_dp = dp.abs().sqrt();
        let vel = self.sqrt_2_over_rho * root_dp; // Bernoulli velocity [m/s]
                                                  // 2 λ/λ_crit with the flow number λ = d_h v/ν (eq. 27).
        let z = self.z_per_dh * d_h * root_dp;
        let th = tanh_nonneg(z);
        let cq = o.cd * th; // eq. 28
        let q = (cq * area * vel).copysign(dp);
        // Q = C_d A sgn(Δp) tanh(k v) v with k = 2 d_h / (ν λ_crit) and v = sqrt(2|Δp|/ρ):
        // ∂Q/∂Δp = C_d A (tanh(k v)/v + k sech²(k v)) / ρ, finite (2 C_d A k / ρ) at v = 0.
        T::lin_with(q, [area_m2, d_h_m, dp_pa], || {
            let k = 2.0 * d_h / (o.nu * o.lambda_crit);
            let sech2 = 1.0 - th * th;
            let th_over_v = if z < 1e-4 {
                k * (1.0 - z * z / 3.0)
            } else {
                th / vel
            };
            let dq_ddp = o.cd * area * (th_over_v + k * sech2) / o.rho;
            let dz_ddh = 2.0 * vel / (o.nu * o.lambda_crit);
            let dq_ddh = (o.cd * area * sech2 * dz_ddh * vel).copysign(dp);
            [q / area, dq_ddh, dq_ddp]
        })
    }
}

/// tanh z for z ≥ 0 within a few units in the last place, without libm's expm1: its Taylor
/// polynomial through z¹³ up to z = 0.1 (the first omitted term is below 2e-17 of the sum),
/// (1 − e^{−2z})/(1 + e^{−2z}) from there (one `exp`, no cancellation worse than 1 − e^{−0.2}),
/// and exactly 1 beyond z ≈ 19.06, where tanh rounds to 1.
fn tanh_nonneg(z: f64) -> f64 {
    // (−1)^k 2^{2k+2} (2^{2k+2} − 1) B_{2k+2} / (2k+2)!, k = 0 … 6.
    const TAYLOR: [f64; 7] = [
        1.0,
        -1.0 / 3.0,
        2.0 / 15.0,
        -17.0 / 315.0,
        62.0 / 2835.0,
        -1382.0 / 155_925.0,
        21_844.0 / 6_081_075.0,
    ];
    if z > 20.0 {
        1.0
    } else if z > 0.1 {
        let t = Real::exp(-2.0 * z);
        (1.0 - t) / (1.0 + t)
    } else {
        let z2 = z * z;
        z * TAYLOR.iter().rev().fold(0.0, |acc, &c| acc * z2 + c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cheaper_tanh_is_libms_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for k in 0..=20_000 {
            let z = 30.0 * (k as f64 / 20_000.0).powi(2);
            let (a, b) = (tanh_nonneg(z), z.tanh());
            worst = worst.max(if b == 0.0 {
                a.abs()
            } else {
                (a / b - 1.0).abs()
            });
        }
        assert!(worst < 1e-15, "{worst}");
        assert_eq!(tanh_nonneg(19.1), 19.1f64.tanh());
    }

    const O: Orifice = Orifice {
        cd: 0.6,
        lambda_crit: 100.0,
        rho: 870.0,
        nu: 4.6e-5,
    };

    #[test]
    fn turbulent_limit_is_the_square_root_law() {
        // Large opening and drop: tanh → 1, Q = C_d A sqrt(2Δp/ρ) (seed 000 eq. 2.2d, C5).
        let (a, dh, dp) = (1e-5, 1e-3, 1e7);
        let q = O.flow(a, dh, dp);
        let turbulent = 0.6 * a * (2.0 * dp / 870.0f64).sqrt();
        assert!((q / turbulent - 1.0).abs() < 1e-9, "{q} vs {turbulent}");
        // 4x the drop gives 2x the flow.
        assert!((O.flow(a, dh, 4.0 * dp) / q - 2.0).abs() < 1e-9);
    }

    #[test]
    fn laminar_limit_has_a_finite_slope_and_is_odd() {
        let (a, dh) = (1e-8, 2e-6);
        let g = O.laminar_conductance(a, dh);
        for dp in [1e-3, 1.0, 10.0] {
            let q = O.flow(a, dh, dp);
            assert!(
                (q / (g * dp) - 1.0).abs() < 1e-3,
                "dp {dp}: {q} vs {}",
                g * dp
            );
            assert_eq!(O.flow(a, dh, -dp), -q);
        }
        assert_eq!(O.flow(a, dh, 0.0), 0.0);
        assert_eq!(O.flow(0.0, dh, 1e6), 0.0);
    }
}
