"""Closed-loop yaw-rate torque vectoring (beyond the report) through the packaged FMU alone, wheel
speeds set by hand as in test_tm.py: the car rolls without slip at vx, and Vehicle.YawRate is set
to give the controller a yaw-rate error.

Expected values are written here from the documented formulas (README; the header of
src/model/torque/yaw_control.rs), independently of the Rust code:
- reference: TV.YawRateRef = vx delta / (L + K_us vx^2), delta = SWA / Steering_ratio,
  |TV.YawRateRef| <= TV.MuMax g / vx (cosim.metrics.yaw_rate_reference_formula), in steady state
  (an FMU with TV.RefTimeConstant lags it by a first order; set to 0 here where not tested);
- yaw moment TV.YawMomentRequest (+ left) = TV.YawRate_ff J_z dr_ref/dt + PI(r_ref - r), none below
  TV.SpeedDeadBand and in reverse, the integral held at what the wheels can give;
- it becomes a right-minus-left wheel torque difference M 2 R / track, shared by the two-motor
  axles, on top of the distributed torque (the total stays the demand), also at zero demand;
- off (TV_closed_loop false): eq. 2, with TV.Normalization 1 (effective SWA over its range) and the
  default gain the same L2R as TV.Normalization 0 (road-wheel angle) with TV_gain_params 5.5.
The TV parameters' defaults are the FMU's own start values (model description), so that the tests
hold for the FMU under test whatever params/default.toml says meanwhile.
"""

import math

import numpy as np
import pytest

from cosim.metrics import G, yaw_rate_reference_formula
from fmu_helpers import DEFAULTS, WHEELS, run_steps

P = DEFAULTS
VP = P["VehicleParams"]
R = VP["WheelRadius"]
TRACK = VP["TrackWidth"]
L = VP["Wheelbase"]
JZ = VP["J_z"]
RATIO = P["Steering_ratio"]
KMH = 3.6
TV = {}  # TV.<name> -> the FMU's start value, filled by the autouse fixture below
TV_NAMES = ("UndersteerGradient", "MuMax", "YawRate_p", "YawRate_i", "YawRate_ff", "RefTimeConstant", "Normalization",
            "SWA_DeadBand", "SWA_Saturation", "SpeedDeadBand", "MaxYawMoment")  # fmt: skip


@pytest.fixture(autouse=True, scope="module")
def tv_defaults(variables):
    missing = [n for n in ("TV_closed_loop", "TV.YawRateRef", "TV.YawMomentRequest") if n not in variables]
    if missing:
        pytest.fail(f"the FMU has no closed-loop torque vectoring: {missing} missing", pytrace=False)
    TV.clear()
    for n in TV_NAMES:
        v = variables.get(f"TV.{n}")
        if v is not None:
            TV[n] = float(v.start)
    TV["TV_gain_params"] = float(variables["TV_gain_params"].start)
    TV["has_lag"] = "TV.RefTimeConstant" in variables


def no_lag():
    """Start values that remove the reference's lag, where the FMU has one."""
    return {"TV.RefTimeConstant": 0.0} if TV["has_lag"] else {}
OUT = (
    ["TV.YawRateRef", "TV.YawMomentRequest", "MCU.TorqueDemand", "TM.L2R.Front", "TM.L2R.Rear"]
    + [f"TM.WheelRequest.{w}" for w in WHEELS]
    + [f"PT.W{w}.Trq_Drive" for w in WHEELS]
)
C = {n: i for i, n in enumerate(OUT)}


def rolling(vx):
    return {"Vehicle.vx": vx, **{f"PT.W{w}.rotv": vx / R for w in WHEELS}}


def start(swa_deg, v_kmh, pedal=0.5, yaw_rate=0.0, closed=True, **extra):
    vals = {
        "TV_active": True,
        "TV_closed_loop": closed,
        "Driver.GasPedal": pedal,
        "Driver.SteeringWheelAngle": math.radians(swa_deg),
        "Vehicle.YawRate": yaw_rate,
        **rolling(v_kmh / KMH),
    }
    vals.update(no_lag())
    vals.update(extra)
    return vals


def run(slave, layout, values, n, inputs=None, outputs=OUT):
    slave.init(layout, values, external=None)
    _, y = run_steps(slave, n, outputs=outputs, inputs=inputs)
    return y


def ref_formula(swa_deg, v_kmh, k_us=None, mu_max=None):
    return float(
        yaw_rate_reference_formula(
            v_kmh / KMH,
            math.radians(swa_deg),
            RATIO,
            L,
            TV["UndersteerGradient"] if k_us is None else k_us,
            TV["MuMax"] if mu_max is None else mu_max,
        )
    )


