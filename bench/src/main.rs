//! The real-time benchmark host (`make bench`).
//!
//! Unzips the packaged `target/fmu/EvPropulsion.fmu`, dlopens `binaries/linux64/EvPropulsion.so`
//! and drives it through the FMI 2.0 C ABI the way a real-time (HiL/DiL) host does: instantiate
//! with a logger, set the parameter file and the feature switches, set up, initialize, then a
//! fixed-step loop of fmi2SetReal (8 inputs) → fmi2DoStep → fmi2GetReal (21 outputs) with a
//! moving pedal / steering / speed / wheel-slip profile. For every layout with torque vectoring,
//! slip control and the dynamic split on, and for communication steps of 1 ms and 10 ms, it
//! times each step (set + doStep + get) with `Instant` into a pre-allocated buffer and reports
//! median, p99, p99.9 and max, the real-time factor and the instantiate / initialization times.
//!
//! Allocation: the malloc family of this process is interposed ([`malloc_count`]), so every
//! `malloc`/`free` of the FMU *and* of this host is counted; the count over the timed loop must
//! be 0 and the run fails otherwise.
//!
//! Usage: `cargo run --release -p bench -- [--fmu PATH] [--steps N] [--warmup N] [--cpu K|none]
//! [--fifo] [--closed-loop] [--out PATH] [--fmpy PATH] [--only LAYOUT.toml] [--step-ms 1|10]`; defaults: the packaged FMU, 10⁶ steps, 50 000 warm-up
//! steps, pinned to the last CPU, `out/bench.md`, fmpy fragment `out/bench_fmpy.md`.

mod malloc_count;

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

// ------------------------------------------------------------------ the FMI 2.0 C ABI, as a host sees it

type Component = *mut c_void;
type Status = c_uint;
const OK: Status = 0;
const CO_SIMULATION: c_uint = 1;

type Logger = unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

#[repr(C)]
struct Callbacks {
    logger: Option<Logger>,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    component_environment: *mut c_void,
}

type Instantiate = unsafe extern "C" fn(
    *const c_char,
    c_uint,
    *const c_char,
    *const c_char,
    *const Callbacks,
    c_int,
    c_int,
) -> Component;
type Setup = unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> Status;
type Plain = unsafe extern "C" fn(Component) -> Status;
type Free = unsafe extern "C" fn(Component);
type SetReal = unsafe extern "C" fn(Component, *const c_uint, usize, *const f64) -> Status;
type GetReal = unsafe extern "C" fn(Component, *const c_uint, usize, *mut f64) -> Status;
type SetInt = unsafe extern "C" fn(Component, *const c_uint, usize, *const c_int) -> Status;
type SetString = unsafe extern "C" fn(Component, *const c_uint, usize, *const *const c_char) -> Status;
type DoStep = unsafe extern "C" fn(Component, f64, f64, c_int) -> Status;

/// The entry points, resolved once (the library stays loaded as long as this lives).
struct Fmu {
    _lib: libloading::Library,
    instantiate: Instantiate,
    setup: Setup,
    enter_init: Plain,
    exit_init: Plain,
    terminate: Plain,
    free: Free,
    set_real: SetReal,
    get_real: GetReal,
    set_integer: SetInt,
    set_boolean: SetInt,
    set_string: SetString,
    do_step: DoStep,
}

impl Fmu {
    fn load(so: &Path) -> Result<Self, String> {
        // SAFETY: loading the FMU runs no initializers of concern (Rust cdylib); every symbol is
        // looked up with the C type of the FMI 2.0 header.
        unsafe {
            let lib = libloading::Library::new(so).map_err(|e| format!("{}: {e}", so.display()))?;
            macro_rules! sym {
                ($name:literal) => {
                    *lib.get(concat!($name, "\0").as_bytes()).map_err(|e| format!("{}: {e}", $name))?
                };
            }
            Ok(Fmu {
                instantiate: sym!("fmi2Instantiate"),
                setup: sym!("fmi2SetupExperiment"),
                enter_init: sym!("fmi2EnterInitializationMode"),
                exit_init: sym!("fmi2ExitInitializationMode"),
                terminate: sym!("fmi2Terminate"),
                free: sym!("fmi2FreeInstance"),
                set_real: sym!("fmi2SetReal"),
                get_real: sym!("fmi2GetReal"),
                set_integer: sym!("fmi2SetInteger"),
                set_boolean: sym!("fmi2SetBoolean"),
                set_string: sym!("fmi2SetString"),
                do_step: sym!("fmi2DoStep"),
                _lib: lib,
            })
        }
    }
}

