//! The valve family: from the ideal servovalve the model uses today to physical
//! valves with their own dynamics, all behind one shape so the servo model can swap them.
//!
//! - [`datasheet`]: rated flow, rated drop, bandwidth and null leakage of a servovalve
//!   datasheet ↔ the geometry of [`SpoolValve`] and [`SpoolDynamics`](super::spool_dynamics).
//! - [`proportional`]: a proportional valve's deadband (seed 000 §2.3, 10–15 % of the command)
//!   as a spool overlap, with an optional inverse-deadband compensation of the command.
//! - [`solenoid_valve`]: the physical single-stage valve of seed 000 §2.2–2.3: coil RL circuit,
//!   one or two solenoids, centring springs, steady and transient flow forces, spool stops.
//! - [`ehsv`]: the two-stage two-spool flapper-nozzle servovalve of seed 001.
//! - [`pilot_operated`]: seed 002's pilot-operated proportional valve: the PWM drive and
//!   flux-linkage solenoid, the pilot's U-notch ports and springs, the control chambers, and
//!   the assembled valve with its position and current loops ([`pilot_operated::valve`]).
//!
//! # The interface for integration: [`ValveModel`]
//!
//! A valve with dynamics owns `M` states (its slice of the servo model's state vector) and one
//! discrete mode (which stop its spool rests on). Given the normalised command u ∈ [−1, 1]
//! (each model scales it to its own physical input: coil voltage, torque-motor current) and
//! the four port pressures [`Ports`], it gives
//! - (a) `M` and its states' magnitudes ([`ValveModel::scale`]) and rest state
//!   ([`ValveModel::rest`]);
//! - (b) the derivatives of its own states ([`ValveDynamics::rhs`]);
//! - (c) the flows into A and B and out of P ([`ValveDynamics::flows`]), from which the servo
//!   model's chambers integrate as today;
//! - (d) its event functions and switching rules at the spool stops and drive edges
//!   ([`ValveModel::events`], [`ValveModel::settle`], given the time) with the sign convention of
//!   [`HybridSystem`](crate::solver::HybridSystem), and which states must stay inside their
//!   physical range ([`ValveModel::admissible`]).
//!
//! The servo model then places the `M` states after its own, forwards rhs/events/settle, and
//! takes q_A, q_B, q_P from `flows` instead of `SpoolValve::flows`.

#[cfg(test)]
mod ad_check;
pub mod datasheet;
pub mod ehsv;
pub mod pilot_operated;
pub mod proportional;
pub mod solenoid_valve;

use super::spool_dynamics::SpoolMode;
pub use super::spool_valve::PortFlows;
use super::spool_valve::SpoolValve;
use crate::ad::Real;

/// Pressures at the valve's four ports \[Pa\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ports<T = f64> {
    /// Supply P \[Pa\].
    pub p_s: T,
    /// Tank T \[Pa\].
    pub p_t: T,
    /// Work port A \[Pa\].
    pub p_a: T,
    /// Work port B \[Pa\].
    pub p_b: T,
}

impl<T: Real> Ports<T> {
    /// The pressures' values (for the parts of a model that are not differentiated).
    pub fn re(&self) -> Ports {
        Ports {
            p_s: self.p_s.re(),
            p_t: self.p_t.re(),
            p_a: self.p_a.re(),
            p_b: self.p_b.re(),
        }
    }
}

/// The smooth part of a valve with `M` states, generic over the number type so that the
/// servo model's Jacobian comes from automatic differentiation ([`crate::ad`]): the same code
/// runs on f64 in the simulation. Within a mode (a spool stop, a PWM phase) it is smooth.
pub trait ValveDynamics<const M: usize> {
    /// dx/dt of the valve's own states for command `u` \[1\] in the current mode.
    fn rhs<T: Real>(&self, u: T, ports: &Ports<T>, x: &[T; M], dx: &mut [T; M]);
    /// Flows into A and B and out of P [m³/s].
    fn flows<T: Real>(&self, x: &[T; M], ports: &Ports<T>) -> PortFlows<T>;
}

