//! The reference comparison (`make bench-reference REFERENCE_FMU=…/Feedthrough.fmu`): the
//! performance target "AWD 2×2, all features, 1 ms steps, 7 inputs set and 5 outputs read per
//! step, in a plain C host, against the Reference FMU Feedthrough with one set and one get per
//! step; ratio of medians; p99.9".
//!
//! Both FMUs are loaded into this one process and stepped in alternating blocks (`--block`
//! steps each; the order within a round alternates too: ours first, then the reference first), so
//! that slow phases of the machine (frequency changes, the other tenants of a shared VM) fall on
//! both alike. Each step is timed as in the main table: the inputs are computed untimed, then
//! fmi2SetReal → fmi2DoStep → fmi2GetReal through the API table, 1 ms communication steps.
//!
//! - ours: `awd_2x2.toml`, TV_active = SC_active = Dynamic_split_active = true, driving mode
//!   sport; inputs the gas pedal, the steering-wheel angle, vx and the four wheel speeds (the main
//!   table's profile without the yaw rate), outputs the four wheel drive torques and
//!   PT.Trq_Supp2Bdy1.y;
//! - the Reference FMU Feedthrough (FMI 2.0, built from the Modelica Reference-FMUs, never part
//!   of this repository): Float64_continuous_input set to the pedal value, Float64_continuous_output
//!   read.

use std::path::Path;
use std::time::Instant;

use fmi_host::alloc_count::{Counter, Scope};
use fmi_host::{Instance, LogMode, Options, ScalarType, Unpacked};

use crate::{check, instance, percentile, profile, write_report, Args, Stepper, Vrs};

const LAYOUT: &str = "awd_2x2.toml";
const H: f64 = 1e-3;
/// The 7 inputs: [`crate::INPUTS`] without the yaw rate (index 3 of the profile).
const OURS_INPUTS: [&str; 7] = [
    "Driver.GasPedal",
    "Driver.SteeringWheelAngle",
    "Vehicle.vx",
    "PT.WFL.rotv",
    "PT.WFR.rotv",
    "PT.WRL.rotv",
    "PT.WRR.rotv",
];
const OURS_OUTPUTS: [&str; 5] =
    ["PT.WFL.Trq_Drive", "PT.WFR.Trq_Drive", "PT.WRL.Trq_Drive", "PT.WRR.Trq_Drive", "PT.Trq_Supp2Bdy1.y"];
const REF_INPUT: &str = "Float64_continuous_input";
const REF_OUTPUT: &str = "Float64_continuous_output";

/// One side of the comparison: its timings and what the loop saw.
struct Side {
    label: String,
    calls: String,
    ns: Vec<u64>,
    allocs: u64,
    frees: u64,
    log_calls: u64,
    status: u32,
}

impl Side {
    fn new(label: String, calls: String, n: usize) -> Side {
        Side { label, calls, ns: vec![1u64; n], allocs: 0, frees: 0, log_calls: 0, status: 0 }
    }
}

/// One timed block of `side` through `stepper`, steps n0.. (simulated) into ns[at..].
#[allow(clippy::too_many_arguments)]
fn block(
    side: &mut Side,
    stepper: &Stepper,
    inst: &Instance,
    n0: usize,
    at: usize,
    len: usize,
    u: &mut [f64],
    y: &mut [f64],
) -> f64 {
    let logs0 = inst.sink().count();
    let counter = Counter::start(Scope::Process);
    let (s, checksum) = stepper.run(n0, &mut side.ns[at..at + len], u, y);
    let (a, f) = counter.counts();
    drop(counter);
    side.allocs += a;
    side.frees += f;
    side.status |= s;
    side.log_calls += inst.sink().count() - logs0;
    checksum
}

