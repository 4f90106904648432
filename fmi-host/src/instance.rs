//! One FMU instance behind typed calls: instantiate with the host's callbacks, set and get by
//! name or by value reference, the co-simulation calling sequence (FMI 2.0 section 4.2.4), the
//! FMU-state functions (section 2.1.8), freed on drop.
//!
//! The `_vr` calls allocate nothing (they only pass the caller's slices through the API table):
//! those are the ones for counted or timed loops. The by-name calls look names up and collect
//! into vectors; the getters by name assert fmi2OK, with the messages in the panic.

use std::ffi::{CStr, CString};

use crate::api::Api;
use crate::callbacks::{LogMode, Msg, Sink};
use crate::description::{Description, ScalarType};
use crate::types::*;

/// Arguments of fmi2Instantiate besides the callbacks.
#[derive(Clone, Debug)]
pub struct Options<'a> {
    pub name: &'a str,
    /// fmuResourceLocation (a `file:` URI), None: NULL
    pub resources: Option<&'a str>,
    pub logging_on: bool,
    pub log: LogMode,
}

impl<'a> Options<'a> {
    pub fn new(name: &'a str) -> Self {
        Options { name, resources: None, logging_on: false, log: LogMode::Collect }
    }
}

/// A serialized FMU state.
pub type StateBytes = Vec<u8>;

/// An instance of an FMU (co-simulation), freed on drop.
pub struct Instance<'h> {
    pub api: &'h Api,
    pub desc: &'h Description,
    /// the fmi2Component
    pub c: Component,
    sink: Box<Sink>,
}

// SAFETY: an FMI instance may be used from any thread, one call at a time; Instance is not Sync
// (every call takes &self, so a shared reference across threads would allow concurrent calls).
unsafe impl Send for Instance<'_> {}

