//! Electric motor (report 3.4.2.1): a torque controller that limits the request to the motor's
//! torque, power and speed capability (symmetric for motoring and generating) and an external
//! power limit, a first-order torque response with time constant `Tc_controller`, and a rotor of
//! inertia `J_EM` (report eq. 4: J dω/dt = T_EM − T_react).
//!
//! The dynamic part is linear and is assembled with the rest of the drive unit in
//! [`super::drive_unit`]; this file holds the limits and the motor's rows of the state equations.

/// Motor parameters of one axle (report table 2); motoring and generating are symmetric.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MotorParams {
    /// W
    pub p_max: f64,
    /// N m
    pub t_max: f64,
    /// rad/s
    pub w_max: f64,
    /// kg m²
    pub j: f64,
    /// s, first-order torque response
    pub tc: f64,
}

/// Motoring torque fades linearly to zero over this last share of `w_max_EM`, so the speed limit
/// holds without torque chatter at the limit.
pub const SPEED_FADE: f64 = 0.02;

/// The torque command the motor controller applies for the request `t_req` (N m at the rotor) at
/// rotor speed `w` (rad/s), with the power limits `p_motoring` and `p_generating` (W, ≥ 0) already
/// combined from the motor's own `P_max_EM` and the battery arbitration.
pub fn command(p: &MotorParams, t_req: f64, w: f64, p_motoring: f64, p_generating: f64) -> f64 {
    // `apply(t_req, w, limits(p, w, p_motoring, p_generating))`, computing only the limit of the
    // request's direction
    if !has_torque(t_req) {
        return 0.0;
    }
    let wa = w.abs();
    let lim = if t_req * w >= 0.0 {
        power_limited(p, wa, p_motoring) * speed_fade(p.w_max, wa)
    } else {
        power_limited(p, wa, p_generating)
    };
    clamp(t_req, lim)
}

/// `t.clamp(-lim, lim)` for the limits here, never NaN nor negative (so without clamp's check
/// of its bounds).
#[inline(always)]
fn clamp(mut t: f64, lim: f64) -> f64 {
    if t < -lim {
        t = -lim;
    }
    if t > lim {
        t = lim;
    }
    t
}

/// `T_max_EM`, or less where |T·ω| would pass `p_lim` at |ω| = `wa` (without dividing by a
/// speed that may be 0).
fn power_limited(p: &MotorParams, wa: f64, p_lim: f64) -> f64 {
    if wa * p.t_max > p_lim {
        p_lim / wa
    } else {
        p.t_max
    }
}

/// Whether a request gives torque at all: 0, ±∞ and NaN give none. |t| in (0, MAX] fails for
/// each (two float compares, fewer instructions than the bit test of is_finite).
fn has_torque(t_req: f64) -> bool {
    let a = t_req.abs();
    a > 0.0 && a <= f64::MAX
}

/// Torque limits at rotor speed `w`: (motoring, generating) magnitudes, N m, from the torque
/// limit, the power limits (|T·ω| ≤ P, without dividing by a speed that may be 0) and, for
/// motoring, the speed fade. Computed once per unit and tick, used for availability and command.
pub fn limits(p: &MotorParams, w: f64, p_motoring: f64, p_generating: f64) -> (f64, f64) {
    let wa = w.abs();
    (power_limited(p, wa, p_motoring) * speed_fade(p.w_max, wa), power_limited(p, wa, p_generating))
}

/// The request `t_req` clamped to `lims` = (motoring, generating) at rotor speed `w`. At
/// standstill the mechanical power is 0 whatever the torque: it counts as motoring.
pub fn apply(t_req: f64, w: f64, lims: (f64, f64)) -> f64 {
    if !has_torque(t_req) {
        return 0.0;
    }
    let lim = if t_req * w >= 0.0 { lims.0 } else { lims.1 };
    clamp(t_req, lim)
}

/// 1 below (1 − SPEED_FADE)·w_max, falling linearly to 0 at w_max and beyond.
pub fn speed_fade(w_max: f64, w_abs: f64) -> f64 {
    ((w_max - w_abs) / (SPEED_FADE * w_max)).clamp(0.0, 1.0)
}

/// d T_EM / dt = (T_cmd − T_EM) / Tc: coefficients on (T_EM, T_cmd).
pub fn torque_response(p: &MotorParams) -> (f64, f64) {
    (-1.0 / p.tc, 1.0 / p.tc)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motor() -> MotorParams {
        MotorParams { p_max: 100e3, t_max: 250.0, w_max: 1675.5, j: 0.05, tc: 0.01 }
    }

    #[test]
    fn torque_limit_below_base_speed() {
        let m = motor();
        assert_eq!(command(&m, 400.0, 100.0, 100e3, 100e3), 250.0);
        assert_eq!(command(&m, -400.0, 100.0, 100e3, 100e3), -250.0);
        assert_eq!(command(&m, 120.0, 100.0, 100e3, 100e3), 120.0);
    }

    #[test]
    fn power_limit_above_base_speed_both_directions() {
        let m = motor();
        for w in [500.0, 800.0, 1200.0, -700.0] {
            for t in [-1000.0, 1000.0] {
                let c = command(&m, t, w, 100e3, 60e3);
                let p_lim = if t * w > 0.0 { 100e3 } else { 60e3 };
                assert!((c * w).abs() <= p_lim * (1.0 + 1e-12), "T {c} at w {w}");
                assert!((c * w).abs() >= p_lim * (1.0 - 1e-12) || w.abs() > 1600.0, "not at the limit: T {c} at w {w}");
            }
        }
    }

    #[test]
    fn external_power_limit_and_standstill() {
        let m = motor();
        // 20 kW at 400 rad/s: 50 N m.
        assert!((command(&m, 250.0, 400.0, 20e3, 20e3) - 50.0).abs() < 1e-12);
        // zero power available at standstill still allows torque (no power flows)
        assert_eq!(command(&m, 250.0, 0.0, 0.0, 0.0), 250.0);
        assert_eq!(command(&m, f64::NAN, 10.0, 1e5, 1e5), 0.0);
    }

    #[test]
    fn speed_limit_stops_motoring_not_generating() {
        let m = motor();
        assert_eq!(command(&m, 100.0, 1675.5, 100e3, 100e3), 0.0);
        assert_eq!(command(&m, 100.0, 2000.0, 100e3, 100e3), 0.0);
        assert!((command(&m, -50.0, 1700.0, 100e3, 100e3) + 50.0).abs() < 1e-12);
        // halfway into the fade: half the power-limited torque
        let w = 1675.5 * (1.0 - SPEED_FADE / 2.0);
        let half = command(&m, 1000.0, w, 100e3, 100e3);
        assert!((half - 0.5 * 100e3 / w).abs() < 1e-9, "{half}");
    }
}
