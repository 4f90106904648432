"""Brake blending and the driver-assistance interface (beyond the report;
src/model/torque/brake.rs) through the packaged FMU alone, wheels held rolling at a speed: the
total braking torque (friction requests plus the regeneration the wheels deliver) is the asked
deceleration times m R whatever the battery can take; an ADAS acceleration request is m a R."""

import numpy as np
import pytest

from fmu_helpers import DEFAULTS, WHEELS, run_steps

VEH = DEFAULTS["VehicleParams"]
M, R = VEH["Mass"], VEH["WheelRadius"]
OUT = [*[f"Brake.W{w}.Trq_Req" for w in WHEELS], *[f"PT.W{w}.Trq_Drive" for w in WHEELS], "Brake.RegenShare"]


def run(slave, inputs, n=1500, speed=20.0, layout="awd_2x2.toml"):
    vals = {"Vehicle.vx": speed, **{f"PT.W{w}.rotv": speed / R for w in WHEELS}, **inputs}
    slave.init(layout, vals, external=None)
    y = run_steps(slave, n, outputs=OUT)[1]
    friction = y[:, 0:4].sum(axis=1)
    drive = y[:, 4:8].sum(axis=1)
    return friction, drive, y[:, 8]


@pytest.mark.parametrize("speed", [25.0, 8.0])
def test_the_total_braking_torque_does_not_depend_on_what_the_battery_takes(make_slave, speed):
    """Brake pedal 0.3 (3 m/s2): after 1 s, friction requests - wheel drive torques = 3 m R
    within 2 % for charge limits -75 kW, -20 kW and 0 W; the regeneration share falls with the
    limit and is 0 when the battery takes nothing."""
    want = 0.3 * DEFAULTS["Brake"]["MaxDecel"] * M * R
    shares = []
    for limit in (-75e3, -20e3, 0.0):
        inputs = {"Driver.BrakePedal": 0.3, "Battery.PowerLimitCharge": limit}
        friction, drive, share = run(make_slave(), inputs, speed=speed)
        total = friction - drive
        print(f"{speed} m/s, {limit / 1e3:g} kW: total / m a R = {total[-1] / want:.5f}, regen share {share[-1]:.3f}")
        assert np.all(friction >= 0.0)
        assert total[-1] == pytest.approx(want, rel=0.02), (speed, limit)
        # no dip while regeneration builds up: the total holds from the first tick
        assert np.all(np.abs(total[2:] - want) <= 0.02 * want), (speed, limit, total.min())
        shares.append(share[-1])
    assert shares[0] > shares[1] > 0.0 and shares[2] == 0.0, shares


def test_no_friction_request_while_driving_or_coasting(slave):
    """Gas pedal 0.5, then released (one-pedal regeneration): no friction-brake request."""
    vals = {"Vehicle.vx": 20.0, **{f"PT.W{w}.rotv": 20.0 / R for w in WHEELS}, "Driver.GasPedal": 0.5}
    slave.init("awd_2x2.toml", vals, external=None)

    def inputs(k):
        return {"Driver.GasPedal": 0.0} if k == 1000 else None

    y = run_steps(slave, 2000, outputs=OUT, inputs=inputs)[1]
    assert np.all(y[:, 0:4] == 0.0)
    assert y[900, 4:8].sum() > 0.0 and y[-1, 4:8].sum() < 0.0, "drives, then regenerates"


@pytest.mark.parametrize("accel", [-2.0, 1.0])
def test_adas_acceleration_request_is_m_a_r(slave, accel):
    """ADAS.Active: -2 m/s2 gives a total braking torque of m 2 R, +1 m/s2 a drive torque of m 1 R,
    within 5 %, after 1 s (the gas pedal at 0.8 is ignored)."""
    friction, drive, _ = run(
        slave, {"ADAS.Active": True, "ADAS.AccelRequest": accel, "Driver.GasPedal": 0.8}, speed=15.0
    )
    total = drive[-1] - friction[-1]
    print(f"ADAS {accel} m/s2: torque / m a R = {total / (M * accel * R):.4f}")
    assert total == pytest.approx(M * accel * R, rel=0.05)


def test_the_brake_pedal_overrides_adas_and_the_larger_deceleration_wins(slave):
    friction, drive, _ = run(slave, {"ADAS.Active": True, "ADAS.AccelRequest": -1.0, "Driver.BrakePedal": 0.5})
    want = 0.5 * DEFAULTS["Brake"]["MaxDecel"] * M * R
    assert friction[-1] - drive[-1] == pytest.approx(want, rel=0.02)


# ------------------------------------------------------------------ on the CommonRoad chassis


