//! Torque management (report section 3.3): front/rear split, torque vectoring, the per-wheel
//! distribution of the total demand, slip control and the arbitration between them.

pub mod arbitration;
pub mod brake;
pub mod distribution;
#[cfg(test)]
pub(crate) mod quarter_car;
pub mod reference_speed;
pub mod slip_control;
pub mod split;
pub mod vectoring;
pub mod yaw_control;

/// `x.clamp(lo, hi)` for bounds that are ordered by construction (`lo = −hi` of an `hi ≥ 0`):
/// the same comparisons, without `clamp`'s check of the bounds.
#[inline(always)]
pub(crate) fn clamp_ordered(x: f64, lo: f64, hi: f64) -> f64 {
    let x = if x < lo { lo } else { x };
    if x > hi {
        hi
    } else {
        x
    }
}
