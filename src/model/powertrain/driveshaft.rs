//! Driveshaft (report 3.4.2.3, eq. 6): a torsional spring-damper between the transmission output
//! and the wheel. φ' = ω_in − ω_out, T = k·φ + b·φ'. The wheel speed ω_out is the host's input,
//! held over each integration segment.

/// Driveshaft parameters of one axle (one shaft).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShaftParams {
    /// N m/rad
    pub stiffness: f64,
    /// N m s/rad
    pub damping: f64,
}

/// Shaft torque for twist `phi` (rad) and the two end speeds (rad/s).
pub fn torque(k: f64, b: f64, phi: f64, w_in: f64, w_out: f64) -> f64 {
    k * phi + b * (w_in - w_out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn spring_and_damper_add() {
        assert_eq!(super::torque(8000.0, 50.0, 0.01, 11.0, 10.0), 80.0 + 50.0);
    }
}
