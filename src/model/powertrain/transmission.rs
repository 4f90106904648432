//! Transmission (report 3.4.2.2, eq. 5): a lossless fixed ratio between the rotor and the
//! driveshaft. ω_out = ω_in / ratio, T_in = T_out / ratio.

/// Speed on the driveshaft side for rotor speed `w_motor`.
pub fn output_speed(ratio: f64, w_motor: f64) -> f64 {
    w_motor / ratio
}

/// Torque the driveshaft puts back on the rotor for a shaft torque `t_out`.
pub fn input_torque(ratio: f64, t_out: f64) -> f64 {
    t_out / ratio
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lossless_power_through() {
        let (r, w, t) = (9.0, 900.0, 1800.0);
        let p_in = input_torque(r, t) * w;
        let p_out = t * output_speed(r, w);
        assert!((p_in - p_out).abs() < 1e-9);
        assert_eq!(output_speed(r, w), 100.0);
    }
}
