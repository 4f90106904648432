//! Test plant for the slip controller (unit tests only): a quarter car, the wheel with its
//! reflected drivetrain on a Pacejka-like tyre, pushing a quarter of the vehicle's mass, behind a
//! first-order motor torque lag. Its own slip definition is independent of the controller's.

/// Control tick, s.
pub const DT: f64 = 1e-3;
/// Wheel radius, m.
pub const R: f64 = 0.344;
pub const J_WHEEL: f64 = 1.7 + 0.05 * 81.0; // kg·m², wheel + rotor J_EM·i² (i = 9)
pub const FZ: f64 = 2700.0; // N
pub const MASS: f64 = FZ / 9.81; // kg, quarter car
pub const TC_MOTOR: f64 = 0.01; // s, PTparams.*.Motor.Tc_controller

/// Magic formula `sin(C·atan(B·s))`: peak 1 at s ≈ 0.1, 0.62 at s = 1.
pub fn mu_curve(s: f64) -> f64 {
    (1.65 * (14.0 * s).atan()).sin()
}

/// Quarter car: wheel + reflected drivetrain on a Pacejka-like tyre,
/// pushing the quarter of the vehicle mass, behind a first-order motor
/// torque delay.
pub struct QuarterCar {
    /// wheel speed, rad/s
    pub omega: f64,
    /// ground speed, m/s
    pub vx: f64,
    /// motor torque at the wheel, N·m
    pub motor_nm: f64,
    /// road friction relative to the tyre's
    pub mu: f64,
}

impl QuarterCar {
    /// The plant's own slip (independent of `wheel_slip`).
    pub fn slip(&self) -> f64 {
        let vw = self.omega * R;
        (vw - self.vx) / vw.abs().max(self.vx.abs()).max(0.1)
    }

    /// Advances one control tick with the wheel torque command `cmd_nm`
    /// (20 explicit Euler substeps: the tyre mode is stiff at low speed).
    pub fn advance(&mut self, cmd_nm: f64) {
        let n = 20;
        let h = DT / n as f64;
        for _ in 0..n {
            self.motor_nm += (cmd_nm - self.motor_nm) * h / TC_MOTOR;
            let f = self.mu * FZ * mu_curve(self.slip());
            self.omega += (self.motor_nm - f * R) / J_WHEEL * h;
            self.vx += f / MASS * h;
        }
    }
}
