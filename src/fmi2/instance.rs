//! One FMU instance: the FMI 2.0 co-simulation state machine, the logger, parameter handling and
//! the get/set rules. Everything here is safe Rust on slices; `super` turns the C pointers into
//! them.
//!
//! Error policy: a call that returns `fmi2Error` because of its arguments (unknown value
//! reference, NaN, value out of range, wrong state) has changed nothing and the instance stays
//! usable; only a caught panic moves it to the Fatal state.

use std::ffi::{CStr, CString};
use std::fmt::Write as _;
use std::path::PathBuf;

use super::types::*;
use crate::fmu::files;
use crate::fmu::generated::{self as g, LOG_CATEGORIES, N_VARS, VARIABLES};
use crate::fmu::table::{Causality, VarInfo, VarType, Variability};
use crate::fmu::{params, state};
use crate::model::Model;
use crate::model::Vars;

/// FMI 2.0 co-simulation states (Reference-FMUs naming).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    Instantiated = 1 << 1,
    InitializationMode = 1 << 2,
    StepComplete = 1 << 5,
    StepInProgress = 1 << 6,
    StepFailed = 1 << 7,
    StepCanceled = 1 << 8,
    Terminated = 1 << 9,
    Error = 1 << 10,
    Fatal = 1 << 11,
}

