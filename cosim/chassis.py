"""The chassis of the maneuver tests: the CommonRoad multi-body model (PyPI
`commonroad-vehicle-models` 3.0.2, `vehiclemodels.vehicle_dynamics_mb`, TUM, BSD licence) driven
by the four wheel drive torques of the FMU.

What this wrapper adds to the third-party model, and why:

- **Right-hand side.** `mb_rhs` is `vehicle_dynamics_mb` transcribed line by line (same states,
  same Pacejka tyre formulas of `vehiclemodels.utils.tire_model`, the parameter set's numbers),
  with the parameters unpacked once into floats, because the original, called 40 times per
  millisecond, would make the suite too slow. With unit friction, no drive torque and no extra
  force it returns what the original returns (tests_py/test_maneuvers.py checks it at random
  states to 1e-9). Its own additions, each where the original has an input for it or none:
    * wheel drive torques: the model is called with acceleration 0 (its own engine and brake
      torques are then 0) and `T_i / I_y_w` is added to the derivative of wheel speed i;
    * per-wheel friction (split-mu, mu patches): the longitudinal and lateral tyre force of wheel
      i (combined slip) are multiplied by `mu_i`, the road's friction under that wheel relative
      to the tyre as parameterized (mu = 1: the dry road of the parameter set; mu = 0.1: ice,
      one tenth of the force at every slip - peak slip unchanged; the model itself has one friction
      coefficient for all four wheels);
    * road gradient, aerodynamic drag and rolling resistance (the model has none): one
      longitudinal force on the vehicle, added to the derivative of vx:
          F = -m g sin(theta) - 0.5 rho c_d A vx |vx| - c_rr m g cos(theta) tanh(vx / 0.1 m/s)
      with theta = atan(grade). They act at the centre of gravity, so they pitch nothing
      directly; the pitch (and the load on each axle) follows from the tyre forces that balance
      them, as on a real slope. The normal loads are not reduced by cos(theta) (1.1 % at 15 %).
      Defaults: c_d A = 0.30 * 2.2 m^2 (a BMW 320i class saloon), rho 1.2 kg/m^3, c_rr 0.010 (a
      maneuver's `[road_load]` table sets them: cosim/maneuver.py). The force is evaluated once
      per exchange step at its start and held over it, in the Python and the compiled path alike
      (`road_load_forces`; the loop records its parts as the columns F_grade, F_aero, F_roll);
    * the kinematic branch (|vx| < 0.1 m/s, no tyre forces) would ignore the wheel torques, so
      there the wrapper feeds the equivalent acceleration (sum T_i / R_w + F) / (m + 4 I_y_w / R_w^2)
      and lets the wheels roll with the car (omega = vx / R_w);
    * standing (a step that starts in the kinematic branch): nothing holds the car sideways there
      (no tyre forces), and the lateral velocities of the body and the unsprung masses drift (at a
      stop of a drive cycle, metres per second after half a minute, and the car would leave the
      stop sliding); at the start of such a step the wrapper sets them and the yaw rate to the
      kinematic model's (`Chassis._hold_sideways`: 0 with the wheels straight).
- **Steering.** The road-wheel angle state x[2] is set directly, at the start of each step, to
  SWA / steering_ratio, clamped to the parameter set's steering limits (the steering-rate input
  is 0, so the model's steering-rate limit does not apply).
- **Signs.** CommonRoad's multi-body model is SAE-like (y right, z down: a positive road-wheel
  angle, yaw rate and lateral velocity turn and move the car to the right; its "left" wheels are
  the left ones). Everything this wrapper takes and gives is ISO 8855 (x forward, y left, z up,
  positive steering = left turn): steering, yaw angle and rate, lateral velocity and position are
  negated at the boundary. Wheel speeds are positive rolling forward in both.
- **Integration.** Classic RK4 with the torques and the steering held over the exchange step
  (zero-order hold), split into substeps. The wheel-spin mode is stiff: its eigenvalue is about
  -K_x R_w^2 / (I_y_w u) (K_x the tyre's slip stiffness, u the wheel's ground speed), about
  -4200/u s^-1 for parameter set 2 at mu = 1. `substeps="auto"` (default) takes, per exchange
  step, the smallest count that keeps |lambda| h_sub <= 2 (RK4 is stable to 2.78), at least 1:
  10 at 0.5 m/s, 1 above about 2 m/s; 1 while the whole step stays in the kinematic branch
  (|vx| < 0.1 m/s at both ends: no tyre forces, nothing stiff). An integer fixes the count.
- **Speed.** The substeps of one exchange step run in one call of `_substeps` compiled by numba
  (`compiled_function`): `mb_rhs`, `_tyre` and `_rk4` are compiled into it as they are written
  here (numba's `register_jitable`: the Python functions stay what they are, the compiled ones
  come from the same source), without fast-math, so the compiled chassis reproduces the Python
  one bit for bit (tests_py/test_maneuvers.py checks both against each other and the compiled
  `mb_rhs` against the original too). The parameters are a named tuple of floats (`_P`), which
  both take. Without numba, or with `Chassis(compiled=False)`, the Python functions run.
- **Spin-out.** The model divides by a wheel's ground speed; when one reaches 0 (the car spins or
  rolls backwards) it would fail with ZeroDivisionError. The wrapper raises `SpinOut` instead,
  naming the wheel and the time; the state stays readable (`Chassis.state`).

The class keeps all of its state in the instance (no module globals), so it can be wrapped as a
co-simulation FMU (pythonfmu) as it is: `Chassis(...)`, then per step
`state = chassis.step(dt, torques, steering_wheel_angle)`.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass, field

WHEELS = ("FL", "FR", "RL", "RR")
G = 9.81  # m/s^2, as in vehicle_dynamics_mb


class SpinOut(RuntimeError):
    """The chassis left the model's domain: a wheel's ground speed reached 0 (spin-out) or the car
    rolled backwards. `t` is the time, `reason` a sentence, `state` the last valid state."""

    def __init__(self, t, reason, state=None):
        super().__init__(f"t = {t:.3f} s: {reason}")
        self.t = t
        self.reason = reason
        self.state = state


# ----------------------------------------------------------------------------------------- road


@dataclass
class Patch:
    """A friction patch: mu on `track` ("left", "right" or "both") from s_start to s_end (m)."""

    s_start: float
    s_end: float
    mu: float
    track: str = "both"

    def __post_init__(self):
        if self.track not in ("left", "right", "both"):
            raise ValueError(f"patch track must be left, right or both, not {self.track!r}")
        if not self.s_end > self.s_start:
            raise ValueError(f"patch s_end {self.s_end} must exceed s_start {self.s_start}")


@dataclass
class Road:
    """A road along the path the car drives: the coordinate s (m) is the distance travelled by the
    car's centre of gravity (a curved path counts its arc length), starting at s = 0. A wheel is
    at s + a (front) or s - b (rear). Friction: `mu` everywhere, except on the patches (the last
    listed patch that covers a wheel wins). Gradient: `grades` is a list of (s_start, grade)
    pieces, grade = rise / run (0.15 = 15 %, uphill positive), piecewise constant, 0 before the
    first piece, evaluated at the centre of gravity."""

    mu: float = 1.0
    patches: list = field(default_factory=list)
    grades: list = field(default_factory=list)

    def __post_init__(self):
        self.patches = [p if isinstance(p, Patch) else Patch(**p) for p in self.patches]
        self.grades = sorted((float(s), float(g)) for s, g in self.grades)

    def mu_at(self, s, left):
        mu = self.mu
        side = "left" if left else "right"
        for p in self.patches:
            if p.s_start <= s < p.s_end and p.track in (side, "both"):
                mu = p.mu
        return mu

    def grade_at(self, s):
        g = 0.0
        for s0, g0 in self.grades:
            if s >= s0:
                g = g0
        return g


# ----------------------------------------------------------------------------------------- parameters


def load_parameters(parameter_set=2):
    """The CommonRoad parameter set 1, 2 or 3 (or a VehicleParameters object, returned as is)."""
    if not isinstance(parameter_set, int):
        return parameter_set
    from vehiclemodels.vehicle_parameters import setup_vehicle_parameters

    return setup_vehicle_parameters(vehicle_id=parameter_set)


def fmu_vehicle_params(p, steering_ratio):
    """The FMU's vehicle parameters (report table 1) from a CommonRoad parameter set, so the
    controller and the chassis describe one car (params/default.toml's defaults are set 2)."""
    return {
        "VehicleParams.WheelRadius": p.R_w,
        "VehicleParams.Wheelbase": p.a + p.b,
        "VehicleParams.TrackWidth": p.T_f,
        "VehicleParams.Mass": p.m,
        "VehicleParams.H_CoG": p.h_s,
        "VehicleParams.Mass_F2R": p.b / (p.a + p.b),
        "VehicleParams.J_z": p.I_z,
        "Steering_ratio": steering_ratio,
        "Max_steering_angle": p.steering.max,
    }


# ----------------------------------------------------------------------------------------- the model


_PARAMETERS = (
    "m m_s m_uf m_ur a b I_Phi_s I_y_s I_z I_xz_s K_sf K_sdf K_sr K_sdr T_f T_r K_ras K_tsf "
    "K_tsr K_rad K_zt h_raf h_rar h_s I_uf I_ur I_y_w K_lt R_w D_f D_r E_f E_r T_sb"
).split()
_TIRE_PARAMETERS = (
    "p_cx1 p_dx1 p_dx3 p_ex1 p_kx1 p_hx1 p_vx1 r_bx1 r_bx2 r_cx1 r_ex1 r_hx1 p_cy1 p_dy1 p_dy3 "
    "p_ey1 p_ky1 p_hy1 p_hy3 p_vy1 p_vy3 r_by1 r_by2 r_by3 r_cy1 r_ey1 r_hy1 r_vy1 r_vy3 r_vy4 "
    "r_vy5 r_vy6"
).split()
_Params = namedtuple("_Params", [*_PARAMETERS, *_TIRE_PARAMETERS, "steer_min", "steer_max"])


def _P(p):
    """The parameter set unpacked into plain floats (attribute access on the dataclasses is the
    slow part of calling the original), as a named tuple: the compiled right-hand side takes it as
    it is."""
    return _Params(
        *(float(getattr(p, k)) for k in _PARAMETERS),
        *(float(getattr(p.tire, k)) for k in _TIRE_PARAMETERS),
        float(p.steering.min),
        float(p.steering.max),
    )


def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _tyre(P, s, alpha, gamma, Fz):
    """(F_x, F_y) of one tyre: vehiclemodels.utils.tire_model's four formulas (pure slip, then
    combined slip), transcribed. s: CommonRoad slip 1 - R w / u (braking positive)."""
    atan = math.atan
    # formula_longitudinal (note: S_vx inside the sine, as in the original)
    kx = -s + P.p_hx1
    Dx = P.p_dx1 * (1 - P.p_dx3 * gamma * gamma) * Fz
    Bx = Fz * P.p_kx1 / (P.p_cx1 * Dx)
    bk = Bx * kx
    F0x = Dx * math.sin(P.p_cx1 * atan(bk - P.p_ex1 * (bk - atan(bk))) + Fz * P.p_vx1)
    # formula_lateral
    sg = _sign(gamma)
    ag = abs(gamma)
    ay = alpha + sg * (P.p_hy1 + P.p_hy3 * ag)
    mu_y = P.p_dy1 * (1 - P.p_dy3 * gamma * gamma)
    Dy = mu_y * Fz
    By = Fz * P.p_ky1 / (P.p_cy1 * Dy)
    ba = By * ay
    F0y = Dy * math.sin(P.p_cy1 * atan(ba - P.p_ey1 * (ba - atan(ba)))) + sg * Fz * (P.p_vy1 + P.p_vy3 * ag)
    # formula_longitudinal_comb (called with the braking-positive slip, as in the original)
    S = P.r_hx1
    a_s = alpha + S
    Bxa = P.r_bx1 * math.cos(atan(P.r_bx2 * s))
    bS = Bxa * S
    Dxa = F0x / math.cos(P.r_cx1 * atan(bS - P.r_ex1 * (bS - atan(bS))))
    ba = Bxa * a_s
    Fx = Dxa * math.cos(P.r_cx1 * atan(ba - P.r_ex1 * (ba - atan(ba))))
    # formula_lateral_comb
    S = P.r_hy1
    k_s = s + S
    Byk = P.r_by1 * math.cos(atan(P.r_by2 * (alpha - P.r_by3)))
    bS = Byk * S
    Dyk = F0y / math.cos(P.r_cy1 * atan(bS - P.r_ey1 * (bS - atan(bS))))
    Dv = mu_y * Fz * (P.r_vy1 + P.r_vy3 * gamma) * math.cos(atan(P.r_vy4 * alpha))
    Sv = Dv * math.sin(P.r_vy5 * atan(P.r_vy6 * s))
    bk = Byk * k_s
    Fy = Dyk * math.cos(P.r_cy1 * atan(bk - P.r_ey1 * (bk - atan(bk)))) + Sv
    return Fx, Fy


class _WheelStopped(Exception):
    def __init__(self, wheel):
        self.wheel = wheel


def mb_rhs(x, steer_rate, P, mu=(1.0, 1.0, 1.0, 1.0), T=(0.0, 0.0, 0.0, 0.0), F_ext=0.0):
    """d/dt of the 29 states of vehicle_dynamics_mb (SAE-like signs, see the module doc) with the
    wrapper's additions: per-wheel friction `mu`, wheel drive torques `T` (N m, FL FR RL RR),
    extra longitudinal force `F_ext` (N). The original's acceleration input is 0 (so are its
    engine and brake torques); its steering-rate constraint is not applied (the wrapper's
    steering rate is 0, which the constraint leaves unchanged).

    Raises _WheelStopped(i) where the original would divide by zero (wheel i's ground speed 0)."""
    sin, cos, atan = math.sin, math.cos, math.atan
    (_x0, _x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14, x15, x16, x17, x18, x19, x20,
     x21, x22, x23, x24, x25, x26, x27, x28) = x  # fmt: skip
    a, b, Tf, Tr, Rw = P.a, P.b, P.T_f, P.T_r, P.R_w
    kinematic = abs(x3) < 0.1

    if kinematic:
        beta = 0.0
    else:
        beta = atan(x10 / x3)
    vel = math.sqrt(x3 * x3 + x10 * x10)

    # vertical tyre forces
    cf, sf, cr, sr = cos(x13), sin(x13), cos(x18), sin(x18)
    Fz_LF = (x16 + Rw * (cf - 1) - 0.5 * Tf * sf) * P.K_zt
    Fz_RF = (x16 + Rw * (cf - 1) + 0.5 * Tf * sf) * P.K_zt
    Fz_LR = (x21 + Rw * (cr - 1) - 0.5 * Tr * sr) * P.K_zt
    Fz_RR = (x21 + Rw * (cr - 1) + 0.5 * Tr * sr) * P.K_zt

    # tyre ground speeds
    cd, sd = cos(x2), sin(x2)
    u_lf = (x3 + 0.5 * Tf * x5) * cd + (x10 + a * x5) * sd
    u_rf = (x3 - 0.5 * Tf * x5) * cd + (x10 + a * x5) * sd
    u_lr = x3 + 0.5 * Tr * x5
    u_rr = x3 - 0.5 * Tr * x5
    u_lf = max(u_lf, 0.0)
    u_rf = max(u_rf, 0.0)
    u_lr = max(u_lr, 0.0)
    u_rr = max(u_rr, 0.0)

    if kinematic:
        s_lf = s_rf = s_lr = s_rr = 0.0
        al_LF = al_RF = al_LR = al_RR = 0.0
    else:
        for i, u in enumerate((u_lf, u_rf, u_lr, u_rr)):
            if u == 0.0:
                raise _WheelStopped(i)
        s_lf = 1 - Rw * x23 / u_lf
        s_rf = 1 - Rw * x24 / u_rf
        s_lr = 1 - Rw * x25 / u_lr
        s_rr = 1 - Rw * x26 / u_rr
        nf = x10 + a * x5 - x14 * (Rw - x16)
        nr = x10 - b * x5 - x19 * (Rw - x21)
        al_LF = atan(nf / (x3 + 0.5 * Tf * x5)) - x2
        al_RF = atan(nf / (x3 - 0.5 * Tf * x5)) - x2
        al_LR = atan(nr / (x3 + 0.5 * Tr * x5))
        al_RR = atan(nr / (x3 - 0.5 * Tr * x5))

    # auxiliary suspension movement
    c6 = cos(x6)
    s6 = sin(x6)
    zf = (P.h_s - Rw + x16 - x11) / c6 - P.h_s + Rw + a * x8
    zr = (P.h_s - Rw + x21 - x11) / c6 - P.h_s + Rw - b * x8
    z_SLF = zf + 0.5 * (x6 - x13) * Tf
    z_SRF = zf - 0.5 * (x6 - x13) * Tf
    z_SLR = zr + 0.5 * (x6 - x18) * Tr
    z_SRR = zr - 0.5 * (x6 - x18) * Tr
    dzf = x17 - x12 + a * x9
    dzr = x22 - x12 - b * x9
    dz_SLF = dzf + 0.5 * (x7 - x14) * Tf
    dz_SRF = dzf - 0.5 * (x7 - x14) * Tf
    dz_SLR = dzr + 0.5 * (x7 - x19) * Tr
    dz_SRR = dzr - 0.5 * (x7 - x19) * Tr

    # camber angles
    g_LF = x6 + P.D_f * z_SLF + P.E_f * z_SLF**2
    g_RF = x6 - P.D_f * z_SRF - P.E_f * z_SRF**2
    g_LR = x6 + P.D_r * z_SLR + P.E_r * z_SLR**2
    g_RR = x6 - P.D_r * z_SRR - P.E_r * z_SRR**2

    # tyre forces (combined slip), scaled by the road friction under each wheel
    Fx_LF, Fy_LF = _tyre(P, s_lf, al_LF, g_LF, Fz_LF)
    Fx_RF, Fy_RF = _tyre(P, s_rf, al_RF, g_RF, Fz_RF)
    Fx_LR, Fy_LR = _tyre(P, s_lr, al_LR, g_LR, Fz_LR)
    Fx_RR, Fy_RR = _tyre(P, s_rr, al_RR, g_RR, Fz_RR)
    m0, m1, m2, m3 = mu
    Fx_LF *= m0
    Fy_LF *= m0
    Fx_RF *= m1
    Fy_RF *= m1
    Fx_LR *= m2
    Fy_LR *= m2
    Fx_RR *= m3
    Fy_RR *= m3

    # compliant joint equations
    dlt_z_f = P.h_s - Rw + x16 - x11
    dlt_z_r = P.h_s - Rw + x21 - x11
    dlt_phi_f = x6 - x13
    dlt_phi_r = x6 - x18
    dot_dlt_phi_f = x7 - x14
    dot_dlt_phi_r = x7 - x19
    dot_dlt_z_f = x17 - x12
    dot_dlt_z_r = x22 - x12
    dot_dlt_y_f = x10 + a * x5 - x15
    dot_dlt_y_r = x10 - b * x5 - x20
    delta_f = dlt_z_f * s6 - x27 * c6 - (P.h_raf - Rw) * sin(dlt_phi_f)
    delta_r = dlt_z_r * s6 - x28 * c6 - (P.h_rar - Rw) * sin(dlt_phi_r)
    dot_delta_f = (
        (dlt_z_f * c6 + x27 * s6) * x7
        + dot_dlt_z_f * s6
        - dot_dlt_y_f * c6
        - (P.h_raf - Rw) * cos(dlt_phi_f) * dot_dlt_phi_f
    )
    dot_delta_r = (
        (dlt_z_r * c6 + x28 * s6) * x7
        + dot_dlt_z_r * s6
        - dot_dlt_y_r * c6
        - (P.h_rar - Rw) * cos(dlt_phi_r) * dot_dlt_phi_r
    )
    F_RAF = delta_f * P.K_ras + dot_delta_f * P.K_rad
    F_RAR = delta_r * P.K_ras + dot_delta_r * P.K_rad

    # suspension forces
    wf = P.m_s * G * b / (2 * (a + b))
    wr = P.m_s * G * a / (2 * (a + b))
    F_SLF = wf - z_SLF * P.K_sf - dz_SLF * P.K_sdf + (x6 - x13) * P.K_tsf / Tf
    F_SRF = wf - z_SRF * P.K_sf - dz_SRF * P.K_sdf - (x6 - x13) * P.K_tsf / Tf
    F_SLR = wr - z_SLR * P.K_sr - dz_SLR * P.K_sdr + (x6 - x18) * P.K_tsr / Tr
    F_SRR = wr - z_SRR * P.K_sr - dz_SRR * P.K_sdr - (x6 - x18) * P.K_tsr / Tr

    # sprung mass
    Fxf = Fx_LF + Fx_RF
    Fyf = Fy_LF + Fy_RF
    sumX = Fx_LR + Fx_RR + Fxf * cd - Fyf * sd
    sumN = (
        Fyf * a * cd
        + Fxf * a * sd
        + (Fy_RF - Fy_LF) * 0.5 * Tf * sd
        + (Fx_LF - Fx_RF) * 0.5 * Tf * cd
        + (Fx_LR - Fx_RR) * 0.5 * Tr
        - (Fy_LR + Fy_RR) * b
    )
    F_S = F_SLF + F_SLR + F_SRF + F_SRR
    sumY_s = (F_RAF + F_RAR) * c6 + F_S * s6
    sumL = (
        0.5 * F_SLF * Tf
        + 0.5 * F_SLR * Tr
        - 0.5 * F_SRF * Tf
        - 0.5 * F_SRR * Tr
        - F_RAF / c6 * (P.h_s - x11 - Rw + x16 - (P.h_raf - Rw) * cf)
        - F_RAR / c6 * (P.h_s - x11 - Rw + x21 - (P.h_rar - Rw) * cr)
    )
    sumZ_s = F_S * c6 - (F_RAF + F_RAR) * s6
    sumM_s = a * (F_SLF + F_SRF) - b * (F_SLR + F_SRR) + (Fxf * cd - Fyf * sd + Fx_LR + Fx_RR) * (P.h_s - x11)

    # unsprung masses
    sumL_uf = (
        0.5 * F_SRF * Tf
        - 0.5 * F_SLF * Tf
        - F_RAF * (P.h_raf - Rw)
        + Fz_LF * (Rw * sf + 0.5 * Tf * cf - P.K_lt * Fy_LF)
        - Fz_RF * (-Rw * sf + 0.5 * Tf * cf + P.K_lt * Fy_RF)
        - (Fyf * cd + Fxf * sd) * (Rw - x16)
    )
    sumL_ur = (
        0.5 * F_SRR * Tr
        - 0.5 * F_SLR * Tr
        - F_RAR * (P.h_rar - Rw)
        + Fz_LR * (Rw * sr + 0.5 * Tr * cr - P.K_lt * Fy_LR)
        - Fz_RR * (-Rw * sr + 0.5 * Tr * cr + P.K_lt * Fy_RR)
        - (Fy_LR + Fy_RR) * (Rw - x21)
    )
    sumZ_uf = Fz_LF + Fz_RF + F_RAF * s6 - (F_SLF + F_SRF) * c6
    sumZ_ur = Fz_LR + Fz_RR + F_RAR * s6 - (F_SLR + F_SRR) * c6
    sumY_uf = Fyf * cd + Fxf * sd - F_RAF * c6 - (F_SLF + F_SRF) * s6
    sumY_ur = Fy_LR + Fy_RR - F_RAR * c6 - (F_SLR + F_SRR) * s6

    lwb = a + b
    if kinematic:
        # vehicle_dynamics_ks_cog with the equivalent acceleration (see the module doc)
        m_eff = P.m + 4 * P.I_y_w / Rw**2
        acc = (sum(T) / Rw + F_ext) / m_eff
        bk = atan(math.tan(x2) * b / lwb)
        f = [x3 * cos(bk + x4), x3 * sin(bk + x4), steer_rate, acc, x3 * cos(bk) * math.tan(x2) / lwb]
        d_beta = (b * steer_rate) / (lwb * cd**2 * (1 + (math.tan(x2) ** 2 * b / lwb) ** 2))
        dd_psi = (
            1
            / lwb
            * (
                acc * c6 * math.tan(x2)
                - x3 * s6 * d_beta * math.tan(x2)
                + x3 * c6 * steer_rate / cd**2
            )
        )
        f.append(dd_psi)
    else:
        Iz_eff = P.I_z - P.I_xz_s**2 / P.I_Phi_s
        f = [
            cos(beta + x4) * vel,
            sin(beta + x4) * vel,
            steer_rate,
            1 / P.m * sumX + x5 * x10 + F_ext / P.m,
            x5,
            1 / Iz_eff * (sumN + P.I_xz_s / P.I_Phi_s * sumL),
        ]

    f += [
        x7,
        1 / (P.I_Phi_s - P.I_xz_s**2 / P.I_z) * (P.I_xz_s / P.I_z * sumN + sumL),
        x9,
        1 / P.I_y_s * sumM_s,
        1 / P.m_s * sumY_s - x5 * x3,
        x12,
        G - 1 / P.m_s * sumZ_s,
        x14,
        1 / P.I_uf * sumL_uf,
        1 / P.m_uf * sumY_uf - x5 * x3,
        x17,
        G - 1 / P.m_uf * sumZ_uf,
        x19,
        1 / P.I_ur * sumL_ur,
        1 / P.m_ur * sumY_ur - x5 * x3,
        x22,
        G - 1 / P.m_ur * sumZ_ur,
    ]

    # wheels: the tyre force's moment plus the drive torque T_i (the original's engine and brake
    # torques are 0 with acceleration input 0); kinematic branch: rolling with the car
    if kinematic:
        dw = f[3] / Rw
        f += [dw, dw, dw, dw]
    else:
        Iw = P.I_y_w
        f += [
            (-Rw * Fx_LF + T[0]) / Iw,
            (-Rw * Fx_RF + T[1]) / Iw,
            (-Rw * Fx_LR + T[2]) / Iw,
            (-Rw * Fx_RR + T[3]) / Iw,
        ]
    # negative wheel spin forbidden (the original also zeroes the state; the integrator does)
    for i in range(23, 27):
        if x[i] < 0.0 and f[i] < 0.0:
            f[i] = 0.0
    f += [dot_dlt_y_f, dot_dlt_y_r]
    return f


# ----------------------------------------------------------------------------------------- integrator


def _rk4(x, h, P, mu, T, F):
    """One classic RK4 step of mb_rhs from the state x (any sequence of the 29 floats) over h with
    the inputs held; returns (the new state as a list, the distance travelled along the path)."""
    k1 = mb_rhs(x, 0.0, P, mu, T, F)
    v1 = math.hypot(x[3], x[10])
    x2 = [x[i] + 0.5 * h * k1[i] for i in range(29)]
    k2 = mb_rhs(x2, 0.0, P, mu, T, F)
    v2 = math.hypot(x2[3], x2[10])
    x3 = [x[i] + 0.5 * h * k2[i] for i in range(29)]
    k3 = mb_rhs(x3, 0.0, P, mu, T, F)
    v3 = math.hypot(x3[3], x3[10])
    x4 = [x[i] + h * k3[i] for i in range(29)]
    k4 = mb_rhs(x4, 0.0, P, mu, T, F)
    v4 = math.hypot(x4[3], x4[10])
    h6 = h / 6.0
    xn = [x[i] + h6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(29)]
    for i in range(23, 27):  # negative wheel spin forbidden (as the original)
        if xn[i] < 0.0:
            xn[i] = 0.0
    # distance along the path (signed by the direction of travel)
    sgn = 1.0 if xn[3] >= 0 else -1.0
    return xn, sgn * h6 * (v1 + 2 * v2 + 2 * v3 + v4)


def _substeps(x, s, n, h, P, mu, T, F):
    """n RK4 steps of h from the state x and the road coordinate s; returns (state list, s)."""
    y = [x[i] for i in range(29)]
    for _ in range(n):
        y, ds = _rk4(y, h, P, mu, T, F)
        s += ds
    return y, s


def _substeps_p(x, s, n, h, p, mu, T, F):
    """_substeps with the parameters as a plain tuple (the compiled entry: numba types a plain
    tuple of floats at each call in C, a named one in Python, a few microseconds)."""
    return _substeps(x, s, n, h, _Params(*p), mu, T, F)


def _mb_rhs_p(x, steer_rate, p, mu, T, F_ext):
    """mb_rhs with the parameters as a plain tuple (the compiled right-hand side on its own, for
    the tests)."""
    return mb_rhs(x, steer_rate, _Params(*p), mu, T, F_ext)


_COMPILED = {}  # name -> the compiled function, once per process (compiled_function)


def compiled_function(name="substeps"):
    """`_substeps_p` ("substeps") or `_mb_rhs_p` ("rhs") compiled by numba (nopython, cached on
    disk), with `_substeps`, `_rk4`, `mb_rhs`, `_tyre` and `_sign` compiled into it as they are:
    the same source, the same operations in the same order, no fast-math (the compiled chassis
    gives the Python one's results bit for bit; the tests check it). None when numba is not
    installed: the chassis then runs the Python functions. The first call in a process compiles
    or loads the cache (`__pycache__` next to this file, or NUMBA_CACHE_DIR): seconds the first
    time, a fraction of one after. The cache is checked against this file only, which is why
    every function compiled into it lives here."""
    if not _COMPILED:
        try:
            import numba
            from numba.extending import register_jitable
        except ImportError:
            _COMPILED[None] = None
        else:
            for fn in (_sign, _tyre, mb_rhs, _rk4, _substeps):
                register_jitable(fn)  # compiled where a compiled function calls it; unchanged in Python
            f64, tup = numba.float64, numba.types.UniTuple
            state, params, four = tup(f64, 29), tup(f64, len(_Params._fields)), tup(f64, 4)
            # the argument types given: compiled (or loaded) here, not at the first call
            _COMPILED["substeps"] = numba.njit((state, f64, numba.int64, f64, params, four, four, f64), cache=True)(
                _substeps_p
            )
            _COMPILED["rhs"] = numba.njit(cache=True)(_mb_rhs_p)  # (tests only: at its first call)
    return _COMPILED.get(name)


# ----------------------------------------------------------------------------------------- wrapper


@dataclass
class ChassisState:
    """The chassis at time t, ISO 8855 (x forward, y left, z up). Wheel arrays: FL, FR, RL, RR."""

    t: float
    vx: float  # m/s, longitudinal speed of the body (the FMU's Vehicle.vx)
    vy: float  # m/s, lateral speed, + left
    yaw_rate: float  # rad/s, + left
    yaw: float  # rad
    x: float  # m, global position
    y: float  # m, + left
    s: float  # m, distance travelled (the road coordinate)
    steer: float  # rad, road-wheel angle, + left
    wheel_speed: tuple  # rad/s
    slip: tuple  # 1, (R w - u) / max(|R w|, |u|, 0.1 m/s), traction positive (FMU convention)
    mu: tuple  # road friction under each wheel
    grade: float  # road gradient at the CoG (rise/run)
    ax: float  # m/s^2, dvx/dt of the last step
    status: str = "ok"  # "ok" or the SpinOut reason


class Chassis:
    """The CommonRoad multi-body chassis with the wrapper's additions (module doc).

    Chassis(parameter_set=2, road=Road(), steering_ratio=15.0, v0=0.5, substeps="auto",
            cda=0.66, rho=1.2, c_rr=0.010, t0=0.0, compiled=True)
        compiled: integrate with the numba-compiled functions (compiled_function) where numba is
        installed; False: with the Python ones (the same results bit for bit, about ten times slower)
    step(dt, torques, steering_wheel_angle=0.0) -> ChassisState  (torques: N m, FL FR RL RR)
    fmu_inputs() -> {FMU input name: value} for the current state (Vehicle.vy: skip it for an FMU
                    without that input)
    fmu_parameters() -> the FMU's vehicle parameters for this car
    """

    def __init__(
        self,
        parameter_set=2,
        road=None,
        steering_ratio=15.0,
        v0=0.5,
        substeps="auto",
        cda=0.30 * 2.2,
        rho=1.2,
        c_rr=0.010,
        t0=0.0,
        compiled=True,
    ):
        from vehiclemodels.init_mb import init_mb

        self.params = load_parameters(parameter_set)
        self._P = _P(self.params)
        self.road = road if road is not None else Road()
        self.steering_ratio = float(steering_ratio)
        self.substeps = substeps
        self.cda, self.rho, self.c_rr = float(cda), float(rho), float(c_rr)
        self.x = [float(v) for v in init_mb([0.0, 0.0, 0.0, float(v0), 0.0, 0.0, 0.0], self.params)]
        self.t = float(t0)
        self.s = 0.0
        self.ax = 0.0
        self.status = "ok"
        self.last_substeps = 0
        self._substeps = (compiled and compiled_function("substeps")) or _substeps
        self._p = tuple(self._P)
        # slip stiffness per unit load and the rest load per wheel, for the substep count
        P = self._P
        self._kx = P.p_kx1 * P.R_w**2 / P.I_y_w
        self.state = self._state()

    # -- inputs to the model ------------------------------------------------------------------

    def mu_under_wheels(self, s=None):
        s = self.s if s is None else s
        a, b = self._P.a, self._P.b
        r = self.road
        return (r.mu_at(s + a, True), r.mu_at(s + a, False), r.mu_at(s - b, True), r.mu_at(s - b, False))

    def road_load_forces(self, vx, grade, xp=math):
        """(gradient, aerodynamic drag, rolling resistance) in N along the body's x axis at the
        speed vx (m/s) and the gradient (rise/run): the three terms of the module doc's F. With
        xp=numpy, vx and grade may be arrays (the loop's recorded columns: one formula for both)."""
        theta = xp.atan(grade)
        m = self._P.m
        return (
            -m * G * xp.sin(theta),
            -0.5 * self.rho * self.cda * vx * abs(vx),
            -self.c_rr * m * G * xp.cos(theta) * xp.tanh(vx / 0.1),
        )

    def external_force(self, vx, grade):
        f_grade, f_aero, f_roll = self.road_load_forces(vx, grade)
        return f_grade + f_aero + f_roll

    def _n_substeps(self, dt, mu):
        if isinstance(self.substeps, int):
            return self.substeps
        x, P = self.x, self._P
        lam = 0.0
        u_min = max(abs(x[3]) - 0.5 * P.T_f * abs(x[5]), 0.1)  # the slowest wheel, roughly
        fz = (max(x[16], x[21]) + 0.0) * P.K_zt  # the larger axle's static tyre deflection
        lam = self._kx * fz * max(mu) / u_min
        return max(1, math.ceil(dt * lam / 2.0))

    # -- stepping --------------------------------------------------------------------------------

    def step(self, dt, torques, steering_wheel_angle=0.0):
        """Advances by dt (s) with the four wheel drive torques (N m, FL FR RL RR, held) and the
        steering-wheel angle (rad, ISO: + left). Returns the new ChassisState; raises SpinOut."""
        if self.status != "ok":
            raise SpinOut(self.t, self.status, self.state)
        P = self._P
        delta = steering_wheel_angle / self.steering_ratio
        delta = min(max(delta, P.steer_min), P.steer_max)
        x = self.x
        x[2] = -delta  # ISO -> CommonRoad (SAE-like)
        T = tuple(map(float, torques))
        if abs(x[3]) < 0.1:
            self._hold_sideways(x)
        mu = self.mu_under_wheels()
        F = self.external_force(x[3], self.road.grade_at(self.s))
        n = self._n_substeps(dt, mu)
        if n > 1 and not isinstance(self.substeps, int) and abs(x[3]) < 0.099:
            # standing (or creeping): the kinematic branch has no tyre forces, hence nothing stiff,
            # and with the inputs held its acceleration is constant; when the whole step stays in
            # it (|vx| < 0.1 m/s at both ends), one RK4 step does (a stop of a drive cycle costs
            # no more than cruising)
            acc = (sum(T) / P.R_w + F) / (P.m + 4 * P.I_y_w / P.R_w**2)
            if abs(x[3] + acc * dt) < 0.099:
                n = 1
        self.last_substeps = n
        h = dt / n
        vx0 = x[3]
        try:
            if self._substeps is _substeps:
                x, s = _substeps(x, self.s, n, h, P, mu, T, F)
            else:  # compiled: plain tuples of floats (typed once)
                x, s = self._substeps(tuple(x), self.s, n, h, self._p, tuple(map(float, mu)), T, float(F))
        except _WheelStopped as e:
            self.status = (
                f"rolled backwards (vx = {self.x[3]:.2f} m/s)"
                if self.x[3] < 0.1
                else f"spin-out: {WHEELS[e.wheel]} wheel's ground speed reached 0"
            )
            raise SpinOut(self.t, self.status, self.state) from None
        self.x = x
        self.s = s
        self.ax = (x[3] - vx0) / dt
        self.t += dt
        if x[3] < -0.1:
            self.status = f"rolled backwards (vx = {x[3]:.2f} m/s)"
            self.state = self._state()
            raise SpinOut(self.t, self.status, self.state)
        self.state = self._state()
        return self.state

    def _hold_sideways(self, x):
        """Standing (the kinematic branch, |vx| < 0.1 m/s): no tyre forces hold the body and the
        unsprung masses sideways there, and their lateral velocities drift (0.2 m/s^2 while the
        car stands at a UDDS stop: after 30 s it would leave the stop sliding sideways at 6 m/s).
        Set them, and the yaw rate, to the kinematic model's: yaw rate vx cos(beta) tan(delta) / L,
        lateral velocity vx sin(beta) at the centre of gravity, plus a r and - b r at the axles."""
        P = self._P
        lwb = P.a + P.b
        beta = math.atan(math.tan(x[2]) * P.b / lwb)
        r = x[3] * math.cos(beta) * math.tan(x[2]) / lwb
        vy = x[3] * math.sin(beta)
        x[5], x[10], x[15], x[20] = r, vy, vy + P.a * r, vy - P.b * r

    # -- outputs ---------------------------------------------------------------------------------

    def _state(self):
        x, P = self.x, self._P
        Rw = P.R_w
        # ground speeds of the wheels along their heading (as the model computes them), ISO vx
        cd, sd = math.cos(x[2]), math.sin(x[2])
        u = (
            (x[3] + 0.5 * P.T_f * x[5]) * cd + (x[10] + P.a * x[5]) * sd,
            (x[3] - 0.5 * P.T_f * x[5]) * cd + (x[10] + P.a * x[5]) * sd,
            x[3] + 0.5 * P.T_r * x[5],
            x[3] - 0.5 * P.T_r * x[5],
        )
        w = tuple(x[23:27])
        slip = tuple((Rw * wi - ui) / max(abs(Rw * wi), abs(ui), 0.1) for wi, ui in zip(w, u, strict=True))
        return ChassisState(
            t=self.t,
            vx=x[3],
            vy=-x[10],
            yaw_rate=-x[5],
            yaw=-x[4],
            x=x[0],
            y=-x[1],
            s=self.s,
            steer=-x[2],
            wheel_speed=w,
            slip=slip,
            mu=self.mu_under_wheels(),
            grade=self.road.grade_at(self.s),
            ax=self.ax,
            status=self.status,
        )

    def brake_torques(self, decel):
        """Friction-brake torques (N m, FL FR RL RR, <= 0) for a requested deceleration (m/s^2):
        m R decel shared as the parameter set's brake split T_sb (front) and fading out as a
        wheel stops (tanh(omega / 1 rad/s)), so a brake never drives a wheel backwards."""
        if decel <= 0.0:
            return (0.0, 0.0, 0.0, 0.0)
        P, w = self._P, self.x[23:27]
        total = P.m * P.R_w * decel
        share = (0.5 * P.T_sb, 0.5 * P.T_sb, 0.5 * (1 - P.T_sb), 0.5 * (1 - P.T_sb))
        return tuple(-total * sh * math.tanh(wi / 1.0) for sh, wi in zip(share, w, strict=True))

    def fmu_inputs(self):
        """The FMU inputs the chassis provides, for its current state."""
        st = self.state
        d = {"Vehicle.vx": st.vx, "Vehicle.vy": st.vy, "Vehicle.YawRate": st.yaw_rate}
        for p, w in zip(WHEELS, st.wheel_speed, strict=True):
            d[f"PT.W{p}.rotv"] = w
        return d

    def fmu_parameters(self):
        return fmu_vehicle_params(self.params, self.steering_ratio)
