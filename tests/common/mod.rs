//! A small host for the robustness tests: one FMU instance driven through the exported C
//! functions in process, with a logger that keeps the instance's messages.

#![allow(dead_code)]

use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::Mutex;

use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmi2::*;
use ev_propulsion::fmu::generated::{GUID, VARIABLES};
use ev_propulsion::fmu::params;
use ev_propulsion::fmu::table::VarType;

/// One logged message.
#[derive(Clone, Debug)]
pub struct Msg {
    pub status: Fmi2Status,
    pub category: String,
    pub text: String,
}

#[derive(Default)]
struct Sink(Mutex<Vec<Msg>>);

/// The FMU always calls `logger(env, name, status, category, "%s", msg)`: this takes those six
/// arguments and is cast to the variadic type (see tests/alloc.rs).
unsafe extern "C" fn logger(
    env: *mut c_void,
    _name: *const c_char,
    status: Fmi2Status,
    category: *const c_char,
    _fmt: *const c_char,
    msg: *const c_char,
) {
    let text = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    // SAFETY: env is the instance's Sink, alive as long as the instance.
    let sink = unsafe { &*(env as *const Sink) };
    sink.0.lock().unwrap().push(Msg { status, category: text(category), text: text(msg) });
}

type Fixed = unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, *const c_char);

pub fn vr(name: &str) -> u32 {
    VARIABLES[index(name)].vr
}

pub fn index(name: &str) -> usize {
    params::find(name).unwrap_or_else(|| panic!("no variable {name}"))
}

/// An instance of the FMU (freed on drop).
pub struct Fmu {
    pub c: Fmi2Component,
    sink: Box<Sink>,
}

// SAFETY: an FMI instance may be used from any thread, one call at a time; Fmu is not Sync.
unsafe impl Send for Fmu {}

