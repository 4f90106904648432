//! FMU state through the exported C functions: save at t1, run to t2, restore, run again to t2:
//! bit-identical; a serialized state restored into a fresh instance continues identically; a
//! corrupted or foreign buffer is rejected with fmi2Error, never a crash.

mod common;

use std::ffi::c_char;

use common::{vr, Fmu};
use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmi2::*;
use ev_propulsion::fmu::generated::VARIABLES;
use ev_propulsion::fmu::table::{Causality, VarType};

/// An initialized AWD 2x2 instance with slip control, vectoring and the active split on.
fn init() -> Fmu {
    let f = Fmu::new("s");
    f.setup_and_enter(Some("awd_2x2.toml"));
    assert_eq!(f.set_boolean(&["SC_active", "TV_active", "Dynamic_split_active"], &[true, true, true]), FMI2_OK);
    f.exit_init();
    f
}

fn outputs() -> Vec<u32> {
    VARIABLES.iter().filter(|v| v.ty == VarType::Real && v.causality == Causality::Output).map(|v| v.vr).collect()
}

/// Steps k = from..to with a profile that slips the RL wheel and steers; returns all outputs.
fn run(f: &Fmu, from: usize, to: usize) -> Vec<f64> {
    let c = f.c;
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
    let f = init();
    let c = f.c;
    unsafe {
        run(&f, 0, 700);
        let mut s: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), FMI2_OK);
        let first = run(&f, 700, 1500);
        assert_eq!(fmi2SetFMUstate(c, s), FMI2_OK);
        let again = run(&f, 700, 1500);
        assert!(first == again, "restored run differs");
        // reuse of the same state object, then free (twice is harmless: the pointer is nulled)
        assert_eq!(fmi2GetFMUstate(c, &mut s), FMI2_OK);
        assert_eq!(fmi2FreeFMUstate(c, &mut s), FMI2_OK);
        assert!(s.is_null());
        assert_eq!(fmi2FreeFMUstate(c, &mut s), FMI2_OK);
    }
}

#[test]
fn serialized_state_continues_in_a_fresh_instance() {
    let fa = init();
    let a = fa.c;
    unsafe {
        run(&fa, 0, 900);
        let mut s: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(a, &mut s), FMI2_OK);
        let mut n = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(a, s, &mut n), FMI2_OK);
        let mut buf = vec![0 as c_char; n];
        assert_eq!(fmi2SerializeFMUstate(a, s, buf.as_mut_ptr(), n), FMI2_OK);
        let want = run(&fa, 900, 1600);

        let fb = Fmu::new("fresh"); // Instantiated, default parameters
        let b = fb.c;
        let mut t: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(fmi2DeSerializeFMUstate(b, buf.as_ptr(), n, &mut t), FMI2_OK);
        assert_eq!(fmi2SetFMUstate(b, t), FMI2_OK);
        let got = run(&fb, 900, 1600);
        assert!(want == got, "fresh instance continued differently");
        assert_eq!(fmi2FreeFMUstate(b, &mut t), FMI2_OK);
        assert_eq!(fmi2FreeFMUstate(a, &mut s), FMI2_OK);
    }
}

#[test]
fn corrupted_or_foreign_buffers_are_rejected() {
    let f = init();
    let c = f.c;
    unsafe {
        run(&f, 0, 100);
        let mut s: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), FMI2_OK);
        let mut n = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(c, s, &mut n), FMI2_OK);
        let mut buf = vec![0 as c_char; n];
        assert_eq!(fmi2SerializeFMUstate(c, s, buf.as_mut_ptr(), n), FMI2_OK);
        // too small a buffer
        assert_eq!(fmi2SerializeFMUstate(c, s, buf.as_mut_ptr(), n - 1), FMI2_ERROR);
        f.messages(); // from here on, count the errors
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
        let errors = f.messages().iter().filter(|m| m.status >= FMI2_ERROR).count();
        assert_eq!(errors, 400, "every rejection is logged");
        // a pointer that is not a state of ours
        let mut x = 0u64;
        assert_eq!(fmi2SetFMUstate(c, &mut x as *mut u64 as Fmi2FmuState), FMI2_ERROR);
        // the instance is untouched and still runs
        run(&f, 100, 200);
        assert_eq!(fmi2FreeFMUstate(c, &mut s), FMI2_OK);
    }
}
