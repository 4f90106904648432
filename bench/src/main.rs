//! The real-time benchmark host (`make bench`, `make bench-reference`).
//!
//! Unpacks the packaged `target/fmu/EvPropulsion.fmu`, dlopens `binaries/linux64/EvPropulsion.so`
//! and drives it through the FMI 2.0 C ABI the way a real-time (HiL/DiL) host does, with the
//! repository's one host (the fmi-host crate: callbacks, API table, model description, typed
//! calls, allocation counter): instantiate with a logger, set the parameter file and the feature
//! switches, set up, initialize, then a fixed-step loop of fmi2SetReal (8 inputs) → fmi2DoStep →
//! fmi2GetReal (21 outputs) with a moving pedal / steering / speed / wheel-slip profile. For every
//! layout with torque vectoring, slip control and the dynamic split on, and for communication
//! steps of 1 ms and 10 ms, it times each step (set + doStep + get, plain C calls through the API
//! table) with `Instant` into a pre-allocated buffer and reports median, p99, p99.9 and max, the
//! real-time factor and the instantiate / initialization times.
//!
//! With `--reference PATH` it runs the comparison of [`reference`] instead: AWD 2×2 against the
//! Reference FMU Feedthrough, interleaved in one process.
//!
//! Allocation: the malloc family of this process is interposed (`fmi_host::interpose_malloc!`,
//! exported by build.rs), so every `malloc`/`free` of the FMU *and* of this host is counted, in
//! the whole process; the count over the timed loop must be 0 and the run fails otherwise.
//!
//! Usage: `cargo run --release -p bench -- [--fmu PATH] [--steps N] [--warmup N] [--cpu K|none]
//! [--fifo] [--closed-loop] [--out PATH] [--fmpy PATH] [--only LAYOUT.toml] [--step-ms 1|10]
//! [--reference Feedthrough.fmu [--block N]]`; defaults: the packaged FMU, 10⁶ steps, 50 000
//! warm-up steps, pinned to the last CPU, `out/bench.md` (`out/bench_reference.md` with
//! `--reference`), fmpy fragment `out/bench_fmpy.md`, blocks of 1000 steps.

mod reference;

use std::path::{Path, PathBuf};
use std::time::Instant;

use fmi_host::alloc_count::{Counter, Scope};
use fmi_host::types::{Component, Status, OK};
use fmi_host::{Api, Description, Instance, LogMode, Options, ScalarType, Sink, Unpacked};

fmi_host::interpose_malloc!();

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

/// The shipped layouts, and AWD 2×2 with every loss on (motor maps, transmissions, battery).
const LAYOUTS: [&str; 5] = ["rwd.toml", "awd_1x1.toml", "awd_2x2.toml", "trimotor_1f2r.toml", "losses.toml"];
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
        percentile(&self.sorted_ns, p)
    }
    fn mean(&self) -> f64 {
        self.sum_ns as f64 / self.steps as f64
    }
    fn rtf(&self) -> f64 {
        self.steps as f64 * self.h / (self.sum_ns as f64 * 1e-9)
    }
}

/// The value at quantile `p` of sorted durations (nearest rank).
fn percentile(sorted: &[u64], p: f64) -> u64 {
    let n = sorted.len();
    let k = ((p * n as f64).ceil() as usize).clamp(1, n) - 1;
    sorted[k]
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
            *v = d.vr_of(n, ScalarType::Real)?;
        }
        let mut outputs = [0; 21];
        for (v, n) in outputs.iter_mut().zip(OUTPUTS) {
            *v = d.vr_of(n, ScalarType::Real)?;
        }
        let mut features = [0; 3];
        for (v, n) in features.iter_mut().zip(FEATURES) {
            *v = d.vr_of(n, ScalarType::Boolean)?;
        }
        Ok(Vrs {
            params_file: d.vr_of("ParamsFile", ScalarType::String)?,
            features,
            closed_loop: if closed_loop { Some(d.vr_of("TV_closed_loop", ScalarType::Boolean)?) } else { None },
            mode: d.vr_of("Driver.DrivingMode", ScalarType::Integer)?,
            radius: d.vr_of("VehicleParams.WheelRadius", ScalarType::Real)?,
            inputs,
            outputs,
        })
    }
}

/// One FMU's stepping loop as a plain C host runs it: per step the inputs are computed (untimed),
/// then fmi2SetReal of `inputs`, fmi2DoStep, fmi2GetReal of `outputs` through the API table.
struct Stepper<'a> {
    api: &'a Api,
    c: Component,
    inputs: &'a [u32],
    outputs: &'a [u32],
    h: f64,
    /// the inputs at time t
    fill: &'a dyn Fn(f64, &mut [f64]),
}

