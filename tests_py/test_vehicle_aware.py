"""Vehicle-aware torque management through the packaged FMU alone (fmpy, wheel speeds set by hand):
each wheel's reference ground speed (TM.RefSpeedMode), the report's slip output, the load-aware
regenerative split (Split.RegenByLoad), the passive split's overflow (Split.PassiveOverflow) and
the battery-limited torque from the driven wheels' speed. Beyond the report; the expected values
are written here from the kinematics and the parameters, independently of the Rust code.

Geometry (ISO 8855: x forward, y left): wheelbase L, track T, CoG to the front axle
lf = L (1 - Mass_F2R), to the rear lr = L Mass_F2R. Wheel i at (x_i, y_i) = (lf, +-T/2) front,
(-lr, +-T/2) rear (FL, RL at y = +T/2). Its velocity (vx - r y_i, vy + r x_i), projected on its
heading (front wheels turned by delta = SWA / Steering_ratio, rear 0):
v_ref = vx_i cos(delta) + vy_i sin(delta).
"""

import math

import numpy as np
import pytest

from cosim.metrics import G  # the FMU's standard gravity
from fmu_helpers import DEFAULTS, WHEELS, run_steps

P = DEFAULTS
VP = P["VehicleParams"]
R = VP["WheelRadius"]
L = VP["Wheelbase"]
T = VP["TrackWidth"]
LF = L * (1 - VP["Mass_F2R"])
LR = L * VP["Mass_F2R"]
RATIO = P["Steering_ratio"]
KMH = 3.6

POS = {"FL": (LF, T / 2), "FR": (LF, -T / 2), "RL": (-LR, T / 2), "RR": (-LR, -T / 2)}
SLIP = [f"TM.Slip.{w}" for w in WHEELS]
SC = [f"TM.SlipControl.{w}" for w in WHEELS]
REF = [f"TM.RefSpeed.{w}" for w in WHEELS]
REPORT = [f"TM.SlipReport.{w}" for w in WHEELS]
TRQ = [f"PT.W{w}.Trq_Drive" for w in WHEELS]
OUT = SLIP + SC + REF + REPORT + TRQ + ["MCU.TorqueDemand", "MCU.TorqueAvailPropulsion", "TM.F2R.Rear", "Battery.Power"]


def ref_speeds(vx, vy, r, delta):
    """Each wheel's ground speed along its heading."""
    out = {}
    for w, (x, y) in POS.items():
        d = delta if w[0] == "F" else 0.0
        out[w] = (vx - r * y) * math.cos(d) + (vy + r * x) * math.sin(d)
    return out


def kinematic_turn(radius, v):
    """A turn without tyre slip angles: the CoG on `radius` (m, + left) at speed v (m/s).
    Returns (vx, vy, yaw rate, road-wheel angle): yaw rate v/R, vy = r lr, tan(delta) = L / sqrt(R^2 - lr^2)."""
    rr = math.copysign(math.sqrt(radius * radius - LR * LR), radius)  # rear axle's radius
    r = v / radius
    return r * rr, r * LR, r, math.atan(L / rr)


def run(slave, layout, values, n=300, outputs=OUT):
    slave.init(layout, values, external=None)
    _, y = run_steps(slave, n, outputs=outputs)
    slave.reset()
    return {k: y[:, i] for i, k in enumerate(outputs)}


def turn_inputs(vx, vy, r, delta, refs, pedal, mode):
    return {
        "SC_active": True,
        "TM.RefSpeedMode": mode,
        "Driver.GasPedal": pedal,
        "Driver.SteeringWheelAngle": delta * RATIO,
        "Vehicle.vx": vx,
        "Vehicle.vy": vy,
        "Vehicle.YawRate": r,
        **{f"PT.W{w}.rotv": refs[w] / R for w in WHEELS},
    }


# ------------------------------------------------------------------------------- reference speed

