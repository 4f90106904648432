//! FMU state through the exported C functions: save at t1, run to t2, restore, run again to t2:
//! bit-identical; a serialized state restored into a fresh instance continues identically; a
//! corrupted or foreign buffer is rejected with fmi2Error, never a crash.

use std::ffi::{c_char, c_void, CString};
use std::sync::atomic::{AtomicUsize, Ordering};

use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmi2::*;
use ev_propulsion::model::generated::{GUID, VARIABLES};
use ev_propulsion::model::params;
use ev_propulsion::model::vars::{Causality, VarType};

static ERRORS: AtomicUsize = AtomicUsize::new(0);

/// Six-argument logger cast to the variadic type (see tests/alloc.rs).
unsafe extern "C" fn logger(
    _: *mut c_void,
    _: *const c_char,
    status: Fmi2Status,
    _: *const c_char,
    _: *const c_char,
    _: *const c_char,
) {
    if status >= FMI2_ERROR {
        ERRORS.fetch_add(1, Ordering::SeqCst);
    }
}
type Fixed = unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, *const c_char);

fn callbacks() -> Fmi2CallbackFunctions {
    Fmi2CallbackFunctions {
        // SAFETY: see tests/alloc.rs
        logger: Some(unsafe {
            std::mem::transmute::<
                Fixed,
                unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, ...),
            >(logger)
        }),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    }
}

fn vr(name: &str) -> u32 {
    VARIABLES[params::find(name).unwrap()].vr
}

unsafe fn new_instance(cb: &Fmi2CallbackFunctions) -> Fmi2Component {
    let guid = CString::new(GUID).unwrap();
    let c = unsafe { fmi2Instantiate(c"s".as_ptr(), FMI2_CO_SIMULATION, guid.as_ptr(), std::ptr::null(), cb, 0, 0) };
    assert!(!c.is_null());
    c
}

unsafe fn init(c: Fmi2Component) {
    unsafe {
        let l = CString::new("awd_2x2.toml").unwrap();
        assert_eq!(fmi2SetString(c, &vr("ParamsFile"), 1, &l.as_ptr()), FMI2_OK);
        let on = [vr("SC_active"), vr("TV_active"), vr("Dynamic_split_active")];
        assert_eq!(fmi2SetBoolean(c, on.as_ptr(), 3, [1, 1, 1].as_ptr()), FMI2_OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
    }
}

fn outputs() -> Vec<u32> {
    VARIABLES.iter().filter(|v| v.ty == VarType::Real && v.causality == Causality::Output).map(|v| v.vr).collect()
}

/// Steps k = from..to with a profile that slips the RL wheel and steers; returns all outputs.
unsafe fn run(c: Fmi2Component, from: usize, to: usize) -> Vec<f64> {
    let ins: Vec<u32> = [
        "Driver.GasPedal",
        "Driver.SteeringWheelAngle",
        "Vehicle.vx",
        "PT.WFL.rotv",
        "PT.WFR.rotv",
        "PT.WRL.rotv",
        "PT.WRR.rotv",
    ]
    .iter()
    .map(|n| vr(n))
    .collect();
    let outs = outputs();
    let mut all = Vec::new();
    let mut y = vec![0.0; outs.len()];
    for k in from..to {
        let t = k as f64 * 1e-3;
        let vx = 3.0 + 2.0 * t;
        let w = vx / 0.344;
        let u = [0.6 + 0.3 * (3.0 * t).sin(), 0.8 * (t).sin(), vx, w, w, w * (1.0 + 0.3 * (t > 0.5) as i32 as f64), w];
        unsafe {
            assert_eq!(fmi2SetReal(c, ins.as_ptr(), ins.len(), u.as_ptr()), FMI2_OK);
            assert_eq!(fmi2DoStep(c, t, 1e-3, 1), FMI2_OK);
            assert_eq!(fmi2GetReal(c, outs.as_ptr(), outs.len(), y.as_mut_ptr()), FMI2_OK);
        }
        all.extend_from_slice(&y);
    }
    all
}

#[test]
fn save_run_restore_rerun_is_bit_identical() {
    let cb = callbacks();
    unsafe {
        let c = new_instance(&cb);
        init(c);
        run(c, 0, 700);
        let mut s: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), FMI2_OK);
        let first = run(c, 700, 1500);
        assert_eq!(fmi2SetFMUstate(c, s), FMI2_OK);
        let again = run(c, 700, 1500);
        assert!(first == again, "restored run differs");
        // reuse of the same state object, then free (twice is harmless: the pointer is nulled)
        assert_eq!(fmi2GetFMUstate(c, &mut s), FMI2_OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut s), FMI2_OK);
        assert!(s.is_null());
        assert_eq!(fmi2FreeFMUstate(c, &mut s), FMI2_OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn serialized_state_continues_in_a_fresh_instance() {
    let cb = callbacks();
    unsafe {
        let a = new_instance(&cb);
        init(a);
        run(a, 0, 900);
        let mut s: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(a, &mut s), FMI2_OK);
        let mut n = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(a, s, &mut n), FMI2_OK);
        let mut buf = vec![0 as c_char; n];
        assert_eq!(fmi2SerializeFMUstate(a, s, buf.as_mut_ptr(), n), FMI2_OK);
        let want = run(a, 900, 1600);

        let b = new_instance(&cb); // fresh: Instantiated, default parameters
        let mut t: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(fmi2DeSerializeFMUstate(b, buf.as_ptr(), n, &mut t), FMI2_OK);
        assert_eq!(fmi2SetFMUstate(b, t), FMI2_OK);
        let got = run(b, 900, 1600);
        assert!(want == got, "fresh instance continued differently");
        assert_eq!(fmi2FreeFMUstate(b, &mut t), FMI2_OK);
        assert_eq!(fmi2FreeFMUstate(a, &mut s), FMI2_OK);
        fmi2FreeInstance(a);
        fmi2FreeInstance(b);
    }
}