static LOG_CALLS: AtomicU64 = AtomicU64::new(0);
static LOG_PRINT: AtomicBool = AtomicBool::new(true);

/// The host's logger. Stable Rust cannot define a C-variadic function, so this takes the six
/// arguments the FMU always passes (format "%s" and one string) and is cast to the variadic type:
/// on x86-64 System V the fixed arguments travel in the same registers either way.
unsafe extern "C" fn logger(
    _env: *mut c_void,
    name: *const c_char,
    status: Status,
    category: *const c_char,
    _fmt: *const c_char,
    msg: *const c_char,
) {
    LOG_CALLS.fetch_add(1, Ordering::Relaxed);
    if LOG_PRINT.load(Ordering::Relaxed) && !msg.is_null() {
        // SAFETY: the FMU passes NUL-terminated strings that live for the call.
        let (n, c, m) = unsafe { (CStr::from_ptr(name), CStr::from_ptr(category), CStr::from_ptr(msg)) };
        eprintln!("[{} {} status {status}] {}", n.to_string_lossy(), c.to_string_lossy(), m.to_string_lossy());
    }
}

type FixedLogger =
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, *const c_char);

fn callbacks() -> Callbacks {
    Callbacks {
        // SAFETY: see `logger`.
        logger: Some(unsafe { std::mem::transmute::<FixedLogger, Logger>(logger) }),
        allocate_memory: Some(libc::calloc as unsafe extern "C" fn(usize, usize) -> *mut c_void),
        free_memory: Some(libc::free as unsafe extern "C" fn(*mut c_void)),
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    }
}

// ------------------------------------------------------------------ modelDescription.xml

#[derive(Clone, Copy, PartialEq, Debug)]
enum Ty {
    Real,
    Integer,
    Boolean,
    String,
}

/// GUID and (name, value reference, type) of every variable; a minimal reader of the attributes
/// this host needs (the file is the FMU's own, generated, well-formed).
struct Description {
    guid: String,
    vars: Vec<(String, u32, Ty)>,
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let i = tag.find(&key)? + key.len();
    let j = tag[i..].find('"')? + i;
    Some(tag[i..j].replace("&quot;", "\"").replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&"))
}

impl Description {
    fn parse(xml: &str) -> Result<Self, String> {
        let root = xml.find("<fmiModelDescription").ok_or("no <fmiModelDescription>")?;
        let guid = attr(&xml[root..], "guid").ok_or("no guid")?;
        let mut vars = Vec::new();
        let mut rest = xml;
        while let Some(i) = rest.find("<ScalarVariable") {
            rest = &rest[i..];
            let end = rest.find('>').ok_or("unterminated ScalarVariable")?;
            let tag = &rest[..end];
            let name = attr(tag, "name").ok_or("ScalarVariable without name")?;
            let vr: u32 = attr(tag, "valueReference").and_then(|v| v.parse().ok()).ok_or("bad valueReference")?;
            let body = &rest[end..];
            let ty =
                [("<Real", Ty::Real), ("<Integer", Ty::Integer), ("<Boolean", Ty::Boolean), ("<String", Ty::String)]
                    .iter()
                    .filter_map(|(t, ty)| body.find(t).map(|p| (p, *ty)))
                    .min_by_key(|(p, _)| *p)
                    .map(|(_, ty)| ty)
                    .ok_or("ScalarVariable without type")?;
            vars.push((name, vr, ty));
            rest = &rest[end..];
        }
        Ok(Description { guid, vars })
    }

