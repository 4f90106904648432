//! Closed-loop yaw-rate torque vectoring (beyond the report, whose torque vectoring, eq. 2, is
//! open loop): a yaw moment from the error between a reference yaw rate and `Vehicle.YawRate`,
//! turned into a right-minus-left torque difference on every axle with two motors.
//!
//! # Reference
//! The steady-state single-track model: `r_ref = vx·δ / (L + K_us·vx²)`, `δ` the road-wheel angle
//! `SWA / Steering_ratio`, `L` the wheelbase, `K_us` = `TV.UndersteerGradient` [rad·s²/m]: what a
//! car with that understeer gradient does in a steady turn. The tyres cannot give more than
//! `μ·g` of lateral acceleration, `vx·r`, so `|r_ref| ≤ TV.MuMax·g/|vx|`: on a road with less grip
//! than `TV.MuMax` the yaw rate cannot reach the reference anyway, and asking for more would
//! only push the car towards a spin.
//!
//! # Controller
//! `M_z = J_z·TV.YawRate_ff·dr_ref/dt + TV.YawRate_p·e + ∫TV.YawRate_i·e dt`, `e = r_ref − r`
//! [rad/s], `M_z` [N·m] about z, + = left. The feed-forward is the moment that accelerates the
//! body's yaw as the reference moves (`J_z` = `VehicleParams.J_z`, `TV.YawRate_ff` its share, the
//! tyres give the rest). Anti-windup: the integral does not grow while the moment is saturated at
//! what the wheels can give, in the direction of the error, and is clamped to that moment.
//!
//! # At the limit
//! Two rules keep the closed loop from spinning the car where its tyres are saturated (the
//! sine with dwell and the ramp past the limit in `cosim/maneuvers/` spin without them):
//! - `TV.OversteerFrontOnly`: a moment against the yaw rate (the car yaws more than the
//!   reference: oversteer) is made by the front axle alone when it has two motors, the outer
//!   front wheel braking and the inner one driving, as an electronic stability control brakes
//!   the outer front wheel. A braked or driven rear wheel gives up lateral force (the friction
//!   circle) exactly where the rear needs it to hold the car. A moment into the yaw
//!   (understeer) uses every two-motor axle.
//! - `TV.LimitStabilizeOnly`: while `TV.MuMax·g/|vx|` cuts the reference, the driver asks more
//!   than the road gives; the controller then only holds the yaw rate down to the limit and
//!   never pushes into the turn, where more moment would only be more sideslip (on μ 0.3 it
//!   otherwise circles the limit ±7 %).
//!
//! # Fade-in and reverse
//! The moment is faded in linearly from `TV.SpeedDeadBand` to twice it (16 → 32 km/h by
//! default): at walking speed the yaw rate is small and noisy against its reference, and a
//! torque difference there only scrubs the tyres. In reverse (vx < 0) there is no moment, as
//! reverse is outside the report's maps. Below the band the integral is reset.
//!
//! # Torque difference
//! On an axle with two motors a shift `d` (right +d, left −d) [N·m at each wheel] gives
//! `M_z = 2d·(T/2)/R = d·T/R`. The moment is shared equally between the axles that make it (see
//! above), each shift limited so that both wheels stay within their availability (half the
//! axle's, propulsion and regeneration); what one axle cannot take goes to the other. So also at zero demand one
//! wheel drives and the other regenerates. The shift is added to the distributed torques, before
//! slip control, which stays in charge of each wheel (traction and braking slip).

use super::split::G;
use crate::model::snapshot::{Reader, Snapshot, Writer};

/// Tunable closed-loop parameters.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct YawControlParams {
    /// `TV_closed_loop` [bool]: closed loop instead of eq. 2 (with `TV_active`).
    pub closed_loop: bool,
    /// `TV.UndersteerGradient` [rad·s²/m].
    pub understeer_gradient: f64,
    /// `TV.YawRate_p` [N·m·s/rad].
    pub kp: f64,
    /// `TV.YawRate_i` [N·m/rad].
    pub ki: f64,
    /// `TV.YawRate_ff` [-]: share of `J_z·dr_ref/dt` fed forward.
    pub kff: f64,
    /// `TV.MuMax` [-]: friction the reference may use.
    pub mu_max: f64,
    /// `TV.RefTimeConstant` [s]: first-order lag of the reference (the car's own yaw response
    /// time), 0 = the steady-state reference at once.
    pub ref_time_constant_s: f64,
    /// `TV.MaxYawMoment` [N·m]: the largest moment the closed loop asks for.
    pub max_moment_nm: f64,
    /// `TV.OversteerFrontOnly` [bool]: a moment against the yaw rate only on the front axle.
    pub oversteer_front_only: bool,
    /// `TV.LimitStabilizeOnly` [bool]: while the friction limit cuts the reference, no moment
    /// into the turn.
    pub limit_stabilize_only: bool,
}

