//! The propulsion model, ignorant of FMI: variables, parameters and the step.

pub mod mcu;
pub mod params;
pub mod powertrain;
pub mod sim;
pub mod state;
pub mod torque;
pub mod vars;

pub use sim::{Model, StepError};
pub use vars::{Inputs, Outputs, Params, Vars};

/// Generated from `modelDescription/variables.toml` and `params/default.toml` by build.rs:
/// the value-reference table ([`generated::VARIABLES`]), the get/set dispatch and the start values.
#[allow(clippy::needless_lifetimes, clippy::single_match, clippy::unnecessary_cast)]
pub mod generated {
    use super::vars::{Causality, VarInfo, VarType, Variability, Vars};
    include!(concat!(env!("OUT_DIR"), "/vars_generated.rs"));
}

/// The generated modelDescription.xml, as packaged in the FMU.
pub const MODEL_DESCRIPTION_XML: &str = include_str!(concat!(env!("OUT_DIR"), "/modelDescription.xml"));
/// The generated documentation page (`documentation/index.html` in the FMU).
pub const DOCUMENTATION_HTML: &str = include_str!(concat!(env!("OUT_DIR"), "/index.html"));
/// The generated variable reference (docs/VARIABLES.md must equal it).
pub const VARIABLES_MD: &str = include_str!(concat!(env!("OUT_DIR"), "/VARIABLES.md"));

/// Wheel positions in the FMU's order.
pub const WHEELS: [&str; 4] = ["FL", "FR", "RL", "RR"];
