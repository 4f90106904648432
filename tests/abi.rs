//! Pins every exported function against the official FMI 2.0 header, through the `fmi-sys`
//! bindgen typedefs: a signature that drifts from the standard fails to compile.

use ev_propulsion::fmi2::*;
use fmi_sys::fmi2 as h;

const _: h::fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
const _: h::fmi2GetVersionTYPE = Some(fmi2GetVersion);
const _: h::fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
// fmi2Instantiate takes the callback struct, a nominally different type: pinned with the header's
// scalar types here and the struct's layout in the test below.
const _: unsafe extern "C" fn(
    h::fmi2String,
    h::fmi2Type,
    h::fmi2String,
    h::fmi2String,
    *const types::Fmi2CallbackFunctions,
    h::fmi2Boolean,
    h::fmi2Boolean,
) -> h::fmi2Component = fmi2Instantiate;
const _: h::fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
const _: h::fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
const _: h::fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
const _: h::fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
const _: h::fmi2TerminateTYPE = Some(fmi2Terminate);
const _: h::fmi2ResetTYPE = Some(fmi2Reset);
const _: h::fmi2GetRealTYPE = Some(fmi2GetReal);
const _: h::fmi2GetIntegerTYPE = Some(fmi2GetInteger);
const _: h::fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
const _: h::fmi2GetStringTYPE = Some(fmi2GetString);
const _: h::fmi2SetRealTYPE = Some(fmi2SetReal);
const _: h::fmi2SetIntegerTYPE = Some(fmi2SetInteger);
const _: h::fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
const _: h::fmi2SetStringTYPE = Some(fmi2SetString);
const _: h::fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
const _: h::fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
const _: h::fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
const _: h::fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
const _: h::fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
const _: h::fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
const _: h::fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
const _: h::fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
const _: h::fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
const _: h::fmi2DoStepTYPE = Some(fmi2DoStep);
const _: h::fmi2CancelStepTYPE = Some(fmi2CancelStep);
const _: h::fmi2GetStatusTYPE = Some(fmi2GetStatus);
const _: h::fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
const _: h::fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
const _: h::fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
const _: h::fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);

#[test]
fn callback_struct_layout_matches_the_header() {
    assert_eq!(std::mem::size_of::<types::Fmi2CallbackFunctions>(), std::mem::size_of::<h::fmi2CallbackFunctions>());
    assert_eq!(std::mem::align_of::<types::Fmi2CallbackFunctions>(), std::mem::align_of::<h::fmi2CallbackFunctions>());
    use std::mem::offset_of;
    type O = types::Fmi2CallbackFunctions;
    type C = h::fmi2CallbackFunctions;
    assert_eq!(offset_of!(O, logger), offset_of!(C, logger));
    assert_eq!(offset_of!(O, allocate_memory), offset_of!(C, allocateMemory));
    assert_eq!(offset_of!(O, free_memory), offset_of!(C, freeMemory));
    assert_eq!(offset_of!(O, step_finished), offset_of!(C, stepFinished));
    assert_eq!(offset_of!(O, component_environment), offset_of!(C, componentEnvironment));
    // the logger's type, field by field
    let _: fn(types::Fmi2CallbackLogger) -> h::fmi2CallbackLogger = |l| l;
}
