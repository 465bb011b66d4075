//! Pumps (seed 000 §2.6): a fixed-displacement pump whose flow falls with pressure through
//! volumetric leakage, and a pressure-compensated variable-displacement pump whose
//! compensator strokes the displacement from full at the cut-in pressure to zero at cut-off.

use crate::ad::Real;

#[derive(Clone, Copy, Debug)]
pub struct Pump {
    /// Displacement per revolution at full stroke [m³/rev].
    pub displacement: f64,
    /// Shaft speed [rev/s].
    pub speed: f64,
    /// Volumetric (leakage) loss coefficient [m³/(s·Pa)].
    pub c_leak: f64,
}

impl Pump {
    /// Delivered flow [m³/s] at stroke fraction `stroke` ∈ [0, 1] against the pressure rise
    /// `dp` = p_out − p_in \[Pa\]: Q = ε D n − C_leak Δp (the ideal pump has C_leak = 0).
    pub fn flow<T: Real>(&self, stroke: T, dp_pa: T) -> T {
        stroke * self.displacement * self.speed - dp_pa * self.c_leak
    }
}

/// The pressure compensator of a variable-displacement pump.
#[derive(Clone, Copy, Debug)]
pub struct Compensator {
    /// Pressure up to which the pump runs at full displacement \[Pa\].
    pub p_cut_in: f64,
    /// Pressure at which the displacement reaches zero \[Pa\].
    pub p_cut_off: f64,
    /// Time constant of the stroking (swash-plate) dynamics \[s\].
    pub tau: f64,
}

impl Compensator {
    /// Steady stroke fraction at outlet pressure p: 1 below cut-in, 0 above cut-off, linear
    /// in between (seed 000 §2.6: "sharply from the high value at cut-in to zero at cut-off").
    pub fn stroke_demand<T: Real>(&self, p_pa: T) -> T {
        ((-p_pa + self.p_cut_off) / (self.p_cut_off - self.p_cut_in)).clamp(0.0, 1.0)
    }

    /// dε/dt [1/s] of the stroke fraction ε (first-order stroking).
    pub fn stroke_rate<T: Real>(&self, stroke: T, p_pa: T) -> T {
        (self.stroke_demand(p_pa) - stroke) / self.tau
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flow_falls_with_pressure_and_the_compensator_cuts_off() {
        let p = Pump {
            displacement: 50e-6,
            speed: 25.0,
            c_leak: 1e-12,
        };
        assert_eq!(p.flow(1.0, 0.0), 1.25e-3);
        assert!((p.flow(1.0, 2e7) - (1.25e-3 - 2e-5)).abs() < 1e-15);
        let c = Compensator {
            p_cut_in: 19e6,
            p_cut_off: 21e6,
            tau: 0.02,
        };
        assert_eq!(c.stroke_demand(10e6), 1.0);
        assert_eq!(c.stroke_demand(20e6), 0.5);
        assert_eq!(c.stroke_demand(22e6), 0.0);
        assert_eq!(c.stroke_rate(1.0, 20e6), -25.0);
    }
}
