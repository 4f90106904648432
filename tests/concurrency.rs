//! Concurrency: 8 instances with different layouts and input profiles, each in a closed loop with
//! a small wheel model, give bit-identical outputs whether they run one after another, interleaved
//! step by step in one thread, or in 8 threads at once (std::thread::scope, a barrier every few
//! steps so they really overlap). Any state shared between instances (a static, a cache, the
//! logger buffer) would show as a difference.

mod common;

use std::sync::Barrier;

use common::{instance, Fmu, Steps};
use ev_propulsion::fmi2::types::*;
use ev_propulsion::fmu::generated::VARIABLES;
use ev_propulsion::fmu::params::SHIPPED_FILES;
use ev_propulsion::fmu::table::Causality;

const N: usize = 8;
const STEPS: usize = 2500;
const H: f64 = 1e-3;
const WHEELS: [&str; 4] = ["PT.WFL.rotv", "PT.WFR.rotv", "PT.WRL.rotv", "PT.WRR.rotv"];
const DRIVE: [&str; 4] = ["PT.WFL.Trq_Drive", "PT.WFR.Trq_Drive", "PT.WRL.Trq_Drive", "PT.WRR.Trq_Drive"];

/// One instance and its closed loop: the wheel speeds integrate the drive torques.
struct Run {
    k: usize,
    fmu: Fmu,
    w: [f64; 4],
    vx: f64,
    t: f64,
    outputs: Vec<u32>,
    /// every output after every step, as bits
    trace: Vec<u64>,
}

impl Run {
    fn new(k: usize) -> Run {
        let fmu = instance(&format!("car{k}"));
        let layout = SHIPPED_FILES[k % SHIPPED_FILES.len()].0;
        fmu.setup_and_enter(Some(layout));
        let external = k % 4 == 3;
        assert_eq!(fmu.set_boolean(&["TorqueRequest.External"], &[external]), FMI2_OK);
        assert_eq!(fmu.set_boolean(&["TV_active", "SC_active"], &[k % 2 == 0, k % 3 != 0]), FMI2_OK);
        assert_eq!(fmu.set_integer(&["Driver.DrivingMode"], &[1 + (k % 3) as i32]), FMI2_OK);
        let vx = 2.0 + k as f64;
        let w = [vx / 0.344; 4];
        assert_eq!(fmu.set_real(&WHEELS, &w), FMI2_OK);
        assert_eq!(fmu.set_real(&["Vehicle.vx"], &[vx]), FMI2_OK);
        fmu.exit_init();
        let outputs = VARIABLES.iter().filter(|v| v.causality == Causality::Output).map(|v| v.vr).collect();
        Run { k, fmu, w, vx, t: 0.0, outputs, trace: Vec::with_capacity(STEPS * 64) }
    }

    fn step(&mut self, n: usize) {
        let (k, f) = (self.k as f64, &self.fmu);
        let t = self.t;
        let pedal = 0.5 + 0.45 * (t * (0.7 + 0.3 * k)).sin();
        let swa = 0.8 * (t * (0.5 + 0.1 * k)).sin();
        assert_eq!(
            f.set_real(&["Driver.GasPedal", "Driver.SteeringWheelAngle", "Vehicle.vx"], &[pedal, swa, self.vx]),
            FMI2_OK
        );
        if self.k % 4 == 3 {
            let r = 400.0 * (t * (1.0 + k)).sin();
            let req = [r, 0.9 * r, 1.1 * r, r];
            assert_eq!(
                f.set_real(&["TorqueRequest.FL", "TorqueRequest.FR", "TorqueRequest.RL", "TorqueRequest.RR"], &req),
                FMI2_OK
            );
        }
        assert_eq!(f.set_real(&WHEELS, &self.w), FMI2_OK);
        // now and then a rejected value, so the loggers run concurrently too
        if n % 97 == 0 {
            assert_eq!(f.set_real(&["Driver.GasPedal"], &[f64::NAN]), FMI2_ERROR);
        }
        let s = f.do_step(t, H);
        assert_eq!(s, FMI2_OK, "car {}: {:?}", self.k, f.messages());
        self.t = (n + 1) as f64 * H;
        let y = f.get_real_vr(&self.outputs);
        self.trace.extend(y.iter().map(|x| x.to_bits()));
        // wheel model: J dω/dt = T_drive − R F_x, with a little rolling and air drag on the car
        let drive = f.get_real(&DRIVE);
        let (j_wheel, r, mass) = (1.2, 0.344, 1500.0);
        let mut fx = 0.0;
        for (w, d) in self.w.iter_mut().zip(&drive) {
            let slip = (*w * r - self.vx) / (self.vx.abs().max(1.0));
            let f_tyre = 4000.0 * slip.clamp(-0.2, 0.2) / 0.2;
            *w += H * (d - r * f_tyre) / j_wheel;
            fx += f_tyre;
        }
        self.vx += H * (fx - 0.4 * self.vx * self.vx.abs() - 150.0) / mass;
    }