    fn vr(&self, name: &str, ty: Ty) -> Result<u32, String> {
        self.vars
            .iter()
            .find(|(n, _, t)| n == name && *t == ty)
            .map(|(_, vr, _)| *vr)
            .ok_or_else(|| format!("no {ty:?} variable {name} in modelDescription.xml"))
    }
}

// ------------------------------------------------------------------ the maneuver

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

const OUTPUTS: [&str; 21] = [
    "PT.WFL.Trq_Drive",
    "PT.WFR.Trq_Drive",
    "PT.WRL.Trq_Drive",
    "PT.WRR.Trq_Drive",
    "PT.Trq_Supp2Bdy1.y",
    "MCU.AccelRequest",
    "MCU.TorqueDemand",
    "MCU.TorqueAvailPropulsion",
    "MCU.TorqueAvailRegen",
    "TM.F2R.Front",
    "TM.F2R.Rear",
    "TM.L2R.Front",
    "TM.L2R.Rear",
    "TM.SlipControl.FL",
    "TM.SlipControl.FR",
    "TM.SlipControl.RL",
    "TM.SlipControl.RR",
    "TM.Slip.RL",
    "TM.Slip.RR",
    "Battery.Power",
    "Battery.Energy",
];

const LAYOUTS: [&str; 4] = ["rwd.toml", "awd_1x1.toml", "awd_2x2.toml", "trimotor_1f2r.toml"];
const FEATURES: [&str; 3] = ["TV_active", "SC_active", "Dynamic_split_active"];

/// The host's inputs at time `t` (s): pedal waves between 0.1 and 0.9 (regeneration and
/// propulsion), the steering wheel sweeps ±69° (through the vectoring dead band and up to its
/// saturation), speed 8..32 m/s, and the rear wheels spin up in short bursts (up to 12 % slip, so
/// slip control engages) with a left/right speed difference that follows the yaw rate.
fn profile(t: f64, radius: f64, v: &mut [f64; 8]) {
    use std::f64::consts::TAU;
    let pedal = 0.5 + 0.4 * (TAU * t / 7.0).sin();
    let swa = 1.2 * (TAU * t / 11.0).sin();
    let vx = 20.0 + 12.0 * (TAU * t / 40.0).sin();
    let yaw = vx * (swa / 15.0) / 2.9; // kinematic bicycle: δ = swa / ratio, wheelbase 2.9 m
    let burst = (TAU * t / 3.0).sin().max(0.0).powi(4);
    let spin = 1.0 + 0.12 * burst * pedal;
    let w = vx / radius;
    let dw = 0.5 * 1.6 * yaw / radius; // half track · yaw rate, at the wheel
    *v = [pedal, swa, vx, yaw, w - dw, w + dw, (w - dw) * spin, (w + dw) * spin];
}

// ------------------------------------------------------------------ one measurement

struct Run {
    layout: &'static str,
    h: f64,
    steps: usize,
    sorted_ns: Vec<u64>,
    sum_ns: u128,
    instantiate_us: f64,
    init_us: f64,
    allocs: u64,
    frees: u64,
    heap_delta: i64,
    log_calls: u64,
    bad_status: u32,
    checksum: f64,
}

impl Run {
    fn pct(&self, p: f64) -> u64 {
        let n = self.sorted_ns.len();
        let k = ((p * n as f64).ceil() as usize).clamp(1, n) - 1;
        self.sorted_ns[k]
    }
    fn mean(&self) -> f64 {
        self.sum_ns as f64 / self.steps as f64
    }
    fn rtf(&self) -> f64 {
        self.steps as f64 * self.h / (self.sum_ns as f64 * 1e-9)
    }
}

struct Vrs {
    params_file: u32,
    features: [u32; 3],
    /// `TV_closed_loop`, set too when the bench runs with `--closed-loop`
    closed_loop: Option<u32>,
    mode: u32,
    radius: u32,
    inputs: [u32; 8],
    outputs: [u32; 21],
}

impl Vrs {
    fn new(d: &Description, closed_loop: bool) -> Result<Self, String> {
        let mut inputs = [0; 8];
        for (v, n) in inputs.iter_mut().zip(INPUTS) {
            *v = d.vr(n, Ty::Real)?;
        }
        let mut outputs = [0; 21];
        for (v, n) in outputs.iter_mut().zip(OUTPUTS) {
            *v = d.vr(n, Ty::Real)?;
        }
        let mut features = [0; 3];
        for (v, n) in features.iter_mut().zip(FEATURES) {
            *v = d.vr(n, Ty::Boolean)?;
        }
        Ok(Vrs {
            params_file: d.vr("ParamsFile", Ty::String)?,
            features,
            closed_loop: if closed_loop { Some(d.vr("TV_closed_loop", Ty::Boolean)?) } else { None },
            mode: d.vr("Driver.DrivingMode", Ty::Integer)?,
            radius: d.vr("VehicleParams.WheelRadius", Ty::Real)?,
            inputs,
            outputs,
        })
    }
}

/// The stepping loop: steps `n0 ..` of length `h`, one duration per element of `ns`.
/// Returns the OR of all statuses and a checksum of the outputs. Allocates nothing.
#[allow(clippy::too_many_arguments)]
fn steps(
    fmu: &Fmu,
    c: Component,
    vrs: &Vrs,
    h: f64,
    radius: f64,
    n0: usize,
    ns: &mut [u64],
    out: &mut [f64; 21],
) -> (u32, f64) {
    let mut status = 0;
    let mut checksum = 0.0;
    let mut v = [0.0; 8];
    for (k, d) in ns.iter_mut().enumerate() {
        let t = (n0 + k) as f64 * h;
        profile(t, radius, &mut v);
        let start = Instant::now();
        // SAFETY: c is a live instance; the arrays match the counts passed.
        unsafe {
            status |= (fmu.set_real)(c, vrs.inputs.as_ptr(), vrs.inputs.len(), v.as_ptr());
            status |= (fmu.do_step)(c, t, h, 1);
            status |= (fmu.get_real)(c, vrs.outputs.as_ptr(), vrs.outputs.len(), out.as_mut_ptr());
        }
        *d = start.elapsed().as_nanos() as u64;
        checksum += out[0] + out[4] + out[20];
    }
    (status, std::hint::black_box(checksum))
}

fn check(what: &str, s: Status) -> Result<(), String> {
    if s == OK {
        Ok(())
    } else {
        Err(format!("{what} returned status {s}"))
    }
}

#[allow(clippy::too_many_arguments)]
fn measure(
    fmu: &Fmu,
    desc: &Description,
    vrs: &Vrs,
    resources_url: &CStr,
    layout: &'static str,
    h: f64,
    n: usize,
    warmup: usize,
) -> Result<Run, String> {
    let guid = CString::new(desc.guid.as_str()).map_err(|e| e.to_string())?;
    let cb = callbacks();
    let layout_c = CString::new(layout).map_err(|e| e.to_string())?;
    let name = CString::new(format!("bench_{layout}")).map_err(|e| e.to_string())?;
    // everything the loop touches is allocated and paged in before it
    let mut ns = vec![1u64; n];
    let mut warm = vec![1u64; warmup];
    let mut out = [0.0f64; 21];
    let mut v0 = [0.0; 8];
    LOG_PRINT.store(true, Ordering::Relaxed);

    let (a0, _) = malloc_count::counts();
    let t = Instant::now();
    // SAFETY: FMI 2.0 calling sequence on one instance; all pointers live for the calls.
    let c =
        unsafe { (fmu.instantiate)(name.as_ptr(), CO_SIMULATION, guid.as_ptr(), resources_url.as_ptr(), &cb, 0, 0) };
    let instantiate_us = t.elapsed().as_secs_f64() * 1e6;
    if c.is_null() {
        return Err(format!("{layout}: fmi2Instantiate returned NULL"));
    }
    let (a1, _) = malloc_count::counts();
    if a1 == a0 {
        return Err("the allocation counter saw no allocation in fmi2Instantiate: interposition is not working".into());
    }
    let radius;
    let t = Instant::now();
    unsafe {
        check("fmi2SetString(ParamsFile)", (fmu.set_string)(c, &vrs.params_file, 1, &layout_c.as_ptr()))?;
        check("fmi2SetBoolean(features)", (fmu.set_boolean)(c, vrs.features.as_ptr(), 3, [1, 1, 1].as_ptr()))?;
        if let Some(vr) = vrs.closed_loop {
            check("fmi2SetBoolean(TV_closed_loop)", (fmu.set_boolean)(c, &vr, 1, &1))?;
        }
        check("fmi2SetInteger(DrivingMode)", (fmu.set_integer)(c, &vrs.mode, 1, &2))?;
        check("fmi2SetupExperiment", (fmu.setup)(c, 0, 0.0, 0.0, 0, 0.0))?;
        check("fmi2EnterInitializationMode", (fmu.enter_init)(c))?;
        let mut r = 0.0;
        check("fmi2GetReal(WheelRadius)", (fmu.get_real)(c, &vrs.radius, 1, &mut r))?;
        radius = r;
        profile(0.0, radius, &mut v0);
        check("fmi2SetReal(inputs)", (fmu.set_real)(c, vrs.inputs.as_ptr(), 8, v0.as_ptr()))?;
        check("fmi2ExitInitializationMode", (fmu.exit_init)(c))?;
    }
    let init_us = t.elapsed().as_secs_f64() * 1e6;

    // warm up (caches, branch predictors, CPU frequency), then the timed loop
    let (s, _) = steps(fmu, c, vrs, h, radius, 0, &mut warm, &mut out);
    check("warm-up steps", s)?;
    LOG_PRINT.store(false, Ordering::Relaxed);
    let logs0 = LOG_CALLS.load(Ordering::Relaxed);
    let heap0 = malloc_count::in_use_bytes();
    let (a0, f0) = malloc_count::counts();
    let (bad_status, checksum) = steps(fmu, c, vrs, h, radius, warmup, &mut ns, &mut out);
    let (a1, f1) = malloc_count::counts();
    let heap1 = malloc_count::in_use_bytes();
    let log_calls = LOG_CALLS.load(Ordering::Relaxed) - logs0;
    LOG_PRINT.store(true, Ordering::Relaxed);
    unsafe {
        check("fmi2Terminate", (fmu.terminate)(c))?;
        (fmu.free)(c);
    }
    if !out.iter().all(|x| x.is_finite()) {
        return Err(format!("{layout}: non-finite output {out:?}"));
    }
    let sum_ns = ns.iter().map(|&x| x as u128).sum();
    ns.sort_unstable();
    Ok(Run {
        layout,
        h,
        steps: n,
        sorted_ns: ns,
        sum_ns,
        instantiate_us,
        init_us,
        allocs: a1 - a0,
        frees: f1 - f0,
        heap_delta: heap1 as i64 - heap0 as i64,
        log_calls,
        bad_status,
        checksum,
    })
}

// ------------------------------------------------------------------ machine, report

fn pin(cpu: Option<usize>) -> String {
    let Some(cpu) = cpu else { return "not pinned".into() };
    // SAFETY: a zeroed cpu_set_t with one bit set, for this thread.
    let ok = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    };
    if ok {
        format!("pinned to CPU {cpu}")
    } else {
        format!("pinning to CPU {cpu} failed")
    }
}

