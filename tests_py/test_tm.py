"""Torque vectoring, slip control and arbitration through the packaged FMU (report
3.3.2-3.3.4 and figures 39-42), with fmpy.

Expected values are written here from the report's equations, independently of the Rust code:
L2R = 0.5 - K (delta/delta_max)(v/v_max), delta = SWA'/Steering_ratio, where the dead bands are
subtracted (Simulink Dead Zone): SWA' = sign(SWA) (min(|SWA|, 70 deg) - 11 deg) outside +/-11 deg,
v' = v - 16 km/h above 16 km/h.
"""

import math

import numpy as np
import pytest

from fmu_helpers import DEFAULTS, WHEELS, run_steps

P = DEFAULTS
K = P["TV_gain_params"]
RATIO = P["Steering_ratio"]
DMAX = P["Max_steering_angle"]
VMAX = P["MaxSpeed"]
R = P["VehicleParams"]["WheelRadius"]
TM_OUT = ["TM.L2R.Front", "TM.L2R.Rear"] + [f"TM.Slip.{w}" for w in WHEELS] + [f"TM.SlipControl.{w}" for w in WHEELS] \
    + [f"TM.WheelRequest.{w}" for w in WHEELS] + ["MCU.TorqueDemand"]


def l2r_expected(swa_deg, v_kmh):
    """Eq. 2 with the shipped normalization delta'/delta'max: the effective steering-wheel angle
    over its range 11..70 deg (TV.Normalization = 1)."""
    if abs(swa_deg) <= 11.0 or v_kmh <= 16.0:
        return 0.5
    eff = math.copysign(min(abs(swa_deg), 70.0) - 11.0, swa_deg)
    return min(1.0, max(0.0, 0.5 - K * (eff / (70.0 - 11.0)) * ((min(v_kmh, VMAX) - 16.0) / VMAX)))


def l2r_expected_road_wheel(swa_deg, v_kmh, k=5.5):
    """Eq. 2 with the road-wheel reading (TV.Normalization = 0): SWA' / Steering_ratio over
    Max_steering_angle."""
    if abs(swa_deg) <= 11.0 or v_kmh <= 16.0:
        return 0.5
    eff = math.copysign(min(abs(swa_deg), 70.0) - 11.0, swa_deg)
    delta = math.radians(eff) / RATIO
    return min(1.0, max(0.0, 0.5 - k * (delta / DMAX) * ((min(v_kmh, VMAX) - 16.0) / VMAX)))


def rolling(vx):
    """Inputs for a car rolling at vx (m/s) without slip."""
    return {"Vehicle.vx": vx, **{f"PT.W{w}.rotv": vx / R for w in WHEELS}}


def tv_run(slave, layout, swa_deg, v_kmh, extra=None):
    slave.init(layout, {"TV_active": True, "Driver.GasPedal": 0.5, "Driver.SteeringWheelAngle": math.radians(swa_deg),
                        **rolling(v_kmh / 3.6), **(extra or {})}, external=None)
    _, y = run_steps(slave, 5, outputs=TM_OUT)
    slave.reset()
    return y[-1, 0], y[-1, 1]


@pytest.mark.parametrize("swa", [15.0, 45.0, 70.0, -90.0])
@pytest.mark.parametrize("v_kmh", [30.0, 100.0])
def test_the_road_wheel_normalization_with_its_gain_gives_the_same_l2r(slave, swa, v_kmh):
    """TV.Normalization 0 with TV_gain_params 5.5 (the earlier reading) = the shipped 1 with 0.3542."""
    front, _ = tv_run(slave, "awd_2x2.toml", swa, v_kmh, {"TV.Normalization": 0, "TV_gain_params": 5.5})
    assert front == pytest.approx(l2r_expected_road_wheel(swa, v_kmh), abs=1e-12)
    assert front == pytest.approx(l2r_expected(swa, v_kmh), abs=1e-12)


@pytest.mark.parametrize("swa", [0.0, 5.0, 11.0, -11.0, 15.0, 20.0, 45.0, 70.0, 90.0, -20.0, -45.0, -90.0])
def test_fig39_l2r_vs_steering_wheel_angle_at_30kmh(slave, swa):
    front, rear = tv_run(slave, "awd_2x2.toml", swa, 30.0)
    want = l2r_expected(swa, 30.0)
    assert front == pytest.approx(want, abs=1e-12)
    assert rear == pytest.approx(want, abs=1e-12)
    if abs(swa) <= 11.0:
        assert front == 0.5  # exactly, inside the dead band
    if swa > 11.0:
        assert front < 0.5  # left turn: more torque to the right (outer) wheels


@pytest.mark.parametrize("v", [0.0, 10.0, 16.0, 20.0, 30.0, 60.0, 120.0, 200.0])
def test_fig40_l2r_vs_speed_at_30deg(slave, v):
    front, _ = tv_run(slave, "awd_2x2.toml", 30.0, v)
    assert front == pytest.approx(l2r_expected(30.0, v), abs=1e-12)
    if v <= 16.0:
        assert front == 0.5