impl Stepper<'_> {
    /// Steps `n0 ..` of length `h`, one duration per element of `ns`; `u` and `y` hold the inputs
    /// and outputs. Returns the OR of all statuses and a checksum of the outputs. Allocates nothing.
    fn run(&self, n0: usize, ns: &mut [u64], u: &mut [f64], y: &mut [f64]) -> (u32, f64) {
        assert!(u.len() == self.inputs.len() && y.len() == self.outputs.len());
        let mut status = 0;
        let mut checksum = 0.0;
        for (k, d) in ns.iter_mut().enumerate() {
            let t = (n0 + k) as f64 * self.h;
            (self.fill)(t, u);
            let start = Instant::now();
            // SAFETY: c is a live instance; the arrays match the counts passed.
            unsafe {
                status |= (self.api.set_real)(self.c, self.inputs.as_ptr(), self.inputs.len(), u.as_ptr());
                status |= (self.api.do_step)(self.c, t, self.h, 1);
                status |= (self.api.get_real)(self.c, self.outputs.as_ptr(), self.outputs.len(), y.as_mut_ptr());
            }
            *d = start.elapsed().as_nanos() as u64;
            checksum += y[0] + y[y.len() - 1];
        }
        (status, std::hint::black_box(checksum))
    }
}

fn check(what: &str, s: Status) -> Result<(), String> {
    if s == OK {
        Ok(())
    } else {
        Err(format!("{what} returned status {s}"))
    }
}

/// Bytes in use by malloc (glibc `mallinfo2().uordblks`): a second, independent view.
fn in_use_bytes() -> usize {
    // SAFETY: mallinfo2 only reads the allocator's statistics.
    unsafe { libc::mallinfo2() }.uordblks
}

/// The allocation counter must see the dlopened FMU's allocations (its fmi2Instantiate
/// allocates), else a zero in the loop would mean "nothing seen", not "nothing allocated".
fn check_interposition(fmu: &Unpacked) -> Result<(), String> {
    let sink = Sink::new(LogMode::Print);
    let cb = sink.callbacks();
    let name = c"interposition";
    let guid = std::ffi::CString::new(fmu.desc.guid.as_str()).map_err(|e| e.to_string())?;
    let res = std::ffi::CString::new(fmu.resources.as_str()).map_err(|e| e.to_string())?;
    let counter = Counter::start(Scope::Process);
    // SAFETY: valid strings and callbacks, alive for the instance; freed at once.
    let c = unsafe {
        (fmu.lib.api.instantiate)(name.as_ptr(), fmi_host::types::CO_SIMULATION, guid.as_ptr(), res.as_ptr(), &cb, 0, 0)
    };
    let (allocs, _) = counter.counts();
    drop(counter);
    if c.is_null() {
        return Err(format!("{}: fmi2Instantiate returned NULL", fmu.dir.display()));
    }
    // SAFETY: the instance just made.
    unsafe { (fmu.lib.api.free_instance)(c) };
    if allocs == 0 {
        return Err("the allocation counter saw no allocation in fmi2Instantiate: interposition is not working".into());
    }
    Ok(())
}

/// An instance of `layout` with every feature on (driving mode sport), initialized at t = 0 with
/// the profile's inputs; messages printed. Returns it with the wheel radius and the instantiate
/// and initialization times (µs).
fn instance<'h>(
    fmu: &'h Unpacked,
    vrs: &Vrs,
    layout: &str,
    name: &str,
) -> Result<(Instance<'h>, f64, f64, f64), String> {
    let opts = Options { resources: Some(&fmu.resources), log: LogMode::Print, ..Options::new(name) };
    let t = Instant::now();
    let f = Instance::new(&fmu.lib.api, &fmu.desc, &opts)?;
    let instantiate_us = t.elapsed().as_secs_f64() * 1e6;
    let layout_c = std::ffi::CString::new(layout).map_err(|e| e.to_string())?;
    let t = Instant::now();
    check("fmi2SetString(ParamsFile)", f.set_string_vr(&[vrs.params_file], &[&layout_c]))?;
    check("fmi2SetBoolean(features)", f.set_boolean_vr(&vrs.features, &[1, 1, 1]))?;
    if let Some(vr) = vrs.closed_loop {
        check("fmi2SetBoolean(TV_closed_loop)", f.set_boolean_vr(&[vr], &[1]))?;
    }
    check("fmi2SetInteger(DrivingMode)", f.set_integer_vr(&[vrs.mode], &[2]))?;
    check("fmi2SetupExperiment", f.setup_experiment(0.0, None))?;
    check("fmi2EnterInitializationMode", f.enter_initialization_mode())?;
    let mut r = [0.0];
    check("fmi2GetReal(WheelRadius)", f.get_real_into(&[vrs.radius], &mut r))?;
    let mut v0 = [0.0; 8];
    profile(0.0, r[0], &mut v0);
    check("fmi2SetReal(inputs)", f.set_real_vr(&vrs.inputs, &v0))?;
    check("fmi2ExitInitializationMode", f.exit_initialization_mode())?;
    let init_us = t.elapsed().as_secs_f64() * 1e6;
    Ok((f, r[0], instantiate_us, init_us))
}

