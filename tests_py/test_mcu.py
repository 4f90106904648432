"""Main control unit and torque split through the packaged FMU (report 3.2 and 3.3.1), with fmpy.

The throttle-map invariants are checked on the FMU's own output `MCU.AccelRequest`; the
pedal → wheel-torque chain on `TM.WheelRequest.*` and `PT.W*.Trq_Drive`.
"""

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim import maps
from fmu_helpers import FMU_PATH

FMU = str(FMU_PATH)
R = 0.344
WHEELS = ["FL", "FR", "RL", "RR"]


@pytest.fixture(scope="module")
def tables():
    pedals = np.linspace(0.0, 1.0, 41)
    speeds = np.array([0.0, 2.0, 5.0, 10.0, 20.0, 25.0, 30.0, 60.0, 100.0, 150.0, 200.0, 240.0])
    return pedals, speeds, maps.sample_maps(FMU, pedals, speeds)


def test_maps_monotone_in_pedal(tables):
    _, _, t = tables
    for mode, a in t.items():
        assert np.all(np.diff(a, axis=0) >= -1e-15), maps.MODES[mode]


def test_full_pedal_is_one_and_range(tables):
    _, _, t = tables
    for a in t.values():
        assert np.all(a[-1] == 1.0)
        assert a.min() >= -0.3 and a.max() <= 1.0


def test_dead_zone_and_full_regen(tables):
    pedals, speeds, t = tables
    low = pedals <= 0.15
    for a in t.values():
        # exactly 0 below 5 km/h for every pedal up to the dead band
        assert np.all(a[np.ix_(low, speeds <= 5.0)] == 0.0)
        # exactly -0.3 at pedal 0 from 25 km/h on
        assert np.all(a[0, speeds >= 25.0] == -0.3)
        # non-positive below the dead-band pedal at every speed
        assert np.all(a[low] <= 0.0)


def test_sport_above_custom_above_eco_at_mid_pedal(tables):
    pedals, speeds, t = tables
    i = int(np.argmin(np.abs(pedals - 0.5)))
    eco, sport, custom = t[1][i], t[2][i], t[3][i]
    assert np.all(sport > custom) and np.all(custom > eco)
    # the values the closing note quotes (30 km/h)
    j = list(speeds).index(30.0)
    assert eco[j] == pytest.approx(0.2494, abs=1e-4)
    assert custom[j] == pytest.approx(0.5458, abs=1e-4)
    assert sport[j] == pytest.approx(0.8155, abs=1e-4)


def _slave(start):
    md = read_model_description(FMU)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(FMU), modelIdentifier="EvPropulsion", instanceName="mcu")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    for k, v in start.items():
        if isinstance(v, str):
            fmu.setString([vr[k]], [v])
        else:
            fmu.setReal([vr[k]], [float(v)])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, vr


@pytest.mark.parametrize("layout,front", [("awd_1x1.toml", 0.4), ("awd_2x2.toml", 0.4), ("rwd.toml", 0.0),
                                          ("fwd.toml", 1.0), ("trimotor_1f2r.toml", 0.4)])
def test_pedal_to_wheel_torques(layout, front):
    vx = 10.0
    start = {"ParamsFile": layout, "Vehicle.vx": vx, "Driver.GasPedal": 0.5}
    start.update({f"PT.W{w}.rotv": vx / R for w in WHEELS})
    fmu, vr = _slave(start)
    t = 0.0
    for _ in range(3000):
        fmu.doStep(t, 1e-3)
        t += 1e-3
    names = ["MCU.TorqueDemand", "TM.F2R.Front", "TM.F2R.Rear"] + [f"TM.WheelRequest.{w}" for w in WHEELS] \
        + [f"PT.W{w}.Trq_Drive" for w in WHEELS]
    vals = dict(zip(names, fmu.getReal([vr[n] for n in names]), strict=True))
    fmu.terminate()
    fmu.freeInstance()
    d = vals["MCU.TorqueDemand"]
    assert d > 500.0
    assert vals["TM.F2R.Front"] == front
    assert vals["TM.F2R.Front"] + vals["TM.F2R.Rear"] == 1.0
    want = [front * d / 2] * 2 + [(1 - front) * d / 2] * 2
    for w, x in zip(WHEELS, want, strict=True):
        assert vals[f"TM.WheelRequest.{w}"] == pytest.approx(x, rel=1e-12, abs=1e-9)
        assert vals[f"PT.W{w}.Trq_Drive"] == pytest.approx(x, rel=0.01, abs=1e-6)


def test_invalid_driving_mode_keeps_the_last_valid_one():
    start = {"Vehicle.vx": 10.0, "Driver.GasPedal": 0.5}
    fmu, vr = _slave(start)
    fmu.setInteger([vr["Driver.DrivingMode"]], [2])
    fmu.doStep(0.0, 1e-3)
    sport = fmu.getReal([vr["MCU.AccelRequest"]])[0]
    fmu.setInteger([vr["Driver.DrivingMode"]], [9])  # warning, value kept
    fmu.doStep(1e-3, 1e-3)
    assert fmu.getReal([vr["MCU.AccelRequest"]])[0] == sport
    assert fmu.getInteger([vr["Driver.DrivingMode"]])[0] == 2
    fmu.terminate()
    fmu.freeInstance()
