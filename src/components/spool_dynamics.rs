//! Spool position dynamics: a second-order lag on the command with stroke saturation (the
//! servovalve datasheet model; Hopsan's and OpenHydraulics' "omega, zeta" spool).

use crate::ad::Real;
use fmu_derive::Variables;

/// Natural frequency ω [rad/s], damping ratio ζ \[1\], stroke limit x_max \[m\].
#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct SpoolDynamics {
    #[variable(
        vr = 22,
        name = "valve.omega",
        unit = "rad/s",
        start = 500.0,
        min = 0.0,
        exclusive_min,
        max = 1e6,
        description = "spool natural frequency"
    )]
    pub omega: f64,
    #[variable(
        vr = 23,
        name = "valve.zeta",
        unit = "1",
        start = 0.7,
        min = 0.0,
        exclusive_min,
        max = 100.0,
        description = "spool damping ratio"
    )]
    pub zeta: f64,
    #[variable(
        vr = 21,
        name = "valve.x_max",
        unit = "m",
        start = 1e-3,
        min = 0.0,
        exclusive_min,
        max = 0.1,
        description = "spool stroke limit; u = 1 commands x_v = x_max"
    )]
    pub x_max: f64,
}

impl SpoolDynamics {
    /// Commanded position \[m\] for a normalised command u ∈ [−1, 1].
    pub fn reference<T: Real>(&self, u: T) -> T {
        u * self.x_max
    }

    /// Free spool acceleration [m/s²]: ẍ = ω² (x_ref − x) − 2 ζ ω ẋ.
    pub fn acceleration<T: Real>(&self, x_ref: T, x: T, v: T) -> T {
        (x_ref - x) * (self.omega * self.omega) - v * (2.0 * self.zeta * self.omega)
    }
}

/// The spool against its stroke limits (an inelastic stop, like Hopsan's limited
/// second-order spool, but located exactly as an event).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum SpoolMode {
    #[default]
    Free = 0,
    AtMax = 1,
    AtMin = 2,
}

impl SpoolMode {
    pub fn from_u8(v: u8) -> Option<Self> {
        [SpoolMode::Free, SpoolMode::AtMax, SpoolMode::AtMin]
            .into_iter()
            .find(|m| *m as u8 == v)
    }
}

impl SpoolDynamics {
    /// Event functions of `mode`: the mode is left when one of them becomes positive.
    pub fn events(&self, mode: SpoolMode, x: f64, x_ref: f64, g: &mut impl FnMut(f64)) {
        match mode {
            SpoolMode::Free => {
                g(x - self.x_max);
                g(-self.x_max - x);
            }
            // Held at the limit while the free acceleration points outward.
            SpoolMode::AtMax => g(self.x_max - x_ref),
            SpoolMode::AtMin => g(x_ref + self.x_max),
        }
    }

    /// Applies the switching rules at (x, v) until the mode is consistent.
    pub fn settle(&self, mut mode: SpoolMode, x: &mut f64, v: &mut f64, x_ref: f64) -> SpoolMode {
        for _ in 0..3 {
            let next = match mode {
                SpoolMode::Free if *x > self.x_max => SpoolMode::AtMax,
                SpoolMode::Free if *x < -self.x_max => SpoolMode::AtMin,
                SpoolMode::AtMax if x_ref < self.x_max => SpoolMode::Free,
                SpoolMode::AtMin if x_ref > -self.x_max => SpoolMode::Free,
                m => return m,
            };
            if next == SpoolMode::AtMax {
                (*x, *v) = (self.x_max, 0.0);
            } else if next == SpoolMode::AtMin {
                (*x, *v) = (-self.x_max, 0.0);
            }
            mode = next;
        }
        mode
    }
}
