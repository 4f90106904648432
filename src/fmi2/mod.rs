//! The FMI 2.0 C ABI: every function of the common and co-simulation API. The only `unsafe`
//! code of the crate is here: pointers from the host are null-checked and turned into slices,
//! then the [`instance::Instance`] does the work inside `catch_unwind`, so no panic crosses the C
//! boundary (a caught panic logs a fatal message and returns `fmi2Fatal`). Besides the exports,
//! the real-time get and set paths (`access.rs`) read and write Real variables at their generated
//! offsets in the variables (`REAL_SLOT`, whose offsets and types the compiler checks).
//!
//! Functions this FMU does not support (directional derivatives, input derivatives, asynchronous
//! steps) return `fmi2Error` with a logged reason; modelDescription.xml flags them false.
//! FMU states are the serialized instance (`crate::fmu::state`): get/set/serialize all work.

#![allow(clippy::missing_safety_doc)]

mod access;
mod fmu_state;
pub mod instance;
mod logger;
pub mod machine;
pub mod types;

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use instance::{Failed, Instance, MAGIC, R};
use machine::{mask, State};
use types::*;

use crate::fmu::generated::GUID;

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_owned()
    }
}

/// The instance behind `c`, if `c` is a live instance of this FMU.
unsafe fn instance<'a>(c: Fmi2Component) -> Option<&'a mut Instance> {
    let p = c as *mut Instance;
    if p.is_null() {
        return None;
    }
    // SAFETY: a non-null component was returned by fmi2Instantiate (FMI requires it); the magic
    // number catches a freed instance in most cases.
    let inst = unsafe { &mut *p };
    (inst.magic == MAGIC).then_some(inst)
}

/// Runs `f` on the instance if `func` is allowed in its state, catching panics.
unsafe fn guard(c: Fmi2Component, func: &str, allowed: u32, f: impl FnOnce(&mut Instance) -> R) -> Fmi2Status {
    let Some(inst) = (unsafe { instance(c) }) else { return FMI2_ERROR };
    let ptr: *mut Instance = inst;
    match catch_unwind(AssertUnwindSafe(|| {
        inst.allowed(func, allowed)?;
        f(inst)
    })) {
        Ok(Ok(s)) => s,
        Ok(Err(Failed)) => FMI2_ERROR,
        Err(p) => {
            // SAFETY: the instance outlives the closure; the panic left it memory-safe.
            unsafe { (*ptr).fatal(func, &panic_text(p.as_ref())) };
            FMI2_FATAL
        }
    }
}

/// A slice of `n` elements at `p`; `n == 0` is fine with any `p`.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: FMI requires `p` to point at `n` valid elements.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: as `slice`, and the host hands the array over for writing.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

unsafe fn cstr<'a>(p: Fmi2String) -> Option<&'a CStr> {
    // SAFETY: FMI strings are NUL-terminated and live for the call.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) })
}

/// Parses an FMI resource location (`file:///path`, `file:/path`, `file://localhost/path`,
/// percent-encoded) into a directory path. A bare absolute path is accepted too.
pub fn resource_path(url: &str) -> Option<PathBuf> {
    let rest = if let Some(r) = url.strip_prefix("file://") {
        // authority: empty or localhost
        r.strip_prefix("localhost").unwrap_or(r)
    } else if let Some(r) = url.strip_prefix("file:") {
        r
    } else if url.starts_with('/') {
        return Some(PathBuf::from(url));
    } else {
        return None;
    };
    if !rest.starts_with('/') {
        return None;
    }
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3)?;
            let hex = std::str::from_utf8(hex).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    Some(PathBuf::from(String::from_utf8(out).ok()?))
}

// ------------------------------------------------------------------ inquiry

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

