//! Each wheel's reference ground speed for slip and slip control (beyond the report, whose slip
//! uses the speed of the centre of gravity for all four wheels).
//!
//! In a turn the wheels do not move at the speed of the centre of gravity: the outer wheels and,
//! with the front ones steered, the front wheels run faster. Measured against `Vehicle.vx` a
//! freely rolling outer front wheel shows a traction slip of about `(T/2 + …)·r / vx` (0.12 at
//! 8 m radius), which the slip controller would cut. Here the reference of wheel i is the speed
//! of its contact point along the wheel's heading, rigid-body kinematics in the ISO 8855 frame
//! (x forward, y left) of the centre of gravity:
//!
//! ```text
//! position      x_i = l_f (front), −l_r (rear);   y_i = +T/2 (left), −T/2 (right)
//! velocity      u_i = vx − r·y_i,   w_i = vy + r·x_i
//! heading       δ_i = δ (front), 0 (rear),   δ = SWA / Steering_ratio
//! reference     v_i = u_i·cos δ_i + w_i·sin δ_i
//! ```
//!
//! with `l_f = L·(1 − Mass_F2R)`, `l_r = L·Mass_F2R` (`Mass_F2R` is the front axle's share of the
//! mass) and one track width `T` for both axles. `δ` is limited to ±`Max_steering_angle`. The
//! front wheels share one road-wheel angle: with Ackermann steering each turns a little more or
//! less, and the projection is off by 1 − cos of the difference (0.5 % on the inner front wheel
//! of a 4 m turn, less than 0.1 % from 10 m on).
//!
//! `TM.RefSpeedMode` chooses where `r` and `vy` come from:
//! * 0, **report**: every wheel's reference is `Vehicle.vx`;
//! * 1, **measured** (default): `Vehicle.YawRate` and `Vehicle.vy` from the host. A host that
//!   leaves them unconnected (at 0) gets `vx·cos δ` at the front and `vx` at the rear, close to
//!   the report; it should use mode 2;
//! * 2, **kinematic**: the steady-state turn without tyre slip angles, from `vx` and `δ` alone:
//!   `r = vx·tan δ / L`, `vy = r·l_r` (the rear axle moves straight ahead). Exact for a slow
//!   turn; in a fast turn the real yaw rate is lower (understeer), so the estimate errs towards a
//!   larger outer-wheel reference, i.e. less reported traction slip on the outer wheels.

/// Where the yaw rate and lateral speed of the reference come from (`TM.RefSpeedMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefSpeedMode {
    /// `Vehicle.vx` for every wheel (the report).
    Report,
    /// From `Vehicle.vx`, `Vehicle.vy`, `Vehicle.YawRate` and the steering angle.
    Measured,
    /// From `Vehicle.vx` and the steering angle (steady turn without slip angles).
    Kinematic,
}

impl RefSpeedMode {
    /// The mode of the FMI Integer value; `None` outside 0..=2.
    pub fn from_i32(x: i32) -> Option<Self> {
        match x {
            0 => Some(Self::Report),
            1 => Some(Self::Measured),
            2 => Some(Self::Kinematic),
            _ => None,
        }
    }
}

/// Tunable parameters of the reference speed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RefSpeedParams {
    /// `TM.RefSpeedMode`: 0 report, 1 measured, 2 kinematic.
    pub mode: i32,
}

/// The vehicle's geometry as the reference speed needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// `VehicleParams.Wheelbase` [m].
    pub wheelbase_m: f64,
    /// `VehicleParams.Mass_F2R` [-]: front axle's share of the mass.
    pub mass_f2r: f64,
    /// `VehicleParams.TrackWidth` [m].
    pub track_m: f64,
    /// `Steering_ratio` [-]: steering-wheel angle per road-wheel angle.
    pub steering_ratio: f64,
    /// `Max_steering_angle` [rad]: largest road-wheel angle.
    pub max_steering_angle_rad: f64,
}

/// The motion of the centre of gravity the references are computed from.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BodyMotion {
    /// `Vehicle.vx` [m/s].
    pub vx_mps: f64,
    /// `Vehicle.vy` [m/s], + left.
    pub vy_mps: f64,
    /// `Vehicle.YawRate` [rad/s], + left.
    pub yaw_rate_radps: f64,
    /// `Driver.SteeringWheelAngle` [rad], + left.
    pub steering_wheel_angle_rad: f64,
}