    fn finish(self) -> Vec<u64> {
        let m = self.fmu.messages();
        assert!(m.iter().all(|m| m.status == FMI2_ERROR && m.text.contains("Driver.GasPedal")), "{m:?}");
        assert_eq!(self.fmu.terminate(), FMI2_OK);
        self.trace
    }
}

fn one_after_another() -> Vec<Vec<u64>> {
    (0..N)
        .map(|k| {
            let mut r = Run::new(k);
            for n in 0..STEPS {
                r.step(n);
            }
            r.finish()
        })
        .collect()
}

fn interleaved() -> Vec<Vec<u64>> {
    let mut runs: Vec<Run> = (0..N).map(Run::new).collect();
    for n in 0..STEPS {
        // a different order each step
        for j in 0..N {
            runs[(j * 3 + n) % N].step(n);
        }
    }
    runs.into_iter().map(Run::finish).collect()
}

fn threads() -> Vec<Vec<u64>> {
    let barrier = Barrier::new(N);
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..N)
            .map(|k| {
                let barrier = &barrier;
                s.spawn(move || {
                    let mut r = Run::new(k);
                    for n in 0..STEPS {
                        if n % 50 == 0 {
                            barrier.wait();
                        }
                        r.step(n);
                    }
                    r.finish()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("a thread panicked")).collect()
    })
}

fn compare(what: &str, a: &[Vec<u64>], b: &[Vec<u64>]) {
    let names: Vec<&str> = VARIABLES.iter().filter(|v| v.causality == Causality::Output).map(|v| v.name).collect();
    for k in 0..N {
        assert_eq!(a[k].len(), b[k].len());
        if let Some(i) = (0..a[k].len()).find(|&i| a[k][i] != b[k][i]) {
            let (step, var) = (i / names.len(), names[i % names.len()]);
            panic!(
                "{what}: car {k} differs first at step {step}, {var}: {} vs {}",
                f64::from_bits(a[k][i]),
                f64::from_bits(b[k][i])
            );
        }
    }
}

#[test]
fn eight_instances_in_eight_threads_match_a_sequential_run_bit_for_bit() {
    let seq = one_after_another();
    // the runs differ from each other (else the comparison proves little)
    for k in 1..N {
        assert_ne!(seq[k], seq[0], "car {k} ran like car 0");
    }
    compare("interleaved in one thread", &seq, &interleaved());
    for round in 0..2 {
        compare(&format!("8 threads, round {round}"), &seq, &threads());
    }
}

#[test]
fn instances_made_in_one_thread_can_step_in_others() {
    // FMI lets a host call an instance from any thread, one call at a time
    let mut runs: Vec<Run> = (0..N).map(Run::new).collect();
    std::thread::scope(|s| {
        for r in runs.iter_mut() {
            s.spawn(move || {
                for n in 0..STEPS / 5 {
                    r.step(n);
                }
            });
        }
    });
    let mut reference: Vec<Run> = (0..N).map(Run::new).collect();
    for r in reference.iter_mut() {
        for n in 0..STEPS / 5 {
            r.step(n);
        }
    }
    let a: Vec<Vec<u64>> = runs.into_iter().map(Run::finish).collect();
    let b: Vec<Vec<u64>> = reference.into_iter().map(Run::finish).collect();
    compare("stepped in other threads", &b, &a);
}
