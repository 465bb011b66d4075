//! One physical part per file: parameters, units, equations with their seed numbers, as
//! pure functions. Nothing here knows FMI or the integrator.

pub mod chamber;
pub mod controller;
pub mod friction;
pub mod orifice;
pub mod piston;
pub mod pump;
pub mod relief_valve;
pub mod spool_dynamics;
pub mod spool_valve;
pub mod valves;