/// Allowed states per function (FMI 2.0 standard, section 4.2.4; as Reference-FMUs' masks).
pub mod mask {
    use super::State::*;
    const fn m(s: &[super::State]) -> u32 {
        let mut r = 0;
        let mut i = 0;
        while i < s.len() {
            r |= s[i] as u32;
            i += 1;
        }
        r
    }
    pub const SET_DEBUG_LOGGING: u32 = m(&[
        Instantiated,
        InitializationMode,
        StepComplete,
        StepInProgress,
        StepFailed,
        StepCanceled,
        Terminated,
        Error,
    ]);
    pub const SETUP_EXPERIMENT: u32 = m(&[Instantiated]);
    pub const ENTER_INITIALIZATION_MODE: u32 = m(&[Instantiated]);
    pub const EXIT_INITIALIZATION_MODE: u32 = m(&[InitializationMode]);
    pub const TERMINATE: u32 = m(&[StepComplete, StepFailed]);
    pub const RESET: u32 =
        m(&[Instantiated, InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const GET: u32 = m(&[InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const SET: u32 = m(&[Instantiated, InitializationMode, StepComplete]);
    pub const FMU_STATE: u32 =
        m(&[Instantiated, InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const DIRECTIONAL_DERIVATIVE: u32 =
        m(&[InitializationMode, StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const SET_REAL_INPUT_DERIVATIVES: u32 = m(&[Instantiated, InitializationMode, StepComplete]);
    pub const GET_REAL_OUTPUT_DERIVATIVES: u32 = m(&[StepComplete, StepFailed, StepCanceled, Terminated, Error]);
    pub const DO_STEP: u32 = m(&[StepComplete]);
    pub const CANCEL_STEP: u32 = m(&[StepInProgress]);
    pub const GET_STATUS: u32 = m(&[StepComplete, StepInProgress, StepFailed, Terminated]);
}

/// Index of a category in LOG_CATEGORIES.
#[derive(Clone, Copy)]
pub enum Category {
    Warning = 0,
    Error = 1,
    Fatal = 2,
    Calls = 3,
    Params = 4,
}

const CATEGORY_C: [&CStr; 5] = [c"logStatusWarning", c"logStatusError", c"logStatusFatal", c"logCalls", c"logParams"];

/// Marks a live instance, to catch a host passing a pointer that is not one of ours.
pub const MAGIC: u64 = 0x4576_5072_6f70_2032; // "EvProp 2"

/// `repr(C)`: the magic number is first, where a check of a foreign pointer reads it.
#[repr(C)]
pub struct Instance {
    pub magic: u64,
    name: CString,
    callbacks: Fmi2CallbackFunctions,
    /// per category of LOG_CATEGORIES
    log_on: [bool; 5],
    pub state: State,
    resources: Option<PathBuf>,
    /// values before the model is built (Instantiated, InitializationMode)
    vars: Vars,
    /// the variables the host set explicitly: a parameter file never overwrites them
    host_set: [bool; N_VARS],
    model: Option<Model>,
    start_time: f64,
    params_file_c: CString,
    /// outputs must be recomputed from new inputs before the next get
    outputs_dirty: bool,
    /// an out-of-range warning was logged for this input and no valid value came since:
    /// a host that sets the same bad value at 1 kHz gets one line, not a thousand a second
    warned: [bool; N_VARS],
    /// message buffer: logging allocates nothing
    buf: [u8; 2048],
}

/// What went wrong, already logged.
pub struct Failed;
pub type R = Result<Fmi2Status, Failed>;

impl Instance {
    pub fn new(name: &CStr, callbacks: Fmi2CallbackFunctions, resources: Option<PathBuf>, logging_on: bool) -> Self {
        let vars = crate::fmu::start_values();
        Instance {
            magic: MAGIC,
            name: name.to_owned(),
            callbacks,
            log_on: [true, true, true, logging_on, logging_on],
            state: State::Instantiated,
            resources,
            params_file_c: CString::new(vars.params_file.as_str()).unwrap_or_default(),
            vars,
            host_set: [false; N_VARS],
            model: None,
            start_time: 0.0,
            outputs_dirty: false,
            warned: [false; N_VARS],
            buf: [0; 2048],
        }
    }

    /// Logs through the host's logger as `logger(env, name, status, category, "%s", msg)`.
    /// Formats into a fixed buffer: no allocation.
    pub fn log(&mut self, status: Fmi2Status, cat: Category, args: std::fmt::Arguments) {
        let Some(logger) = self.callbacks.logger else { return };
        if !self.log_on[cat as usize] && !matches!(cat, Category::Error | Category::Fatal) {
            return;
        }
        struct W<'a> {
            buf: &'a mut [u8],
            len: usize,
        }
        impl std::fmt::Write for W<'_> {
            fn write_str(&mut self, s: &str) -> std::fmt::Result {
                for &b in s.as_bytes() {
                    // keep room for the NUL; drop interior NULs
                    if self.len + 1 < self.buf.len() && b != 0 {
                        self.buf[self.len] = b;
                        self.len += 1;
                    }
                }
                Ok(())
            }
        }
        let mut w = W { buf: &mut self.buf, len: 0 };
        let _ = w.write_fmt(args);
        let len = w.len;
        self.buf[len] = 0;
        // SAFETY: the logger comes from the host's callback struct, which FMI requires to stay
        // valid for the instance's lifetime; every string passed is NUL-terminated and outlives
        // the call.
        unsafe {
            logger(
                self.callbacks.component_environment,
                self.name.as_ptr(),
                status,
                CATEGORY_C[cat as usize].as_ptr(),
                c"%s".as_ptr(),
                self.buf.as_ptr() as *const std::ffi::c_char,
            );
        }
    }

    pub fn error(&mut self, args: std::fmt::Arguments) -> Failed {
        self.log(FMI2_ERROR, Category::Error, args);
        Failed
    }

    pub fn warn(&mut self, args: std::fmt::Arguments) {
        self.log(FMI2_WARNING, Category::Warning, args);
    }

    pub fn fatal(&mut self, what: &str, msg: &str) {
        self.state = State::Fatal;
        self.log(FMI2_FATAL, Category::Fatal, format_args!("{what}: internal error: {msg}"));
    }

    pub fn log_call(&mut self, args: std::fmt::Arguments) {
        if self.log_on[Category::Calls as usize] {
            self.log(FMI2_OK, Category::Calls, args);
        }
    }

    /// Checks that `func` may be called in the current state.
    pub fn allowed(&mut self, func: &str, mask: u32) -> Result<(), Failed> {
        if self.state as u32 & mask == 0 {
            let s = self.state;
            return Err(self.error(format_args!("{func}: illegal call sequence: not allowed in state {s:?}")));
        }
        Ok(())
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&CStr]) -> R {
        if categories.is_empty() {
            self.log_on = [on; 5];
            return Ok(FMI2_OK);
        }
        // on a copy: a call rejected for an unknown category changes nothing
        let mut log_on = self.log_on;
        for c in categories {
            match LOG_CATEGORIES.iter().position(|n| n.as_bytes() == c.to_bytes()) {
                Some(i) => log_on[i] = on,
                None => {
                    let name = c.to_string_lossy();
                    return Err(self.error(format_args!(
                        "fmi2SetDebugLogging: unknown log category \"{name}\" (known: {})",
                        LOG_CATEGORIES.join(", ")
                    )));
                }
            }
        }
        self.log_on = log_on;
        Ok(FMI2_OK)
    }

    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> R {
        if !start.is_finite() {
            return Err(self.error(format_args!("fmi2SetupExperiment: startTime = {start} is not finite")));
        }
        if let Some(stop) = stop {
            if stop.is_nan() || stop < start {
                return Err(
                    self.error(format_args!("fmi2SetupExperiment: stopTime = {stop} is before startTime = {start}"))
                );
            }
        }
        self.start_time = start;
        Ok(FMI2_OK)
    }

    pub fn enter_initialization_mode(&mut self) -> R {
        self.state = State::InitializationMode;
        Ok(FMI2_OK)
    }

    /// Validates the parameters and builds the model (unless already built for these values).
    fn build(&mut self, func: &str) -> Result<(), Failed> {
        if self.model.is_none() {
            match Model::new(self.vars.clone(), self.start_time) {
                Ok(m) => self.model = Some(m),
                Err(e) => return Err(self.error(format_args!("{func}: invalid parameters: {e}"))),
            }
        }
        Ok(())
    }

    pub fn exit_initialization_mode(&mut self) -> R {
        self.build("fmi2ExitInitializationMode")?;
        self.state = State::StepComplete;
        Ok(FMI2_OK)
    }

    pub fn terminate(&mut self) -> R {
        self.state = State::Terminated;
        Ok(FMI2_OK)
    }

    pub fn reset(&mut self) -> R {
        self.vars = crate::fmu::start_values();
        self.host_set = [false; N_VARS];
        self.model = None;
        self.start_time = 0.0;
        self.params_file_c = CString::new(self.vars.params_file.as_str()).unwrap_or_default();
        self.outputs_dirty = false;
        self.warned = [false; N_VARS];
        self.state = State::Instantiated;
        Ok(FMI2_OK)
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> R {
        let Some(m) = self.model.as_mut() else {
            return Err(self.error(format_args!("fmi2DoStep: the model is not initialized")));
        };
        match m.do_step(t, h) {
            Ok(()) => {
                self.outputs_dirty = false;
                Ok(FMI2_OK)
            }
            Err(e) => Err(self.error(format_args!("fmi2DoStep: {e}; nothing was done"))),
        }
    }

    pub fn time(&self) -> f64 {
        self.model.as_ref().map_or(self.start_time, |m| m.time())
    }

    fn vars(&self) -> &Vars {
        self.model.as_ref().map_or(&self.vars, |m| &m.vars)
    }

    /// Index of `vr` of type `ty`, or a logged error naming it.
    fn index(&mut self, func: &str, ty: VarType, vr: Fmi2ValueReference) -> Result<usize, Failed> {
        let i = match ty {
            VarType::Real => g::index_real(vr),
            VarType::Integer => g::index_integer(vr),
            VarType::Boolean => g::index_boolean(vr),
            VarType::String => g::index_string(vr),
        };
        i.ok_or_else(|| self.error(format_args!("{func}: unknown {ty:?} value reference {vr}")))
    }

    /// Makes the outputs current (they depend directly on inputs), building the model in
    /// initialization mode so the initial outputs can be read.
    fn prepare_get(&mut self, func: &str) -> Result<(), Failed> {
        if self.state == State::InitializationMode {
            self.build(func)?;
        }
        if self.outputs_dirty {
            if let Some(m) = self.model.as_mut() {
                m.refresh_outputs();
            }
            self.outputs_dirty = false;
        }
        Ok(())
    }

    pub fn get_real(&mut self, vrs: &[Fmi2ValueReference], out: &mut [f64]) -> R {
        self.prepare_get("fmi2GetReal")?;
        let vars = self.model.as_ref().map_or(&self.vars, |m| &m.vars);
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            match g::index_real(*vr) {
                Some(i) => *o = g::get_real(vars, i),
                None => return Err(self.error(format_args!("fmi2GetReal: unknown Real value reference {vr}"))),
            }
        }
        Ok(FMI2_OK)
    }

    pub fn get_integer(&mut self, vrs: &[Fmi2ValueReference], out: &mut [Fmi2Integer]) -> R {
        self.prepare_get("fmi2GetInteger")?;
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            let i = self.index("fmi2GetInteger", VarType::Integer, *vr)?;
            *o = g::get_integer(self.vars(), i);
        }
        Ok(FMI2_OK)
    }

    pub fn get_boolean(&mut self, vrs: &[Fmi2ValueReference], out: &mut [Fmi2Boolean]) -> R {
        self.prepare_get("fmi2GetBoolean")?;
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            let i = self.index("fmi2GetBoolean", VarType::Boolean, *vr)?;
            *o = if g::get_boolean(self.vars(), i) { FMI2_TRUE } else { FMI2_FALSE };
        }
        Ok(FMI2_OK)
    }

    /// The returned pointers stay valid until the next call on this instance (FMI 2.0 rule).
    pub fn get_string(&mut self, vrs: &[Fmi2ValueReference], out: &mut [Fmi2String]) -> R {
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            // The only String variable is ParamsFile, mirrored in params_file_c.
            self.index("fmi2GetString", VarType::String, *vr)?;
            *o = self.params_file_c.as_ptr();
        }
        Ok(FMI2_OK)
    }

    /// May variable `info` be set now? Inputs: before and between steps; fixed parameters: before
    /// the end of initialization; tunable parameters: also between steps.
    fn settable(&mut self, func: &str, info: &VarInfo) -> Result<(), Failed> {
        let ok = match info.causality {
            Causality::Output => false,
            Causality::Input => true,
            Causality::Parameter => match info.variability {
                Variability::Tunable => true,
                _ => matches!(self.state, State::Instantiated | State::InitializationMode),
            },
        };
        if !ok {
            let (n, c, v, s) = (info.name, info.causality, info.variability, self.state);
            return Err(self.error(format_args!("{func}: {n} ({c:?}, {v:?}) cannot be set in state {s:?}")));
        }
        Ok(())
    }

    /// Where a set goes: before the model is built, the pending values (and a model built for
    /// reading initial outputs is dropped); afterwards, the running model.
    fn vars_for_set(&mut self) -> &mut Vars {
        if matches!(self.state, State::Instantiated | State::InitializationMode) {
            self.model = None;
            &mut self.vars
        } else {
            self.outputs_dirty = true;
            &mut self.model.as_mut().expect("a model exists after initialization").vars
        }
    }

    /// Logs an out-of-range input once until a valid value arrives.
    fn warn_input(&mut self, i: usize, valid: bool, args: std::fmt::Arguments) {
        if valid {
            self.warned[i] = false;
        } else if !self.warned[i] {
            self.warned[i] = true;
            self.warn(args);
        }
    }

    /// Checks all values first, then sets them, so a rejected call changes nothing. Real inputs
    /// outside their declared range are clamped with a warning; parameters are rejected.
    pub fn set_real(&mut self, vrs: &[Fmi2ValueReference], vals: &[f64]) -> R {
        let mut status = FMI2_OK;
        let mut slow = false; // some value to clamp, or a warning to clear
        for (vr, x) in vrs.iter().zip(vals) {
            let i = self.index("fmi2SetReal", VarType::Real, *vr)?;
            let info = &VARIABLES[i];
            if info.causality != Causality::Input {
                self.settable("fmi2SetReal", info)?;
            }
            if let Err(e) = info.check_range(*x) {
                if info.causality != Causality::Input || !x.is_finite() {
                    return Err(self.error(format_args!("fmi2SetReal: {e}; value kept")));
                }
                status = FMI2_WARNING;
                slow = true;
            }
            slow |= self.warned[i];
        }
        if !slow {
            // the real-time path: every value valid, no warning to log or clear
            let before_init = matches!(self.state, State::Instantiated | State::InitializationMode);
            let vars = if before_init {
                self.model = None;
                &mut self.vars
            } else {
                self.outputs_dirty = true;
                &mut self.model.as_mut().expect("a model exists after initialization").vars
            };
            for (vr, x) in vrs.iter().zip(vals) {
                let i = g::index_real(*vr).unwrap_or_default();
                self.host_set[i] = true;
                g::set_real(vars, i, *x);
            }
            return Ok(status);
        }
        for (vr, x) in vrs.iter().zip(vals) {
            let i = g::index_real(*vr).unwrap_or_default();
            let info = &VARIABLES[i];
            let (lo, hi) = (info.min.unwrap_or(f64::MIN), info.max.unwrap_or(f64::MAX));
            let clamped = x.clamp(lo, hi);
            let n = info.name;
            self.warn_input(
                i,
                clamped == *x,
                format_args!("fmi2SetReal: {n} = {x} is outside [{lo}, {hi}]; clamped to {clamped} (logged once)"),
            );
            self.host_set[i] = true;
            g::set_real(self.vars_for_set(), i, clamped);
        }
        Ok(status)
    }

    /// Integer inputs outside their range (an invalid `Driver.DrivingMode`) keep their last valid
    /// value with a warning; parameters are rejected.
    pub fn set_integer(&mut self, vrs: &[Fmi2ValueReference], vals: &[Fmi2Integer]) -> R {
        let mut status = FMI2_OK;
        for (vr, x) in vrs.iter().zip(vals) {
            let i = self.index("fmi2SetInteger", VarType::Integer, *vr)?;
            let info = &VARIABLES[i];
            self.settable("fmi2SetInteger", info)?;
            if let Err(e) = info.check_range(*x as f64) {
                if info.causality != Causality::Input {
                    return Err(self.error(format_args!("fmi2SetInteger: {e}; value kept")));
                }
                status = FMI2_WARNING;
            }
        }
        for (vr, x) in vrs.iter().zip(vals) {
            let i = g::index_integer(*vr).unwrap_or_default();
            let info = &VARIABLES[i];
            let valid = info.check_range(*x as f64).is_ok();
            let (n, last) = (info.name, g::get_integer(self.vars(), i));
            self.warn_input(
                i,
                valid,
                format_args!("fmi2SetInteger: {n} = {x} is invalid; keeping {last} (logged once)"),
            );
            if valid {
                self.host_set[i] = true;
                g::set_integer(self.vars_for_set(), i, *x);
            }
        }
        Ok(status)
    }

    pub fn set_boolean(&mut self, vrs: &[Fmi2ValueReference], vals: &[Fmi2Boolean]) -> R {
        for vr in vrs {
            let i = self.index("fmi2SetBoolean", VarType::Boolean, *vr)?;
            self.settable("fmi2SetBoolean", &VARIABLES[i])?;
        }
        for (vr, x) in vrs.iter().zip(vals) {
            let i = g::index_boolean(*vr).unwrap_or_default();
            self.host_set[i] = true;
            g::set_boolean(self.vars_for_set(), i, *x != FMI2_FALSE);
        }
        Ok(FMI2_OK)
    }

    /// The only String variable is `ParamsFile`: setting it loads that file at once (only before
    /// initialization: it is fixed), so errors surface at the call that caused them. Atomic: if
    /// any value of the call is rejected, none is applied.
    pub fn set_string(&mut self, vrs: &[Fmi2ValueReference], vals: &[&CStr]) -> R {
        let saved = (self.vars.clone(), self.params_file_c.clone());
        let r = self.set_string_each(vrs, vals);
        if r.is_err() {
            (self.vars, self.params_file_c) = saved;
        }
        r
    }

    fn set_string_each(&mut self, vrs: &[Fmi2ValueReference], vals: &[&CStr]) -> R {
        for (vr, s) in vrs.iter().zip(vals) {
            let i = self.index("fmi2SetString", VarType::String, *vr)?;
            self.settable("fmi2SetString", &VARIABLES[i])?;
            let Ok(name) = s.to_str() else {
                return Err(self.error(format_args!("fmi2SetString: ParamsFile is not valid UTF-8")));
            };
            self.load_params_file(name)?;
            g::set_string(self.vars_for_set(), i, name);
            self.params_file_c = (*s).to_owned();
        }
        Ok(FMI2_OK)
    }

    /// Reads a parameter file: an absolute path as given, otherwise from `resources/params/`; a
    /// shipped file is also found without a resource location (embedded copy). Only a regular
    /// file of at most 1 MiB is read, without blocking (`crate::fmu::files`).
    fn load_params_file(&mut self, name: &str) -> Result<(), Failed> {
        let path = PathBuf::from(name);
        let (text, origin) = if path.is_absolute() {
            match files::read_text(&path) {
                Ok(t) => (t, name.to_owned()),
                Err(e) => return Err(self.error(format_args!("ParamsFile: {e}"))),
            }
        } else {
            if name.contains("..") || name.contains('/') || name.contains('\\') {
                return Err(self.error(format_args!(
                    "ParamsFile: \"{name}\" must be a file name in resources/params/ or an absolute path"
                )));
            }
            // Anything that exists there is read through the same checks (a FIFO is refused,
            // not passed over for the built-in copy).
            let on_disk =
                self.resources.as_ref().map(|r| r.join("params").join(name)).filter(|p| p.symlink_metadata().is_ok());
            match on_disk {
                Some(p) => match files::read_text(&p) {
                    Ok(t) => (t, format!("resources/params/{name}")),
                    Err(e) => return Err(self.error(format_args!("ParamsFile: {e}"))),
                },
                None => match params::SHIPPED_FILES.iter().find(|(n, _)| *n == name) {
                    Some((_, t)) => ((*t).to_owned(), format!("{name} (built in)")),
                    None => {
                        let shipped: Vec<&str> = params::SHIPPED_FILES.iter().map(|(n, _)| *n).collect();
                        return Err(self.error(format_args!(
                            "ParamsFile: no parameter file \"{name}\" in resources/params/ (shipped: {})",
                            shipped.join(", ")
                        )));
                    }
                },
            }
        };
        let keep = self.host_set;
        let mut vars = self.vars.clone();
        if let Err(e) = params::apply_file(&mut vars, &keep, &text, &origin) {
            return Err(self.error(format_args!("ParamsFile: {e}")));
        }
        self.vars = vars;
        self.model = None;
        self.log(FMI2_OK, Category::Params, format_args!("ParamsFile: applied {origin}"));
        Ok(())
    }

    /// The whole instance as bytes (FMU state): the FMI state, the host-set and warned flags, the
    /// start time, every variable and the model's dynamic state (`crate::fmu::state`).
    pub fn save_state(&self) -> Vec<u8> {
        let mut h = crate::model::snapshot::Writer::default();
        h.u32(self.state as u32);
        h.f64(self.start_time);
        h.u8(self.outputs_dirty as u8);
        for (set, warned) in self.host_set.iter().zip(&self.warned) {
            h.u8(*set as u8 | (*warned as u8) << 1);
        }
        state::serialize(&h.buf, &self.vars, self.model.as_ref())
    }

    /// Restores a state saved by [`Instance::save_state`] (of this or another instance of the
    /// same FMU). Checked completely before anything changes.
    pub fn restore_state(&mut self, bytes: &[u8]) -> R {
        let parsed = state::deserialize(bytes).and_then(|r| {
            let mut h = crate::model::snapshot::Reader::new(r.header);
            let st = match h.u32()? {
                x if x == State::Instantiated as u32 => State::Instantiated,
                x if x == State::InitializationMode as u32 => State::InitializationMode,
                x if x == State::StepComplete as u32 => State::StepComplete,
                x if x == State::StepFailed as u32 => State::StepFailed,
                x if x == State::Terminated as u32 => State::Terminated,
                x => return Err(format!("FMU state holds the FMI state {x}, which cannot be restored")),
            };
            let start = h.f64()?;
            let dirty = h.bool()?;
            let mut flags = [(false, false); N_VARS];
            for f in flags.iter_mut() {
                let b = h.u8()?;
                *f = (b & 1 != 0, b & 2 != 0);
            }
            if st == State::StepComplete && r.model.is_none() {
                return Err("FMU state after initialization has no model".into());
            }
            Ok((st, start, dirty, flags, r.vars, r.model))
        });
        match parsed {
            Ok((st, start, dirty, flags, vars, model)) => {
                self.state = st;
                self.start_time = start;
                self.outputs_dirty = dirty;
                for (i, (set, warned)) in flags.iter().enumerate() {
                    self.host_set[i] = *set;
                    self.warned[i] = *warned;
                }
                self.params_file_c = CString::new(vars.params_file.as_str()).unwrap_or_default();
                self.vars = vars;
                self.model = model;
                Ok(FMI2_OK)
            }
            Err(e) => Err(self.error(format_args!("FMU state rejected: {e}; nothing changed"))),
        }
    }

    /// Status queries (nothing ever runs asynchronously).
    pub fn get_real_status(&mut self, kind: Fmi2StatusKind) -> Result<f64, Failed> {
        if kind == FMI2_LAST_SUCCESSFUL_TIME {
            Ok(self.time())
        } else {
            Err(self.error(format_args!(
                "fmi2GetRealStatus: status kind {kind} has no Real value (use fmi2LastSuccessfulTime)"
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inst() -> Instance {
        let cb = Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        Instance::new(c"t", cb, None, false)
    }

    fn vr(name: &str) -> u32 {
        VARIABLES[params::find(name).unwrap()].vr
    }

    #[test]
    fn host_values_beat_the_file_whatever_the_order() {
        let mut i = inst();
        i.set_integer(&[vr("PTparams.FrontAxle.N_motor")], &[2]).ok().unwrap();
        i.set_string(&[vr("ParamsFile")], &[c"rwd.toml"]).ok().unwrap();
        assert_eq!((i.vars.params.front.n_motor, i.vars.params.rear.n_motor), (2, 1));
    }

    #[test]
    fn rejected_values_change_nothing() {
        let mut i = inst();
        let before = i.vars.clone();
        let t = vr("PTparams.RearAxle.Motor.T_max_EM");
        assert!(i.set_real(&[t, vr("PTparams.RearAxle.Motor.J_EM")], &[300.0, -1.0]).is_err());
        assert_eq!(i.vars, before);
        assert!(i.set_real(&[vr("PT.WFL.rotv")], &[f64::NAN]).is_err());
        assert!(i.set_real(&[vr("PT.WFL.Trq_Drive")], &[1.0]).is_err());
        assert!(i.set_string(&[vr("ParamsFile")], &[c"nope.toml"]).is_err());
        assert!(i.set_string(&[vr("ParamsFile")], &[c"../etc/passwd"]).is_err());
        assert_eq!(i.vars, before);
    }

    #[test]
    fn invalid_driving_mode_keeps_the_last_valid_one() {
        let mut i = inst();
        let m = vr("Driver.DrivingMode");
        assert_eq!(i.set_integer(&[m], &[2]).ok(), Some(FMI2_OK));
        assert_eq!(i.set_integer(&[m], &[7]).ok(), Some(FMI2_WARNING));
        assert_eq!(i.vars.inputs.driving_mode, 2);
        assert!(i.warned[params::find("Driver.DrivingMode").unwrap()]);
        assert_eq!(i.set_integer(&[m], &[3]).ok(), Some(FMI2_OK));
        assert!(!i.warned[params::find("Driver.DrivingMode").unwrap()]);
    }

    #[test]
    fn fixed_parameters_lock_after_initialization() {
        let mut i = inst();
        i.enter_initialization_mode().ok().unwrap();
        i.exit_initialization_mode().ok().unwrap();
        assert!(i.set_integer(&[vr("PTparams.RearAxle.N_motor")], &[2]).is_err());
        assert!(i.set_real(&[vr("PTparams.RearAxle.Motor.T_max_EM")], &[200.0]).is_ok());
        assert_eq!(i.vars().params.rear.motor.t_max, 200.0);
    }
}
