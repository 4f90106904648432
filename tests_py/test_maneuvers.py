"""Vehicle maneuvers of report section 5 (5.1.1 and 5.2): the FMU in closed loop with the
third-party CommonRoad multi-body chassis (cosim/chassis.py), one data file per case in
cosim/maneuvers/.

First the chassis wrapper alone (no FMU): the transcribed right-hand side equals CommonRoad's,
a constant drive torque accelerates the car as Newton says, split-mu, gradient and drag act as
stated, ISO signs, adaptive substeps, spin-out reporting.

Then every case, in the [short] variant of its file where it has one (`make demo` runs the full
ones), all runs on 2 processes at once (module fixture); each assertion names its figure.
"""

import itertools
import math
import random

import numpy as np
import pytest

from cosim import Chassis, FmuHandle, Road, SpinOut, load_maneuver, maneuver_files, run_cases
from cosim.chassis import _P, _WheelStopped, compiled_function, mb_rhs
from cosim.cycle import CYCLE_CASES
from cosim.loop import on_grid
from cosim.metrics import (
    EXPECTED_SPIN_OUT,
    allowed_slip,
    band_excess,
    low_mu_wheels,
    max_sideslip,
    on_patch_after,
    settles,
    settling,
    sine_with_dwell,
    step_response,
    within_mu_limit,
    yaw_rate_reference,
    yaw_rate_rms_error,
)
from fmu_helpers import FMU_PATH, WHEELS

KMH = 3.6

# ------------------------------------------------------------------------------- chassis alone


@pytest.fixture(scope="module")
def p2():
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2

    return parameters_vehicle2()


def test_rhs_equals_commonroad_vehicle_dynamics_mb(p2):
    """With unit friction, no torque and no extra force the transcription is the original."""
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

    P = _P(p2)
    rng = random.Random(5)
    for _ in range(100):
        x = init_mb([0, 0, rng.uniform(-0.3, 0.3), rng.uniform(0.5, 40), 0, rng.uniform(-0.5, 0.5), 0.05], p2)
        x = [xi + rng.uniform(-1, 1) * 0.01 * (1 + abs(xi)) for xi in x]
        for i in range(23, 27):
            x[i] *= rng.uniform(0.8, 1.5)
        f0 = vehicle_dynamics_mb(list(x), [0.0, 0.0], p2)
        f1 = mb_rhs(x, 0.0, P)
        np.testing.assert_allclose(f1, f0, rtol=1e-9, atol=1e-9)


def test_compiled_rhs_equals_commonroad_and_the_python_rhs(p2):
    """The numba-compiled mb_rhs (the same source, compiled_function("rhs")): equal to the original
    as the Python transcription is, and bit for bit equal to the Python transcription, also with
    per-wheel friction, drive torques, an extra force and in the kinematic branch; where the
    original divides by a wheel's zero ground speed both raise _WheelStopped for that wheel."""
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

    rhs = compiled_function("rhs")
    assert rhs is not None, "numba is not installed (tests_py/requirements.txt pins it)"
    P = _P(p2)
    p = tuple(P)
    one, zero = (1.0, 1.0, 1.0, 1.0), (0.0, 0.0, 0.0, 0.0)
    rng = random.Random(7)
    for k in range(200):
        vx = rng.uniform(0.5, 40) if k % 10 else rng.uniform(0.0, 0.09)  # every tenth kinematic
        x = init_mb([0, 0, rng.uniform(-0.3, 0.3), vx, 0, rng.uniform(-0.5, 0.5), 0.05], p2)
        x = [xi + rng.uniform(-1, 1) * 0.01 * (1 + abs(xi)) for xi in x]
        x[3] = vx
        for i in range(23, 27):
            x[i] *= rng.uniform(0.8, 1.5)
        f1 = rhs(tuple(x), 0.0, p, one, zero, 0.0)
        if abs(vx) >= 0.1:
            np.testing.assert_allclose(f1, vehicle_dynamics_mb(list(x), [0.0, 0.0], p2), rtol=1e-9, atol=1e-9)
        assert f1 == mb_rhs(x, 0.0, P)
        mu = tuple(rng.choice((0.1, 0.3, 1.0)) for _ in range(4))
        T = tuple(rng.uniform(-500, 800) for _ in range(4))
        F = rng.uniform(-3000, 500)
        assert rhs(tuple(x), 0.0, p, mu, T, F) == mb_rhs(x, 0.0, P, mu, T, F)
    x = [float(v) for v in init_mb([0, 0, 0.0, 5.0, 0, 0.0, 0.0], p2)]
    x[3], x[5] = 0.9, 2.0  # the right wheels' ground speed vx - T / 2 * yaw rate < 0: clamped to 0
    for f in (lambda: mb_rhs(x, 0.0, P), lambda: rhs(tuple(x), 0.0, p, one, zero, 0.0)):
        with pytest.raises(_WheelStopped) as e:
            f()
        assert e.value.wheel == 1  # FR, the first of them