# (CoG radius m, + left; speed km/h): lateral accelerations 1.7 .. 8.7 m/s^2
TURNS = [(4.5, 10.0), (4.5, 20.0), (8.0, 15.0), (8.0, 30.0), (15.0, 40.0), (40.0, 60.0), (-8.0, 15.0), (-4.5, 20.0)]


@pytest.mark.parametrize("mode", [1, 2])
@pytest.mark.parametrize("pedal", [0.25, 1.0])
@pytest.mark.parametrize("radius,v_kmh", TURNS)
def test_steady_turn_without_tyre_slip_gives_no_slip_and_no_cut(slave, radius, v_kmh, pedal, mode):
    """Every wheel rolls at its own ground speed: the slip is 0 on each (|slip| <= 0.02) and the
    slip controller never engages (-1 throughout), with the measured reference (mode 1) and with
    the kinematic estimate (mode 2, exact here: the turn is kinematic). TM.RefSpeed.* is the
    formula's."""
    vx, vy, r, delta = kinematic_turn(radius, v_kmh / KMH)
    refs = ref_speeds(vx, vy, r, delta)
    y = run(slave, "awd_2x2.toml", turn_inputs(vx, vy, r, delta, refs, pedal, mode))
    for w in WHEELS:
        assert np.all(y[f"TM.SlipControl.{w}"] == -1.0), w
        assert np.abs(y[f"TM.Slip.{w}"][1:]).max() <= 0.02, (w, y[f"TM.Slip.{w}"][-1])
        assert y[f"TM.RefSpeed.{w}"][-1] == pytest.approx(refs[w], rel=1e-6, abs=1e-9), w
    assert y["MCU.TorqueDemand"][-1] > 0.0


@pytest.mark.parametrize("radius,v_kmh", [(4.5, 20.0), (8.0, 15.0), (-8.0, 30.0)])
def test_measured_reference_uses_vy_and_the_yaw_rate(slave, radius, v_kmh):
    """A turn with sideslip and less yaw than the kinematic one (a car that understeers): the
    measured reference (mode 1) follows vy and the yaw rate as given, the kinematic estimate
    (mode 2) does not - it is a kinematic turn at the same vx and steering angle."""
    vx, vy, r, delta = kinematic_turn(radius, v_kmh / KMH)
    r_real, vy_real = 0.8 * r, vy - math.copysign(0.3, radius)
    refs = ref_speeds(vx, vy_real, r_real, delta)
    y = run(slave, "awd_2x2.toml", turn_inputs(vx, vy_real, r_real, delta, refs, 0.25, 1), n=50)
    for w in WHEELS:
        assert y[f"TM.RefSpeed.{w}"][-1] == pytest.approx(refs[w], rel=1e-6, abs=1e-9), w
        assert abs(y[f"TM.Slip.{w}"][-1]) < 1e-6
    r_kin = vx * math.tan(delta) / L
    kin = ref_speeds(vx, r_kin * LR, r_kin, delta)
    y = run(slave, "awd_2x2.toml", turn_inputs(vx, vy_real, r_real, delta, refs, 0.25, 2), n=50)
    for w in WHEELS:
        assert y[f"TM.RefSpeed.{w}"][-1] == pytest.approx(kin[w], rel=1e-6, abs=1e-9), w


def test_report_reference_gives_false_slip_in_a_tight_turn(slave):
    """Mode 0 (the report: every wheel against vx) at 8 m and 15 km/h: the outer front wheel rolls
    1.13 times as fast as vx, 0.118 slip, above the allowed 0.095 at 25 % pedal - the controller cuts
    a wheel that does not slip."""
    vx, vy, r, delta = kinematic_turn(8.0, 15.0 / KMH)
    refs = ref_speeds(vx, vy, r, delta)
    y = run(slave, "awd_2x2.toml", turn_inputs(vx, vy, r, delta, refs, 0.25, 0))
    for w in WHEELS:
        assert y[f"TM.RefSpeed.{w}"][-1] == pytest.approx(vx, rel=1e-12)
    fr = refs["FR"]
    assert y["TM.Slip.FR"][-1] == pytest.approx((fr - vx) / fr, rel=1e-6)
    allowed = P["Slip_threshold"] + P["SC"]["MaxSlipError"] * 0.25
    assert allowed == pytest.approx(0.095)
    assert max(y[s][1:].max() for s in SLIP) > allowed
    assert (y["TM.SlipControl.FR"] != -1.0).any()


