//! The API table: every function of the FMI 2.0 common and co-simulation interface (FMI 2.0
//! standard, sections 2.1 and 4.2) as a C function pointer. A host fills it once, either from an
//! FMU linked into the process ([`api!`](crate::api!) with the crate's functions) or from a
//! shared library it dlopens ([`Library::load`]); everything else in this crate calls through it.

use std::ffi::{c_char, c_int, c_void};
use std::path::Path;

use crate::types::*;

/// The C type of each function, as fmi2FunctionTypes.h declares it.
pub mod fns {
    use super::*;
    pub type GetTypesPlatform = unsafe extern "C" fn() -> *const c_char;
    pub type GetVersion = unsafe extern "C" fn() -> *const c_char;
    pub type SetDebugLogging = unsafe extern "C" fn(Component, Boolean, usize, *const FmiString) -> Status;
    pub type Instantiate = unsafe extern "C" fn(
        FmiString,
        FmuType,
        FmiString,
        FmiString,
        *const CallbackFunctions,
        Boolean,
        Boolean,
    ) -> Component;
    pub type FreeInstance = unsafe extern "C" fn(Component);
    pub type SetupExperiment = unsafe extern "C" fn(Component, Boolean, Real, Real, Boolean, Real) -> Status;
    pub type Plain = unsafe extern "C" fn(Component) -> Status;
    pub type GetReal = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut Real) -> Status;
    pub type GetInteger = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut Integer) -> Status;
    pub type GetBoolean = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut Boolean) -> Status;
    pub type GetString = unsafe extern "C" fn(Component, *const ValueReference, usize, *mut FmiString) -> Status;
    pub type SetReal = unsafe extern "C" fn(Component, *const ValueReference, usize, *const Real) -> Status;
    pub type SetInteger = unsafe extern "C" fn(Component, *const ValueReference, usize, *const Integer) -> Status;
    pub type SetBoolean = unsafe extern "C" fn(Component, *const ValueReference, usize, *const Boolean) -> Status;
    pub type SetString = unsafe extern "C" fn(Component, *const ValueReference, usize, *const FmiString) -> Status;
    pub type GetFmuState = unsafe extern "C" fn(Component, *mut FmuState) -> Status;
    pub type SetFmuState = unsafe extern "C" fn(Component, FmuState) -> Status;
    pub type FreeFmuState = unsafe extern "C" fn(Component, *mut FmuState) -> Status;
    pub type SerializedFmuStateSize = unsafe extern "C" fn(Component, FmuState, *mut usize) -> Status;
    pub type SerializeFmuState = unsafe extern "C" fn(Component, FmuState, *mut Byte, usize) -> Status;
    pub type DeSerializeFmuState = unsafe extern "C" fn(Component, *const Byte, usize, *mut FmuState) -> Status;
    pub type GetDirectionalDerivative = unsafe extern "C" fn(
        Component,
        *const ValueReference,
        usize,
        *const ValueReference,
        usize,
        *const Real,
        *mut Real,
    ) -> Status;
    pub type SetRealInputDerivatives =
        unsafe extern "C" fn(Component, *const ValueReference, usize, *const Integer, *const Real) -> Status;
    pub type GetRealOutputDerivatives =
        unsafe extern "C" fn(Component, *const ValueReference, usize, *const Integer, *mut Real) -> Status;
    pub type DoStep = unsafe extern "C" fn(Component, Real, Real, Boolean) -> Status;
    pub type GetStatus = unsafe extern "C" fn(Component, StatusKind, *mut Status) -> Status;
    pub type GetRealStatus = unsafe extern "C" fn(Component, StatusKind, *mut Real) -> Status;
    pub type GetIntegerStatus = unsafe extern "C" fn(Component, StatusKind, *mut Integer) -> Status;
    pub type GetBooleanStatus = unsafe extern "C" fn(Component, StatusKind, *mut Boolean) -> Status;
    pub type GetStringStatus = unsafe extern "C" fn(Component, StatusKind, *mut FmiString) -> Status;
}