// ------------------------------------------------------------------ lifecycle

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: Fmi2String,
    fmu_type: Fmi2Type,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-null, and FMI requires it to point at a callback struct; copied at once.
    let callbacks = unsafe { *functions };
    let name = unsafe { cstr(instance_name) }.unwrap_or(c"EvPropulsion");
    let guid = unsafe { cstr(guid) };
    let resources = unsafe { cstr(resource_location) };
    let r = catch_unwind(AssertUnwindSafe(|| {
        let res_path = resources.and_then(|r| r.to_str().ok()).and_then(resource_path);
        let mut inst = Box::new(Instance::new(name, callbacks, res_path.clone(), logging_on != FMI2_FALSE));
        if fmu_type != FMI2_CO_SIMULATION {
            inst.error(format_args!(
                "fmi2Instantiate: fmuType {fmu_type} not supported: this FMU is Co-Simulation only"
            ));
            return None;
        }
        match guid.map(|g| g.to_bytes()) {
            Some(g) if g == GUID.as_bytes() => {}
            other => {
                let got = other.map(String::from_utf8_lossy).unwrap_or_default();
                inst.error(format_args!("fmi2Instantiate: GUID \"{got}\" does not match this FMU's {GUID}"));
                return None;
            }
        }
        if res_path.is_none() {
            let r = resources.map(|r| r.to_string_lossy().into_owned()).unwrap_or_default();
            inst.warn(format_args!(
                "fmi2Instantiate: resource location \"{r}\" is not a file URL; only the built-in parameter files are available"
            ));
        }
        Some(inst)
    }));
    match r {
        Ok(Some(inst)) => Box::into_raw(inst) as Fmi2Component,
        _ => std::ptr::null_mut(),
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    if let Some(inst) = unsafe { instance(c) } {
        inst.magic = 0;
        // SAFETY: created by Box::into_raw in fmi2Instantiate; the host gives it back once.
        let b = unsafe { Box::from_raw(inst as *mut Instance) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(b)));
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2SetDebugLogging", mask::SET_DEBUG_LOGGING, |i| {
            let Some(cats) = slice(categories, n) else {
                return Err(i.error(format_args!("fmi2SetDebugLogging: categories is NULL with nCategories = {n}")));
            };
            let mut names = [c""; 8];
            if cats.len() > names.len() {
                return Err(i.error(format_args!("fmi2SetDebugLogging: {n} categories; this FMU has 5")));
            }
            for (k, p) in cats.iter().enumerate() {
                match cstr(*p) {
                    Some(s) => names[k] = s,
                    None => return Err(i.error(format_args!("fmi2SetDebugLogging: category {k} is NULL"))),
                }
            }
            i.set_debug_logging(logging_on != FMI2_FALSE, &names[..cats.len()])
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: Fmi2Real,
    start_time: Fmi2Real,
    stop_time_defined: Fmi2Boolean,
    stop_time: Fmi2Real,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2SetupExperiment", mask::SETUP_EXPERIMENT, |i| {
            i.log_call(format_args!("fmi2SetupExperiment(startTime={start_time}, stopTime={stop_time})"));
            i.setup_experiment(start_time, (stop_time_defined != FMI2_FALSE).then_some(stop_time))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2EnterInitializationMode", mask::ENTER_INITIALIZATION_MODE, |i| i.enter_initialization_mode())
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    unsafe { guard(c, "fmi2ExitInitializationMode", mask::EXIT_INITIALIZATION_MODE, |i| i.exit_initialization_mode()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    unsafe { guard(c, "fmi2Terminate", mask::TERMINATE, |i| i.terminate()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    unsafe { guard(c, "fmi2Reset", mask::RESET, |i| i.reset()) }
}

// ------------------------------------------------------------------ get / set

macro_rules! getter {
    ($fname:ident, $t:ty, $method:ident) => {
        #[no_mangle]
        pub unsafe extern "C" fn $fname(
            c: Fmi2Component,
            vr: *const Fmi2ValueReference,
            nvr: usize,
            value: *mut $t,
        ) -> Fmi2Status {
            unsafe {
                guard(c, stringify!($fname), mask::GET, |i| match (slice(vr, nvr), slice_mut(value, nvr)) {
                    (Some(v), Some(out)) => i.$method(v, out),
                    _ => Err(
                        i.error(format_args!(concat!(stringify!($fname), ": vr or value is NULL with nvr = {}"), nvr))
                    ),
                })
            }
        }
    };
}

getter!(fmi2GetReal, Fmi2Real, get_real);
getter!(fmi2GetInteger, Fmi2Integer, get_integer);
getter!(fmi2GetBoolean, Fmi2Boolean, get_boolean);
getter!(fmi2GetString, Fmi2String, get_string);

macro_rules! setter {
    ($fname:ident, $t:ty, $method:ident) => {
        #[no_mangle]
        pub unsafe extern "C" fn $fname(
            c: Fmi2Component,
            vr: *const Fmi2ValueReference,
            nvr: usize,
            value: *const $t,
        ) -> Fmi2Status {
            unsafe {
                guard(c, stringify!($fname), mask::SET, |i| match (slice(vr, nvr), slice(value, nvr)) {
                    (Some(v), Some(x)) => i.$method(v, x),
                    _ => Err(
                        i.error(format_args!(concat!(stringify!($fname), ": vr or value is NULL with nvr = {}"), nvr))
                    ),
                })
            }
        }
    };
}

setter!(fmi2SetReal, Fmi2Real, set_real);
setter!(fmi2SetInteger, Fmi2Integer, set_integer);
setter!(fmi2SetBoolean, Fmi2Boolean, set_boolean);

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2String,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2SetString", mask::SET, |i| {
            let (Some(v), Some(x)) = (slice(vr, nvr), slice(value, nvr)) else {
                return Err(i.error(format_args!("fmi2SetString: vr or value is NULL with nvr = {nvr}")));
            };
            // ParamsFile is fixed: this runs before initialization only, so collecting is fine.
            let mut strs = Vec::with_capacity(x.len());
            for (k, p) in x.iter().enumerate() {
                match cstr(*p) {
                    Some(s) => strs.push(s),
                    None => return Err(i.error(format_args!("fmi2SetString: value {k} is NULL"))),
                }
            }
            i.set_string(v, &strs)
        })
    }
}

