//! Main control unit (report section 3.2): driver-intent interpretation
//! through throttle maps, and torque availability from powertrain and battery.

pub mod availability;
pub mod smf;
pub mod smooth;
pub mod throttle_map;