fn fifo() -> String {
    // SAFETY: plain syscall on this thread.
    let ok = unsafe {
        let p = libc::sched_param { sched_priority: 80 };
        libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) == 0
    };
    if ok {
        "SCHED_FIFO priority 80".into()
    } else {
        "SCHED_FIFO refused (SCHED_OTHER)".into()
    }
}

fn lock_memory() -> &'static str {
    // SAFETY: plain syscall.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        "memory locked (mlockall)"
    } else {
        "mlockall refused"
    }
}

fn machine() -> String {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |k: &str| {
        cpuinfo
            .lines()
            .find(|l| l.starts_with(k))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_owned())
            .unwrap_or_else(|| "?".into())
    };
    let cpus = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0);
    let virt = if field("flags").split(' ').any(|f| f == "hypervisor") { ", virtual machine" } else { "" };
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    format!(
        "{} (family {} model {}), {cpus} CPUs{virt}, {} MHz, Linux {}",
        field("model name"),
        field("cpu family"),
        field("model\t"),
        field("cpu MHz"),
        kernel.trim()
    )
}

/// Median cost of the timing itself (two `Instant::now` calls), ns.
fn timer_overhead() -> u64 {
    let mut v = vec![0u64; 200_000];
    for d in v.iter_mut() {
        let s = Instant::now();
        *d = s.elapsed().as_nanos() as u64;
    }
    v.sort_unstable();
    v[v.len() / 2]
}