# ------------------------------------------------------------------------------- report's slip


@pytest.mark.parametrize(
    "vx,wheel_v,report,bounded",
    [
        (10.0, 30.0, 2.0, 2.0 / 3.0),  # omega R = 3 v: 2.0 (unbounded) vs 0.667
        (10.0, 5.0, -0.5, -0.5),  # braking: both divide by v
        (10.0, 10.0, 0.0, 0.0),
        (0.5, 1.5, 1.0, 1.0 / 1.5),  # below SC.MinSpeed (1 m/s): report's denominator is the floor
    ],
)
def test_slip_report_is_the_reports_definition(slave, vx, wheel_v, report, bounded):
    """TM.SlipReport = (omega R - v) / max(|v|, SC.MinSpeed); TM.Slip keeps the bounded one,
    (omega R - v) / max(|omega R|, |v|, SC.MinSpeed). Straight ahead, RL at wheel_v, the others rolling."""
    u = {"Vehicle.vx": vx, **{f"PT.W{w}.rotv": vx / R for w in WHEELS}}
    u["PT.WRL.rotv"] = wheel_v / R
    y = run(slave, "awd_2x2.toml", {"Driver.GasPedal": 0.0, **u}, n=3)
    assert y["TM.SlipReport.RL"][-1] == pytest.approx(report, rel=1e-9, abs=1e-12)
    assert y["TM.Slip.RL"][-1] == pytest.approx(bounded, rel=1e-9, abs=1e-12)
    for w in ("FL", "FR", "RR"):
        assert abs(y[f"TM.SlipReport.{w}"][-1]) < 1e-12


# ------------------------------------------------------------------------------- regenerative split


def dynamic_rear_share(decel):
    return (1 - VP["Mass_F2R"]) - (decel / G) * VP["H_CoG"] / L


@pytest.mark.parametrize("v_kmh", [25.0, 60.0, 100.0])
def test_regen_split_rear_takes_at_most_its_dynamic_load_share(slave, v_kmh):
    """AWD 1x1, active split, pedal released, wheels rolling: the rear axle's share of the
    regenerative torque is at most its dynamic load share at the deceleration m a = |sum T| / R
    (+ 0.05), the front takes the rest; with Split.RegenByLoad false the report's rear first."""
    vx = v_kmh / KMH
    u = {"Dynamic_split_active": True, "Driver.GasPedal": 0.0, "Vehicle.vx": vx}
    u.update({f"PT.W{w}.rotv": vx / R for w in WHEELS})
    y = run(slave, "awd_1x1.toml", u, n=1000)
    t = {w: y[f"PT.W{w}.Trq_Drive"][-100:].mean() for w in WHEELS}
    total = sum(t.values())
    assert total < -50.0, total
    decel = abs(total) / R / VP["Mass"]
    share = (t["RL"] + t["RR"]) / total
    assert share <= dynamic_rear_share(decel) + 0.05, (share, dynamic_rear_share(decel), decel)
    assert share > 0.2  # both axles regenerate
    assert total == pytest.approx(y["MCU.TorqueDemand"][-1], rel=0.01)
    y = run(slave, "awd_1x1.toml", {**u, "Split.RegenByLoad": False}, n=1000)
    t = [y[f"PT.W{w}.Trq_Drive"][-100:].mean() for w in WHEELS]
    assert (t[2] + t[3]) / sum(t) > 0.95


# ------------------------------------------------------------------------------- passive overflow


