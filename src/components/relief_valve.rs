//! Pressure-relief valve (seed 000 §2.6): closed below its cracking pressure; above it the
//! poppet opens, with first-order lag τ, to pass k (p − p_crack): the straight pressure–flow
//! characteristic a datasheet gives (cracking pressure and gradient).

#[derive(Clone, Copy, Debug)]
pub struct ReliefValve {
    /// Cracking pressure [Pa].
    pub p_crack: f64,
    /// Pressure–flow gradient above cracking [m³/(s·Pa)].
    pub gradient: f64,
    /// Opening time constant [s].
    pub tau: f64,
}

impl ReliefValve {
    /// Opening state s [Pa]: the overpressure the poppet has followed so far. ds/dt [Pa/s].
    pub fn opening_rate(&self, s_pa: f64, p_pa: f64) -> f64 {
        ((p_pa - self.p_crack).max(0.0) - s_pa) / self.tau
    }

    /// Flow to tank [m³/s] at opening s; zero once the upstream pressure no longer exceeds
    /// the tank's (a poppet cannot pump backwards).
    pub fn flow(&self, s_pa: f64, p_pa: f64, p_tank_pa: f64) -> f64 {
        if p_pa <= p_tank_pa {
            0.0
        } else {
            self.gradient * s_pa.max(0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_characteristic_is_crack_plus_gradient() {
        // Benchmark valve: cracks at 20 MPa, passes 7.958e-3 m³/s at about 21.8 MPa.
        let r = ReliefValve {
            p_crack: 20e6,
            gradient: 7.958e-3 / 1.8e6,
            tau: 1e-3,
        };
        let p = 21.8e6;
        let s_steady = 1.8e6;
        assert_eq!(r.opening_rate(s_steady, p), 0.0);
        assert!((r.flow(s_steady, p, 1e5) - 7.958e-3).abs() < 1e-12);
        assert_eq!(r.opening_rate(0.0, 19e6), 0.0);
        assert!(r.opening_rate(1e5, 19e6) < 0.0, "closes below cracking");
    }
}