fn report(runs: &[Run], header: &[String], fmpy: &str) -> String {
    let mut s = String::new();
    s.push_str("# EvPropulsion real-time benchmark (`make bench`)\n\n");
    for l in header {
        s.push_str(&format!("- {l}\n"));
    }
    s.push_str(
        "\nEach step is one fmi2SetReal (8 inputs) + fmi2DoStep + fmi2GetReal (21 outputs) on the dlopened \
         `binaries/linux64/EvPropulsion.so`, TV_active = SC_active = Dynamic_split_active = true, driving mode \
         sport, moving pedal / steering / speed / rear-wheel-spin profile. ns per step; RTF = simulated time / \
         time spent in the FMU calls. Allocations and frees: the interposed malloc family over the timed loop \
         (FMU and host).\n\n",
    );
    s.push_str("| layout | step | steps | median ns | p99 ns | p99.9 ns | max ns | mean ns | RTF | instantiate µs | init µs | allocs / frees (heap Δ B) | log msgs |\n");
    s.push_str("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in runs {
        s.push_str(&format!(
            "| {} | {} ms | {} | {} | {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {} / {} ({}) | {} |\n",
            r.layout.trim_end_matches(".toml"),
            r.h * 1e3,
            r.steps,
            r.pct(0.5),
            r.pct(0.99),
            r.pct(0.999),
            r.sorted_ns[r.steps - 1],
            r.mean(),
            r.rtf(),
            r.instantiate_us,
            r.init_us,
            r.allocs,
            r.frees,
            r.heap_delta,
            r.log_calls
        ));
    }
    if let Some(r) = runs.iter().find(|r| r.layout == "awd_2x2.toml" && r.h == 1e-3) {
        let (med, p999) = (r.pct(0.5), r.pct(0.999));
        s.push_str(&format!(
            "\nTarget (AWD 2×2, all features, 1 ms): median {med} ns ≤ 250 ns: **{}**; p99.9 {p999} ns ≤ 5000 ns: **{}**.\n",
            if med <= 250 { "met" } else { "not met" },
            if p999 <= 5000 { "met" } else { "not met" }
        ));
    }
    s.push('\n');
    s.push_str(fmpy);
    s
}