#[test]
fn corrupted_or_foreign_buffers_are_rejected() {
    let cb = callbacks();
    unsafe {
        let c = new_instance(&cb);
        init(c);
        run(c, 0, 100);
        let mut s: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), FMI2_OK);
        let mut n = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(c, s, &mut n), FMI2_OK);
        let mut buf = vec![0 as c_char; n];
        assert_eq!(fmi2SerializeFMUstate(c, s, buf.as_mut_ptr(), n), FMI2_OK);
        // too small a buffer
        assert_eq!(fmi2SerializeFMUstate(c, s, buf.as_mut_ptr(), n - 1), FMI2_ERROR);
        let before = ERRORS.load(Ordering::SeqCst);
        let mut rejected = 0;
        let mut seed = 0x1234_5678_9abc_def0u64;
        for k in 0..400 {
            let mut bad = buf.clone();
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            match k % 4 {
                0 => bad[(seed as usize) % n] ^= 1 << (seed % 8),
                1 => bad.truncate((seed as usize) % n),
                2 => bad.iter_mut().for_each(|b| *b = (seed as c_char).wrapping_add(1)),
                _ => bad.extend_from_slice(&[7, 7, 7]),
            }
            let mut t: Fmi2FmuState = std::ptr::null_mut();
            let st = fmi2DeSerializeFMUstate(c, bad.as_ptr(), bad.len(), &mut t);
            assert_eq!(st, FMI2_ERROR, "case {k}");
            assert!(t.is_null());
            rejected += 1;
        }
        assert_eq!(rejected, 400);
        assert_eq!(ERRORS.load(Ordering::SeqCst) - before, 400, "every rejection is logged");
        // a pointer that is not a state of ours
        let mut x = 0u64;
        assert_eq!(fmi2SetFMUstate(c, &mut x as *mut u64 as Fmi2FmuState), FMI2_ERROR);
        // the instance is untouched and still runs
        run(c, 100, 200);
        assert_eq!(fmi2FreeFMUstate(c, &mut s), FMI2_OK);
        fmi2FreeInstance(c);
    }
}