impl<'h> Instance<'h> {
    /// fmi2Instantiate (co-simulation, not visible) with the host's callbacks and a fresh sink.
    pub fn new(api: &'h Api, desc: &'h Description, o: &Options) -> Result<Instance<'h>, String> {
        let sink = Box::new(Sink::new(o.log));
        let cb = sink.callbacks();
        let name = CString::new(o.name).map_err(|e| e.to_string())?;
        let guid = CString::new(desc.guid.as_str()).map_err(|e| e.to_string())?;
        let res = o.resources.map(CString::new).transpose().map_err(|e| e.to_string())?;
        let res_p = res.as_ref().map_or(std::ptr::null(), |r| r.as_ptr());
        // SAFETY: valid strings and callbacks; the sink is boxed, so its address (the component
        // environment) stays put for the instance's life.
        let c = unsafe {
            (api.instantiate)(name.as_ptr(), CO_SIMULATION, guid.as_ptr(), res_p, &cb, FALSE, o.logging_on as Boolean)
        };
        if c.is_null() {
            return Err(format!("fmi2Instantiate({}) returned NULL: {:?}", o.name, sink.take()));
        }
        Ok(Instance { api, desc, c, sink })
    }

    /// The messages logged since the last call of this (LogMode::Collect).
    pub fn messages(&self) -> Vec<Msg> {
        self.sink.take()
    }

    pub fn sink(&self) -> &Sink {
        &self.sink
    }

    /// The value references of `names` (panics on an unknown name).
    pub fn vrs(&self, names: &[&str]) -> Vec<u32> {
        names.iter().map(|n| self.desc.vr(n)).collect()
    }

    // ------------------------------------------------------------------ by value reference

    pub fn set_real_vr(&self, vr: &[u32], x: &[f64]) -> Status {
        assert_eq!(vr.len(), x.len());
        // SAFETY: a live instance; both arrays have vr.len() elements.
        unsafe { (self.api.set_real)(self.c, vr.as_ptr(), vr.len(), x.as_ptr()) }
    }

    pub fn set_integer_vr(&self, vr: &[u32], x: &[i32]) -> Status {
        assert_eq!(vr.len(), x.len());
        // SAFETY: as set_real_vr.
        unsafe { (self.api.set_integer)(self.c, vr.as_ptr(), vr.len(), x.as_ptr()) }
    }

    /// Booleans as fmi2Boolean (0 / 1).
    pub fn set_boolean_vr(&self, vr: &[u32], x: &[Boolean]) -> Status {
        assert_eq!(vr.len(), x.len());
        // SAFETY: as set_real_vr.
        unsafe { (self.api.set_boolean)(self.c, vr.as_ptr(), vr.len(), x.as_ptr()) }
    }

    pub fn set_string_vr(&self, vr: &[u32], x: &[&CStr]) -> Status {
        assert_eq!(vr.len(), x.len());
        let p: Vec<FmiString> = x.iter().map(|s| s.as_ptr()).collect();
        // SAFETY: as set_real_vr; the strings live for the call.
        unsafe { (self.api.set_string)(self.c, vr.as_ptr(), vr.len(), p.as_ptr()) }
    }

    pub fn get_real_into(&self, vr: &[u32], out: &mut [f64]) -> Status {
        assert_eq!(vr.len(), out.len());
        // SAFETY: as set_real_vr.
        unsafe { (self.api.get_real)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    pub fn get_integer_into(&self, vr: &[u32], out: &mut [i32]) -> Status {
        assert_eq!(vr.len(), out.len());
        // SAFETY: as set_real_vr.
        unsafe { (self.api.get_integer)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    pub fn get_boolean_into(&self, vr: &[u32], out: &mut [Boolean]) -> Status {
        assert_eq!(vr.len(), out.len());
        // SAFETY: as set_real_vr.
        unsafe { (self.api.get_boolean)(self.c, vr.as_ptr(), vr.len(), out.as_mut_ptr()) }
    }

    /// The Reals of `vr`; asserts fmi2OK.
    pub fn get_real_vr(&self, vr: &[u32]) -> Vec<f64> {
        let mut x = vec![f64::NAN; vr.len()];
        let s = self.get_real_into(vr, &mut x);
        assert_eq!(s, OK, "fmi2GetReal: {:?}", self.messages());
        x
    }

    // ------------------------------------------------------------------ by name

    pub fn set_real(&self, names: &[&str], x: &[f64]) -> Status {
        self.set_real_vr(&self.vrs(names), x)
    }

    pub fn set_integer(&self, names: &[&str], x: &[i32]) -> Status {
        self.set_integer_vr(&self.vrs(names), x)
    }

    pub fn set_boolean(&self, names: &[&str], x: &[bool]) -> Status {
        let x: Vec<Boolean> = x.iter().map(|b| *b as Boolean).collect();
        self.set_boolean_vr(&self.vrs(names), &x)
    }

    pub fn set_string(&self, names: &[&str], x: &[&str]) -> Status {
        let owned: Vec<CString> = x.iter().map(|s| CString::new(*s).unwrap()).collect();
        let refs: Vec<&CStr> = owned.iter().map(|s| s.as_c_str()).collect();
        self.set_string_vr(&self.vrs(names), &refs)
    }

    /// Asserts fmi2OK.
    pub fn get_real(&self, names: &[&str]) -> Vec<f64> {
        self.get_real_vr(&self.vrs(names))
    }

    /// Asserts fmi2OK.
    pub fn get_integer(&self, names: &[&str]) -> Vec<i32> {
        let v = self.vrs(names);
        let mut x = vec![i32::MIN; v.len()];
        let s = self.get_integer_into(&v, &mut x);
        assert_eq!(s, OK, "fmi2GetInteger: {:?}", self.messages());
        x
    }

    /// Asserts fmi2OK and that every value is fmi2True or fmi2False.
    pub fn get_boolean(&self, names: &[&str]) -> Vec<bool> {
        let v = self.vrs(names);
        let mut x = vec![-7; v.len()];
        let s = self.get_boolean_into(&v, &mut x);
        assert_eq!(s, OK, "fmi2GetBoolean: {:?}", self.messages());
        assert!(x.iter().all(|b| *b == TRUE || *b == FALSE), "fmi2GetBoolean: {x:?}");
        x.iter().map(|b| *b == TRUE).collect()
    }

    /// Asserts fmi2OK and a non-NULL string.
    pub fn get_string(&self, name: &str) -> String {
        let v = [self.desc.vr(name)];
        let mut p: FmiString = std::ptr::null();
        // SAFETY: one value reference, one output slot.
        let s = unsafe { (self.api.get_string)(self.c, v.as_ptr(), 1, &mut p) };
        assert_eq!(s, OK, "fmi2GetString: {:?}", self.messages());
        assert!(!p.is_null());
        // SAFETY: the FMU's string, valid until the next call on the instance; copied now.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }

    /// Sets variable `i` of the description (Real: `x`, Integer and Enumeration: `x as i32`,
    /// Boolean: `x != 0`); a String is set to `text`.
    pub fn set_index(&self, i: usize, x: f64, text: &CStr) -> Status {
        let var = &self.desc.vars[i];
        let v = [var.vr];
        match var.ty {
            ScalarType::Real => self.set_real_vr(&v, &[x]),
            ScalarType::Integer | ScalarType::Enumeration => self.set_integer_vr(&v, &[x as i32]),
            ScalarType::Boolean => self.set_boolean_vr(&v, &[(x != 0.0) as Boolean]),
            ScalarType::String => self.set_string_vr(&v, &[text]),
        }
    }

    /// Variable `i` of the description as f64 (Real, Integer, Enumeration, Boolean); asserts
    /// fmi2OK.
    pub fn get_index(&self, i: usize) -> f64 {
        let var = &self.desc.vars[i];
        let v = [var.vr];
        let (s, x) = match var.ty {
            ScalarType::Real => {
                let mut x = [f64::NAN];
                (self.get_real_into(&v, &mut x), x[0])
            }
            ScalarType::Integer | ScalarType::Enumeration => {
                let mut x = [0];
                (self.get_integer_into(&v, &mut x), x[0] as f64)
            }
            ScalarType::Boolean => {
                let mut x = [0];
                (self.get_boolean_into(&v, &mut x), x[0] as f64)
            }
            ScalarType::String => panic!("get_index of the String {}", var.name),
        };
        assert_eq!(s, OK, "get {}: {:?}", var.name, self.messages());
        x
    }

    // ------------------------------------------------------------------ calling sequence

    /// fmi2SetupExperiment without tolerance.
    pub fn setup_experiment(&self, start: f64, stop: Option<f64>) -> Status {
        // SAFETY: a live instance.
        unsafe {
            (self.api.setup_experiment)(self.c, FALSE, 0.0, start, stop.is_some() as Boolean, stop.unwrap_or(0.0))
        }
    }

    pub fn enter_initialization_mode(&self) -> Status {
        // SAFETY: a live instance.
        unsafe { (self.api.enter_initialization_mode)(self.c) }
    }

    pub fn exit_initialization_mode(&self) -> Status {
        // SAFETY: a live instance.
        unsafe { (self.api.exit_initialization_mode)(self.c) }
    }

    /// fmi2DoStep with noSetFMUStatePriorToCurrentPoint = true.
    pub fn do_step(&self, t: f64, h: f64) -> Status {
        // SAFETY: a live instance.
        unsafe { (self.api.do_step)(self.c, t, h, TRUE) }
    }

    pub fn terminate(&self) -> Status {
        // SAFETY: a live instance.
        unsafe { (self.api.terminate)(self.c) }
    }

    pub fn reset(&self) -> Status {
        // SAFETY: a live instance.
        unsafe { (self.api.reset)(self.c) }
    }

    /// fmi2GetRealStatus(fmi2LastSuccessfulTime); asserts fmi2OK.
    pub fn last_successful_time(&self) -> f64 {
        let mut t = f64::NAN;
        // SAFETY: a live instance, one output.
        let s = unsafe { (self.api.get_real_status)(self.c, LAST_SUCCESSFUL_TIME, &mut t) };
        assert_eq!(s, OK, "fmi2GetRealStatus: {:?}", self.messages());
        t
    }

    // ------------------------------------------------------------------ FMU state
    //
    // # Safety (every function here)
    //
    // `state` (or `*state`) is NULL or an FMU state this instance's FMU returned and has not
    // freed: the FMU may dereference it. (An FMU that checks its states, as this repository's
    // does, rejects anything else with fmi2Error; the standard does not require that.)

    /// fmi2GetFMUstate into `state` (NULL: a new one; else reused).
    ///
    /// # Safety
    /// See the section comment.
    pub unsafe fn get_fmu_state(&self, state: &mut FmuState) -> Status {
        // SAFETY: a live instance; the caller vouches for *state.
        unsafe { (self.api.get_fmu_state)(self.c, state) }
    }

    /// # Safety
    /// See the section comment.
    pub unsafe fn set_fmu_state(&self, state: FmuState) -> Status {
        // SAFETY: a live instance; the caller vouches for state.
        unsafe { (self.api.set_fmu_state)(self.c, state) }
    }

    /// fmi2FreeFMUstate; the FMU sets `state` to NULL.
    ///
    /// # Safety
    /// See the section comment.
    pub unsafe fn free_fmu_state(&self, state: &mut FmuState) -> Status {
        // SAFETY: a live instance; the caller vouches for *state.
        unsafe { (self.api.free_fmu_state)(self.c, state) }
    }

    /// fmi2SerializedFMUstateSize then fmi2SerializeFMUstate into a buffer of that size.
    ///
    /// # Safety
    /// See the section comment.
    pub unsafe fn serialize_fmu_state(&self, state: FmuState) -> Result<StateBytes, Status> {
        let mut n = 0usize;
        // SAFETY: a live instance, one output; the caller vouches for state.
        let s = unsafe { (self.api.serialized_fmu_state_size)(self.c, state, &mut n) };
        if s != OK {
            return Err(s);
        }
        let mut buf = vec![0u8; n];
        // SAFETY: as above.
        match unsafe { self.serialize_fmu_state_into(state, &mut buf) } {
            OK => Ok(buf),
            s => Err(s),
        }
    }

    /// fmi2SerializeFMUstate into `buf` (of any size).
    ///
    /// # Safety
    /// See the section comment.
    pub unsafe fn serialize_fmu_state_into(&self, state: FmuState, buf: &mut [u8]) -> Status {
        // SAFETY: a live instance; buf has buf.len() bytes; the caller vouches for state.
        unsafe { (self.api.serialize_fmu_state)(self.c, state, buf.as_mut_ptr() as *mut Byte, buf.len()) }
    }

    /// fmi2DeSerializeFMUstate of `bytes` into `state` (NULL: a new one).
    ///
    /// # Safety
    /// See the section comment.
    pub unsafe fn deserialize_fmu_state(&self, bytes: &[u8], state: &mut FmuState) -> Status {
        // SAFETY: a live instance; bytes has bytes.len() bytes; the caller vouches for *state.
        unsafe { (self.api.de_serialize_fmu_state)(self.c, bytes.as_ptr() as *const Byte, bytes.len(), state) }
    }
}

impl Drop for Instance<'_> {
    fn drop(&mut self) {
        // SAFETY: the instance is live and freed once; fmi2FreeInstance is allowed in every state.
        unsafe { (self.api.free_instance)(self.c) };
    }
}