fn measure(fmu: &Unpacked, vrs: &Vrs, layout: &'static str, h: f64, n: usize, warmup: usize) -> Result<Run, String> {
    // everything the loop touches is allocated and paged in before it
    let mut ns = vec![1u64; n];
    let mut warm = vec![1u64; warmup];
    let mut u = [0.0f64; 8];
    let mut out = [0.0f64; 21];
    let (f, radius, instantiate_us, init_us) = instance(fmu, vrs, layout, &format!("bench_{layout}"))?;
    let fill = move |t: f64, u: &mut [f64]| {
        let mut v = [0.0; 8];
        profile(t, radius, &mut v);
        u.copy_from_slice(&v);
    };
    let stepper = Stepper { api: f.api, c: f.c, inputs: &vrs.inputs, outputs: &vrs.outputs, h, fill: &fill };

    // warm up (caches, branch predictors, CPU frequency), then the timed loop
    let (s, _) = stepper.run(0, &mut warm, &mut u, &mut out);
    check("warm-up steps", s)?;
    f.sink().set_mode(LogMode::Count);
    let logs0 = f.sink().count();
    let heap0 = in_use_bytes();
    let counter = Counter::start(Scope::Process);
    let (bad_status, checksum) = stepper.run(warmup, &mut ns, &mut u, &mut out);
    let (allocs, frees) = counter.counts();
    drop(counter);
    let heap1 = in_use_bytes();
    let log_calls = f.sink().count() - logs0;
    f.sink().set_mode(LogMode::Print);
    check("fmi2Terminate", f.terminate())?;
    drop(f);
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
        allocs,
        frees,
        heap_delta: heap1 as i64 - heap0 as i64,
        log_calls,
        bad_status,
        checksum,
    })
}

/// AWD 2×2 and `losses.toml` (every loss on) stepped in alternating blocks of `block` steps
/// (the order alternating between rounds), so that the machine's slow phases fall on both
/// alike: their sorted step times (ns), the fair measure of what the losses cost.
fn losses_against_awd(
    fmu: &Unpacked,
    vrs: &Vrs,
    n: usize,
    warmup: usize,
    block: usize,
) -> Result<[Vec<u64>; 2], String> {
    let layouts = ["awd_2x2.toml", "losses.toml"];
    let mut made = Vec::new();
    for layout in layouts {
        made.push(instance(fmu, vrs, layout, &format!("bench_ab_{layout}"))?);
    }
    let fills: Vec<_> = made
        .iter()
        .map(|m| {
            let radius = m.1;
            move |t: f64, u: &mut [f64]| {
                let mut v = [0.0; 8];
                profile(t, radius, &mut v);
                u.copy_from_slice(&v);
            }
        })
        .collect();
    let steppers: Vec<Stepper> = made
        .iter()
        .zip(&fills)
        .map(|(m, fill)| Stepper { api: m.0.api, c: m.0.c, inputs: &vrs.inputs, outputs: &vrs.outputs, h: 1e-3, fill })
        .collect();
    let (mut u, mut y) = ([0.0f64; 8], [0.0f64; 21]);
    let mut warm = vec![1u64; warmup];
    for st in &steppers {
        check("warm-up steps", st.run(0, &mut warm, &mut u, &mut y).0)?;
    }
    let mut ns = [vec![1u64; n], vec![1u64; n]];
    let mut status = 0;
    let b = block.min(n);
    for r in 0..n.div_ceil(b) {
        let (at, len) = (r * b, b.min(n - r * b));
        for k in if r % 2 == 0 { [0, 1] } else { [1, 0] } {
            status |= steppers[k].run(warmup + at, &mut ns[k][at..at + len], &mut u, &mut y).0;
        }
    }
    check("interleaved steps", status)?;
    for v in &mut ns {
        v.sort_unstable();
    }
    Ok(ns)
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
    /// None: out/bench.md, or out/bench_reference.md with --reference
    out: Option<PathBuf>,
    fmpy: PathBuf,
    /// only this layout / this step (ms), for profiling
    only: Option<String>,
    step_ms: Option<f64>,
    /// also `TV_closed_loop` = true
    closed_loop: bool,
    /// the Reference FMU Feedthrough: run the comparison instead of the table
    reference: Option<PathBuf>,
    /// steps per block of the interleaved comparison
    block: usize,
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
        out: None,
        fmpy: root.join("out/bench_fmpy.md"),
        only: None,
        step_ms: None,
        closed_loop: false,
        reference: None,
        block: 1000,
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
            "--out" => a.out = Some(val()?.into()),
            "--fmpy" => a.fmpy = val()?.into(),
            "--only" => a.only = Some(val()?),
            "--reference" => a.reference = Some(val()?.into()),
            "--block" => a.block = val()?.parse().map_err(|e| format!("--block: {e}"))?,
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
    if a.block == 0 {
        return Err("--block must be > 0".into());
    }
    if a.out.is_none() {
        a.out = Some(root.join(if a.reference.is_some() { "out/bench_reference.md" } else { "out/bench.md" }));
    }
    Ok(a)
}