/// Steady-state reference yaw rate [rad/s] at `vx_mps` with road-wheel angle `delta_rad`, limited
/// to `mu_max·g/|vx|`. 0 for a non-finite result.
pub fn reference_yaw_rate(vx_mps: f64, delta_rad: f64, wheelbase_m: f64, p: &YawControlParams) -> YawReference {
    let r = vx_mps * delta_rad / (wheelbase_m + p.understeer_gradient * vx_mps * vx_mps);
    let limit = p.mu_max * G / vx_mps.abs().max(0.1);
    if r.is_finite() {
        YawReference { rate: super::clamp_ordered(r, -limit, limit), at_limit: r.abs() > limit }
    } else {
        YawReference::default()
    }
}

/// The steady-state reference yaw rate and whether the friction limit cut it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct YawReference {
    /// [rad/s], + = to the left.
    pub rate: f64,
    /// The single-track model asked for more than `TV.MuMax·g/|vx|`.
    pub at_limit: bool,
}

/// Fade-in of the moment [0, 1] at `vx_mps`: 0 up to `band_kmh`, 1 from twice it, 0 in reverse.
pub fn fade(vx_mps: f64, band_kmh: f64) -> f64 {
    let v = vx_mps * 3.6;
    if v.is_nan() || v <= 0.0 {
        return 0.0;
    }
    if band_kmh <= 0.0 {
        return 1.0;
    }
    ((v - band_kmh) / band_kmh).clamp(0.0, 1.0)
}

/// One two-motor axle's room for a torque shift [N·m at each wheel]: (largest shift to the
/// right, largest to the left), both ≥ 0, with the wheels' torques `t_left`, `t_right` and each
/// wheel's availability `prop` (≥ 0) and `regen` (≤ 0).
fn room(t_left: f64, t_right: f64, prop: f64, regen: f64) -> (f64, f64) {
    let right = (prop - t_right).min(t_left - regen).max(0.0);
    let left = (prop - t_left).min(t_right - regen).max(0.0);
    (right, left)
}

/// The axles (front, rear) that make a moment: every two-motor axle, except that a moment
/// against the yaw rate (`against_yaw`, oversteer correction) goes to the front axle alone when
/// `TV.OversteerFrontOnly` is on and the front has two motors.
fn axles_for(against_yaw: bool, plant: &YawPlant, p: &YawControlParams) -> [bool; 2] {
    if against_yaw && p.oversteer_front_only && plant.two_motors[0] {
        [true, false]
    } else {
        plant.two_motors
    }
}

/// What the closed loop produced in a tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct YawOutputs {
    /// `TV.YawRateRef` [rad/s].
    pub yaw_rate_ref: f64,
    /// `TV.YawMomentRequest` [N·m], + left.
    pub moment_request: f64,
    /// Torque shift per axle (front, rear) [N·m at each wheel], + = to the right wheel.
    pub shift_nm: [f64; 2],
}

/// The vehicle and layout the controller needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YawPlant {
    /// `VehicleParams.J_z` [kg·m²].
    pub j_z: f64,
    /// `VehicleParams.WheelRadius` [m].
    pub wheel_radius_m: f64,
    /// `VehicleParams.TrackWidth` [m].
    pub track_m: f64,
    /// Whether each axle (front, rear) has two motors.
    pub two_motors: [bool; 2],
    /// Each axle's availability per wheel (propulsion ≥ 0, regeneration ≤ 0) [N·m].
    pub avail_per_wheel: [(f64, f64); 2],
}

/// State of the yaw-moment controller.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct YawControl {
    /// Integral part [N·m].
    integral_nm: f64,
    /// The dynamic reference of the previous tick [rad/s] (filter state, and for the
    /// feed-forward).
    prev_ref: Option<f64>,
}

