//! EvPropulsion: an FMI 2.0 co-simulation FMU of a modular electric-vehicle propulsion system.
//!
//! - [`model`]: the pure-Rust model (no FFI, no allocation after initialization).
//! - [`fmu`]: the interface between the C ABI and the model, no FFI (files the FMU reads).
//! - `fmi2`: the C ABI (`fmi2*` exports), the only place with `unsafe`.
//!
//! Signs follow ISO 8855 (x forward, y left, z up); wheel order FL, FR, RL, RR.

pub mod fmi2;
pub mod fmu;
pub mod model;