// ------------------------------------------------------------------ co-simulation

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    current_communication_point: Fmi2Real,
    communication_step_size: Fmi2Real,
    _no_set_fmu_state_prior_to_current_point: Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2DoStep", mask::DO_STEP, |i| {
            i.log_call(format_args!("fmi2DoStep(t={current_communication_point}, h={communication_step_size})"));
            i.do_step(current_communication_point, communication_step_size)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2CancelStep", mask::CANCEL_STEP, |i| {
            Err(i.error(format_args!("fmi2CancelStep: steps never run asynchronously")))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(c: Fmi2Component, kind: Fmi2StatusKind, value: *mut Fmi2Status) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2GetStatus", mask::GET_STATUS, |i| {
            if value.is_null() {
                return Err(i.error(format_args!("fmi2GetStatus: value is NULL")));
            }
            if kind != FMI2_DO_STEP_STATUS {
                return Err(i.error(format_args!("fmi2GetStatus: status kind {kind} has no fmi2Status value")));
            }
            // No step is ever pending: the last one finished with the status it returned.
            *value = if i.state == State::StepFailed { FMI2_ERROR } else { FMI2_OK };
            Ok(FMI2_OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: Fmi2Component, kind: Fmi2StatusKind, value: *mut Fmi2Real) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2GetRealStatus", mask::GET_STATUS, |i| {
            if value.is_null() {
                return Err(i.error(format_args!("fmi2GetRealStatus: value is NULL")));
            }
            *value = i.get_real_status(kind)?;
            Ok(FMI2_OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    _value: *mut Fmi2Integer,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2GetIntegerStatus", mask::GET_STATUS, |i| {
            Err(i.error(format_args!("fmi2GetIntegerStatus: status kind {kind} has no Integer value")))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2GetBooleanStatus", mask::GET_STATUS, |i| {
            if value.is_null() {
                return Err(i.error(format_args!("fmi2GetBooleanStatus: value is NULL")));
            }
            if kind != FMI2_TERMINATED {
                return Err(i.error(format_args!("fmi2GetBooleanStatus: status kind {kind} has no Boolean value")));
            }
            *value = FMI2_FALSE; // the FMU never asks to end the simulation
            Ok(FMI2_OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: Fmi2Component,
    kind: Fmi2StatusKind,
    _value: *mut Fmi2String,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2GetStringStatus", mask::GET_STATUS, |i| {
            Err(i.error(format_args!("fmi2GetStringStatus: status kind {kind}: no step is ever pending")))
        })
    }
}

