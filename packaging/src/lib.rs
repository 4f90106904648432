//! The parts of the packaging that do not run cargo: platform folders from target triples
//! ([`platform`]) and the FMU archive with binaries merged from other builds ([`fmu`]).

pub mod fmu;
pub mod platform;
