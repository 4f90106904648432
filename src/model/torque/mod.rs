//! Torque management (report section 3.3): front/rear split and the
//! per-wheel distribution of the total demand.

pub mod distribution;
pub mod split;
