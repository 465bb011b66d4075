//! Piston and load: motion (seed 000 eq. 2.1d) with true stick-slip and ideal end stops.
//!
//! Sliding, the Tustin law acts (eq. 2.1e). When the velocity reaches zero the piston sticks
//! if the applied force lies within ±F_s (set-valued static friction, seed 003 eq. 3,3: no
//! creep, Viersma's dead zone survives) and breaks away only when |F_app| exceeds F_s. At 0
//! and at the stroke the piston stops inelastically (v = 0) and leaves only when the applied
//! force pulls it away by more than the stiction. Every switch is a zero crossing located by
//! the integrator, so nothing chatters.

use super::friction::Friction;
use crate::ad::Real;
use fmu_derive::Variables;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum PistonMode {
    SlidingPos = 0,
    SlidingNeg = 1,
    Stuck = 2,
    AtRetracted = 3,
    AtExtended = 4,
}

impl PistonMode {
    pub fn from_u8(v: u8) -> Option<Self> {
        use PistonMode::*;
        [SlidingPos, SlidingNeg, Stuck, AtRetracted, AtExtended]
            .into_iter()
            .find(|m| *m as u8 == v)
    }

    pub fn is_sliding(self) -> bool {
        matches!(self, PistonMode::SlidingPos | PistonMode::SlidingNeg)
    }
}

#[derive(Clone, Copy, Debug, Default, Variables)]
pub struct Piston {
    /// Total moving mass m_a \[kg\].
    #[variable(
        vr = 33,
        name = "load.m",
        unit = "kg",
        start = 100.0,
        min = 1e-3,
        max = 1e9,
        description = "total moving mass: piston, rod and load (below 1 g the model leaves its validity)"
    )]
    pub mass: f64,
    /// Stroke between the stops \[m\].
    #[variable(
        vr = 26,
        name = "cylinder.stroke",
        unit = "m",
        start = 0.3,
        min = 0.0,
        exclusive_min,
        max = 100.0,
        description = "piston stroke between the end stops"
    )]
    pub stroke: f64,
    #[nested]
    pub friction: Friction,
}

impl Piston {
    /// (dy/dt, dv/dt, friction force) in `mode` for velocity `v` and applied force `f_app`
    /// \[N\] (= p_A A_A − p_B A_B − F_ext, positive extending).
    pub fn motion<T: Real>(&self, mode: PistonMode, v: T, f_app: T) -> (T, T, T) {
        match mode {
            PistonMode::SlidingPos | PistonMode::SlidingNeg => {
                let dir = if !self.friction.has_stiction() {
                    0.0
                } else if mode == PistonMode::SlidingPos {
                    1.0
                } else {
                    -1.0
                };
                let f_f = self.friction.sliding(v, dir);
                (v, (f_app - f_f) / self.mass, f_f)
            }
            PistonMode::Stuck => (T::cst(0.0), T::cst(0.0), f_app),
            // Stiction holds a pull away from the stop; the stop itself takes a push into it.
            PistonMode::AtRetracted => (T::cst(0.0), T::cst(0.0), f_app.max(T::cst(0.0))),
            PistonMode::AtExtended => (T::cst(0.0), T::cst(0.0), f_app.min(T::cst(0.0))),
        }
    }

    /// Event functions of `mode`; the mode is left when one of them becomes positive.
    pub fn events(&self, mode: PistonMode, y: f64, v: f64, f_app: f64, g: &mut impl FnMut(f64)) {
        let f_s = self.friction.f_s;
        match mode {
            PistonMode::SlidingPos | PistonMode::SlidingNeg => {
                g(-y);
                g(y - self.stroke);
                if self.friction.has_stiction() {
                    g(if mode == PistonMode::SlidingPos {
                        -v
                    } else {
                        v
                    });
                }
            }
            PistonMode::Stuck => g(f_app.abs() - f_s),
            PistonMode::AtRetracted => g(f_app - f_s),
            PistonMode::AtExtended => g(-f_app - f_s),
        }
    }

