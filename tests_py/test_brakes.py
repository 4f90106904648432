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