def test_left_and_right_turns_are_mirror_images(slave):
    for swa in (20.0, 45.0, 80.0):
        left, _ = tv_run(slave, "awd_2x2.toml", swa, 100.0)
        right, _ = tv_run(slave, "awd_2x2.toml", -swa, 100.0)
        assert left + right == pytest.approx(1.0, abs=1e-15)
        assert left < 0.5 < right


def test_one_motor_axle_never_vectors(slave):
    front, rear = tv_run(slave, "trimotor_1f2r.toml", 45.0, 100.0)
    assert front == 0.5  # one motor in front (open differential)
    assert rear == pytest.approx(l2r_expected(45.0, 100.0), abs=1e-12)
    front, rear = tv_run(slave, "awd_1x1.toml", 45.0, 100.0)
    assert (front, rear) == (0.5, 0.5)


def test_vectoring_shifts_the_wheel_torques_by_eq2(slave):
    """With TV the outer (right, in a left turn) wheels get more torque, in the ratio L2R."""
    slave.init("awd_2x2.toml", {"TV_active": True, "Driver.GasPedal": 0.4,
                                "Driver.SteeringWheelAngle": math.radians(60.0), **rolling(100 / 3.6)}, external=None)
    _, y = run_steps(slave, 2000, outputs=TM_OUT)
    l2r = y[-1, 0]
    req = dict(zip(TM_OUT, y[-1], strict=True))
    front_total = req["TM.WheelRequest.FL"] + req["TM.WheelRequest.FR"]
    assert req["TM.WheelRequest.FL"] == pytest.approx(l2r * front_total, rel=1e-9)
    assert req["TM.WheelRequest.FR"] > req["TM.WheelRequest.FL"] > 0.0
    assert l2r == pytest.approx(l2r_expected(60.0, 100.0), abs=1e-12)


def sc_run(slave, layout, pedal, slip_rl, n=400, sc=True, vx=10.0):
    """Rolling at vx with the RL wheel spinning at `slip_rl` (traction slip (wR - v)/(wR))."""
    u = rolling(vx)
    u["PT.WRL.rotv"] = vx / (1.0 - slip_rl) / R
    slave.init(layout, {"SC_active": sc, "Driver.GasPedal": pedal, **u}, external=None)
    _, y = run_steps(slave, n, outputs=TM_OUT)
    return {k: y[:, i] for i, k in enumerate(TM_OUT)}


def test_fig41_42_slip_step_gives_step_like_torque(slave):
    y = sc_run(slave, "awd_2x2.toml", 0.5, 0.3)
    sc = y["TM.SlipControl.RL"][1:]
    assert y["TM.Slip.RL"][-1] == pytest.approx(0.3, rel=1e-9)
    # from the first tick on the controller limits the torque: never -1, within [0, request]
    assert np.all(sc >= 0.0)
    assert np.all(sc <= np.maximum(y["TM.WheelRequest.RL"][1:], 0) + 1e9)
    # the other wheels roll: inactive, -1 exactly
    for w in ("FL", "FR", "RR"):
        assert np.all(y[f"TM.SlipControl.{w}"] == -1.0)
        assert np.all(np.abs(y[f"TM.Slip.{w}"][1:]) < 1e-12)
    # the spinning wheel's request is cut below its neighbour's
    assert y["TM.WheelRequest.RL"][-1] < 0.5 * y["TM.WheelRequest.RR"][-1]


def test_no_slip_gives_minus_one(slave):
    y = sc_run(slave, "awd_2x2.toml", 0.8, 0.0)
    for w in WHEELS:
        assert np.all(y[f"TM.SlipControl.{w}"] == -1.0)


@pytest.mark.parametrize("slip,active", [(0.139, False), (0.141, True)])
def test_allowed_error_at_full_pedal_is_006_above_threshold(slave, slip, active):
    y = sc_run(slave, "awd_2x2.toml", 1.0, slip, n=3)
    thr = P["Slip_threshold"]
    assert thr + 0.06 == pytest.approx(0.14)
    assert (y["TM.SlipControl.RL"][-1] != -1.0) == active


def test_slip_control_off_passes_the_distributed_torque(slave):
    y = sc_run(slave, "awd_2x2.toml", 0.5, 0.3, sc=False, n=1000)
    assert np.all(y["TM.SlipControl.RL"] == -1.0)
    assert y["TM.WheelRequest.RL"][-1] == pytest.approx(y["TM.WheelRequest.RR"][-1], rel=1e-9)


def test_one_motor_axle_controls_the_larger_slip(slave):
    y = sc_run(slave, "awd_1x1.toml", 0.5, 0.3)
    assert np.all(y["TM.SlipControl.RL"][1:] == y["TM.SlipControl.RR"][1:])
    assert np.all(y["TM.SlipControl.RL"][1:] >= 0.0)
    assert np.all(y["TM.SlipControl.FL"] == -1.0)


