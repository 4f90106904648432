//! The FMI-visible variables of the model, grouped as the host sees them. The generated dispatch
//! (`model::generated`) reads and writes these fields by value reference.

/// FMI base type of a variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
}

/// FMI causality (only the ones this FMU uses).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    Parameter,
}

/// FMI variability (only the ones this FMU uses).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variability {
    Continuous,
    Discrete,
    Fixed,
    Tunable,
}

/// Metadata of one variable, as declared in modelDescription.xml.
#[derive(Debug)]
pub struct VarInfo {
    pub name: &'static str,
    pub vr: u32,
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Variability,
    pub unit: &'static str,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl VarInfo {
    /// Checks a numeric value against the declared type range. The error formats lazily, so a
    /// rejected value costs no allocation (it is logged through a fixed buffer).
    pub fn check_range(&'static self, x: f64) -> Result<(), RangeError> {
        let kind = if !x.is_finite() {
            RangeKind::NotFinite
        } else if self.min.is_some_and(|m| x < m) {
            RangeKind::Below
        } else if self.max.is_some_and(|m| x > m) {
            RangeKind::Above
        } else {
            return Ok(());
        };
        Err(RangeError { info: self, x, kind })
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RangeKind {
    NotFinite,
    Below,
    Above,
}

/// A value outside its variable's declared range; the message names the variable.
#[derive(Clone, Copy, Debug)]
pub struct RangeError {
    pub info: &'static VarInfo,
    pub x: f64,
    pub kind: RangeKind,
}

impl std::fmt::Display for RangeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (n, x, u) = (self.info.name, self.x, self.info.unit);
        let u = if u.is_empty() || u == "1" { "" } else { u };
        let sp = if u.is_empty() { "" } else { " " };
        match self.kind {
            RangeKind::NotFinite => write!(f, "{n} = {x} rejected: not a finite number"),
            RangeKind::Below => {
                write!(f, "{n} = {x}{sp}{u} is below its minimum {}{sp}{u}", self.info.min.unwrap_or(0.0))
            }
            RangeKind::Above => {
                write!(f, "{n} = {x}{sp}{u} is above its maximum {}{sp}{u}", self.info.max.unwrap_or(0.0))
            }
        }
    }
}

/// Vehicle parameters (report table 1). Units in the field docs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VehicleParams {
    /// m
    pub wheel_radius: f64,
    /// m
    pub wheelbase: f64,
    /// m
    pub track_width: f64,
    /// kg
    pub mass: f64,
    /// m
    pub h_cog: f64,
    /// share of the mass on the front axle, 0..1
    pub mass_f2r: f64,
    /// kg m²
    pub j_z: f64,
    /// steering-wheel angle / road-wheel angle
    pub steering_ratio: f64,
    /// rad
    pub max_steering_angle: f64,
}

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

/// Driveshaft parameters of one axle (one shaft).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShaftParams {
    /// N m/rad
    pub stiffness: f64,
    /// N m s/rad
    pub damping: f64,
}

/// One axle of the powertrain (report table 2).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AxleParams {
    /// 0, 1 (open differential) or 2 (one motor per wheel)
    pub n_motor: i32,
    /// motor speed / wheel-side speed
    pub trans_ratio: f64,
    pub motor: MotorParams,
    pub shaft: ShaftParams,
}

/// Power-limit arbitration (report 3.4.3).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PowerLimitParams {
    /// share of the battery limit above which the power is shared out, 0..1
    pub threshold: f64,
}

/// Every parameter (tuning values; the runtime state lives in [`super::Model`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Params {
    /// s
    pub ts_control: f64,
    pub external_veh_params: bool,
    pub vehicle: VehicleParams,
    pub front: AxleParams,
    pub rear: AxleParams,
    pub power_limit: PowerLimitParams,
    /// throttle maps (report tables 4-6)
    pub mcu: crate::model::mcu::throttle_map::MapParams,
    pub availability: crate::model::mcu::availability::AvailabilityParams,
    pub split: crate::model::torque::split::SplitParams,
    pub vectoring: crate::model::torque::vectoring::VectoringParams,
    pub slip: crate::model::torque::slip_control::SlipControlParams,
    pub arbitration: crate::model::torque::arbitration::ArbitrationParams,
    pub ref_speed: crate::model::torque::reference_speed::RefSpeedParams,
    pub yaw: crate::model::torque::yaw_control::YawControlParams,
}