def test_compiled_chassis_steps_as_the_python_one_bit_for_bit():
    """Chassis(compiled=True) and Chassis(compiled=False) over a run through the branches that
    matter: a low-speed start (several substeps per step), a split-mu patch, a gradient, steering,
    brakes and a wheel spinning up on the patch; then a spin-out, reported alike."""
    road = Road(patches=[{"s_start": 2.0, "s_end": 40.0, "track": "left", "mu": 0.1}], grades=[(10.0, 0.08)])
    runs = []
    for comp in (True, False):
        c = Chassis(v0=0.5, road=road, compiled=comp)
        states, substeps = [], set()
        for k in range(3000):
            T = (300.0, 200.0, 150.0, 150.0) if k < 2000 else c.brake_torques(4.0)
            states.append(c.step(1e-3, T, math.radians(60.0) * math.sin(k / 400.0)))
            substeps.add(c.last_substeps)
        runs.append((states, c.x, c.s, substeps))
    (sa, xa, s_a, na), (sb, xb, s_b, nb) = runs
    assert max(st.slip[0] for st in sa) > 0.3 and max(na) >= 5 and 1 in na
    assert sa == sb and xa == xb and s_a == s_b and na == nb
    spins = []
    for comp in (True, False):
        c = Chassis(v0=0.5, road=Road(grades=[(0.0, 0.4)]), compiled=comp)
        with pytest.raises(SpinOut) as e:
            for _ in range(5000):
                c.step(1e-3, (0.0,) * 4)
        spins.append((e.value.t, e.value.reason, c.x))
    assert spins[0] == spins[1]


def _m_eff(c):
    P = c._P
    return P.m + 4 * P.I_y_w / P.R_w**2


def test_constant_drive_torque_accelerates_plausibly():
    """4 x 150 N m from 0.5 m/s for 3 s: a = (sum T / R - drag - rolling) / (m + 4 J / R^2)."""
    c = Chassis(v0=0.5)
    for _ in range(3000):
        st = c.step(1e-3, (150.0, 150.0, 150.0, 150.0))
    expected = (600.0 / 0.344 + c.external_force(st.vx, 0.0)) / _m_eff(c)
    assert st.ax == pytest.approx(expected, rel=0.03)
    assert 4.5 < st.vx < 4.9  # about 1.4 m/s^2 for 3 s
    assert all(0 < s < 0.02 for s in st.slip)  # small traction slip, positive
    # straight: only the tyre model's small lateral offsets (Pacejka S_hy, S_vy) act sideways
    assert st.status == "ok" and abs(st.yaw_rate) < 1e-3 and abs(st.vy) < 1e-2


def test_drag_and_rolling_resistance_decelerate_a_coasting_car():
    c = Chassis(v0=30.0)
    for _ in range(500):
        st = c.step(1e-3, (0.0, 0.0, 0.0, 0.0))
    F = 0.5 * 1.2 * 0.66 * st.vx**2 + 0.010 * c._P.m * 9.81
    assert st.ax == pytest.approx(-F / _m_eff(c), rel=0.05)


def test_gradient_pulls_the_car_back():
    """15 % uphill, no torque, from 5 m/s: a = -(g sin(atan 0.15) + rolling + drag) / m_eff."""
    c = Chassis(v0=5.0, road=Road(grades=[(0.0, 0.15)]))
    for _ in range(500):
        st = c.step(1e-3, (0.0, 0.0, 0.0, 0.0))
    assert st.grade == 0.15
    assert st.ax == pytest.approx(c.external_force(st.vx, 0.15) / _m_eff(c), rel=0.03)
    assert st.ax < -1.4


def test_split_mu_scales_the_tyre_forces_of_the_wheels_on_the_patch():
    road = Road(patches=[{"s_start": 2.0, "s_end": 1000.0, "track": "left", "mu": 0.1}])
    c = Chassis(v0=5.0, road=road)
    assert c.state.mu == (1.0, 1.0, 1.0, 1.0)
    # the front axle (a = 1.16 m ahead of the CoG) reaches s = 2 m first, then the rear
    for _ in range(300):
        st = c.step(1e-3, (0.0, 0.0, 0.0, 0.0))
    assert st.mu == (0.1, 1.0, 1.0, 1.0)
    for _ in range(600):
        st = c.step(1e-3, (0.0, 0.0, 0.0, 0.0))
    assert st.mu == (0.1, 1.0, 0.1, 1.0)
    # the same state, friction 0.1 on FL: its longitudinal tyre force is one tenth
    x = list(c.x)
    x[23] *= 1.05  # some traction slip on every wheel
    x[24] *= 1.05
    P = c._P
    f1 = mb_rhs(x, 0.0, P, (1.0, 1.0, 1.0, 1.0))
    f01 = mb_rhs(x, 0.0, P, (0.1, 1.0, 1.0, 1.0))
    assert f01[23] == pytest.approx(0.1 * f1[23], rel=1e-12)  # -R Fx / I, T = 0
    assert f01[24] == pytest.approx(f1[24], rel=1e-12)
    # on the patch a torque the dry wheel carries spins the icy one
    for _ in range(500):
        st = c.step(1e-3, (300.0, 300.0, 0.0, 0.0))
    assert st.slip[0] > 0.5 and st.slip[1] < 0.05


def test_iso_signs_left_steer_turns_left():
    c = Chassis(v0=10.0)
    for _ in range(2000):
        st = c.step(1e-3, (40.0,) * 4, math.radians(45.0))
    assert st.steer == pytest.approx(math.radians(45.0) / 15.0)
    assert st.yaw_rate > 0.1 and st.y > 0.5 and st.yaw > 0
    # outer (right) wheels turn faster in a left turn
    assert st.wheel_speed[1] > st.wheel_speed[0] and st.wheel_speed[3] > st.wheel_speed[2]