fn write_report(out: &Path, text: &str) -> Result<(), String> {
    if let Some(d) = out.parent() {
        std::fs::create_dir_all(d).map_err(|e| e.to_string())?;
    }
    std::fs::write(out, text).map_err(|e| format!("{}: {e}", out.display()))?;
    println!("{text}");
    println!("(written to {})", out.display());
    Ok(())
}

fn run() -> Result<(), String> {
    let a = args()?;
    let out = a.out.clone().expect("set by args()");
    let mut header = vec![format!("machine: {}", machine())];
    header.push(format!("host: {}, {}", pin(a.cpu), if a.fifo { fifo() } else { "SCHED_OTHER".into() }));

    // unpack the FMU as a host does
    let fmu = Unpacked::open(&a.fmu, "bench").map_err(|e| format!("{e} (run `make fmu`)"))?;
    let vrs = Vrs::new(&fmu.desc, a.closed_loop)?;
    let dlopen_us = fmu.load_time.as_secs_f64() * 1e6;
    header.push(format!("FMU: {} (GUID {}), dlopen {dlopen_us:.0} µs", a.fmu.display(), fmu.desc.guid));
    check_interposition(&fmu)?;
    if let Some(path) = &a.reference {
        let reference = Unpacked::open(path, "reference")?;
        header.push(format!("reference: {} (GUID {})", path.display(), reference.desc.guid));
        header.push(lock_memory().to_owned());
        let overhead = timer_overhead();
        header.push(format!("timer: std::time::Instant, {overhead} ns per reading pair (included in every figure)"));
        return reference::compare(&fmu, &reference, &vrs, &a, &header, &out);
    }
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
            let r = measure(&fmu, &vrs, layout, h, a.steps, a.warmup)?;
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
    // what the losses cost, measured fairly: both in one run, in alternating blocks
    let ab = if a.only.is_none() && a.step_ms.is_none_or(|ms| ms == 1.0) {
        let [awd, lossy] = losses_against_awd(&fmu, &vrs, a.steps, a.warmup, a.block)?;
        let (m0, m1) = (percentile(&awd, 0.5), percentile(&lossy, 0.5));
        eprintln!("losses.toml against awd_2x2.toml, interleaved: median {m1} ns against {m0} ns");
        Some((m0, m1, percentile(&awd, 0.999), percentile(&lossy, 0.999)))
    } else {
        None
    };
    drop(fmu);

    let fmpy = std::fs::read_to_string(&a.fmpy).unwrap_or_else(|_| {
        format!("(fmpy timing not found at {}: `make bench` runs bench/fmpy_bench.py first)\n", a.fmpy.display())
    });
    let mut text = report(&runs, &header, &fmpy);
    if let Some((m0, m1, q0, q1)) = ab {
        let rise = m1 as f64 / m0 as f64 - 1.0;
        let at = text.find("\n## fmpy").unwrap_or(text.len());
        text.insert_str(
            at,
            &format!(
                "\nEvery loss on against AWD 2×2, the two in one run in alternating blocks of {} steps ({} steps each, \
                 1 ms): median {m1} ns against {m0} ns, {:+.1} % (≤ +15 %: **{}**); p99.9 {q1} ns against {q0} ns.\n",
                a.block,
                a.steps,
                100.0 * rise,
                if rise <= 0.15 { "met" } else { "not met" }
            ),
        );
    }
    write_report(&out, &text)?;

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