/// Inputs from the host.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Inputs {
    /// rad/s, FL FR RL RR
    pub wheel_speed: [f64; 4],
    /// W, > 0
    pub p_discharge: f64,
    /// W, < 0
    pub p_charge: f64,
    pub external_request: bool,
    /// N m at the wheels, FL FR RL RR
    pub torque_request: [f64; 4],
    /// used instead of `Params::vehicle` when `Params::external_veh_params`
    pub vehicle: VehicleParams,
    /// 0..1
    pub gas_pedal: f64,
    /// 1 eco, 2 sport, 3 custom
    pub driving_mode: i32,
    /// m/s
    pub vx: f64,
    /// rad, + left
    pub steering_wheel_angle: f64,
    /// rad/s, + left
    pub yaw_rate: f64,
    /// m/s, lateral speed of the centre of gravity, + left
    pub vy: f64,
    /// fault injection: capability left per motor, positions F R FL FR RL RR, 0..1
    pub derate: [f64; 6],
}

/// Outputs to the host.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outputs {
    /// N m, FL FR RL RR
    pub wheel_torque: [f64; 4],
    /// N m about y
    pub body_torque: f64,
    /// N m, positions F R FL FR RL RR
    pub motor_torque: [f64; 6],
    /// rad/s, positions F R FL FR RL RR
    pub motor_speed: [f64; 6],
    /// W
    pub battery_power: f64,
    /// J
    pub battery_energy: f64,
    /// throttle-map output, -MaxDecel..1
    pub accel_request: f64,
    /// N m, total at the wheels
    pub torque_demand: f64,
    /// N m, >= 0
    pub avail_prop: f64,
    /// N m, <= 0
    pub avail_regen: f64,
    pub f2r_front: f64,
    pub f2r_rear: f64,
    /// N m, FL FR RL RR, sent to the powertrain
    pub wheel_request: [f64; 4],
    pub l2r_front: f64,
    pub l2r_rear: f64,
    /// FL FR RL RR
    pub slip: [f64; 4],
    /// N m, -1 when inactive
    pub slip_control: [f64; 4],
    /// m/s, FL FR RL RR: each wheel's reference ground speed along its heading
    pub ref_speed: [f64; 4],
    /// FL FR RL RR: slip in the report's definition (omega R - v) / v
    pub slip_report: [f64; 4],
    /// rad/s, reference yaw rate of the closed-loop torque vectoring
    pub yaw_rate_ref: f64,
    /// N m about z, + left
    pub yaw_moment_request: f64,
}

/// The vehicle parameters in force: `VehicleParamsIn.*` when EXTERNAL_VEH_PARAMS_FLAG is set,
/// else the parameters (report table 1). Takes the two parts so callers can hold other borrows.
pub fn vehicle_in_force<'a>(p: &'a Params, inp: &'a Inputs) -> &'a VehicleParams {
    if p.external_veh_params {
        &inp.vehicle
    } else {
        &p.vehicle
    }
}

/// All FMI-visible values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Vars {
    pub params: Params,
    pub inputs: Inputs,
    pub outputs: Outputs,
    /// name or absolute path of the parameter file applied over the defaults
    pub params_file: String,
}

impl Vars {
    /// Every input and parameter at its start value.
    pub fn with_start_values() -> Self {
        let mut v = Vars::default();
        super::generated::set_start_values(&mut v);
        // before the first tick the slip controllers are inactive: the report's −1, not 0
        v.outputs.slip_control = [crate::model::torque::slip_control::SC_INACTIVE; 4];
        v
    }

    /// The vehicle parameters in force: the inputs when EXTERNAL_VEH_PARAMS_FLAG is set.
    pub fn vehicle(&self) -> &VehicleParams {
        vehicle_in_force(&self.params, &self.inputs)
    }
}