def stopping_distance(v0, decel, t_on, m, v_end=1.0, h=1e-3):
    """Distance to v_end of a point mass m: coasting until t_on, then braked at decel, with the
    chassis' drag 0.5 rho c_d A v^2 and rolling resistance c_rr m g."""
    v, s, t = v0, 0.0, 0.0
    while v > v_end:
        resist = (0.5 * 1.2 * 0.66 * v * v + 0.010 * m * 9.81) / m
        v -= ((decel if t >= t_on else 0.0) + resist) * h
        s += v * h
        t += h
    return s


@pytest.fixture(scope="module")
def chassis_runs():
    from cosim import maneuver_files, run_cases
    from fmu_helpers import FMU_PATH

    files = [f for f in maneuver_files() if f.stem.startswith(("x8_", "x9_"))]
    return run_cases(files, FMU_PATH, short=True)


def test_brake_to_stop_distance_energy_and_no_lock(chassis_runs):
    """From 100 km/h, brake pedal 0.8 (8 m/s2) from 0.5 s: the distance to 1 m/s is that of a point
    mass braked at D from 0.55 s (half the pedal ramp) with the chassis' aerodynamic drag and rolling
    resistance (cosim/chassis.py: c_d A 0.66 m2, rho 1.2, c_rr 0.010), within 5 %; the battery
    takes back energy, at most the kinetic energy; without regeneration (charge limit 0) the
    friction brakes stop the car as well (within 5 % of the same distance, 0 J recovered). On mu
    0.3 at 2.5 m/s2 no wheel locks (braking slip above -0.1) and most of it is regenerated."""
    runs = {run: r for (case, run), r in chassis_runs.items() if case.startswith("x8_")}
    v0 = 27.778
    m = DEFAULTS["VehicleParams"]["Mass"]
    for name, decel, t_on in (("dry", 8.0, 0.55), ("dry_no_regen", 8.0, 0.55), ("low_mu", 2.5, 0.55)):
        r = runs[name]
        assert r.status == "ok", (name, r.status)
        vx = r["vx"]
        k = int(np.argmax(vx < 1.0))
        assert k > 0, f"{name}: never below 1 m/s"
        want = stopping_distance(v0, decel, t_on, m)
        assert r["s"][k] == pytest.approx(want, rel=0.05), name
        recovered = -r["Battery.Energy"][k]
        kinetic = 0.5 * m * v0**2
        if name == "dry_no_regen":
            assert abs(recovered) < 1.0
        else:
            assert 0.2 * kinetic < recovered < kinetic, (name, recovered / kinetic)
        slip = min(r[f"slip.{p}"][:k].min() for p in WHEELS)
        assert slip > -0.1, (name, slip)
    assert np.nanmax(runs["low_mu"]["Brake.RegenShare"]) > 0.9
    # the regeneration fades out below Brake.RegenFadeSpeed and the friction brakes take over with
    # no dip in the total (dry: within 1 % of m D R while braking below 3 m/s)
    r = runs["dry"]
    regen = -sum(r[f"PT.W{p}.Trq_Drive"] for p in WHEELS)
    total = regen + sum(r[f"Brake.W{p}.Trq_Req"] for p in WHEELS)
    want = 8.0 * float(r.parameters["VehicleParams.Mass"]) * float(r.parameters["VehicleParams.WheelRadius"])
    fade = (r["brake_pedal"] > 0) & (r["vx"] < 3.0)
    assert fade.sum() > 50
    assert np.all(np.abs(total[fade] / want - 1.0) < 0.01), (total[fade] / want).min()
    assert regen[fade][-1] < 0.6 * regen[fade][0], "regeneration fades out"


def test_acc_following_keeps_its_gap_and_splits_regeneration_and_friction(chassis_runs):
    """The lead slows from 90 to 54 km/h and speeds up to 80 km/h: the follower never comes closer
    than its standstill distance plus half the time gap, ends at the lead's speed at the wanted gap
    (5 m + 1.5 s v, within 2 m); regeneration does the braking when the battery takes 75 kW (friction
    below 200 N m), the friction brakes join when it takes 10 kW."""
    runs = {run: r for (case, run), r in chassis_runs.items() if case.startswith("x9_")}
    fr = {}
    for name, r in runs.items():
        assert r.status == "ok", (name, r.status)
        gap, vx = r["gap"][:-1], r["vx"][:-1]
        assert np.all(gap > 5.0 + 0.75 * vx), (name, float((gap - 5.0 - 0.75 * vx).min()))
        assert vx[-1] == pytest.approx(r["lead_v"][-2], abs=0.5)
        assert gap[-1] == pytest.approx(5.0 + 1.5 * vx[-1], abs=2.0)
        fr[name] = float(sum(r[f"Brake.W{p}.Trq_Req"] for p in WHEELS).max())
    assert fr["regen"] < 200.0 < fr["charge_limited"], fr