def test_adaptive_substeps_match_ten_fixed_substeps():
    """The stiff wheel-spin mode: adaptive substeps (1 at speed) against 10 per 1 ms."""
    road = Road(patches=[{"s_start": 0.0, "s_end": 1000.0, "track": "left", "mu": 0.1}])
    runs = []
    for sub in ("auto", 10):
        c = Chassis(v0=0.5, road=road, substeps=sub)
        for k in range(2000):
            st = c.step(1e-3, (250.0, 250.0, 150.0, 150.0) if k < 1500 else (0.0,) * 4)
        runs.append(st)
    a, b = runs
    assert a.vx == pytest.approx(b.vx, rel=1e-3)
    np.testing.assert_allclose(a.wheel_speed, b.wheel_speed, rtol=5e-3)


def test_spin_out_is_reported_not_a_crash():
    """Rolling backwards down a 40 % slope: the model's wheel ground speeds reach 0."""
    c = Chassis(v0=0.5, road=Road(grades=[(0.0, 0.4)]))
    with pytest.raises(SpinOut) as e:
        for _ in range(5000):
            c.step(1e-3, (0.0,) * 4)
    assert "rolled backwards" in e.value.reason or "spin-out" in e.value.reason
    assert c.status != "ok"
    with pytest.raises(SpinOut):
        c.step(1e-3, (0.0,) * 4)


def test_every_maneuver_file_loads():
    files = maneuver_files()
    assert len(files) >= 10
    for f in files:
        for short in (False, True):
            runs = load_maneuver(f, short=short)
            assert runs
            for m in runs.values():
                assert m.duration > 0 and m.layout.endswith(".toml")


def test_profiles_on_the_grid_equal_the_profiles_called_per_step():
    """cosim.loop.on_grid (the driver's inputs sampled before the loop) gives, bit for bit, what
    calling each profile at t_k = k dt gives, for every profile of every run of every file."""
    for f in maneuver_files():
        for short in (False, True):
            for m in load_maneuver(f, short=short).values():
                if m.speed_trace is not None:
                    continue  # a drive cycle: its driver sets the pedals during the run
                t = np.arange(m.n_steps + 1) * m.dt
                for prof in (m.pedal, m.steering, m.brake):
                    want = [prof(k * m.dt) for k in range(m.n_steps + 1)]
                    assert on_grid(prof, t).tolist() == want, (f.stem, m.run)


def test_throughput_benchmark_runs():
    """`python -m cosim.throughput` measures the runs one by one (no timing asserted)."""
    from cosim.throughput import run_group

    f = [p for p in maneuver_files() if p.stem == "5211_split_awd1x1"]
    rows = run_group(f, FmuHandle(FMU_PATH), short=True, log=lambda _: None)
    assert [r[1] for r in rows] == ["passive", "active"]
    assert all(r[2] == pytest.approx(4.0) and r[3] > 0 and r[4] > 0 and r[5] == "ok" for r in rows)


# ------------------------------------------------------------------------------- the maneuvers


# cases that set the vehicle-aware parameters (TM.RefSpeedMode, SC_regen_active, ...): run in a
# fixture of their own, so an FMU without those variables fails only their tests
VEHICLE_AWARE_CASES = ("x1_tight_turn_launch_awd2x2", "x2_regen_ice_awd1x1")
# cases of the closed-loop yaw-rate torque vectoring (TV_closed_loop, TV.*): likewise
YAW_CASES = (
    "x3_ramp_steer_awd2x2",
    "x3_ramp_steer_trimotor",
    "x4_step_steer_awd2x2",
    "x4_step_steer_trimotor",
    "x5_sine_dwell_awd2x2",
    "x6_low_mu_turn_awd2x2",
    "x7_ramp_to_limit_awd2x2",
)


@pytest.fixture(scope="module")
def results():
    if not FMU_PATH.is_file():
        pytest.fail(f"{FMU_PATH} does not exist: run `make fmu` first", pytrace=False)
    own = VEHICLE_AWARE_CASES + YAW_CASES + CYCLE_CASES  # (the drive cycles: tests_py/test_cycle.py)
    return run_cases([f for f in maneuver_files() if f.stem not in own], FMU_PATH, short=True)


@pytest.fixture(scope="module")
def aware_results():
    if not FMU_PATH.is_file():
        pytest.fail(f"{FMU_PATH} does not exist: run `make fmu` first", pytrace=False)
    return run_cases([f for f in maneuver_files() if f.stem in VEHICLE_AWARE_CASES], FMU_PATH, short=True)


def runs_of(results, case):
    return {run: r for (c, run), r in results.items() if c == case}


def _no_crash_no_nan(results):
    for key, r in results.items():
        if key in EXPECTED_SPIN_OUT:
            assert r.status.startswith("spin-out"), (key, r.status)
            assert r.t[-1] > 1.0
            continue
        assert r.status == "ok", (key, r.status)
        assert r.t[-1] == pytest.approx(r.maneuver.duration)
        assert np.all(np.isfinite(r.data)), key


def test_no_crash_no_nan_in_any_case(results):
    assert len(results) >= 20
    _no_crash_no_nan(results)