/// A valve with `M` states of its own and a stop mode (see the module doc).
pub trait ValveModel<const M: usize>: ValveDynamics<M> {
    /// The spool-stop mode(s).
    type Mode: Copy + PartialEq + std::fmt::Debug;
    fn mode(&self) -> Self::Mode;
    /// The state at rest with zero command.
    fn rest(&self, ports: &Ports) -> [f64; M];
    /// Magnitude of each state, for absolute tolerances.
    fn scale(&self) -> [f64; M];
    /// Event functions of the current mode at time `t` \[s\] (≤ 0 while it holds; a PWM drive
    /// switches on the time).
    fn events(&self, t: f64, u: f64, ports: &Ports, x: &[f64; M], g: &mut dyn FnMut(f64));
    /// Applies the switching rules at `t` \[s\] (projecting the state onto a stop); true if the
    /// mode changed.
    fn settle(&mut self, t: f64, u: f64, ports: &Ports, x: &mut [f64; M]) -> bool;
    /// False for states the physics excludes (e.g. a non-positive pilot pressure).
    fn admissible(&self, x: &[f64; M]) -> bool {
        x.iter().all(|v| v.is_finite())
    }
}

/// The four-edge main stage of a valve, as the servo model's [`SpoolValve`] has it: a spool
/// model hands its position to `flows` (so the laps, leakage and laminar transition are the
/// same in every member of the family).
pub fn main_stage_flows<T: Real>(stage: &SpoolValve, x_v: T, ports: &Ports<T>) -> PortFlows<T> {
    stage.flows(x_v, ports.p_s, ports.p_t, ports.p_a, ports.p_b)
}

/// Root of an increasing function `f` on [lo, hi] by bisection (the geometric inversions of
/// this module are monotone but not smooth enough everywhere for Newton); None if f(lo) and
/// f(hi) do not bracket zero.
pub fn bisect(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> Option<f64> {
    if f(lo) > 0.0 || f(hi) < 0.0 {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// A spool's stop events in `mode` (the rules of spool_dynamics.rs, on the force): free, it
/// meets ±x_max \[m\]; held, it leaves when the force at rest `force_at(x)` \[N\] pulls it away.
pub fn stop_events(
    mode: SpoolMode,
    x: f64,
    x_max: f64,
    force_at: impl Fn(f64) -> f64,
    g: &mut dyn FnMut(f64),
) {
    match mode {
        SpoolMode::Free => {
            g(x - x_max);
            g(-x_max - x);
        }
        SpoolMode::AtMax => g(-force_at(x_max)),
        SpoolMode::AtMin => g(force_at(-x_max)),
    }
}

/// Applies the stop rules to (x \[m\], v [m/s]): projects onto a stop it reaches, frees it when
/// the force at rest pulls it away; returns the new mode.
pub fn stop_settle(
    mode: SpoolMode,
    x: &mut f64,
    v: &mut f64,
    x_max: f64,
    force_at: impl Fn(f64) -> f64,
) -> SpoolMode {
    let mut mode = mode;
    for _ in 0..3 {
        let next = match mode {
            SpoolMode::Free if *x >= x_max => SpoolMode::AtMax,
            SpoolMode::Free if *x <= -x_max => SpoolMode::AtMin,
            SpoolMode::AtMax if force_at(x_max) < 0.0 => SpoolMode::Free,
            SpoolMode::AtMin if force_at(-x_max) > 0.0 => SpoolMode::Free,
            _ => break,
        };
        match next {
            SpoolMode::AtMax => (*x, *v) = (x_max, 0.0),
            SpoolMode::AtMin => (*x, *v) = (-x_max, 0.0),
            SpoolMode::Free => {}
        }
        mode = next;
    }
    mode
}
