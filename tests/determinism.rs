//! Determinism (docs/ARCHITECTURE.md, "Numerics"): the same host profile through the exported C
//! functions gives bit-identical outputs, run after run and instance beside instance, for every
//! layout with torque vectoring, slip control and the dynamic split on. The same loop also checks
//! that stepping with every feature on allocates nothing (a thread-local counting allocator, so
//! tests running on other threads do not disturb the count).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CString;

use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmi2::*;
use ev_propulsion::fmu::generated::{GUID, VARIABLES};
use ev_propulsion::fmu::params;
use ev_propulsion::fmu::table::VarType;

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static EVENTS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if COUNTING.with(|c| c.get()) {
        EVENTS.with(|e| e.set(e.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        count();
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

const LAYOUTS: [&str; 4] = ["rwd.toml", "awd_1x1.toml", "awd_2x2.toml", "trimotor_1f2r.toml"];
const INPUTS: [&str; 8] = [
    "Driver.GasPedal",
    "Driver.SteeringWheelAngle",
    "Vehicle.vx",
    "Vehicle.YawRate",
    "PT.WFL.rotv",
    "PT.WFR.rotv",
    "PT.WRL.rotv",
    "PT.WRR.rotv",
];
const STEPS: usize = 2500;

fn vr(name: &str) -> u32 {
    VARIABLES[params::find(name).unwrap()].vr
}

/// An instance of `layout` with every feature on, initialized at t = 0.
fn instance(layout: &str) -> Fmi2Component {
    let cb = Fmi2CallbackFunctions {
        logger: None,
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let guid = CString::new(GUID).unwrap();
    let l = CString::new(layout).unwrap();
    let features = [vr("TV_active"), vr("SC_active"), vr("Dynamic_split_active")];
    unsafe {
        let c =
            fmi2Instantiate(c"determinism".as_ptr(), FMI2_CO_SIMULATION, guid.as_ptr(), std::ptr::null(), &cb, 0, 0);
        assert!(!c.is_null());
        assert_eq!(fmi2SetString(c, &vr("ParamsFile"), 1, &l.as_ptr()), FMI2_OK);
        assert_eq!(fmi2SetBoolean(c, features.as_ptr(), 3, [FMI2_TRUE; 3].as_ptr()), FMI2_OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
        assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
        assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
        c
    }
}

/// The host's inputs for step `n`: pedal, steering sweep, speed, yaw rate and wheel speeds with
/// rear-wheel spin bursts (the bench's profile, compressed in time); and the step length: mostly
/// 1 ms, some 2.5 ms (partial ticks) and 10 ms steps.
fn profile(n: usize, t: f64, v: &mut [f64; 8]) -> f64 {
    use std::f64::consts::TAU;
    let pedal = 0.5 + 0.45 * (TAU * t / 0.9).sin();
    let swa = 1.2 * (TAU * t / 1.3).sin();
    let vx = 15.0 + 10.0 * (TAU * t / 2.0).sin();
    let yaw = vx * swa / 15.0 / 2.9;
    let spin = 1.0 + 0.15 * (TAU * t / 0.4).sin().max(0.0);
    let w = vx / 0.344;
    let dw = 0.8 * yaw / 0.344;
    *v = [pedal, swa, vx, yaw, w - dw, w + dw, (w - dw) * spin, (w + dw) * spin];
    match n % 100 {
        37 => 2.5e-3,
        71 => 1e-2,
        _ => 1e-3,
    }
}

/// A run in lock-step with others: each call advances every instance by one step and appends the
/// bits of all Real outputs of each to its trace. Returns the number of allocations and frees.
fn run(cs: &[Fmi2Component], traces: &mut [Vec<u64>]) -> usize {
    let inputs: Vec<u32> = INPUTS.iter().map(|n| vr(n)).collect();
    let outputs: Vec<u32> = VARIABLES
        .iter()
        .filter(|v| v.ty == VarType::Real && v.causality == ev_propulsion::fmu::table::Causality::Output)
        .map(|v| v.vr)
        .collect();
    assert!(outputs.len() >= 20);
    for tr in traces.iter_mut() {
        tr.reserve(STEPS * outputs.len());
    }
    let mut out = vec![0.0f64; outputs.len()];
    let mut v = [0.0; 8];
    let mut t = 0.0;
    EVENTS.with(|e| e.set(0));
    COUNTING.with(|c| c.set(true));
    for n in 0..STEPS {
        let h = profile(n, t, &mut v);
        for (c, tr) in cs.iter().zip(traces.iter_mut()) {
            unsafe {
                assert_eq!(fmi2SetReal(*c, inputs.as_ptr(), inputs.len(), v.as_ptr()), FMI2_OK);
                assert_eq!(fmi2DoStep(*c, t, h, FMI2_TRUE), FMI2_OK);
                assert_eq!(fmi2GetReal(*c, outputs.as_ptr(), outputs.len(), out.as_mut_ptr()), FMI2_OK);
            }
            tr.extend(out.iter().map(|x| x.to_bits()));
        }
        t += h;
    }
    COUNTING.with(|c| c.set(false));
    EVENTS.with(|e| e.get())
}

fn free(c: Fmi2Component) {
    unsafe {
        assert_eq!(fmi2Terminate(c), FMI2_OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn repeated_runs_are_bit_identical_and_allocate_nothing() {
    for layout in LAYOUTS {
        // one instance alone, then two side by side (shared state between instances would show)
        let a = instance(layout);
        let mut first = vec![Vec::new()];
        assert_eq!(run(&[a], &mut first), 0, "{layout}: allocations or frees while stepping");
        free(a);
        let (b, c) = (instance(layout), instance(layout));
        let mut pair = vec![Vec::new(), Vec::new()];
        assert_eq!(run(&[b, c], &mut pair), 0, "{layout}: allocations or frees while stepping");
        free(b);
        free(c);
        let f = f64::from_bits;
        assert!(first[0].iter().all(|&x| f(x).is_finite()), "{layout}: non-finite output");
        assert!(first[0].iter().any(|&x| f(x) != 0.0), "{layout}: all outputs zero");
        for (k, other) in pair.iter().enumerate() {
            if let Some(i) = first[0].iter().zip(other).position(|(x, y)| x != y) {
                panic!("{layout}: run {} differs at output word {i}: {} vs {}", k + 2, f(first[0][i]), f(other[i]));
            }
            assert_eq!(first[0].len(), other.len());
        }
    }
}