impl Fmu {
    /// Instantiates with the repository as resource location (its params/ are found).
    pub fn new(name: &str) -> Fmu {
        let sink = Box::<Sink>::default();
        let cb = Fmi2CallbackFunctions {
            // SAFETY: see `logger`.
            logger: Some(unsafe {
                std::mem::transmute::<
                    Fixed,
                    unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, ...),
                >(logger)
            }),
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: &*sink as *const Sink as *mut c_void,
        };
        let name = CString::new(name).unwrap();
        let guid = CString::new(GUID).unwrap();
        let res = CString::new(format!("file://{}", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let c = unsafe { fmi2Instantiate(name.as_ptr(), FMI2_CO_SIMULATION, guid.as_ptr(), res.as_ptr(), &cb, 0, 0) };
        assert!(!c.is_null(), "fmi2Instantiate failed");
        Fmu { c, sink }
    }

    /// The messages logged since the last call of this.
    pub fn messages(&self) -> Vec<Msg> {
        std::mem::take(&mut *self.sink.0.lock().unwrap())
    }

    pub fn set_real(&self, names: &[&str], x: &[f64]) -> Fmi2Status {
        let v: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        assert_eq!(v.len(), x.len());
        unsafe { fmi2SetReal(self.c, v.as_ptr(), v.len(), x.as_ptr()) }
    }

    pub fn set_integer(&self, names: &[&str], x: &[i32]) -> Fmi2Status {
        let v: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        unsafe { fmi2SetInteger(self.c, v.as_ptr(), v.len(), x.as_ptr()) }
    }

    pub fn set_boolean(&self, names: &[&str], x: &[bool]) -> Fmi2Status {
        let v: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        let x: Vec<Fmi2Boolean> = x.iter().map(|b| *b as Fmi2Boolean).collect();
        unsafe { fmi2SetBoolean(self.c, v.as_ptr(), v.len(), x.as_ptr()) }
    }

    pub fn set_string(&self, names: &[&str], x: &[&str]) -> Fmi2Status {
        let v: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        let owned: Vec<CString> = x.iter().map(|s| CString::new(*s).unwrap()).collect();
        let p: Vec<Fmi2String> = owned.iter().map(|s| s.as_ptr()).collect();
        unsafe { fmi2SetString(self.c, v.as_ptr(), v.len(), p.as_ptr()) }
    }

    /// Sets variable `i` of the table (of any type) to `x` (Boolean: x != 0; String: ignored,
    /// a shipped file name is set).
    pub fn set_index(&self, i: usize, x: f64) -> Fmi2Status {
        let info = &VARIABLES[i];
        let v = [info.vr];
        unsafe {
            match info.ty {
                VarType::Real => fmi2SetReal(self.c, v.as_ptr(), 1, &x),
                VarType::Integer => fmi2SetInteger(self.c, v.as_ptr(), 1, &(x as i32)),
                VarType::Boolean => fmi2SetBoolean(self.c, v.as_ptr(), 1, &((x != 0.0) as i32)),
                VarType::String => fmi2SetString(self.c, v.as_ptr(), 1, &c"rwd.toml".as_ptr()),
            }
        }
    }

    pub fn get_real(&self, names: &[&str]) -> Vec<f64> {
        let v: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        self.get_real_vr(&v)
    }

    pub fn get_real_vr(&self, v: &[u32]) -> Vec<f64> {
        let mut x = vec![f64::NAN; v.len()];
        let s = unsafe { fmi2GetReal(self.c, v.as_ptr(), v.len(), x.as_mut_ptr()) };
        assert_eq!(s, FMI2_OK, "fmi2GetReal: {:?}", self.messages());
        x
    }

    pub fn get_integer(&self, names: &[&str]) -> Vec<i32> {
        let v: Vec<u32> = names.iter().map(|n| vr(n)).collect();
        let mut x = vec![i32::MIN; v.len()];
        let s = unsafe { fmi2GetInteger(self.c, v.as_ptr(), v.len(), x.as_mut_ptr()) };
        assert_eq!(s, FMI2_OK, "fmi2GetInteger: {:?}", self.messages());
        x
    }

    pub fn get_string(&self, name: &str) -> String {
        let v = [vr(name)];
        let mut p: Fmi2String = std::ptr::null();
        let s = unsafe { fmi2GetString(self.c, v.as_ptr(), 1, &mut p) };
        assert_eq!(s, FMI2_OK, "fmi2GetString: {:?}", self.messages());
        assert!(!p.is_null());
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }

    /// Variable `i` of the table as f64 (Real, Integer, Boolean).
    pub fn get_index(&self, i: usize) -> f64 {
        let info = &VARIABLES[i];
        let v = [info.vr];
        let (s, x) = unsafe {
            match info.ty {
                VarType::Real => {
                    let mut x = f64::NAN;
                    (fmi2GetReal(self.c, v.as_ptr(), 1, &mut x), x)
                }
                VarType::Integer => {
                    let mut x = 0;
                    (fmi2GetInteger(self.c, v.as_ptr(), 1, &mut x), x as f64)
                }
                VarType::Boolean => {
                    let mut x = 0;
                    (fmi2GetBoolean(self.c, v.as_ptr(), 1, &mut x), x as f64)
                }
                VarType::String => panic!("get_index of a String"),
            }
        };
        assert_eq!(s, FMI2_OK, "get {}: {:?}", info.name, self.messages());
        x
    }

    pub fn setup_and_enter(&self, layout: Option<&str>) {
        if let Some(l) = layout {
            assert_eq!(self.set_string(&["ParamsFile"], &[l]), FMI2_OK, "{:?}", self.messages());
        }
        unsafe {
            assert_eq!(fmi2SetupExperiment(self.c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
            assert_eq!(fmi2EnterInitializationMode(self.c), FMI2_OK);
        }
    }

    pub fn exit_init(&self) {
        assert_eq!(unsafe { fmi2ExitInitializationMode(self.c) }, FMI2_OK, "{:?}", self.messages());
    }

    /// ParamsFile (if given), setup, initialization: StepComplete at t = 0.
    pub fn init(&self, layout: Option<&str>) {
        self.setup_and_enter(layout);
        self.exit_init();
    }

    pub fn step(&self, t: f64, h: f64) -> Fmi2Status {
        unsafe { fmi2DoStep(self.c, t, h, 1) }
    }

    pub fn terminate(&self) -> Fmi2Status {
        unsafe { fmi2Terminate(self.c) }
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) };
    }
}