def test_reference_lags_by_its_time_constant(slave):
    """Closed loop at 80 km/h, straight for 50 ms, then a steering step: the reported reference
    rises as a first order with TV.RefTimeConstant (63 % after one time constant, within 2 ms)."""
    if not TV["has_lag"] or TV["RefTimeConstant"] <= 0.0:
        pytest.skip("the FMU's reference has no lag")
    tau = TV["RefTimeConstant"]
    n0, n = 50, 50 + round(6 * tau / 1e-3)
    vals = start(0.0, 80.0, **{"TV.RefTimeConstant": tau})
    def steer(k):
        return {"Driver.SteeringWheelAngle": math.radians(20.0)} if k == n0 else None

    y = run(slave, "awd_2x2.toml", vals, n, inputs=steer)
    ref = y[n0:, C["TV.YawRateRef"]]  # ref[j]: after j ticks with the new angle
    assert ref[0] == 0.0
    final = ref_formula(20.0, 80.0)
    assert ref[-1] == pytest.approx(final * (1 - math.exp(-6)), rel=0.02)
    j63 = int(np.argmax(ref >= (1 - math.exp(-1)) * final))
    assert abs(j63 * 1e-3 - tau) <= 2e-3, (j63, tau)


def wheel_diff(y, k=-1, name="TM.WheelRequest"):
    """Right minus left per axle (front, rear) at row k."""
    return tuple(y[k, C[f"{name}.{a}R"]] - y[k, C[f"{name}.{a}L"]] for a in "FR")


# ------------------------------------------------------------------------------------ reference


@pytest.mark.parametrize("v", [20.0, 40.0, 80.0, 120.0])
@pytest.mark.parametrize("swa", [-200.0, -45.0, -10.0, 0.0, 5.0, 20.0, 60.0, 200.0])
def test_reference_yaw_rate_is_the_formula_within_the_mu_limit(slave, swa, v):
    y = run(slave, "awd_2x2.toml", start(swa, v), 3)
    ref = y[-1, C["TV.YawRateRef"]]
    assert ref == pytest.approx(ref_formula(swa, v), rel=1e-9, abs=1e-12)
    assert abs(ref) <= TV["MuMax"] * G / (v / KMH) * (1 + 1e-12)  # the mu limit
    if swa != 0.0:
        assert math.copysign(1.0, ref) == math.copysign(1.0, swa)
    limit = TV["MuMax"] * G / (v / KMH)
    if abs(ref_formula(swa, v, mu_max=1e9)) > limit:  # beyond the limit: on it
        assert swa in (-200.0, 200.0) or v >= 80.0
        assert abs(ref) == pytest.approx(limit, rel=1e-12)


@pytest.mark.parametrize("k_us,mu_max", [(0.0, 1.0), (0.004, 0.3)])
def test_reference_follows_its_parameters_and_is_computed_with_the_loop_off(slave, make_slave, k_us, mu_max):
    for swa, v in ((20.0, 60.0), (45.0, 100.0), (-90.0, 50.0)):
        for closed in (True, False):
            s = make_slave()
            vals = start(swa, v, closed=closed, **{"TV.UndersteerGradient": k_us, "TV.MuMax": mu_max})
            y = run(s, "awd_2x2.toml", vals, 3)
            assert y[-1, C["TV.YawRateRef"]] == pytest.approx(ref_formula(swa, v, k_us, mu_max), rel=1e-9)


# ------------------------------------------------------------------------------------ yaw moment