// ------------------------------------------------------------------ main

struct Args {
    fmu: PathBuf,
    steps: usize,
    warmup: usize,
    cpu: Option<usize>,
    fifo: bool,
    out: PathBuf,
    fmpy: PathBuf,
    /// only this layout / this step (ms), for profiling
    only: Option<String>,
    step_ms: Option<f64>,
    /// also `TV_closed_loop` = true
    closed_loop: bool,
}

fn args() -> Result<Args, String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().ok_or("no workspace root")?.to_path_buf();
    let last_cpu = std::thread::available_parallelism().map(|n| n.get() - 1).unwrap_or(0);
    let mut a = Args {
        fmu: root.join("target/fmu/EvPropulsion.fmu"),
        steps: 1_000_000,
        warmup: 50_000,
        cpu: Some(last_cpu),
        fifo: false,
        out: root.join("out/bench.md"),
        fmpy: root.join("out/bench_fmpy.md"),
        only: None,
        step_ms: None,
        closed_loop: false,
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < v.len() {
        let val = || v.get(i + 1).cloned().ok_or(format!("{} needs a value", v[i]));
        match v[i].as_str() {
            "--fmu" => a.fmu = val()?.into(),
            "--steps" => a.steps = val()?.parse().map_err(|e| format!("--steps: {e}"))?,
            "--warmup" => a.warmup = val()?.parse().map_err(|e| format!("--warmup: {e}"))?,
            "--cpu" => {
                a.cpu = if val()? == "none" { None } else { Some(val()?.parse().map_err(|e| format!("--cpu: {e}"))?) }
            }
            "--out" => a.out = val()?.into(),
            "--fmpy" => a.fmpy = val()?.into(),
            "--only" => a.only = Some(val()?),
            "--closed-loop" => {
                a.closed_loop = true;
                i += 1;
                continue;
            }
            "--step-ms" => a.step_ms = Some(val()?.parse().map_err(|e| format!("--step-ms: {e}"))?),
            "--fifo" => {
                a.fifo = true;
                i += 1;
                continue;
            }
            other => return Err(format!("unknown argument {other}")),
        }
        i += 2;
    }
    if a.steps == 0 {
        return Err("--steps must be > 0".into());
    }
    Ok(a)
}