// ------------------------------------------------------------------ not supported

macro_rules! unsupported {
    ($fname:ident, $mask:expr, $why:expr, ($($arg:ident : $t:ty),*)) => {
        #[no_mangle]
        pub unsafe extern "C" fn $fname(c: Fmi2Component, $($arg: $t),*) -> Fmi2Status {
            $(let _ = $arg;)*
            unsafe {
                guard(c, stringify!($fname), $mask, |i| {
                    Err(i.error(format_args!(concat!(stringify!($fname), ": not supported: ", $why))))
                })
            }
        }
    };
}

// ------------------------------------------------------------------ FMU state

/// An FMU state handed to the host: the serialized instance (`Instance::save_state`).
/// `repr(C)`: the magic number is first, where a check of a foreign pointer reads it.
#[repr(C)]
pub struct FmuState {
    magic: u64,
    bytes: Vec<u8>,
}

const STATE_MAGIC: u64 = 0x4576_5374_6174_6532; // "EvState2"

unsafe fn fmu_state<'a>(p: Fmi2FmuState) -> Option<&'a mut FmuState> {
    let p = p as *mut FmuState;
    if p.is_null() {
        return None;
    }
    // SAFETY: the host passes back a pointer this FMU returned and did not free (FMI rule); the
    // magic number catches most other pointers.
    let s = unsafe { &mut *p };
    (s.magic == STATE_MAGIC).then_some(s)
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2GetFMUstate", mask::FMU_STATE, |i| {
            if state.is_null() {
                return Err(i.error(format_args!("fmi2GetFMUstate: FMUstate is NULL")));
            }
            let bytes = i.save_state();
            match fmu_state(*state) {
                // a previous state of ours: reuse it, as FMI 2.0 suggests
                Some(s) => s.bytes = bytes,
                None if (*state).is_null() => {
                    *state = Box::into_raw(Box::new(FmuState { magic: STATE_MAGIC, bytes })) as Fmi2FmuState
                }
                None => {
                    return Err(
                        i.error(format_args!("fmi2GetFMUstate: *FMUstate is not NULL and not a state of this FMU"))
                    )
                }
            }
            Ok(FMI2_OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2SetFMUstate", mask::FMU_STATE, |i| match fmu_state(state) {
            Some(s) => i.restore_state(&s.bytes),
            None => Err(i.error(format_args!("fmi2SetFMUstate: not an FMU state of this FMU"))),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2FreeFMUstate", mask::FMU_STATE, |i| {
            if state.is_null() || (*state).is_null() {
                return Ok(FMI2_OK); // nothing to free
            }
            match fmu_state(*state) {
                Some(s) => {
                    s.magic = 0;
                    // SAFETY: made by Box::into_raw in fmi2GetFMUstate or fmi2DeSerializeFMUstate.
                    drop(Box::from_raw(s as *mut FmuState));
                    *state = std::ptr::null_mut();
                    Ok(FMI2_OK)
                }
                None => Err(i.error(format_args!("fmi2FreeFMUstate: not an FMU state of this FMU"))),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Fmi2Component,
    state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2SerializedFMUstateSize", mask::FMU_STATE, |i| match (fmu_state(state), size.is_null()) {
            (Some(s), false) => {
                *size = s.bytes.len();
                Ok(FMI2_OK)
            }
            (None, _) => Err(i.error(format_args!("fmi2SerializedFMUstateSize: not an FMU state of this FMU"))),
            (_, true) => Err(i.error(format_args!("fmi2SerializedFMUstateSize: size is NULL"))),
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Fmi2Component,
    state: Fmi2FmuState,
    bytes: *mut Fmi2Byte,
    size: usize,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2SerializeFMUstate", mask::FMU_STATE, |i| {
            let Some(s) = fmu_state(state) else {
                return Err(i.error(format_args!("fmi2SerializeFMUstate: not an FMU state of this FMU")));
            };
            let n = s.bytes.len();
            if size < n {
                return Err(i.error(format_args!("fmi2SerializeFMUstate: buffer of {size} bytes; the state needs {n}")));
            }
            match slice_mut(bytes as *mut u8, n) {
                Some(out) => {
                    out.copy_from_slice(&s.bytes);
                    Ok(FMI2_OK)
                }
                None => Err(i.error(format_args!("fmi2SerializeFMUstate: serializedState is NULL"))),
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Fmi2Component,
    bytes: *const Fmi2Byte,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    unsafe {
        guard(c, "fmi2DeSerializeFMUstate", mask::FMU_STATE, |i| {
            let Some(data) = slice(bytes as *const u8, size) else {
                return Err(i.error(format_args!("fmi2DeSerializeFMUstate: serializedState is NULL with size {size}")));
            };
            if state.is_null() {
                return Err(i.error(format_args!("fmi2DeSerializeFMUstate: FMUstate is NULL")));
            }
            // check it all now, so a bad buffer fails here and not at fmi2SetFMUstate
            if let Err(e) = crate::fmu::state::deserialize(data) {
                return Err(i.error(format_args!("fmi2DeSerializeFMUstate: {e}")));
            }
            // FMI 2.0: *FMUstate is NULL (allocate) or a previous state of ours (reuse it)
            let bytes = data.to_vec();
            match fmu_state(*state) {
                Some(s) => s.bytes = bytes,
                None if (*state).is_null() => {
                    *state = Box::into_raw(Box::new(FmuState { magic: STATE_MAGIC, bytes })) as Fmi2FmuState
                }
                None => {
                    return Err(i.error(format_args!(
                        "fmi2DeSerializeFMUstate: *FMUstate is not NULL and not a state of this FMU"
                    )))
                }
            }
            Ok(FMI2_OK)
        })
    }
}

unsupported!(
    fmi2GetDirectionalDerivative,
    mask::DIRECTIONAL_DERIVATIVE,
    "providesDirectionalDerivative is false",
    (v_unknown: *const Fmi2ValueReference, n_unknown: usize, v_known: *const Fmi2ValueReference, n_known: usize, dv_known: *const Fmi2Real, dv_unknown: *mut Fmi2Real)
);
unsupported!(
    fmi2SetRealInputDerivatives,
    mask::SET_REAL_INPUT_DERIVATIVES,
    "canInterpolateInputs is false",
    (vr: *const Fmi2ValueReference, nvr: usize, order: *const Fmi2Integer, value: *const Fmi2Real)
);
unsupported!(
    fmi2GetRealOutputDerivatives,
    mask::GET_REAL_OUTPUT_DERIVATIVES,
    "maxOutputDerivativeOrder is 0",
    (vr: *const Fmi2ValueReference, nvr: usize, order: *const Fmi2Integer, value: *mut Fmi2Real)
);

#[cfg(test)]
mod tests {
    use super::resource_path;
    use std::path::PathBuf;

    #[test]
    fn resource_urls() {
        assert_eq!(resource_path("file:///tmp/a%20b/resources"), Some(PathBuf::from("/tmp/a b/resources")));
        assert_eq!(resource_path("file:/tmp/x"), Some(PathBuf::from("/tmp/x")));
        assert_eq!(resource_path("file://localhost/tmp/x/"), Some(PathBuf::from("/tmp/x/")));
        assert_eq!(resource_path("/tmp/x"), Some(PathBuf::from("/tmp/x")));
        assert_eq!(resource_path("http://example.com/x"), None);
        assert_eq!(resource_path("file:///bad%zz"), None);
    }
}