def test_no_crash_no_nan_in_the_vehicle_aware_cases(aware_results):
    assert len(aware_results) >= 8
    _no_crash_no_nan(aware_results)


# -- 5.1.1 main control unit


def test_fig34_35_lower_battery_limits_give_lower_speed_after_the_first_second(results):
    runs = runs_of(results, "511a_mcu_battery_limits")
    hi, lo = runs["limits_250_75"], runs["limits_125_20"]
    i = hi.t >= 1.0
    assert np.all(lo["vx"][i] < hi["vx"][i])
    # and the battery power stays inside each pair of limits (5 % for the shaft dynamics)
    for r, (pd, pc) in ((hi, (250e3, -75e3)), (lo, (125e3, -20e3))):
        p = r["Battery.Power"]
        assert p.max() <= 1.05 * pd and p.min() >= 1.05 * pc


def test_fig34_regeneration_above_25_kmh_none_in_the_dead_zone(results):
    for r in runs_of(results, "511a_mcu_battery_limits").values():
        v, pedal, dem = r["vx"] * KMH, r["pedal"], r["MCU.TorqueDemand"]
        # pedal released for 0.3 s (arbitration smoothing) above 25 km/h: regeneration
        released = np.convolve(pedal == 0.0, np.ones(300), "full")[: len(pedal)] >= 300
        regen = released & (v > 27.0)
        assert regen.sum() > 1000
        assert np.all(dem[regen] < -10.0)
        # below 5 km/h with the pedal in the dead band (<= 15 %): no demand at all
        # (both at this sample and the one before: the FMU answers the previous step's inputs)
        dead = (v < 5.0) & (np.roll(v, 1) < 5.0) & (pedal <= 0.15) & (np.roll(pedal, 1) <= 0.15)
        assert dead.sum() > 500
        assert np.all(np.abs(dem[dead]) < 1e-9)
        # nor any wheel request once the arbitration smoothing (tau 0.1 s) has settled; the shaft
        # torques are then only the rotors' inertia reaction while the car slows (a few N m)
        req = sum(np.abs(r[f"TM.WheelRequest.{p}"]) for p in WHEELS)
        dead_1s = np.convolve(dead, np.ones(1000), "full")[: len(dead)] >= 1000
        assert dead_1s.sum() > 500
        assert np.all(req[dead_1s] < 1.0)


def test_fig36_traction_diagram_demand_rises_with_the_pedal_within_availability(results):
    """Compared at equal speeds (5 km/h up to the slowest run's top speed); 20 % is inside the
    eco map's lower breakpoint (10 % of the propulsion travel above the 15 % dead band): 0."""
    runs = runs_of(results, "511b_traction_diagram")
    names = ["p20", "p40", "p60", "p80", "p100"]
    assert np.all(runs["p20"]["MCU.TorqueDemand"] == 0.0)
    vmax = min(runs[n]["vx"].max() for n in names[1:]) * KMH
    grid = np.linspace(5.0, vmax, 20)
    curves = []
    for n in names:
        r = runs[n]
        curves.append(np.interp(grid, np.maximum.accumulate(r["vx"] * KMH), r["MCU.TorqueDemand"]))
    for lo, hi in itertools.pairwise(curves):
        assert np.all(hi >= lo), (lo, hi)
    assert curves[-1].min() > 0.9 * 4500.0  # full pedal: the two motors' 2 x 250 N m x 9
    for r in runs.values():
        assert np.all(r["MCU.TorqueDemand"] <= r["MCU.TorqueAvailPropulsion"] + 1e-6)


# -- 5.2.1 torque split


SPLIT_CASES = {"5211_split_awd1x1": 2250.0, "5212a_split_awd2x2": 4500.0, "5212b_split_trimotor": 4500.0}


@pytest.mark.parametrize("case", sorted(SPLIT_CASES))
def test_fig44_46_47_passive_split_holds_40_front_while_demand_positive(results, case):
    r = runs_of(results, case)["passive"]
    pos = r["MCU.TorqueDemand"] > 1.0
    assert pos.sum() > 1000
    np.testing.assert_allclose(r["TM.F2R.Front"][pos], 0.4, atol=1e-9)
    np.testing.assert_allclose(r["TM.F2R.Rear"][pos], 0.6, atol=1e-9)


@pytest.mark.parametrize("case", sorted(SPLIT_CASES))
def test_fig44_45_active_split_rear_first_then_front_share_rises(results, case):
    """Rear only while the demand is below the rear axle's availability (N T_max ratio, or its
    power limit at speed), then the front share rises."""
    r = runs_of(results, case)["active"]
    n_rear = SPLIT_CASES[case] / (250.0 * 9.0)
    w = 0.5 * (r["w.RL"] + r["w.RR"])
    rear_avail = n_rear * np.minimum(250.0 * 9.0, 100e3 / np.maximum(w, 1e-3))
    dem = r["MCU.TorqueDemand"]
    below = (dem > 1.0) & (dem < 0.95 * rear_avail)
    above = dem > 1.05 * rear_avail
    assert below.sum() > 100 and above.sum() > 100
    assert np.all(r["TM.F2R.Front"][below] < 1e-6)
    assert np.all(r["TM.F2R.Front"][above] > 0.0)
    assert r["TM.F2R.Front"].max() > 0.1
    # the front share is what the rear cannot take: (demand - rear availability) / demand
    k = above & (r.t < 1.5)
    np.testing.assert_allclose(r["TM.F2R.Front"][k], 1 - rear_avail[k] / dem[k], atol=0.02)