impl YawControl {
    /// Integral part of the moment [N·m].
    pub fn integral_nm(&self) -> f64 {
        self.integral_nm
    }

    /// [`YawControl::step`] of a controller that is off: it resets and asks nothing; the
    /// reference `target` is still reported.
    pub fn idle(&mut self, target: YawReference) -> YawOutputs {
        *self = YawControl::default();
        YawOutputs { yaw_rate_ref: target.rate, ..Default::default() }
    }

    /// One tick of `dt_s`: the moment and the shift per axle for the distributed wheel torques
    /// `torque_nm` (FL, FR, RL, RR). `active`: `TV_active && TV_closed_loop`; when false the
    /// controller resets and asks nothing (the reference is still reported).
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        active: bool,
        target: YawReference,
        yaw_rate: f64,
        fade: f64,
        torque_nm: &[f64; 4],
        plant: &YawPlant,
        p: &YawControlParams,
        dt_s: f64,
    ) -> YawOutputs {
        if !active || fade <= 0.0 || !plant.two_motors.contains(&true) || dt_s.is_nan() || dt_s <= 0.0 {
            return self.idle(target);
        }
        let yaw_rate_ref = target.rate;
        let mut out = YawOutputs { yaw_rate_ref, ..Default::default() };
        // moment per unit shift, each axle's room, and the axles each direction uses
        let gain = plant.track_m / plant.wheel_radius_m; // N·m of moment per N·m of shift
        let mut rooms = [(0.0, 0.0); 2];
        for a in 0..2 {
            if plant.two_motors[a] {
                let (prop, regen) = plant.avail_per_wheel[a];
                rooms[a] = room(torque_nm[2 * a], torque_nm[2 * a + 1], prop, regen);
            }
        }
        let r = if yaw_rate.is_finite() { yaw_rate } else { 0.0 };
        let left_axles = axles_for(r < 0.0, plant, p); // a + (left) moment is against a right turn
        let right_axles = axles_for(r > 0.0, plant, p);
        let sum = |axles: [bool; 2], room: fn(&(f64, f64)) -> f64| -> f64 {
            (0..2).filter(|a| axles[*a]).map(|a| room(&rooms[a])).sum()
        };
        // largest moment to the left (+) and to the right, within TV.MaxYawMoment
        let mut hi = (gain * sum(left_axles, |x| x.0)).min(p.max_moment_nm);
        let mut lo = -(gain * sum(right_axles, |x| x.1)).min(p.max_moment_nm);
        // at the friction limit no moment into the turn: the tyres cannot give more lateral
        // force, so more yaw would only be sideslip
        if p.limit_stabilize_only && target.at_limit {
            if target.rate > 0.0 {
                hi = hi.min(0.0);
            } else {
                lo = lo.max(0.0);
            }
        }

        // the dynamic reference: the steady-state one through the car's yaw lag
        let tau = p.ref_time_constant_s;
        let a = if tau > 0.0 { dt_s / (tau + dt_s) } else { 1.0 };
        let reference = match self.prev_ref {
            Some(prev) => prev + a * (yaw_rate_ref - prev),
            None => yaw_rate_ref,
        };
        out.yaw_rate_ref = reference;
        let e = if yaw_rate.is_finite() { reference - yaw_rate } else { 0.0 };
        let ff = match self.prev_ref {
            Some(prev) => p.kff * plant.j_z * (reference - prev) / dt_s,
            None => 0.0,
        };
        self.prev_ref = Some(reference);
        let pd = ff + p.kp * e;
        let mut integral = self.integral_nm + p.ki * e * dt_s;
        // anti-windup: no growth beyond what the wheels can give, in the error's direction
        if e > 0.0 {
            integral = integral.min((hi - pd).max(self.integral_nm));
        } else if e < 0.0 {
            integral = integral.max((lo - pd).min(self.integral_nm));
        }
        self.integral_nm = if integral.is_finite() { integral.clamp(lo, hi) } else { 0.0 };
        let request = fade * (pd + self.integral_nm).clamp(lo, hi);
        out.moment_request = if request.is_finite() { request } else { 0.0 };

        // shift: shared equally over the direction's axles, the rest to the other one
        let want = out.moment_request / gain; // total shift, + to the right
        let to_left = want >= 0.0;
        let axles = if to_left { left_axles } else { right_axles };
        let room_of = |a: usize| if to_left { rooms[a].0 } else { rooms[a].1 };
        let n = axles.iter().filter(|x| **x).count().max(1);
        let mut shift = [0.0; 2];
        let share = want.abs() / n as f64;
        let mut rest = 0.0;
        for (a, s) in shift.iter_mut().enumerate() {
            if axles[a] {
                *s = share.min(room_of(a));
                rest += share - *s;
            }
        }
        for (a, s) in shift.iter_mut().enumerate() {
            if axles[a] && rest > 0.0 {
                let more = rest.min(room_of(a) - *s);
                *s += more;
                rest -= more;
            }
        }
        out.shift_nm = shift.map(|s| s.copysign(want));
        out
    }
}