def axle_availability(omega_wheel, axle="RearAxle"):
    """Propulsion availability of a one-motor axle at the wheels (N m)."""
    a = P["PTparams"][axle]
    m, ratio = a["Motor"], a["Trans_ratio"]
    return a["N_motor"] * ratio * min(m["T_max_EM"], m["P_max_EM"] / (omega_wheel * ratio))


@pytest.mark.parametrize("pedal", [1.0, 0.7])
def test_passive_overflow_delivers_the_demand(slave, pedal):
    """AWD 1x1, passive 40:60 split, 72 km/h (each axle's motor at its power limit: 1720 N m),
    custom map: full pedal asks both axles' 3440 N m, 70 % about 3200 N m. The rear's 60 % is
    above its 1720 N m in both. With Split.PassiveOverflow the rear's excess goes to the front,
    and the wheels deliver MCU.TorqueDemand within 1 % (until both axles saturate); without it
    (the report) the rear's excess is lost: 3096 N m at full pedal. The battery limit is raised
    out of the way (2 MW)."""
    vx = 72.0 / KMH
    w = vx / R
    u = {"Driver.GasPedal": pedal, "Driver.DrivingMode": 3, "Vehicle.vx": vx, "Battery.PowerLimitDischarge": 2e6}
    u.update({f"PT.W{p}.rotv": w for p in WHEELS})
    front_share = P["T_split_F2R_passive"]
    avail_f, avail_r = axle_availability(w, "FrontAxle"), axle_availability(w, "RearAxle")
    results = {}
    for overflow in (True, False):
        y = run(slave, "awd_1x1.toml", {**u, "Split.PassiveOverflow": overflow}, n=1000)
        delivered = sum(y[f"PT.W{p}.Trq_Drive"][-100:].mean() for p in WHEELS)
        results[overflow] = (delivered, y["MCU.TorqueDemand"][-1])
    d_on, dem_on = results[True]
    d_off, dem_off = results[False]
    assert (1 - front_share) * dem_off > 1.05 * avail_r  # the rear saturates in the report's split
    assert d_on == pytest.approx(min(dem_on, avail_f + avail_r), rel=0.01), results
    assert d_on == pytest.approx(dem_on, rel=0.01), results
    expected_off = min(front_share * dem_off, avail_f) + min((1 - front_share) * dem_off, avail_r)
    assert d_off == pytest.approx(expected_off, rel=0.01), results
    assert d_off < 0.97 * dem_off  # the report's shortfall


def test_battery_limited_torque_uses_the_driven_wheels_speed(slave):
    """RWD, 60 kW battery limit, rear wheels at 80 rad/s, front (undriven) at 40: the battery allows
    60 kW / 80 rad/s = 750 N m at the driven wheels (the mean of all four, 60 rad/s, would give 1000
    N m and draw 80 kW); the motor alone could give 9 x 100 kW / 720 rad/s = 1250 N m."""
    u = {"Driver.GasPedal": 1.0, "Vehicle.vx": 80.0 * R, "Battery.PowerLimitDischarge": 60e3}
    u.update({"PT.WFL.rotv": 40.0, "PT.WFR.rotv": 40.0, "PT.WRL.rotv": 80.0, "PT.WRR.rotv": 80.0})
    y = run(slave, "rwd.toml", u, n=1000)
    assert axle_availability(80.0) == pytest.approx(1250.0)
    assert y["MCU.TorqueAvailPropulsion"][-1] == pytest.approx(60e3 / 80.0, rel=0.01)
    delivered = y["PT.WRL.Trq_Drive"][-100:].mean() + y["PT.WRR.Trq_Drive"][-100:].mean()
    assert delivered == pytest.approx(750.0, rel=0.01)
    assert y["Battery.Power"][-100:].max() <= 60e3 * 1.01
    assert y["PT.WFL.Trq_Drive"][-1] == 0.0 == y["PT.WFR.Trq_Drive"][-1]
