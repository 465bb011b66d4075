//! Pressure-relief valve (seed 000 §2.6): closed below its cracking pressure; above it the
//! poppet opens, with first-order lag τ, to pass k (p − p_crack): the straight pressure–flow
//! characteristic a datasheet gives (cracking pressure and gradient).

use crate::ad::Real;
use fmu_derive::Variables;

#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct ReliefValve {
    /// Cracking pressure \[Pa\].
    #[variable(
        vr = 57,
        name = "relief.p_crack",
        unit = "Pa",
        start = 22e6,
        min = 0.0,
        exclusive_min,
        max = 1e9,
        description = "cracking pressure of the relief valve (pump supply models)"
    )]
    pub p_crack: f64,
    /// Pressure–flow gradient above cracking [m³/(s·Pa)].
    #[variable(
        vr = 58,
        name = "relief.k",
        unit = "m3/(s.Pa)",
        start = 1.25e-9,
        min = 0.0,
        exclusive_min,
        max = 1e-3,
        description = "pressure-flow gradient of the relief valve above cracking"
    )]
    pub gradient: f64,
    /// Opening time constant \[s\].
    #[variable(
        vr = 59,
        name = "relief.tau",
        unit = "s",
        start = 1e-3,
        min = 0.0,
        exclusive_min,
        max = 10.0,
        description = "opening time constant of the relief valve"
    )]
    pub tau: f64,
}

impl ReliefValve {
    /// Opening state s \[Pa\]: the overpressure the poppet has followed so far. ds/dt [Pa/s].
    pub fn opening_rate<T: Real>(&self, s_pa: T, p_pa: T) -> T {
        ((p_pa - self.p_crack).max(T::cst(0.0)) - s_pa) / self.tau
    }

    /// Flow to tank [m³/s] at opening s: k·s, but never more than the gradient times the drop
    /// across the valve (continuous in p: a poppet still open as p falls to the tank
    /// pressure passes less and less, and cannot pump backwards).
    pub fn flow<T: Real>(&self, s_pa: T, p_pa: T, p_tank_pa: T) -> T {
        s_pa.min(p_pa - p_tank_pa).max(T::cst(0.0)) * self.gradient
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

    #[test]
    fn flow_is_continuous_as_the_supply_falls_to_the_tank_pressure() {
        // A tank pressure above cracking must not make the flow jump at p = p_T (fuzzing
        // found the supply volume chattering there).
        let r = ReliefValve {
            p_crack: 20e6,
            gradient: 1e-9,
            tau: 1e-3,
        };
        let (s, p_t) = (2e6, 30e6);
        assert_eq!(r.flow(s, p_t, p_t), 0.0);
        assert!((r.flow(s, p_t + 1.0, p_t) - 1e-9).abs() < 1e-21);
        assert_eq!(r.flow(s, p_t - 1.0, p_t), 0.0);
        assert_eq!(r.flow(s, p_t + 3e6, p_t), 1e-9 * s);
    }
}
