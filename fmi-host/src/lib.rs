//! The one FMI 2.0 co-simulation host of this repository's tests (tests/common re-exports it) and
//! of the benchmark (bench/).
//!
//! - [`types`]: the C types of the FMI 2.0 header, as a host declares them;
//! - [`api`]: the API table, a struct of C function pointers filled either from an FMU linked into
//!   the process (the [`api!`] macro with the crate's functions) or from a dlopened binary
//!   ([`api::Library::load`]);
//! - [`callbacks`]: the logger (messages with status, category and text, into a [`Sink`]) and
//!   allocateMemory/freeMemory;
//! - [`description`]: modelDescription.xml read with quick-xml: GUID, model identifier, variables;
//!   the value reference by name;
//! - [`instance`]: typed calls on one instance (instantiate, set/get by name or value reference,
//!   setup, initialization, doStep, FMU state, free on drop);
//! - [`alloc_count`]: the allocation counter (per thread or per process) fed by the interposed C
//!   malloc family ([`interpose_malloc!`]);
//! - [`archive`]: an `.fmu` unpacked and its binary loaded.

pub mod alloc_count;
pub mod api;
pub mod archive;
pub mod callbacks;
pub mod description;
pub mod instance;
pub mod types;

pub use api::{Api, Library};
pub use archive::Unpacked;
pub use callbacks::{LogMode, Msg, Sink};
pub use description::{Description, ScalarType, Var};
pub use instance::{Instance, Options};
