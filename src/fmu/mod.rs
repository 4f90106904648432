//! The interface between the C ABI (`fmi2`) and the model: no FFI, no `unsafe`.
//!
//! - [`files`]: every file a parameter points at is read here, bounded in size and never blocking.

pub mod files;
