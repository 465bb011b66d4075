//! Pumps (seed 000 §2.6): a fixed-displacement pump whose flow falls with pressure through
//! volumetric leakage, and a pressure-compensated variable-displacement pump whose
//! compensator strokes the displacement from full at the cut-in pressure to zero at cut-off.

use crate::ad::Real;
use fmu_derive::Variables;

#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct Pump {
    /// Displacement per revolution at full stroke [m³/rev].
    #[variable(
        vr = 51,
        name = "pump.D",
        unit = "m3",
        start = 50e-6,
        min = 0.0,
        exclusive_min,
        max = 1.0,
        description = "displacement per revolution at full stroke"
    )]
    pub displacement: f64,
    /// Shaft speed [rev/s].
    #[variable(
        vr = 52,
        name = "pump.n",
        unit = "1/s",
        start = 25.0,
        min = 0.0,
        max = 1e3,
        description = "shaft speed in revolutions per second"
    )]
    pub speed: f64,
    /// Volumetric (leakage) loss coefficient [m³/(s·Pa)].
    #[variable(
        vr = 53,
        name = "pump.C_leak",
        unit = "m3/(s.Pa)",
        start = 1e-12,
        min = 0.0,
        max = 1e-6,
        description = "volumetric loss coefficient: delivered flow = D n stroke - C_leak (p_supply - p_T)"
    )]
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
#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct Compensator {
    /// Pressure up to which the pump runs at full displacement \[Pa\].
    #[variable(
        vr = 54,
        name = "pump.p_cut_in",
        unit = "Pa",
        start = 20e6,
        min = 0.0,
        exclusive_min,
        max = 1e9,
        description = "compensated_pump: pressure up to which the pump runs at full displacement"
    )]
    pub p_cut_in: f64,
    /// Pressure at which the displacement reaches zero \[Pa\].
    #[variable(
        vr = 55,
        name = "pump.p_cut_off",
        unit = "Pa",
        start = 21e6,
        min = 0.0,
        exclusive_min,
        max = 1e9,
        description = "compensated_pump: pressure at which the displacement reaches zero (above pump.p_cut_in)"
    )]
    pub p_cut_off: f64,
    /// Time constant of the stroking (swash-plate) dynamics \[s\].
    #[variable(
        vr = 56,
        name = "pump.tau",
        unit = "s",
        start = 0.02,
        min = 0.0,
        exclusive_min,
        max = 100.0,
        description = "compensated_pump: time constant of the stroking dynamics"
    )]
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