/// Road-wheel angle [rad] of the steering-wheel angle `swa_rad` [rad] at `steering_ratio` [-]
/// (1 when not > 0), before the limit to `Max_steering_angle`.
#[inline(always)]
pub fn road_wheel_angle(swa_rad: f64, steering_ratio: f64) -> f64 {
    swa_rad / if steering_ratio > 0.0 { steering_ratio } else { 1.0 }
}

/// Reference ground speed [m/s] of each wheel (FL, FR, RL, RR) along its heading.
/// No allocation; NaN geometry or motion gives NaN speeds only where it enters (the slip then
/// counts as 0, see `slip_control::wheel_slip`).
// inlined into the model's tick
#[inline(always)]
pub fn reference_speeds(mode: RefSpeedMode, m: &BodyMotion, g: &Geometry) -> [f64; 4] {
    let vx = m.vx_mps;
    if mode == RefSpeedMode::Report {
        return [vx; 4];
    }
    let l = g.wheelbase_m;
    let lr = l * g.mass_f2r;
    let lf = l - lr;
    let dmax = g.max_steering_angle_rad.abs();
    let delta = super::clamp_ordered(road_wheel_angle(m.steering_wheel_angle_rad, g.steering_ratio), -dmax, dmax);
    let (r, vy) = match mode {
        RefSpeedMode::Kinematic if l > 0.0 => {
            let r = vx * delta.tan() / l;
            (r, r * lr)
        }
        RefSpeedMode::Kinematic => (0.0, 0.0),
        _ => (m.yaw_rate_radps, m.vy_mps),
    };
    let half = 0.5 * g.track_m;
    // u_i (also the rear wheels' reference) and w at the front axle
    let u = |y: f64| vx - r * y;
    let w = vy + r * lf;
    let [fl, fr] = if w == 0.0 {
        // No lateral speed at the front axle (no yaw rate and no vy, as from a host that leaves
        // them unconnected): w·sin δ is ±0, which leaves a nonzero u·cos δ as it is, so sin δ is
        // needed only where that is 0 (whose sign the sum decides) or NaN.
        let cos_d = delta.cos();
        let along = [u(half) * cos_d, u(-half) * cos_d];
        if along.iter().all(|a| a.abs() > 0.0) {
            along
        } else {
            let sin_d = delta.sin();
            along.map(|a| a + w * sin_d)
        }
    } else {
        let (sin_d, cos_d) = delta.sin_cos();
        [u(half) * cos_d + w * sin_d, u(-half) * cos_d + w * sin_d]
    };
    [fl, fr, u(half), u(-half)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CommonRoad parameter set 2 (params/default.toml).
    fn geometry() -> Geometry {
        let v = crate::fmu::start_values().params.vehicle;
        Geometry {
            wheelbase_m: v.wheelbase,
            mass_f2r: v.mass_f2r,
            track_m: v.track_width,
            steering_ratio: v.steering_ratio,
            max_steering_angle_rad: v.max_steering_angle,
        }
    }

    /// A slow steady turn of radius `radius` (to the centre of gravity) at `v`, + left: the body
    /// motion and each wheel's exact rolling speed from the turn centre, which lies on the rear
    /// axle's line (no slip angles; Ackermann steering, each front wheel along its own path).
    fn turn(radius: f64, v: f64, g: &Geometry) -> (BodyMotion, [f64; 4]) {
        let (l, lr) = (g.wheelbase_m, g.wheelbase_m * g.mass_f2r);
        let lf = l - lr;
        let sign = radius.signum();
        let rho = radius.abs();
        // rear-axle radius: the centre of gravity is lr ahead of the rear axle
        let r_rear = (rho * rho - lr * lr).sqrt();
        let yaw = sign * v / rho;
        let delta = sign * (l / r_rear).atan();
        // the body's velocity at the centre of gravity, perpendicular to the radius
        let (vx, vy) = (yaw.abs() * r_rear, yaw * lr);
        let half = 0.5 * g.track_m;
        // distance of each contact point from the turn centre (0, sign·r_rear) in the body frame
        let dist = |x: f64, y: f64| ((x + lr).powi(2) + (sign * r_rear - y).powi(2)).sqrt();
        let w = [dist(lf, half), dist(lf, -half), dist(-lr, half), dist(-lr, -half)].map(|d| d * yaw.abs());
        let m = BodyMotion {
            vx_mps: vx,
            vy_mps: vy,
            yaw_rate_radps: yaw,
            steering_wheel_angle_rad: delta * g.steering_ratio,
        };
        (m, w)
    }

    #[test]
    fn straight_ahead_every_wheel_runs_at_vx() {
        let g = geometry();
        let m = BodyMotion { vx_mps: 20.0, ..Default::default() };
        for mode in [RefSpeedMode::Report, RefSpeedMode::Measured, RefSpeedMode::Kinematic] {
            assert_eq!(reference_speeds(mode, &m, &g), [20.0; 4]);
        }
    }

    #[test]
    fn in_a_slow_turn_each_reference_is_the_wheels_rolling_speed() {
        let g = geometry();
        for radius in [4.0, 8.0, 20.0, -8.0, -4.0] {
            let (m, exact) = turn(radius, 4.0, &g);
            for mode in [RefSpeedMode::Measured, RefSpeedMode::Kinematic] {
                let v = reference_speeds(mode, &m, &g);
                // rear: exact; front: projected on the axle's mean angle, off by 1 − cos of the
                // Ackermann difference (≤ 0.6 % at 4 m)
                for (i, tol) in [(0, 6e-3), (1, 6e-3), (2, 1e-12), (3, 1e-12)] {
                    assert!((v[i] / exact[i] - 1.0).abs() < tol, "R {radius} {mode:?} wheel {i}: {v:?} vs {exact:?}");
                }
            }
            // the report's reference (vx) is off on the outer front wheel by far more than a band
            let outer_front = if radius > 0.0 { 1 } else { 0 };
            let excess = exact[outer_front] / m.vx_mps - 1.0;
            assert!(excess > 0.4 / radius.abs(), "R {radius}: {exact:?} vs vx {}", m.vx_mps);
        }
    }

    #[test]
    fn reversing_mirrors_the_speeds() {
        let g = geometry();
        let (m, _) = turn(8.0, 4.0, &g);
        let back = BodyMotion { vx_mps: -m.vx_mps, vy_mps: -m.vy_mps, yaw_rate_radps: -m.yaw_rate_radps, ..m };
        let (f, b) =
            (reference_speeds(RefSpeedMode::Measured, &m, &g), reference_speeds(RefSpeedMode::Measured, &back, &g));
        for i in 0..4 {
            assert!((f[i] + b[i]).abs() < 1e-12, "{f:?} {b:?}");
        }
        // kinematic mode in reverse: the same geometry, speeds negative
        let k = reference_speeds(RefSpeedMode::Kinematic, &back, &g);
        for i in 0..4 {
            assert!((k[i] + f[i]).abs() < 1e-9, "{k:?} {f:?}");
        }
    }

    /// Without lateral speed at the front axle the front references skip sin δ: the same bits as
    /// `u·cos δ + w·sin δ`, also at standstill (signed zeros) and with NaN.
    #[test]
    fn without_lateral_speed_the_front_references_are_the_full_formula() {
        let g = geometry();
        let full = |m: &BodyMotion| {
            let (l, lr) = (g.wheelbase_m, g.wheelbase_m * g.mass_f2r);
            let dmax = g.max_steering_angle_rad.abs();
            let delta = (m.steering_wheel_angle_rad / g.steering_ratio).clamp(-dmax, dmax);
            let (sin_d, cos_d) = delta.sin_cos();
            let (r, half) = (m.yaw_rate_radps, 0.5 * g.track_m);
            let front = |y: f64| (m.vx_mps - r * y) * cos_d + (m.vy_mps + r * (l - lr)) * sin_d;
            [front(half), front(-half)]
        };
        let (nan, inf) = (f64::NAN, f64::INFINITY);
        for vx in [20.0, -3.0, 0.0, -0.0, 1e-310, inf, nan] {
            for swa in [0.0, -0.0, 0.3, -1.2, 9.0, -9.0, nan] {
                for (yaw, vy) in [(0.0, 0.0), (-0.0, -0.0), (0.0, -0.0), (0.2, 0.0), (0.0, 0.5)] {
                    let m = BodyMotion { vx_mps: vx, vy_mps: vy, yaw_rate_radps: yaw, steering_wheel_angle_rad: swa };
                    let got = reference_speeds(RefSpeedMode::Measured, &m, &g);
                    let want = full(&m);
                    for i in 0..2 {
                        assert_eq!(got[i].to_bits(), want[i].to_bits(), "{m:?} wheel {i}: {got:?} {want:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn modes_from_the_integer() {
        assert_eq!(RefSpeedMode::from_i32(0), Some(RefSpeedMode::Report));
        assert_eq!(RefSpeedMode::from_i32(2), Some(RefSpeedMode::Kinematic));
        assert_eq!(RefSpeedMode::from_i32(3), None);
    }
}