# -- 5.2.2 torque vectoring


TV_CASES = ("5221_tv_low_speed", "5222_tv_high_speed")


def expected_l2r(r):
    """Eq. 2 with the dead bands (11 deg .. 70 deg steering-wheel angle, 16 km/h) subtracted."""
    swa = np.minimum(np.maximum(np.abs(r["swa"]) - math.radians(11.0), 0.0), math.radians(70.0 - 11.0))
    v = np.maximum(r["vx"] * KMH - 16.0, 0.0)
    delta = swa / 15.0
    return 0.5 - 5.5 * (delta / 1.066) * (v / 200.0)


@pytest.mark.parametrize("case", TV_CASES)
def test_fig49_50_53_54_tv_outer_wheels_carry_more_torque_by_eq2(results, case):
    runs = runs_of(results, case)
    off, on = runs["without"], runs["with"]
    np.testing.assert_allclose(off["TM.L2R.Front"][1:], 0.5, atol=1e-12)  # row 0: before step 1
    np.testing.assert_allclose(off["TM.L2R.Rear"][1:], 0.5, atol=1e-12)
    act = (np.abs(on["swa"]) > math.radians(13.0)) & (on["vx"] * KMH > 20.0)
    assert act.sum() > 1000
    l2r = on["TM.L2R.Front"]
    # left turn: the left (inner) share below 0.5; eq. 2 from the previous step's inputs
    assert np.all(l2r[act] < 0.5)
    exp = np.roll(expected_l2r(on), 1)
    np.testing.assert_allclose(l2r[act], exp[act], atol=0.01)
    np.testing.assert_allclose(on["TM.L2R.Rear"][act], l2r[act], atol=1e-12)
    for ax in ("F", "R"):
        inner, outer = on[f"PT.W{ax}L.Trq_Drive"], on[f"PT.W{ax}R.Trq_Drive"]
        assert np.mean(outer[act] - inner[act]) > 5.0
        assert np.mean(outer[act] > inner[act]) > 0.95


@pytest.mark.parametrize("case", TV_CASES)
def test_fig50_54_yaw_rate_differs_with_torque_vectoring(results, case):
    runs = runs_of(results, case)
    off, on = runs["without"], runs["with"]
    i = off.t >= off.t[-1] - 1.0
    d = np.mean(on["yaw_rate"][i] - off["yaw_rate"][i])
    assert abs(d) > 0.01 * np.mean(np.abs(off["yaw_rate"][i]))
    assert d > 0  # more torque outside turns the car into the (left) curve


# -- 5.2.3 slip control


SLIP_CASES = ("5231_split_mu_awd2x2", "5232_split_mu_awd1x1", "5233_gradient_split_mu_awd2x2")


@pytest.mark.parametrize("case", SLIP_CASES)
def test_fig57_61_66_slip_control_halves_the_peak_slip_of_the_low_mu_wheels(results, case):
    runs = runs_of(results, case)
    off, on = runs["without"], runs["with"]
    assert all(np.all(off[f"TM.SlipControl.{p}"] == -1.0) for p in WHEELS)
    for p in low_mu_wheels(off):
        peak_off, peak_on = off[f"TM.Slip.{p}"].max(), on[f"TM.Slip.{p}"].max()
        assert peak_off > 0.3, (p, peak_off)
        assert peak_on <= 0.5 * peak_off, (p, peak_on, peak_off)
        assert (on[f"TM.SlipControl.{p}"] >= 0).any()


@pytest.mark.parametrize("case", SLIP_CASES)
def test_fig57_61_66_slip_stays_in_the_allowed_band_after_half_a_second_on_the_patch(results, case):
    """Within the band + 0.01 (the 1 ms exchange and the slip's rounding) from 0.5 s after each
    low-mu wheel enters the patch until it leaves it (measured: at most 0.002 above)."""
    on = runs_of(results, case)["with"]
    for p in low_mu_wheels(on):
        assert on_patch_after(on, p, 0.5).sum() > 200
    assert band_excess(on, 0.5) < 0.01
    # and the controller does not overshoot into a limit cycle below the band either
    allowed = allowed_slip(on)
    for p in low_mu_wheels(on):
        late = on_patch_after(on, p, 1.0)
        assert np.mean(np.abs(on[f"TM.Slip.{p}"] - allowed)[late]) < 0.01


# AWD 2x2: one motor per wheel, so cutting the ice wheel's torque costs the dry wheel nothing
SPEED_CASES = ("5231_split_mu_awd2x2", "5233_gradient_split_mu_awd2x2")


@pytest.mark.parametrize("case", SPEED_CASES)
def test_fig59_60_68_69_slip_control_reaches_at_least_the_speed_without(results, case):
    runs = runs_of(results, case)
    off, on = runs["without"], runs["with"]
    assert on["vx"][-1] >= off["vx"][-1] - 0.1 / KMH


