//! No heap allocation in the real-time path: a counting global allocator around a host loop of
//! fmi2SetReal → fmi2DoStep → fmi2GetReal on the exported C functions (docs/ARCHITECTURE.md,
//! "FMI rules").

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::{c_char, c_void, CString};
use std::sync::atomic::{AtomicUsize, Ordering};

use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmi2::*;
use ev_propulsion::fmu::generated::{GUID, VARIABLES};
use ev_propulsion::fmu::params;

struct Counting;
// Per thread: only the host loop's own thread is counted. The test harness's main thread does
// its own bookkeeping (allocating) right after it starts the test thread; on a loaded machine
// that overlapped the loop and failed the test with a few allocations that were not the FMU's.
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    // try_with: false during thread teardown, when the thread-local is gone
    COUNTING.try_with(Cell::get).unwrap_or(false)
}
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static FREES: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        if counting() {
            FREES.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if counting() {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

static LOGGED: AtomicUsize = AtomicUsize::new(0);

/// A logger that counts. Rust cannot define a C-variadic function on stable, so this takes the
/// six arguments the FMU always passes (format "%s" and one string) and is cast to the variadic
/// pointer type: on x86-64 System V the fixed arguments travel in the same registers either way.
unsafe extern "C" fn counting_logger(
    _: *mut c_void,
    _: *const c_char,
    _: Fmi2Status,
    _: *const c_char,
    _: *const c_char,
    _: *const c_char,
) {
    LOGGED.fetch_add(1, Ordering::Relaxed);
}

type Fixed = unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, *const c_char);

fn vr(name: &str) -> u32 {
    VARIABLES[params::find(name).unwrap()].vr
}

#[test]
fn stepping_loop_allocates_nothing() {
    let cb = Fmi2CallbackFunctions {
        // SAFETY: see counting_logger.
        logger: Some(unsafe {
            std::mem::transmute::<
                Fixed,
                unsafe extern "C" fn(*mut c_void, *const c_char, Fmi2Status, *const c_char, *const c_char, ...),
            >(counting_logger)
        }),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    };
    let guid = CString::new(GUID).unwrap();
    for layout in ["rwd.toml", "awd_1x1.toml", "awd_2x2.toml", "trimotor_1f2r.toml"] {
        unsafe {
            let c = fmi2Instantiate(c"alloc".as_ptr(), FMI2_CO_SIMULATION, guid.as_ptr(), std::ptr::null(), &cb, 0, 0);
            assert!(!c.is_null());
            let l = CString::new(layout).unwrap();
            assert_eq!(fmi2SetString(c, &vr("ParamsFile"), 1, &l.as_ptr()), FMI2_OK);
            assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), FMI2_OK);
            assert_eq!(fmi2EnterInitializationMode(c), FMI2_OK);
            assert_eq!(fmi2ExitInitializationMode(c), FMI2_OK);
            let inputs: Vec<u32> =
                ["Driver.GasPedal", "Vehicle.vx", "PT.WFL.rotv", "PT.WFR.rotv", "PT.WRL.rotv", "PT.WRR.rotv"]
                    .iter()
                    .map(|n| vr(n))
                    .collect();
            let outputs: Vec<u32> =
                VARIABLES.iter().filter(|v| v.ty == ev_propulsion::fmu::table::VarType::Real).map(|v| v.vr).collect();
            let mut vals = [0.0f64; 6];
            let mut out = vec![0.0f64; outputs.len()];
            let mode = vr("Driver.DrivingMode");
            COUNTING.set(true);
            let mut t = 0.0;
            for n in 0..20_000 {
                let pedal = 0.5 + 0.5 * (n as f64 * 1e-3).sin();
                let vx = 5.0 + 0.002 * n as f64;
                vals[0] = pedal;
                vals[1] = vx;
                for w in &mut vals[2..] {
                    *w = vx / 0.344;
                }
                assert_eq!(fmi2SetReal(c, inputs.as_ptr(), inputs.len(), vals.as_ptr()), FMI2_OK);
                assert_eq!(fmi2SetInteger(c, &mode, 1, &(1 + n / 5000 % 3)), FMI2_OK);
                // mostly 1 ms, sometimes 2.5 ms (a partial tick)
                let h = if n % 1000 == 999 { 2.5e-3 } else { 1e-3 };
                assert_eq!(fmi2DoStep(c, t, h, 1), FMI2_OK);
                t += h;
                assert_eq!(fmi2GetReal(c, outputs.as_ptr(), outputs.len(), out.as_mut_ptr()), FMI2_OK);
                // a rejected value logs through the fixed buffer: still no allocation
                assert_eq!(fmi2SetReal(c, inputs.as_ptr(), 1, [f64::NAN].as_ptr()), FMI2_ERROR);
            }
            COUNTING.set(false);
            assert!(out.iter().all(|x| x.is_finite()));
            fmi2FreeInstance(c);
        }
        assert!(LOGGED.load(Ordering::SeqCst) >= 20_000, "the rejected values were logged");
        assert_eq!(ALLOCS.load(Ordering::SeqCst), 0, "{layout}: allocations in the stepping loop");
        assert_eq!(FREES.load(Ordering::SeqCst), 0, "{layout}: frees in the stepping loop");
    }
}
