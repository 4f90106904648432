//! Determinism (docs/ARCHITECTURE.md, "Numerics"): the same host profile through the exported C
//! functions gives bit-identical outputs, run after run and instance beside instance, for every
//! layout with torque vectoring, slip control and the dynamic split on. The same loop also checks
//! that stepping with every feature on allocates nothing (the host's allocation counter, on this
//! thread only, so tests running on other threads do not disturb the count).

mod common;

use common::alloc_count::{Counter, Scope};
use common::{instance_with, vr, Fmu, LogMode, Options};
use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmu::generated::VARIABLES;
use ev_propulsion::fmu::table::VarType;

fmi_host::interpose_malloc!();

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

/// An instance of `layout` with every feature on, initialized at t = 0.
fn instance(layout: &str) -> Fmu {
    // messages are only counted: the logger allocates nothing
    let f = instance_with(&Options { log: LogMode::Count, ..Options::new("determinism") });
    assert_eq!(f.set_string(&["ParamsFile"], &[layout]), FMI2_OK);
    assert_eq!(f.set_boolean(&["TV_active", "SC_active", "Dynamic_split_active"], &[true; 3]), FMI2_OK);
    assert_eq!(f.setup_experiment(0.0, None), FMI2_OK);
    assert_eq!(f.enter_initialization_mode(), FMI2_OK);
    assert_eq!(f.exit_initialization_mode(), FMI2_OK);
    f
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
fn run(cs: &[&Fmu], traces: &mut [Vec<u64>]) -> u64 {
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
    let counter = Counter::start(Scope::Thread);
    for n in 0..STEPS {
        let h = profile(n, t, &mut v);
        for (c, tr) in cs.iter().zip(traces.iter_mut()) {
            assert_eq!(c.set_real_vr(&inputs, &v), FMI2_OK);
            assert_eq!(c.do_step(t, h), FMI2_OK);
            assert_eq!(c.get_real_into(&outputs, &mut out), FMI2_OK);
            tr.extend(out.iter().map(|x| x.to_bits()));
        }
        t += h;
    }
    let (allocs, frees) = counter.counts();
    allocs + frees
}

fn free(f: Fmu) {
    assert_eq!(f.terminate(), FMI2_OK);
}

#[test]
fn repeated_runs_are_bit_identical_and_allocate_nothing() {
    for layout in LAYOUTS {
        // one instance alone, then two side by side (shared state between instances would show)
        let a = instance(layout);
        let mut first = vec![Vec::new()];
        assert_eq!(run(&[&a], &mut first), 0, "{layout}: allocations or frees while stepping");
        free(a);
        let (b, c) = (instance(layout), instance(layout));
        let mut pair = vec![Vec::new(), Vec::new()];
        assert_eq!(run(&[&b, &c], &mut pair), 0, "{layout}: allocations or frees while stepping");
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