/// Builds an [`Api`] by calling `$get!(fmi2Name, fns::Type)` for every function: the one list of
/// the FMI 2.0 functions. [`Library::load`] passes a dlsym lookup; a test crate that links the FMU
/// passes a macro naming the crate's function (`ev_propulsion::fmi2::$name as $ty`).
#[macro_export]
macro_rules! api {
    ($get:ident) => {
        $crate::api::Api {
            get_types_platform: $get!(fmi2GetTypesPlatform, $crate::api::fns::GetTypesPlatform),
            get_version: $get!(fmi2GetVersion, $crate::api::fns::GetVersion),
            set_debug_logging: $get!(fmi2SetDebugLogging, $crate::api::fns::SetDebugLogging),
            instantiate: $get!(fmi2Instantiate, $crate::api::fns::Instantiate),
            free_instance: $get!(fmi2FreeInstance, $crate::api::fns::FreeInstance),
            setup_experiment: $get!(fmi2SetupExperiment, $crate::api::fns::SetupExperiment),
            enter_initialization_mode: $get!(fmi2EnterInitializationMode, $crate::api::fns::Plain),
            exit_initialization_mode: $get!(fmi2ExitInitializationMode, $crate::api::fns::Plain),
            terminate: $get!(fmi2Terminate, $crate::api::fns::Plain),
            reset: $get!(fmi2Reset, $crate::api::fns::Plain),
            get_real: $get!(fmi2GetReal, $crate::api::fns::GetReal),
            get_integer: $get!(fmi2GetInteger, $crate::api::fns::GetInteger),
            get_boolean: $get!(fmi2GetBoolean, $crate::api::fns::GetBoolean),
            get_string: $get!(fmi2GetString, $crate::api::fns::GetString),
            set_real: $get!(fmi2SetReal, $crate::api::fns::SetReal),
            set_integer: $get!(fmi2SetInteger, $crate::api::fns::SetInteger),
            set_boolean: $get!(fmi2SetBoolean, $crate::api::fns::SetBoolean),
            set_string: $get!(fmi2SetString, $crate::api::fns::SetString),
            get_fmu_state: $get!(fmi2GetFMUstate, $crate::api::fns::GetFmuState),
            set_fmu_state: $get!(fmi2SetFMUstate, $crate::api::fns::SetFmuState),
            free_fmu_state: $get!(fmi2FreeFMUstate, $crate::api::fns::FreeFmuState),
            serialized_fmu_state_size: $get!(fmi2SerializedFMUstateSize, $crate::api::fns::SerializedFmuStateSize),
            serialize_fmu_state: $get!(fmi2SerializeFMUstate, $crate::api::fns::SerializeFmuState),
            de_serialize_fmu_state: $get!(fmi2DeSerializeFMUstate, $crate::api::fns::DeSerializeFmuState),
            get_directional_derivative: $get!(fmi2GetDirectionalDerivative, $crate::api::fns::GetDirectionalDerivative),
            set_real_input_derivatives: $get!(fmi2SetRealInputDerivatives, $crate::api::fns::SetRealInputDerivatives),
            get_real_output_derivatives: $get!(
                fmi2GetRealOutputDerivatives,
                $crate::api::fns::GetRealOutputDerivatives
            ),
            do_step: $get!(fmi2DoStep, $crate::api::fns::DoStep),
            cancel_step: $get!(fmi2CancelStep, $crate::api::fns::Plain),
            get_status: $get!(fmi2GetStatus, $crate::api::fns::GetStatus),
            get_real_status: $get!(fmi2GetRealStatus, $crate::api::fns::GetRealStatus),
            get_integer_status: $get!(fmi2GetIntegerStatus, $crate::api::fns::GetIntegerStatus),
            get_boolean_status: $get!(fmi2GetBooleanStatus, $crate::api::fns::GetBooleanStatus),
            get_string_status: $get!(fmi2GetStringStatus, $crate::api::fns::GetStringStatus),
        }
    };
}

/// The FMI 2.0 functions of one FMU. Plain data: copy it, keep it in a `static`.
#[derive(Clone, Copy)]
pub struct Api {
    pub get_types_platform: fns::GetTypesPlatform,
    pub get_version: fns::GetVersion,
    pub set_debug_logging: fns::SetDebugLogging,
    pub instantiate: fns::Instantiate,
    pub free_instance: fns::FreeInstance,
    pub setup_experiment: fns::SetupExperiment,
    pub enter_initialization_mode: fns::Plain,
    pub exit_initialization_mode: fns::Plain,
    pub terminate: fns::Plain,
    pub reset: fns::Plain,
    pub get_real: fns::GetReal,
    pub get_integer: fns::GetInteger,
    pub get_boolean: fns::GetBoolean,
    pub get_string: fns::GetString,
    pub set_real: fns::SetReal,
    pub set_integer: fns::SetInteger,
    pub set_boolean: fns::SetBoolean,
    pub set_string: fns::SetString,
    pub get_fmu_state: fns::GetFmuState,
    pub set_fmu_state: fns::SetFmuState,
    pub free_fmu_state: fns::FreeFmuState,
    pub serialized_fmu_state_size: fns::SerializedFmuStateSize,
    pub serialize_fmu_state: fns::SerializeFmuState,
    pub de_serialize_fmu_state: fns::DeSerializeFmuState,
    pub get_directional_derivative: fns::GetDirectionalDerivative,
    pub set_real_input_derivatives: fns::SetRealInputDerivatives,
    pub get_real_output_derivatives: fns::GetRealOutputDerivatives,
    pub do_step: fns::DoStep,
    pub cancel_step: fns::Plain,
    pub get_status: fns::GetStatus,
    pub get_real_status: fns::GetRealStatus,
    pub get_integer_status: fns::GetIntegerStatus,
    pub get_boolean_status: fns::GetBooleanStatus,
    pub get_string_status: fns::GetStringStatus,
}

/// A dlopened FMU binary and its API table; the library stays loaded as long as this lives.
pub struct Library {
    pub api: Api,
    _lib: libloading::Library,
}

impl Library {
    /// dlopens `path` and resolves every FMI 2.0 function (all of them are mandatory for a
    /// co-simulation FMU; FMI 2.0 section 2.1.1).
    pub fn load(path: &Path) -> Result<Library, String> {
        // SAFETY: loading the FMU runs its initializers (an FMU has none of concern); every
        // symbol is looked up with the C type of the FMI 2.0 header.
        unsafe {
            let lib = libloading::Library::new(path).map_err(|e| format!("{}: {e}", path.display()))?;
            macro_rules! sym {
                ($name:ident, $ty:ty) => {
                    *lib.get::<$ty>(concat!(stringify!($name), "\0").as_bytes())
                        .map_err(|e| format!("{}: {}: {e}", path.display(), stringify!($name)))?
                };
            }
            let api = crate::api!(sym);
            Ok(Library { api, _lib: lib })
        }
    }
}

// The layout the FMU expects (fmi2CallbackFunctions: five pointers).
const _: () = assert!(std::mem::size_of::<CallbackFunctions>() == 5 * std::mem::size_of::<*const c_void>());
const _: () = assert!(std::mem::size_of::<Boolean>() == std::mem::size_of::<c_int>());
