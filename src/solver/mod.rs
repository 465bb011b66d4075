//! Generic numerics between the FMI layer and the model: an L-stable Rosenbrock-W integrator
//! that hands over to an explicit Dormand–Prince method where the problem is not stiff, with
//! error control, located mode switches and kinks, for any [`HybridSystem`]. Knows neither
//! FMI nor hydraulics.

mod dopri;
mod linalg;
pub mod rosenbrock;

pub use rosenbrock::{Rosenbrock, Stats};

/// Hears of each mode switch: (time, what switched).
pub type EventLog<'a> = Option<&'a mut dyn FnMut(f64, &str)>;

/// A continuous system with discrete modes. Within a mode the right-hand side is smooth;
/// the mode is left when one of its event functions becomes positive.
pub trait HybridSystem<const N: usize> {
    /// dx/dt at time t in the current mode.
    fn rhs(&self, t: f64, x: &[f64; N], dx: &mut [f64; N]);
    /// True when `rhs` depends on t explicitly (interpolated inputs): the integrator then
    /// adds the ∂f/∂t term of the non-autonomous Rosenbrock formulation.
    fn time_dependent(&self) -> bool {
        false
    }
    /// Writes ∂f/∂x at (t, x) in the current mode into `jac` (zeroed by the caller) if the
    /// system forms it exactly (automatic differentiation); false leaves it to the
    /// integrator's finite differences.
    fn jacobian(&self, _t: f64, _x: &[f64; N], _jac: &mut [[f64; N]; N]) -> bool {
        false
    }
    /// Calls `g` with each event function of the current mode at (t, x); all are ≤ 0 while
    /// the mode is consistent.
    fn events(&self, t: f64, x: &[f64; N], g: &mut dyn FnMut(f64));
    /// dx/dt and the largest event value at (t, x) together: what the integrator needs at the
    /// end of every accepted step (a system whose two share their work overrides it, and may
    /// keep what it worked out there: the last call is at the state an integration ends on).
    fn rhs_and_max_event(&mut self, t: f64, x: &[f64; N], dx: &mut [f64; N]) -> f64 {
        self.rhs(t, x, dx);
        largest(|g| self.events(t, x, g))
    }
    /// Calls `g` with each kink function at x (at most 64): smooth functions of the state
    /// whose zero marks where the right-hand side, smooth on either side, turns on a scale far
    /// below any step (a chamber's cavitation knee). The integrator ends a step where one
    /// changes sign, so that no step straddles a kink: the same equations continue, nothing
    /// switches.
    fn kinks(&self, _x: &[f64; N], _g: &mut dyn FnMut(f64)) {}
    /// What a mode switch reports; formatted only when the master listens.
    type Switch: std::fmt::Display;
    /// Applies the switching rules at (t, x) (which they may project, e.g. v = 0 at a stop);
    /// returns what switched, if anything.
    fn settle(&mut self, t: f64, x: &mut [f64; N]) -> Option<Self::Switch>;
    /// [`Self::settle`], then dx/dt at the settled (t, x): what the integrator does first (a
    /// system whose two share their work overrides it).
    fn settle_and_rhs(
        &mut self,
        t: f64,
        x: &mut [f64; N],
        dx: &mut [f64; N],
    ) -> Option<Self::Switch> {
        let switch = self.settle(t, x);
        self.rhs(t, x, dx);
        switch
    }
    /// False for states the physics excludes (e.g. a non-positive absolute pressure): the
    /// step that produced it is rejected and retried smaller.
    fn admissible(&self, x: &[f64; N]) -> bool;
    /// Magnitude of each state, for absolute tolerances (atol_i = rtol · scale_i).
    fn scale(&self) -> [f64; N];
    /// States that move in this configuration. The others have zero derivative: their
    /// Jacobian columns are skipped, they do not enter the error norm, and a step leaves them
    /// unchanged. Fixed within a configuration: `settle` must not change it, as the
    /// integrator reads it once per `integrate` call.
    fn active(&self) -> [bool; N] {
        [true; N]
    }
}

/// The largest event value at (t, x) (positive once any event function has crossed zero).
pub fn max_event<S: HybridSystem<N>, const N: usize>(sys: &S, t: f64, x: &[f64; N]) -> f64 {
    largest(|g| sys.events(t, x, g))
}

/// The sides of the kink functions at x: bit i set where kink i is positive.
pub fn kink_sides<S: HybridSystem<N>, const N: usize>(sys: &S, x: &[f64; N]) -> u64 {
    let (mut bits, mut i) = (0u64, 0u32);
    sys.kinks(x, &mut |g| {
        debug_assert!(i < 64, "at most 64 kink functions");
        if g > 0.0 {
            bits |= 1 << (i & 63);
        }
        i += 1;
    });
    bits
}

/// The kinks at x on the other side than `sides` gave: bit i set where kink i turned.
pub fn turned_kinks<S: HybridSystem<N>, const N: usize>(sys: &S, x: &[f64; N], sides: u64) -> u64 {
    kink_sides(sys, x) ^ sides
}

/// The largest of the kink functions in `among` at x, each turned to the side `sides` gave
/// it: ≤ 0 on those sides, positive once one has changed sign (−∞ for none). Only kinks that
/// cross enter the location: one far from its zero would flatten the secant.
pub fn kink_crossing<S: HybridSystem<N>, const N: usize>(
    sys: &S,
    x: &[f64; N],
    sides: u64,
    among: u64,
) -> f64 {
    let (mut worst, mut i) = (f64::NEG_INFINITY, 0u32);
    sys.kinks(x, &mut |g| {
        let bit = 1 << (i & 63);
        if among & bit != 0 {
            worst = worst.max(if sides & bit != 0 { -g } else { g });
        }
        i += 1;
    });
    worst
}

/// The largest of the values `each` hands to its callback (−∞ for none).
pub fn largest(each: impl FnOnce(&mut dyn FnMut(f64))) -> f64 {
    let mut worst = f64::NEG_INFINITY;
    each(&mut |g| worst = worst.max(g));
    worst
}