    /// The mode of a piston found at (y, v) with no history: at rest it is stuck, or held at a
    /// stop; then [`settle`](Self::settle) releases it if the force says so.
    pub fn initial_mode(&self, y: f64, v: f64) -> PistonMode {
        if v > 0.0 {
            PistonMode::SlidingPos
        } else if v < 0.0 {
            PistonMode::SlidingNeg
        } else if y <= 0.0 {
            PistonMode::AtRetracted
        } else if y >= self.stroke {
            PistonMode::AtExtended
        } else if self.friction.has_stiction() {
            PistonMode::Stuck
        } else {
            PistonMode::SlidingPos
        }
    }

    /// Applies the switching rules at (y, v) under `f_app` until the mode is consistent.
    pub fn settle(&self, mut mode: PistonMode, y: &mut f64, v: &mut f64, f_app: f64) -> PistonMode {
        use PistonMode::*;
        let f_s = self.friction.f_s;
        let stiction = self.friction.has_stiction();
        for _ in 0..4 {
            let next = match mode {
                SlidingPos | SlidingNeg if *y < 0.0 => AtRetracted,
                SlidingPos | SlidingNeg if *y > self.stroke => AtExtended,
                SlidingPos if stiction && *v < 0.0 => {
                    *v = 0.0;
                    if f_app < -f_s {
                        SlidingNeg
                    } else {
                        Stuck
                    }
                }
                SlidingNeg if stiction && *v > 0.0 => {
                    *v = 0.0;
                    if f_app > f_s {
                        SlidingPos
                    } else {
                        Stuck
                    }
                }
                Stuck if f_app > f_s => SlidingPos,
                Stuck if f_app < -f_s => SlidingNeg,
                AtRetracted if f_app > f_s => SlidingPos,
                AtExtended if f_app < -f_s => SlidingNeg,
                m => return m,
            };
            match next {
                AtRetracted => (*y, *v) = (0.0, 0.0),
                AtExtended => (*y, *v) = (self.stroke, 0.0),
                _ => {}
            }
            mode = next;
        }
        mode
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use PistonMode::*;

    fn piston(f_s: f64) -> Piston {
        Piston {
            mass: 100.0,
            stroke: 0.3,
            friction: Friction {
                f_s,
                f_c: 0.6 * f_s,
                v_s: 0.02,
                b: 100.0,
            },
        }
    }

    #[test]
    fn sticks_within_stiction_and_breaks_away_beyond() {
        let p = piston(400.0);
        let (mut y, mut v) = (0.1, -1e-12);
        assert_eq!(p.settle(SlidingPos, &mut y, &mut v, 399.0), Stuck);
        assert_eq!(v, 0.0);
        let (mut y, mut v) = (0.1, -1e-12);
        assert_eq!(p.settle(SlidingPos, &mut y, &mut v, -401.0), SlidingNeg);
        assert_eq!(p.settle(Stuck, &mut y, &mut v, 401.0), SlidingPos);
        // Exactly at the breakaway force it stays stuck: no switch without progress.
        assert_eq!(p.settle(Stuck, &mut y, &mut v, 400.0), Stuck);
        assert_eq!(p.motion(Stuck, 0.0, 300.0), (0.0, 0.0, 300.0));
    }

    #[test]
    fn end_stops_hold_until_pulled_away() {
        let p = piston(400.0);
        let (mut y, mut v) = (0.3 + 1e-12, 0.2);
        assert_eq!(p.settle(SlidingPos, &mut y, &mut v, 5e3), AtExtended);
        assert_eq!((y, v), (0.3, 0.0));
        assert_eq!(p.settle(AtExtended, &mut y, &mut v, -300.0), AtExtended);
        assert_eq!(p.settle(AtExtended, &mut y, &mut v, -500.0), SlidingNeg);
        let (mut y, mut v) = (-1e-12, -0.1);
        assert_eq!(p.settle(SlidingNeg, &mut y, &mut v, 0.0), AtRetracted);
        assert_eq!(p.initial_mode(0.0, 0.0), AtRetracted);
        // Frictionless: no stuck mode, no velocity event.
        let free = Piston {
            friction: Friction {
                f_s: 0.0,
                f_c: 0.0,
                v_s: 1.0,
                b: 0.0,
            },
            ..p
        };
        assert_eq!(free.initial_mode(0.1, 0.0), SlidingPos);
        let mut n = 0;
        free.events(SlidingPos, 0.1, -1.0, 0.0, &mut |_| n += 1);
        assert_eq!(n, 2);
    }
}