@pytest.mark.parametrize("layout", ["awd_2x2.toml", "trimotor_1f2r.toml"])
@pytest.mark.parametrize("pedal", [0.5, 0.15])  # 0.15 = PedalDeadBandLimit: zero demand
@pytest.mark.parametrize("err", [0.05, -0.05])
def test_torque_difference_has_the_sign_of_the_error_and_equals_the_moment(slave, make_slave, layout, pedal, err):
    """P only (no integral, no feed-forward): a constant moment p x error; after 20 smoothing time
    constants the right-minus-left wheel requests add up to M 2 R / track, the total stays the
    demand; at zero demand one side drives and the other regenerates. The axles: a moment into
    the turn (err > 0, understeer) on both two-motor axles; against the yaw rate (err < 0,
    oversteer) on the front alone (TV.OversteerFrontOnly; shared with it off); trimotor: the rear
    pair either way."""
    swa, v = 20.0, 80.0
    ref = ref_formula(swa, v)
    p = TV["YawRate_p"]
    vals = start(swa, v, pedal, yaw_rate=ref - err, **{"TV.YawRate_i": 0.0, "TV.YawRate_ff": 0.0})
    y = run(slave, layout, vals, 2000)
    m = y[-1, C["TV.YawMomentRequest"]]
    assert m == pytest.approx(p * err, rel=1e-6)
    front, rear = wheel_diff(y)
    assert front + rear == pytest.approx(m * 2 * R / TRACK, rel=1e-4)
    if layout == "trimotor_1f2r.toml":
        assert front == 0.0
        assert math.copysign(1.0, rear) == math.copysign(1.0, err)
    elif err > 0:
        assert front > 0.0 and rear == pytest.approx(front, rel=1e-9)
    else:
        assert front < 0.0 and rear == 0.0
        # switched off: shared by both axles
        shared = make_slave()
        y2 = run(shared, layout, {**vals, "TV.OversteerFrontOnly": False}, 2000)
        f2, r2 = wheel_diff(y2)
        assert f2 < 0.0 and r2 == pytest.approx(f2, rel=1e-9) and f2 + r2 == pytest.approx(front, rel=1e-4)
    req = [y[-1, C[f"TM.WheelRequest.{w}"]] for w in WHEELS]
    demand = y[-1, C["MCU.TorqueDemand"]]
    assert sum(req) == pytest.approx(demand, abs=1e-6 * max(1.0, abs(demand)))
    # eq. 2 is off in the closed loop
    assert y[-1, C["TM.L2R.Front"]] == 0.5 and y[-1, C["TM.L2R.Rear"]] == 0.5
    if pedal == 0.15:
        assert demand == 0.0
        # the side the moment pushes forward drives, the other regenerates
        sign = math.copysign(1.0, err)
        pairs = {"awd_2x2.toml": "FR" if err < 0 else "FR RR", "trimotor_1f2r.toml": "RR"}[layout]
        for right in pairs.split():
            left = right[0] + "L"
            assert sign * y[-1, C[f"TM.WheelRequest.{right}"]] > 10.0
            assert sign * y[-1, C[f"TM.WheelRequest.{left}"]] < -10.0


def test_feed_forward_is_jz_times_the_reference_rate(slave):
    """p = i = 0, feed-forward share 1, the steering-wheel angle ramped at 20 deg/s at 80 km/h:
    M = J_z d(r_ref)/dt = J_z vx (rate / Steering_ratio) / (L + K_us vx^2)."""
    vx = 80.0 / KMH
    rate = math.radians(20.0)
    vals = start(0.0, 80.0, **{"TV.YawRate_p": 0.0, "TV.YawRate_i": 0.0, "TV.YawRate_ff": 1.0})
    y = run(slave, "awd_2x2.toml", vals, 500, inputs=lambda k: {"Driver.SteeringWheelAngle": rate * k * 1e-3})
    expected = JZ * vx * rate / RATIO / (L + TV["UndersteerGradient"] * vx * vx)
    np.testing.assert_allclose(y[10:, C["TV.YawMomentRequest"]], expected, rtol=1e-6)


def test_integral_is_held_at_what_the_wheels_can_give(slave):
    """I only, a large error (0.5 rad/s) for 3 s at 80 km/h: without anti-windup the moment would
    reach 0.5 x 3 x TV.YawRate_i; it stays within the moment the four motors can give (each
    min(T_max ratio, P_max / omega_motor x ratio) at the wheel, right driving and left braking)
    and TV.MaxYawMoment where the FMU has it, and it comes off at once when the error reverses."""
    vx = 80.0 / KMH
    ref = ref_formula(20.0, 80.0)
    vals = start(20.0, 80.0, yaw_rate=ref - 0.5, **{"TV.YawRate_p": 0.0, "TV.YawRate_ff": 0.0})
    y = run(slave, "awd_2x2.toml", vals, 3000)
    mot = P["PTparams"]["RearAxle"]["Motor"]
    n = P["PTparams"]["RearAxle"]["Trans_ratio"]
    w_motor = vx / R * n
    per_wheel = min(mot["T_max_EM"] * n, mot["P_max_EM"] / w_motor * n)
    m_max = min(4 * per_wheel * TRACK / (2 * R), TV.get("MaxYawMoment", math.inf))
    m = y[:, C["TV.YawMomentRequest"]]
    assert 0.5 * m_max < m[-1] <= m_max * (1 + 1e-9), (m[-1], m_max)
    assert abs(m[-1] - m[-500]) < 1e-3 * m_max  # held, not growing
    # the error reverses: the moment falls at the integral's rate from the held value
    i_gain = TV["YawRate_i"]
    def reverse(k):
        return {"Vehicle.YawRate": ref + 0.5} if k == 0 else None

    _, y2 = run_steps(slave, 300, outputs=OUT, t0=3.0, inputs=reverse)
    m2 = y2[:, C["TV.YawMomentRequest"]]
    assert m2[100] < m[-1] - 0.8 * 0.1 * 0.5 * i_gain