fn run() -> Result<(), String> {
    let a = args()?;
    let mut header = vec![format!("machine: {}", machine())];
    header.push(format!("host: {}, {}", pin(a.cpu), if a.fifo { fifo() } else { "SCHED_OTHER".into() }));

    // unpack the FMU as a host does
    let dir = std::env::temp_dir().join(format!("evprop-bench-{}", std::process::id()));
    let file = std::fs::File::open(&a.fmu).map_err(|e| format!("{}: {e} (run `make fmu`)", a.fmu.display()))?;
    zip::ZipArchive::new(file).and_then(|mut z| z.extract(&dir)).map_err(|e| format!("{}: {e}", a.fmu.display()))?;
    let xml = std::fs::read_to_string(dir.join("modelDescription.xml")).map_err(|e| e.to_string())?;
    let desc = Description::parse(&xml)?;
    let vrs = Vrs::new(&desc, a.closed_loop)?;
    let so = dir.join("binaries/linux64/EvPropulsion.so");
    let resources = CString::new(format!("file://{}", dir.join("resources").display())).map_err(|e| e.to_string())?;
    let t = Instant::now();
    let fmu = Fmu::load(&so)?;
    let dlopen_us = t.elapsed().as_secs_f64() * 1e6;
    header.push(format!("FMU: {} (GUID {}), dlopen {dlopen_us:.0} µs", a.fmu.display(), desc.guid));
    header.push(lock_memory().to_owned());
    if a.closed_loop {
        header.push("TV_closed_loop = true: closed-loop yaw-rate torque vectoring on every run".to_owned());
    }
    let overhead = timer_overhead();
    header.push(format!("timer: std::time::Instant, {overhead} ns per reading pair (included in every figure)"));
    header.push(format!("{} warm-up steps before each timed run of {} steps", a.warmup, a.steps));

    let mut runs = Vec::new();
    for h in [1e-3, 1e-2] {
        if a.step_ms.is_some_and(|ms| ms * 1e-3 != h) {
            continue;
        }
        for layout in LAYOUTS {
            if a.only.as_ref().is_some_and(|o| o != layout) {
                continue;
            }
            let r = measure(&fmu, &desc, &vrs, &resources, layout, h, a.steps, a.warmup)?;
            eprintln!(
                "{layout:>20} h={:>2} ms  median {:>6} ns  p99.9 {:>6} ns  max {:>8} ns  allocs {} frees {}  (checksum {:.3e})",
                h * 1e3,
                r.pct(0.5),
                r.pct(0.999),
                r.sorted_ns[r.steps - 1],
                r.allocs,
                r.frees,
                r.checksum
            );
            runs.push(r);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);

    let fmpy = std::fs::read_to_string(&a.fmpy).unwrap_or_else(|_| {
        format!("(fmpy timing not found at {}: `make bench` runs bench/fmpy_bench.py first)\n", a.fmpy.display())
    });
    let text = report(&runs, &header, &fmpy);
    if let Some(d) = a.out.parent() {
        std::fs::create_dir_all(d).map_err(|e| e.to_string())?;
    }
    std::fs::write(&a.out, &text).map_err(|e| format!("{}: {e}", a.out.display()))?;
    println!("{text}");
    println!("(written to {})", a.out.display());

    let bad: Vec<String> = runs
        .iter()
        .filter(|r| r.allocs != 0 || r.frees != 0 || r.bad_status != 0 || r.log_calls != 0)
        .map(|r| {
            format!(
                "{} h={} s: {} allocs, {} frees, {} log messages, status bits {} (heap Δ {} B)",
                r.layout, r.h, r.allocs, r.frees, r.log_calls, r.bad_status, r.heap_delta
            )
        })
        .collect();
    if !bad.is_empty() {
        return Err(format!("the stepping loop is not clean:\n  {}", bad.join("\n  ")));
    }
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("bench: {e}");
        std::process::exit(1);
    }
}