def test_fig63_64_one_motor_axles_trade_speed_for_traction_through_the_open_differential(results):
    """AWD 1x1 (report 3.4.2: a differential splits the axle torque equally): the expectation
    "with slip control at least the speed without" does not hold here, by physics. Without slip
    control the ice wheel spins up, and the torque that accelerates its inertia (wheel 1.7 kg m^2
    plus its half of the reflected rotor) also reaches the dry wheel; the stored spin comes back as
    thrust when the wheel regrips. Slip control holds the ice wheel at the band, so each dry wheel
    only gets what the ice can take. Asserted: that mechanism, with numbers, and a bounded cost.
    Measured ([short] run): in the first second on the patch the ice wheels spin up by 166 (FL) and
    82 (RL) rad/s without slip control, the dry wheels get 349 / 215 N m without and 120 / 114 N m
    with it; the run with slip control ends 5.2 km/h slower at 8 s (full run: 3.4 km/h at 12 s)."""
    runs = runs_of(results, "5232_split_mu_awd1x1")
    off, on = runs["without"], runs["with"]
    assert low_mu_wheels(off) == ["FL", "RL"]
    for axle, p_ice, p_dry in (("F", "FL", "FR"), ("R", "RL", "RR")):
        for r in (off, on):
            # equal torque on both wheels of the axle (open differential), every step
            np.testing.assert_array_equal(r[f"PT.W{p_ice}.Trq_Drive"], r[f"PT.W{p_dry}.Trq_Drive"])
        patch = off[f"mu.{p_ice}"] < 0.5
        k0 = np.argmax(patch)
        first = patch & (off.t < off.t[k0] + 1.0)
        # without slip control the ice wheel spins up by more than 50 rad/s in its first second
        assert off[f"w.{p_ice}"][first].max() - off[f"w.{p_ice}"][k0] > 50.0
        # ... and the dry wheel gets over 1.5 times the torque it gets with slip control
        t_off = off[f"PT.W{p_dry}.Trq_Drive"][first].mean()
        t_on = on[f"PT.W{p_dry}.Trq_Drive"][first].mean()
        assert t_off > 1.5 * t_on, (axle, t_off, t_on)
    # the price: a few km/h, not a stall (measured 5.2 km/h at 105 km/h)
    deficit = KMH * (off["vx"][-1] - on["vx"][-1])
    assert 0.0 < deficit < 0.08 * KMH * off["vx"][-1], deficit
    on_patch = on["mu.FL"] < 0.5
    assert np.all(on["ax"][on_patch] > 0.3)


def test_fig66_69_with_slip_control_the_car_keeps_climbing_the_15_percent_gradient(results):
    on = runs_of(results, "5233_gradient_split_mu_awd2x2")["with"]
    climbing = on["grade"] > 0.1
    assert climbing.sum() > 1000
    assert np.all(on["vx"][climbing] > 2.0)
    assert np.all(np.diff(on["s"][climbing]) > 0)
    assert on["vx"][-1] > on["vx"][np.argmax(climbing)]


# -- slip control: settling after the engagement (no limit cycle)


LIMIT_CYCLE_RUNS = [("5212a_split_awd2x2", "active")] + [(c, "with") for c in SLIP_CASES]


@pytest.mark.parametrize("case,run", LIMIT_CYCLE_RUNS)
def test_slip_settles_into_the_band_within_03_s_without_overshoot(results, case, run):
    """Per engagement of a wheel's slip controller (cosim.metrics.settling): within 0.3 s the
    slip stays within the allowed slip +/- 0.03 until the episode ends (release, patch left, end
    of the run), and it never rises more than 0.1 above the allowed slip. Measured (full runs,
    worst episode, settle / overshoot): the FMU before the smoother release: 5212a active RL/RR
    0.74 s / 0.29, an 8 Hz limit cycle with slip 0.04..0.40; 5233 FL/FR at the launch 0.62 s /
    0.23 (8 Hz); 5232 front axle 0.18 s / 0.111; 5231 0.13 s / 0.046. With it (FMU of 03:09):
    5212a 0.067 / 0.040, 5231 0.042 / 0.034, 5232 0.112 / 0.071, 5233 0.121 / 0.050."""
    r = runs_of(results, case)[run]
    rows = settling(r)
    assert rows, "the slip controller engaged"
    assert settles(rows) == [], [(e["wheel"], e["t0"], e["settle"], e["overshoot"], e["hz"]) for e in rows]


# -- vehicle-aware reference speed: tight-turn launch (beyond the report)

TURN = "x1_tight_turn_launch_awd2x2"


def test_tight_turn_steering_angle_is_a_kinematic_5_m_turn(p2):
    man = load_maneuver(f"{TURN}.toml")["dry"]
    delta = man.steering(man.duration) / man.steering_ratio
    L, b = p2.a + p2.b, p2.b
    radius = math.hypot(b, L / math.tan(delta))  # of the centre of gravity
    assert radius == pytest.approx(5.0, abs=0.01)
    assert delta < p2.steering.max


def after_pedal(r):
    return r.t > r.t[np.argmax(r["pedal"] > 0)]


