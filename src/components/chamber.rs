//! Cylinder chamber: pressure build-up (seed 000 eq. 2.1b,c) in a liquid carrying free air,
//! which gives the physical cavitation floor.
//!
//! Per unit reference volume the mixture occupies ϑ(p) = (1 − ε) e^{−(p − p0)/β} + ε p0/p
//! (liquid of bulk modulus β plus an isothermal air fraction ε at p0). The effective bulk
//! modulus β_e = −ϑ / (dϑ/dp) equals β for ε = 0; below sqrt(ε p0 β) it falls as p²/(ε p0), and
//! as p → 0 it tends to p, so a chamber being emptied approaches 0 Pa (absolute) without ever
//! reaching it: the void fills with air.

/// Reference pressure p0 of the air fraction: atmosphere [Pa].
pub const P_AIR_REF_PA: f64 = 1e5;

#[derive(Clone, Copy, Debug)]
pub struct Fluid {
    /// Bulk modulus of the air-free liquid β [Pa].
    pub beta: f64,
    /// Free-air volume fraction ε at `P_AIR_REF_PA` [1].
    pub air_fraction: f64,
}

impl Fluid {
    /// Effective bulk modulus β_e(p) [Pa] of the liquid–air mixture at absolute pressure p.
    pub fn effective_bulk_modulus(&self, p_pa: f64) -> f64 {
        // Guards trial states of the integrator; accepted states always have p > 0.
        let p = p_pa.max(1e-6);
        let liquid = (1.0 - self.air_fraction) * (-(p - P_AIR_REF_PA) / self.beta).exp();
        let air = self.air_fraction * P_AIR_REF_PA / p;
        (liquid + air) / (liquid / self.beta + air / p)
    }

    /// dp/dt [Pa/s] of a chamber of volume `v_m3` receiving the net flow `q_net` [m³/s]
    /// (valve inflow minus the volume swept by the piston minus leakage out, eq. 2.1b,c).
    pub fn pressure_rate(&self, p_pa: f64, v_m3: f64, q_net_m3s: f64) -> f64 {
        self.effective_bulk_modulus(p_pa) * q_net_m3s / v_m3
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c1_blocked_piston_compressibility() {
        // dP/dt = β Q / V (eq. 2.1b with ẏ = 0), exact as the air fraction vanishes.
        let f = Fluid {
            beta: 1.4e9,
            air_fraction: 1e-12,
        };
        let (v, q, p) = (2e-4 + 3e-3 * 0.1, 1e-4, 10e6);
        let rate = f.pressure_rate(p, v, q);
        assert!((rate / (1.4e9 * q / v) - 1.0).abs() < 1e-9, "{rate}");
    }

    #[test]
    fn air_softens_the_fluid_only_at_low_pressure_and_gives_a_floor() {
        let f = Fluid {
            beta: 1e9,
            air_fraction: 1e-5,
        };
        assert!((f.effective_bulk_modulus(20e6) / 1e9 - 1.0).abs() < 1e-3);
        assert!(f.effective_bulk_modulus(1e5) < 0.95e9);
        // Below sqrt(ε p0 β) ≈ 3e4 Pa the air's compressibility takes over: β_e ≈ p²/(ε p0).
        let soft = f.effective_bulk_modulus(1e3);
        assert!((soft / (1e3f64.powi(2) / 1.0) - 1.0).abs() < 0.01, "{soft}");
        // Near vacuum the air fills the chamber and β_e → p: p decays, never crosses 0.
        for p in [1e-4, 1e-6] {
            assert!((f.effective_bulk_modulus(p) / p - 1.0).abs() < 1e-3);
        }
    }
}