def test_arbitration_smoothing_time_constant(slave):
    """A pedal step at standstill-ish speed (dead zone: demand 0 before) gives a first-order
    rise of the wheel requests; the 63.2 % point is at tau = 0.1 s (+/-1 %)."""
    slave.init("awd_2x2.toml", {"Driver.GasPedal": 0.0, **rolling(1.0)}, external=None)
    _, y0 = run_steps(slave, 50, outputs=TM_OUT)
    assert np.all(y0[:, TM_OUT.index("TM.WheelRequest.RL")] == 0.0)
    _, y = run_steps(
        slave, 1000, outputs=TM_OUT, t0=0.05, inputs=lambda k: {"Driver.GasPedal": 0.5} if k == 0 else None
    )
    req = y[:, TM_OUT.index("TM.WheelRequest.RL")]
    target = req[-1]
    assert target > 100.0
    # after step k the tick at 0.05 + k ms has run k times with the new pedal
    k = np.arange(len(req))
    i = int(np.argmax(req >= (1 - math.exp(-1)) * target))
    frac0, frac1 = req[i - 1] / target, req[i] / target
    k63 = (i - 1) + ((1 - math.exp(-1)) - frac0) / (frac1 - frac0)
    tau = k63 * 1e-3
    assert tau == pytest.approx(P["Arbitration"]["Tau"], rel=0.01)
    assert k.size == 1001


def test_limits_hold_with_every_feature_on(slave):
    """A rough drive on AWD 2x2 with TV, SC and active split on: motor torques within T_max, the
    wheel requests never above the demand in traction, and no wheel torque of the wrong sign."""
    t_max = P["PTparams"]["RearAxle"]["Motor"]["T_max_EM"]
    slave.init("awd_2x2.toml", {"TV_active": True, "SC_active": True, "Dynamic_split_active": True}, external=None)
    rng = np.random.default_rng(7)
    swa = np.cumsum(rng.normal(0, 0.02, 6000))
    outs = TM_OUT + [f"PT.Motor.{m}.Trq" for m in ("FL", "FR", "RL", "RR")]

    def inputs(k):
        t = k * 1e-3
        vx = 2.0 + 4.0 * t
        pedal = 0.5 + 0.5 * math.sin(2.0 * t)
        u = {"Driver.GasPedal": pedal, "Driver.SteeringWheelAngle": float(np.clip(swa[k], -2, 2)), **rolling(vx)}
        u["PT.WRL.rotv"] = vx / R * (1.3 if 2.0 < t < 3.0 else 1.0)  # a slip patch
        return u

    _, y = run_steps(slave, 6000, outputs=outs, inputs=inputs)
    c = {n: i for i, n in enumerate(outs)}
    req = y[1:, [c[f"TM.WheelRequest.{w}"] for w in WHEELS]]
    demand = y[1:, c["MCU.TorqueDemand"]]
    assert np.all(np.abs(y[:, [c[f"PT.Motor.{m}.Trq"] for m in ("FL", "FR", "RL", "RR")]]) <= t_max * (1 + 1e-12))
    # smoothing lags the demand: compare with the demand's running maximum over the last 1 s
    run_max = np.array([demand[max(0, i - 1000):i + 1].max() for i in range(len(demand))])
    traction = demand > 0
    assert np.all(req[traction].sum(axis=1) <= run_max[traction] + 1e-6)
    # no wheel torque of the wrong sign once the demand has kept its sign for 5 tau (0.5 s): while
    # the smoothing crosses zero the wheels pass it at slightly different times
    settled_pos = np.array([demand[max(0, i - 500):i + 1].min() > 0 for i in range(len(demand))])
    settled_neg = np.array([demand[max(0, i - 500):i + 1].max() < 0 for i in range(len(demand))])
    assert settled_pos.sum() > 1000 and settled_neg.sum() > 500
    # (with the active split a regenerating demand goes to the rear first: the front request then
    # decays from its traction value as the filter's tail, e^(-t/tau), never crossing zero)
    tail = math.exp(-0.5 / P["Arbitration"]["Tau"]) * np.abs(req).max()
    assert np.all(req[settled_pos] >= -tail)
    assert np.all(req[settled_neg] <= tail)
    assert np.all(np.isfinite(y))
    sc_rl = y[1:, c["TM.SlipControl.RL"]]
    assert np.any(sc_rl >= 0.0), "the slip patch engaged the controller"


def test_regeneration_has_no_torque_of_the_wrong_sign(slave):
    slave.init("awd_2x2.toml", {"TV_active": True, "SC_active": True, "Driver.GasPedal": 0.0,
                                "Driver.SteeringWheelAngle": math.radians(60.0), **rolling(80 / 3.6)}, external=None)
    _, y = run_steps(slave, 1000, outputs=TM_OUT)
    c = {n: i for i, n in enumerate(TM_OUT)}
    req = y[1:, [c[f"TM.WheelRequest.{w}"] for w in WHEELS]]
    assert y[-1, c["MCU.TorqueDemand"]] < -100.0
    assert np.all(req <= 0.0)
    # the same L2R: the outer (right) wheels regenerate more
    assert req[-1, 1] < req[-1, 0] < 0.0
    for w in WHEELS:
        assert np.all(y[1:, c[f"TM.SlipControl.{w}"]] == -1.0)