pub fn compare(
    fmu: &Unpacked,
    reference: &Unpacked,
    vrs: &Vrs,
    a: &Args,
    header: &[String],
    out: &Path,
) -> Result<(), String> {
    let n = a.steps;
    let b = a.block.min(n);
    let rounds = n.div_ceil(b);

    // ours
    let ours_in: Vec<u32> =
        OURS_INPUTS.iter().map(|v| fmu.desc.vr_of(v, ScalarType::Real)).collect::<Result<_, _>>()?;
    let ours_out: Vec<u32> =
        OURS_OUTPUTS.iter().map(|v| fmu.desc.vr_of(v, ScalarType::Real)).collect::<Result<_, _>>()?;
    let (ours, radius, _, _) = instance(fmu, vrs, LAYOUT, "bench_reference_ours")?;
    let ours_fill = move |t: f64, u: &mut [f64]| {
        let mut v = [0.0; 8];
        profile(t, radius, &mut v);
        u[..3].copy_from_slice(&v[..3]);
        u[3..].copy_from_slice(&v[4..]);
    };
    let ours_step = Stepper { api: ours.api, c: ours.c, inputs: &ours_in, outputs: &ours_out, h: H, fill: &ours_fill };

    // the reference
    let need = |name: &str| {
        reference
            .desc
            .vr_of(name, ScalarType::Real)
            .map_err(|e| format!("{e} (the Reference FMU Feedthrough is expected)"))
    };
    let ref_in = [need(REF_INPUT)?];
    let ref_out = [need(REF_OUTPUT)?];
    let opts =
        Options { resources: Some(&reference.resources), log: LogMode::Print, ..Options::new("bench_reference") };
    let refi = Instance::new(&reference.lib.api, &reference.desc, &opts)?;
    check("reference fmi2SetupExperiment", refi.setup_experiment(0.0, None))?;
    check("reference fmi2EnterInitializationMode", refi.enter_initialization_mode())?;
    check("reference fmi2ExitInitializationMode", refi.exit_initialization_mode())?;
    let ref_fill = move |t: f64, u: &mut [f64]| {
        let mut v = [0.0; 8];
        profile(t, radius, &mut v);
        u[0] = v[0];
    };
    let ref_step = Stepper { api: refi.api, c: refi.c, inputs: &ref_in, outputs: &ref_out, h: H, fill: &ref_fill };

    let mut mine = Side::new(
        format!("EvPropulsion {}, all features", LAYOUT.trim_end_matches(".toml")),
        "set 7, doStep, get 5".into(),
        n,
    );
    let mut theirs = Side::new(
        format!("Reference FMU {}", reference.desc.co_simulation.as_deref().unwrap_or("?")),
        "set 1, doStep, get 1".into(),
        n,
    );
    let (mut u7, mut y5) = ([0.0; 7], [0.0; 5]);
    let (mut u1, mut y1) = ([0.0; 1], [0.0; 1]);

    // warm-up, each alone, then the interleaved rounds
    let mut warm = vec![1u64; a.warmup];
    check("warm-up steps (ours)", ours_step.run(0, &mut warm, &mut u7, &mut y5).0)?;
    check("warm-up steps (reference)", ref_step.run(0, &mut warm, &mut u1, &mut y1).0)?;
    ours.sink().set_mode(LogMode::Count);
    refi.sink().set_mode(LogMode::Count);
    let t0 = Instant::now();
    let mut checksum = 0.0;
    for r in 0..rounds {
        let at = r * b;
        let len = b.min(n - at);
        let n0 = a.warmup + at;
        // even rounds: ours first; odd rounds: the reference first
        for ours_now in [r % 2 == 0, r % 2 != 0] {
            checksum += if ours_now {
                block(&mut mine, &ours_step, &ours, n0, at, len, &mut u7, &mut y5)
            } else {
                block(&mut theirs, &ref_step, &refi, n0, at, len, &mut u1, &mut y1)
            };
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    ours.sink().set_mode(LogMode::Print);
    refi.sink().set_mode(LogMode::Print);
    check("fmi2Terminate", ours.terminate())?;
    check("reference fmi2Terminate", refi.terminate())?;
    drop((ours, refi));
    if !y5.iter().all(|x| x.is_finite()) {
        return Err(format!("non-finite output {y5:?}"));
    }
    mine.ns.sort_unstable();
    theirs.ns.sort_unstable();
    eprintln!("reference comparison: {rounds} rounds of {b} steps each in {wall_s:.1} s (checksum {checksum:.3e})");

    let mut s = String::new();
    s.push_str("# EvPropulsion against the Reference FMU Feedthrough (`make bench-reference`)\n\n");
    for l in header {
        s.push_str(&format!("- {l}\n"));
    }
    s.push_str(&format!(
        "- {} warm-up steps each, then {n} timed steps each in {rounds} rounds of one block of {b} steps per FMU, \
         alternating which FMU goes first\n",
        a.warmup
    ));
    s.push_str(
        "\nOne step: the inputs computed (untimed), then fmi2SetReal → fmi2DoStep → fmi2GetReal through the C \
         function pointers of the dlopened binaries, 1 ms communication steps. Ours: AWD 2×2, TV_active = \
         SC_active = Dynamic_split_active = true, driving mode sport; inputs gas pedal, steering-wheel angle, vx \
         and the four wheel speeds; outputs the four wheel drive torques and PT.Trq_Supp2Bdy1.y. Feedthrough: \
         Float64_continuous_input set, Float64_continuous_output read. ns per step; allocations and frees: the \
         interposed malloc family over that FMU's timed blocks (FMU and host).\n\n",
    );
    s.push_str(
        "| FMU | calls per step | steps | median ns | p99 ns | p99.9 ns | max ns | allocs / frees | log msgs |\n",
    );
    s.push_str("|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for side in [&mine, &theirs] {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} / {} | {} |\n",
            side.label,
            side.calls,
            side.ns.len(),
            percentile(&side.ns, 0.5),
            percentile(&side.ns, 0.99),
            percentile(&side.ns, 0.999),
            side.ns[side.ns.len() - 1],
            side.allocs,
            side.frees,
            side.log_calls
        ));
    }
    let ratio = |p: f64| percentile(&mine.ns, p) as f64 / percentile(&theirs.ns, p).max(1) as f64;
    s.push_str(&format!(
        "| **ratio ours / Feedthrough** | | | **{:.2}** | {:.2} | **{:.2}** | {:.2} | | |\n",
        ratio(0.5),
        ratio(0.99),
        ratio(0.999),
        mine.ns[n - 1] as f64 / theirs.ns[n - 1].max(1) as f64
    ));
    write_report(out, &s)?;

    let mut bad = Vec::new();
    if mine.allocs != 0 || mine.frees != 0 || mine.log_calls != 0 || mine.status != 0 {
        bad.push(format!(
            "ours: {} allocs, {} frees, {} log messages, status bits {}",
            mine.allocs, mine.frees, mine.log_calls, mine.status
        ));
    }
    if theirs.status != 0 {
        bad.push(format!("the reference: status bits {} ({} log messages)", theirs.status, theirs.log_calls));
    }
    if !bad.is_empty() {
        return Err(format!("the stepping loop is not clean:\n  {}", bad.join("\n  ")));
    }
    Ok(())
}