@pytest.mark.parametrize("v", [0.0, 10.0, 16.0, -10.0, -30.0])
def test_no_moment_below_the_speed_dead_band_nor_in_reverse(slave, v):
    assert TV["SpeedDeadBand"] == 16.0
    y = run(slave, "awd_2x2.toml", start(20.0, v, yaw_rate=-0.3), 500)
    np.testing.assert_array_equal(y[:, C["TV.YawMomentRequest"]], 0.0)
    for a in "FR":
        np.testing.assert_array_equal(y[:, C[f"TM.WheelRequest.{a}L"]], y[:, C[f"TM.WheelRequest.{a}R"]])


def test_moment_fades_in_above_the_speed_dead_band(slave, make_slave):
    """With the same error the moment grows with speed from 0 at the dead band to full (p x error)."""
    ms = []
    for v in (17.0, 20.0, 30.0, 80.0):
        s = make_slave()
        ref = ref_formula(20.0, v)
        y = run(s, "awd_2x2.toml", start(20.0, v, yaw_rate=ref - 0.05, **{"TV.YawRate_i": 0.0}), 300)
        ms.append(y[-1, C["TV.YawMomentRequest"]] / (TV["YawRate_p"] * 0.05))
    assert 0.0 < ms[0] < ms[1] <= ms[2] <= ms[3]
    assert ms[3] == pytest.approx(1.0, rel=1e-6)


# ------------------------------------------------------------------------------------ loop off


def test_closed_loop_off_is_the_open_loop_whatever_the_yaw_rate(make_slave):
    """TV_closed_loop false (set) with a varying yaw-rate error against the FMU's default (not set)
    with none: every output is the same, no yaw moment, and L2R is eq. 2."""
    outs = [*OUT, "PT.Trq_Supp2Bdy1.y", "Battery.Power"]

    def inputs_a(k):
        t = k * 1e-3
        return {"Driver.SteeringWheelAngle": math.radians(60.0 * math.sin(t)), "Vehicle.YawRate": 0.5 * math.cos(3 * t)}

    def inputs_b(k):
        t = k * 1e-3
        return {"Driver.SteeringWheelAngle": math.radians(60.0 * math.sin(t))}

    a, b = make_slave("a"), make_slave("b")
    ya = run(a, "awd_2x2.toml", start(0.0, 90.0, 0.6, closed=False), 3000, inputs_a, outs)
    vals = start(0.0, 90.0, 0.6)
    del vals["TV_closed_loop"]
    yb = run(b, "awd_2x2.toml", vals, 3000, inputs_b, outs)
    np.testing.assert_array_equal(ya, yb)
    np.testing.assert_array_equal(ya[:, outs.index("TV.YawMomentRequest")], 0.0)
    assert ya[:, outs.index("TM.L2R.Front")].min() < 0.45  # it vectored


def eq2_normalized(swa_deg, v_kmh, k):
    """Eq. 2 with TV.Normalization 1: delta'/delta'max = (min(|SWA|, sat) - db)+ / (sat - db)."""
    db, sat = math.degrees(TV["SWA_DeadBand"]), math.degrees(TV["SWA_Saturation"])
    if v_kmh <= TV["SpeedDeadBand"]:
        return 0.5
    eff = max(min(abs(swa_deg), sat) - db, 0.0) / (sat - db)
    x = math.copysign(eff, swa_deg) * (min(v_kmh, P["MaxSpeed"]) - TV["SpeedDeadBand"]) / P["MaxSpeed"]
    return min(1.0, max(0.0, 0.5 - k * x))


def test_default_normalization_is_the_effective_steering_angle(variables):
    assert int(variables["TV.Normalization"].start) == 1
    assert variables["TV_closed_loop"].start in ("false", False)
    k = TV["TV_gain_params"]
    # the same bias as 5.5 with the road-wheel reading: 5.5 (59 deg / 15) / 1.066 rad
    sat_db = TV["SWA_Saturation"] - TV["SWA_DeadBand"]
    assert k == pytest.approx(5.5 * sat_db / RATIO / P["Max_steering_angle"], rel=1e-12)


@pytest.mark.parametrize("v", [10.0, 20.0, 50.0, 100.0, 150.0, 200.0, 230.0])
@pytest.mark.parametrize("swa", [-120.0, -45.0, -12.0, 0.0, 11.0, 15.0, 30.0, 69.0, 70.0, 90.0])
def test_l2r_normalization_1_default_gain_equals_normalization_0_gain_5_5(make_slave, swa, v):
    a, b = make_slave("n1"), make_slave("n0")
    ya = run(a, "awd_2x2.toml", start(swa, v, closed=False), 3)
    yb = run(b, "awd_2x2.toml", start(swa, v, closed=False, **{"TV.Normalization": 0, "TV_gain_params": 5.5}), 3)
    for ax in ("TM.L2R.Front", "TM.L2R.Rear"):
        assert ya[-1, C[ax]] == pytest.approx(yb[-1, C[ax]], abs=1e-9)
        assert ya[-1, C[ax]] == pytest.approx(eq2_normalized(swa, v, TV["TV_gain_params"]), abs=1e-12)
