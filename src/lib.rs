//! ServoCylinder: an FMI 2.0 co-simulation FMU of an electrohydraulic servovalve driving a
//! single-rod cylinder. Three layers: `fmi2` (generic FMI, C ABI), `solver` (generic
//! numerics), `model` + `components` (the physics).

#![deny(unsafe_code)]

pub mod ad;
pub mod components;
pub mod fmi2;
pub mod model;
pub mod solver;

/// The model this library exports through the FMI C ABI.
pub type ExportedModel = model::ServoCylinder;