@pytest.mark.parametrize("run", ["dry", "dry_kinematic"])
def test_tight_turn_dry_no_false_cut(aware_results, run):
    """Dry road, 30 % pedal (0.25 g) in a 5 m turn: no wheel really slips (chassis slip below 0.04),
    so the slip controller never engages, and the FMU's slip is the chassis's (measured reference,
    mode 1: within 0.02; the kinematic estimate, mode 2: within 0.04, the car's sideslip and
    understeer are not in it)."""
    r = runs_of(aware_results, TURN)[run]
    assert r.status == "ok"
    for p in WHEELS:
        assert np.all(r[f"TM.SlipControl.{p}"] == -1.0), p
        assert np.abs(r[f"slip.{p}"]).max() < 0.04
        # the FMU's slip at t_k+1 is computed from the chassis state at t_k
        d = np.abs(r[f"TM.Slip.{p}"][1:] - r[f"slip.{p}"][:-1]).max()
        assert d <= (0.02 if run == "dry" else 0.04), (p, d)
    assert r["vx"][-1] > 4.0  # the car accelerated: 2 m/s at the pedal step (0.25 g for 1.5 s)
    assert r["yaw_rate"][-1] * 5.5 > r["vx"][-1]  # still in a tight turn (radius below 5.5 m)


def test_tight_turn_dry_report_reference_cuts_the_outer_wheels(aware_results):
    """The report's reference (every wheel against vx, mode 0) sees the outer front wheel, which
    rolls 1.2 times as fast as vx, slip about 0.2: the controller cuts its torque on a dry road,
    and the car ends far slower."""
    runs = runs_of(aware_results, TURN)
    rep, dry = runs["dry_report"], runs["dry"]
    k = after_pedal(rep)
    assert np.mean(rep["TM.SlipControl.FR"][k] != -1.0) > 0.5
    assert np.abs(rep["slip.FR"]).max() < 0.04  # no real slip
    assert rep["vx"][-1] < 0.8 * dry["vx"][-1]


def test_tight_turn_low_mu_spin_is_still_controlled(aware_results):
    """mu 0.3, full pedal (9000 N m asked, 8 times the grip) at 1.7 m/s in the 5 m turn: every
    wheel really spins; with slip control the slip settles into the band and the car drives on;
    without it the wheels spin up (peak slip above 0.9). This case does NOT meet the 0.3 s / 0.1
    criterion of the report's cases, and the limits here say so: at 1.7 m/s the torque keeps
    rising for the 10 ms motor lag plus about a quarter period of the driveshaft's 13 Hz
    torsional mode before a cut reaches the tyre, which spins a wheel (1.7 kg m^2 before the
    shaft) up by about 0.15 of slip whatever the gains; the shaft mode then rings for about
    0.3 s, faster loops ring longer (docs/TUNING.md). Measured: worst settle 0.34 s, first peak
    0.16 above the band; the FMU before: 1.04 s, 0.46, an 8-10 Hz cycle."""
    runs = runs_of(aware_results, TURN)
    on, off = runs["low_mu"], runs["low_mu_sc_off"]
    assert on.status == "ok"
    for p in WHEELS:
        assert (on[f"TM.SlipControl.{p}"] != -1.0).any(), p
        assert off[f"slip.{p}"].max() > 0.9
    rows = settling(on)
    bad = settles(rows, settle_max=0.4, overshoot_max=0.2)
    assert bad == [], [(e["wheel"], e["t0"], e["settle"], e["overshoot"], e["hz"]) for e in rows]
    assert on["vx"][-1] > 3.0


# -- regeneration on ice (beyond the report)

REGEN = "x2_regen_ice_awd1x1"


def locked(r):
    """Per wheel: whether it locks (rolls below 5 % of the car's speed while the car moves)."""
    R = Chassis().params.R_w
    moving = r["vx"] > 3.0
    return {p: bool(np.any((r[f"w.{p}"] * R < 0.05 * r["vx"]) & moving)) for p in WHEELS}


def test_regen_on_ice_without_braking_slip_control_a_wheel_locks(aware_results):
    runs = runs_of(aware_results, REGEN)
    for run in ("regen_sc_off", "report"):
        r = runs[run]
        assert r["MCU.TorqueDemand"].min() < -300.0  # the one-pedal map regenerates
        assert any(locked(r).values()), run
        assert min(r[f"slip.{p}"].min() for p in WHEELS) < -0.9, run
    # the report (rear first) locks the rear axle
    assert locked(runs["report"])["RL"] and locked(runs["report"])["RR"]


def test_regen_on_ice_with_braking_slip_control_no_wheel_locks(aware_results):
    """SC_regen_active: the braking slip stays above -0.15 (SC.RegenSlipThreshold 0.08 plus the
    settling), no wheel locks, and the car still decelerates by regeneration."""
    r = runs_of(aware_results, REGEN)["regen_sc_on"]
    assert r.status == "ok"
    assert not any(locked(r).values())
    for p in WHEELS:
        assert r[f"TM.Slip.{p}"].min() >= -0.15, p
        assert r[f"slip.{p}"].min() >= -0.15, p
        assert (r[f"TM.SlipControl.{p}"] != -1.0).any(), p
    assert r["Battery.Power"].min() < -1e3  # energy recovered
    # deceleration: more than drag and rolling resistance alone (0.2 m/s^2 at 60 km/h)
    assert (r["vx"][0] - r["vx"][-1]) / r.t[-1] > 0.5
    rows = [e for e in settling(r) if e["kind"] == "braking"]
    assert rows and settles(rows) == [], rows