/// The integral, then the previous reference.
impl Snapshot for YawControl {
    fn save(&self, w: &mut Writer) {
        w.f64(self.integral_nm);
        w.option_f64(self.prev_ref);
    }

    fn restore(&mut self, r: &mut Reader) -> Result<(), String> {
        self.integral_nm = r.f64()?;
        self.prev_ref = r.option_f64()?;
        Ok(())
    }
}

/// Adds the shifts to the wheel torques (FL, FR, RL, RR): the right wheel +d, the left −d.
pub fn apply_shift(torque_nm: &mut [f64; 4], shift_nm: [f64; 2]) {
    for (a, d) in shift_nm.iter().enumerate() {
        torque_nm[2 * a] -= d;
        torque_nm[2 * a + 1] += d;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped gains, the reference without its lag (tested on its own below).
    fn params() -> YawControlParams {
        let p = crate::fmu::start_values().params.yaw;
        YawControlParams { closed_loop: true, ref_time_constant_s: 0.0, ..p }
    }

    /// A reference within the friction limit.
    fn rf(rate: f64) -> YawReference {
        YawReference { rate, at_limit: false }
    }

    fn plant() -> YawPlant {
        YawPlant {
            j_z: 1791.6,
            wheel_radius_m: 0.344,
            track_m: 1.387,
            two_motors: [true, true],
            avail_per_wheel: [(2700.0, -2700.0), (2700.0, -2700.0)],
        }
    }

    #[test]
    fn the_reference_is_the_single_track_model_within_the_friction_limit() {
        let p = YawControlParams { understeer_gradient: 0.002, mu_max: 1.0, ..params() };
        let (l, v, d) = (2.579, 20.0, 0.02);
        let r = reference_yaw_rate(v, d, l, &p);
        assert!((r.rate - v * d / (l + 0.002 * v * v)).abs() < 1e-15 && !r.at_limit);
        assert_eq!(reference_yaw_rate(v, -d, l, &p).rate, -r.rate);
        // a large angle at speed: limited to mu g / v
        let r = reference_yaw_rate(30.0, 0.2, l, &p);
        assert!((r.rate - G / 30.0).abs() < 1e-12 && r.at_limit, "{r:?}");
        assert_eq!(reference_yaw_rate(f64::NAN, 0.1, l, &p), YawReference::default());
    }

    #[test]
    fn fade_in_above_the_dead_band_and_nothing_in_reverse() {
        assert_eq!(fade(10.0 / 3.6, 16.0), 0.0);
        assert_eq!(fade(24.0 / 3.6, 16.0), 0.5);
        assert_eq!(fade(40.0 / 3.6, 16.0), 1.0);
        assert_eq!(fade(-20.0, 16.0), 0.0);
        assert_eq!(fade(f64::NAN, 16.0), 0.0);
    }

    #[test]
    fn an_error_gives_a_moment_of_its_sign_as_a_shift_on_both_axles() {
        let p = params();
        let mut c = YawControl::default();
        let t = [500.0; 4];
        let out = c.step(true, rf(0.3), 0.2, 1.0, &t, &plant(), &p, 1e-3);
        assert!(out.moment_request > 0.0, "{out:?}");
        let gain = plant().track_m / plant().wheel_radius_m;
        assert!((out.shift_nm[0] + out.shift_nm[1]) * gain - out.moment_request < 1e-9);
        assert_eq!(out.shift_nm[0], out.shift_nm[1]);
        let mut w = t;
        apply_shift(&mut w, out.shift_nm);
        assert!(w[1] > w[0] && w[3] > w[2], "right wheels drive more for a left moment: {w:?}");
        assert!((w.iter().sum::<f64>() - 2000.0).abs() < 1e-9, "the total is unchanged");
    }

    #[test]
    fn at_zero_demand_one_side_drives_and_the_other_regenerates() {
        let p = params();
        let mut c = YawControl::default();
        let out = c.step(true, rf(-0.2), 0.0, 1.0, &[0.0; 4], &plant(), &p, 1e-3);
        let mut w = [0.0; 4];
        apply_shift(&mut w, out.shift_nm);
        assert!(out.moment_request < 0.0 && w[0] > 0.0 && w[1] < 0.0, "{w:?}");
    }

    #[test]
    fn the_shift_stays_within_each_wheels_availability_and_the_integral_does_not_wind_up() {
        let p = params();
        let mut c = YawControl::default();
        let pl = YawPlant { avail_per_wheel: [(600.0, -100.0), (600.0, -100.0)], ..plant() };
        let t = [500.0, 500.0, 500.0, 500.0];
        let mut out = YawOutputs::default();
        for _ in 0..5000 {
            out = c.step(true, rf(1.0), 0.0, 1.0, &t, &pl, &p, 1e-3);
        }
        // right wheel at most +100 (600 − 500), left wheel at least −100 below 500? (500 − (−100))
        assert!(out.shift_nm.iter().all(|d| (*d - 100.0).abs() < 1e-9), "{out:?}");
        let gain = pl.track_m / pl.wheel_radius_m;
        assert!(c.integral_nm <= 200.0 * gain + 1e-9, "integral clamped: {}", c.integral_nm);
        // the error reverses: the moment follows at once, no unwinding of a huge integral
        let back = c.step(true, rf(-1.0), 0.0, 1.0, &t, &pl, &p, 1e-3);
        assert!(back.moment_request < out.moment_request);
    }

    #[test]
    fn one_two_motor_axle_takes_the_whole_moment_and_none_without() {
        let p = params();
        let mut c = YawControl::default();
        let tri = YawPlant { two_motors: [false, true], ..plant() };
        let out = c.step(true, rf(0.3), 0.0, 1.0, &[250.0; 4], &tri, &p, 1e-3);
        assert_eq!(out.shift_nm[0], 0.0);
        assert!(out.shift_nm[1] > 0.0);
        let none = YawPlant { two_motors: [false, false], ..plant() };
        let out = c.step(true, rf(0.3), 0.0, 1.0, &[250.0; 4], &none, &p, 1e-3);
        assert_eq!(out.shift_nm, [0.0; 2]);
        assert_eq!(out.moment_request, 0.0);
    }

    #[test]
    fn off_or_below_the_band_it_resets_and_asks_nothing() {
        let p = params();
        let mut c = YawControl::default();
        c.step(true, rf(0.05), 0.0, 1.0, &[0.0; 4], &plant(), &p, 1e-3);
        assert!(c.integral_nm != 0.0);
        let out = c.step(true, rf(0.3), 0.0, 0.0, &[0.0; 4], &plant(), &p, 1e-3);
        assert_eq!((out.moment_request, out.shift_nm), (0.0, [0.0; 2]));
        assert_eq!(c, YawControl::default());
        let out = c.step(false, rf(0.3), 0.0, 1.0, &[0.0; 4], &plant(), &p, 1e-3);
        assert_eq!(out.yaw_rate_ref, 0.3);
        assert_eq!(out.moment_request, 0.0);
    }

    /// `TV.RefTimeConstant`: the reported reference follows a step of the steady-state one with
    /// the first-order lag (63 % after τ), and `TV.MaxYawMoment` bounds the request.
    #[test]
    fn the_reference_lags_by_its_time_constant_and_the_moment_is_bounded() {
        let p = YawControlParams { ref_time_constant_s: 0.1, ..params() };
        let mut c = YawControl::default();
        c.step(true, rf(0.0), 0.0, 1.0, &[0.0; 4], &plant(), &p, 1e-3);
        let mut out = YawOutputs::default();
        for _ in 0..100 {
            out = c.step(true, rf(0.2), 0.0, 1.0, &[0.0; 4], &plant(), &p, 1e-3);
        }
        let frac = out.yaw_rate_ref / 0.2;
        assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 0.01, "{frac}");
        assert!(out.moment_request.abs() <= p.max_moment_nm + 1e-9, "{out:?}");
        for _ in 0..3000 {
            out = c.step(true, rf(0.2), 0.0, 1.0, &[0.0; 4], &plant(), &p, 1e-3);
        }
        assert!((out.moment_request - p.max_moment_nm).abs() < 1e-9, "saturates at the authority: {out:?}");
    }

    /// `TV.OversteerFrontOnly`: a moment against the yaw rate is made by the front axle alone
    /// (bounded by its room), shared otherwise; without two front motors the rear makes it.
    #[test]
    fn a_moment_against_the_yaw_rate_goes_to_the_front_axle_alone() {
        let p = params();
        assert!(p.oversteer_front_only);
        let t = [300.0; 4];
        let out = YawControl::default().step(true, rf(0.2), 0.4, 1.0, &t, &plant(), &p, 1e-3);
        assert!(out.moment_request < 0.0 && out.shift_nm[0] < 0.0, "{out:?}");
        assert_eq!(out.shift_nm[1], 0.0, "the rear keeps its torques: {out:?}");
        let gain = plant().track_m / plant().wheel_radius_m;
        assert!((out.shift_nm[0] * gain - out.moment_request).abs() < 1e-9);
        // into the yaw (understeer): both axles
        let out = YawControl::default().step(true, rf(0.4), 0.2, 1.0, &t, &plant(), &p, 1e-3);
        assert!(out.shift_nm[0] > 0.0 && out.shift_nm[0] == out.shift_nm[1], "{out:?}");
        // switched off: shared
        let shared = YawControlParams { oversteer_front_only: false, ..p.clone() };
        let out = YawControl::default().step(true, rf(0.2), 0.4, 1.0, &t, &plant(), &shared, 1e-3);
        assert!(out.shift_nm[0] < 0.0 && out.shift_nm[0] == out.shift_nm[1], "{out:?}");
        // tri-motor: the rear pair is the only one
        let tri = YawPlant { two_motors: [false, true], ..plant() };
        let out = YawControl::default().step(true, rf(0.2), 0.4, 1.0, &t, &tri, &p, 1e-3);
        assert!(out.shift_nm[0] == 0.0 && out.shift_nm[1] < 0.0, "{out:?}");
        // the front's room bounds the moment (and the integral) against the yaw rate
        let small = YawPlant { avail_per_wheel: [(400.0, -50.0), (2700.0, -2700.0)], ..plant() };
        let mut c = YawControl::default();
        let mut out = YawOutputs::default();
        for _ in 0..2000 {
            out = c.step(true, rf(0.0), 0.5, 1.0, &t, &small, &p, 1e-3);
        }
        // to the right: the left front up to 400 (+100), the right front down to -50 (-350)
        assert!((out.shift_nm[0] + 100.0).abs() < 1e-9 && out.shift_nm[1] == 0.0, "{out:?}");
        assert!((out.moment_request + 100.0 * gain).abs() < 1e-9, "{out:?}");
        assert!(c.integral_nm >= -100.0 * gain - 1e-9, "{}", c.integral_nm);
    }

    /// `TV.LimitStabilizeOnly`: while the friction limit cuts the reference the controller only
    /// holds the yaw rate down, it never pushes into the turn.
    #[test]
    fn at_the_friction_limit_there_is_no_moment_into_the_turn() {
        let p = params();
        let t = [300.0; 4];
        for (rate, yaw) in [(0.3, 0.2), (-0.3, -0.2)] {
            let limit = YawReference { rate, at_limit: true };
            let mut c = YawControl::default();
            let mut out = YawOutputs::default();
            for _ in 0..500 {
                out = c.step(true, limit, yaw, 1.0, &t, &plant(), &p, 1e-3);
            }
            assert_eq!((out.moment_request, out.shift_nm), (0.0, [0.0; 2]), "{out:?}");
            assert_eq!(c.integral_nm, 0.0);
            // above the limit it acts, against the turn
            let out = c.step(true, limit, 1.5 * rate, 1.0, &t, &plant(), &p, 1e-3);
            assert!(out.moment_request * rate < 0.0, "{out:?}");
            // switched off: it pushes into the turn as below the limit
            let both = YawControlParams { limit_stabilize_only: false, ..p.clone() };
            let out = YawControl::default().step(true, limit, yaw, 1.0, &t, &plant(), &both, 1e-3);
            assert!(out.moment_request * rate > 0.0, "{out:?}");
        }
    }
}
