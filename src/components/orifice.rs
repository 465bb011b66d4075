//! Sharp-edged orifice with a flow-number discharge coefficient (seed 002 eq. 26–28).
//!
//! The turbulent law Q = C_d A sqrt(2 Δp / ρ) has an infinite slope at Δp = 0. Seed 002 makes
//! the discharge coefficient a function of the flow number λ = d_h sqrt(2|Δp|/ρ) / ν:
//! C_q = C_d tanh(2 λ / λ_crit). Below λ_crit the flow is laminar (Q ∝ Δp), above it turbulent,
//! so dQ/dΔp stays finite and the transition follows the physics of the edge, not a fixed
//! pressure.

/// Fluid and edge constants of an orifice.
#[derive(Clone, Copy, Debug)]
pub struct Orifice {
    /// Turbulent discharge coefficient C_d (seed 002 C_tu = 0.7, seed 000 C_dp = 0.60) [1].
    pub cd: f64,
    /// Critical flow number λ_crit (seed 002: 100) [1].
    pub lambda_crit: f64,
    /// Density ρ [kg/m³].
    pub rho: f64,
    /// Kinematic viscosity ν [m²/s] (seed 002's "η"; pitfall 16 of seed-models.md).
    pub nu: f64,
}

impl Orifice {
    /// Volume flow [m³/s] from upstream to downstream through `area` [m²] with hydraulic
    /// diameter `d_h` [m] under `dp` = p_up − p_down [Pa]; negative when the flow reverses.
    pub fn flow(&self, area_m2: f64, d_h_m: f64, dp_pa: f64) -> f64 {
        if area_m2 <= 0.0 {
            return 0.0;
        }
        let vel = (2.0 * dp_pa.abs() / self.rho).sqrt(); // Bernoulli velocity [m/s]
        let lambda = d_h_m * vel / self.nu; // eq. 27
        let cq = self.cd * (2.0 * lambda / self.lambda_crit).tanh(); // eq. 28
        (cq * area_m2 * vel).copysign(dp_pa)
    }

    /// dQ/dΔp at Δp → 0 [m³/(s·Pa)]: the laminar limit C_d (2 d_h / (ν λ_crit)) A (2/ρ).
    pub fn laminar_conductance(&self, area_m2: f64, d_h_m: f64) -> f64 {
        self.cd * 2.0 * d_h_m / (self.nu * self.lambda_crit) * area_m2 * 2.0 / self.rho
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