# -- closed-loop yaw-rate torque vectoring (beyond the report)
#
# Measured with TV off (FMU of the lead's first closed-loop build, 03:41): the chassis is almost
# neutral, K_us = (vx delta / r - L) / vx^2 in steady state at 80 km/h 0.00001..0.00004 rad s^2/m
# up to 0.45 g, 0.00008 at 0.65 g, 0.00017 at 0.81 g (at 50 km/h -0.00003..-0.00008); it holds
# 40 deg SWA at 80 km/h (0.81 g) and spins out at 45 deg (limit oversteer).


@pytest.fixture(scope="module")
def yaw_results():
    if not FMU_PATH.is_file():
        pytest.fail(f"{FMU_PATH} does not exist: run `make fmu` first", pytrace=False)
    return run_cases([f for f in maneuver_files() if f.stem in YAW_CASES], FMU_PATH, short=True)


SPIN_SIDESLIP_DEG = 20.0  # a car whose sideslip passes this has spun, whether or not a wheel stopped


def test_no_crash_no_nan_in_the_yaw_rate_cases(yaw_results):
    assert len(yaw_results) >= 15
    _no_crash_no_nan(yaw_results)


def test_closed_loop_never_spins_out(yaw_results):
    """Every closed-loop run ends at its duration (the chassis reports no spin-out) and its sideslip
    stays below 20 deg (TV off: at most 10 deg, in the sine with dwell at 180 deg)."""
    bad = []
    for (case, run), r in yaw_results.items():
        if run.startswith("closed_loop"):
            beta = max_sideslip(r)
            if r.status != "ok" or beta > SPIN_SIDESLIP_DEG:
                bad.append((case, run, r.status, round(beta, 1)))
    assert bad == []


def test_tv_off_and_open_loop_ask_no_yaw_moment(yaw_results):
    for (case, run), r in yaw_results.items():
        if not run.startswith("closed_loop"):
            assert np.all(r["TV.YawMomentRequest"] == 0.0), (case, run)


def test_reference_yaw_rate_is_the_formula_in_every_run(yaw_results):
    """TV.YawRateRef (computed also with the loop off) against cosim.metrics' formula with the
    run's parameters, in closed loop through the FMU's first-order lag (TV.RefTimeConstant):
    equal within 1e-6 rad/s + 1e-4 of the largest reference."""
    for (case, run), r in yaw_results.items():
        got, want = r["TV.YawRateRef"], yaw_rate_reference(r, source="formula")
        assert np.abs(got - want).max() < 1e-6 + 1e-4 * np.abs(want).max(), (case, run)


@pytest.mark.parametrize("case", ["x3_ramp_steer_awd2x2", "x3_ramp_steer_trimotor"])
def test_ramp_steer_closed_loop_halves_the_rms_yaw_rate_error(yaw_results, case):
    runs = runs_of(yaw_results, case)
    rms = {n: yaw_rate_rms_error(r) for n, r in runs.items()}
    assert rms["closed_loop"] <= 0.5 * rms["open_loop"], rms


@pytest.mark.parametrize("case", ["x4_step_steer_awd2x2", "x4_step_steer_trimotor"])
def test_step_steer_closed_loop_overshoot_at_most_15_percent(yaw_results, case):
    runs = runs_of(yaw_results, case)
    fig = {n: step_response(r) for n, r in runs.items()}
    assert fig["tv_off"]["overshoot"] < 0.15  # the chassis itself (measured 3.6 %)
    assert fig["closed_loop"]["overshoot"] <= 0.15, fig
    # and it settles (within 5 % of its steady state) before the end of the hold
    assert fig["closed_loop"]["settle"] < 2.0, fig


def test_low_mu_closed_loop_stays_within_the_mu_limit(yaw_results):
    """mu 0.3, TV.MuMax 0.3: from the steer-in on, |yaw rate| <= 1.05 TV.MuMax g / vx and
    |vx r| <= 1.05 mu g (TV off: 0.35 and 1.04 of its dry-road TV.MuMax limit and of mu g)."""
    runs = runs_of(yaw_results, "x6_low_mu_turn_awd2x2")
    figs = {n: within_mu_limit(r) for n, r in runs.items()}
    yaw, ay = figs["closed_loop"]
    assert yaw <= 1.05 and ay <= 1.05, figs
    # with the dry road's TV.MuMax the reference asks too much; the car must not spin all the same
    # (test_closed_loop_never_spins_out) and keeps within its own limit
    assert figs["closed_loop_mu_default"][0] <= 1.05, figs


def test_sine_with_dwell_fmvss126_yaw_rate_ratios(yaw_results):
    """FMVSS 126 S5.2: the yaw rate 1.0 s after the completion of steer at most 35 %, 1.75 s after at
    most 20 % of the first peak after the steering wheel changes sign. TV off meets them (ratio at
    1 s about 0.02 at 180 deg); the closed loop must, at 91 (6.5 A), 180 and 270 deg. The open
    loop spins out at 180 deg (expected, see the file)."""
    runs = runs_of(yaw_results, "x5_sine_dwell_awd2x2")
    figs = {n: sine_with_dwell(r) for n, r in runs.items()}
    assert figs["tv_off"]["ratio_1s"] <= 0.35 and figs["tv_off"]["ratio_175s"] <= 0.20
    bad = {
        n: (round(f["ratio_1s"], 3), round(f["ratio_175s"], 3))
        for n, f in figs.items()
        if n.startswith("closed_loop") and not (f["ratio_1s"] <= 0.35 and f["ratio_175s"] <= 0.20)
    }
    assert bad == {}, bad
