"""FMU state through fmpy (fmi2GetFMUstate and serialization, src/model/state.rs): get/set and
serialize/deserialize give bit-identical continuations, also in a fresh instance; garbage is
rejected."""

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmu_helpers import WHEELS, run_steps

OUT = [f"PT.W{w}.Trq_Drive" for w in WHEELS] + ["PT.Trq_Supp2Bdy1.y", "Battery.Energy", "TM.SlipControl.RL",
                                                 "TM.L2R.Rear", "MCU.TorqueDemand", "PT.PowerLoss",
                                                 "PT.LossEnergy", "Battery.SOC", "Battery.Voltage"]
# the state's size: a few KiB, plus the loss maps (params/losses.toml: two of 21 x 21 nodes)
MAX_BLOB = {"awd_2x2.toml": 8192, "losses.toml": 24576}
START = {"TV_active": True, "SC_active": True, "Driver.GasPedal": 0.8}


def profile(k):
    t = k * 1e-3
    vx = 3.0 + 3.0 * t
    u = {
        "Vehicle.vx": vx,
        "Driver.SteeringWheelAngle": 0.6 * np.sin(t),
        **{f"PT.W{w}.rotv": vx / 0.344 for w in WHEELS},
    }
    u["PT.WRL.rotv"] *= 1.25 if t > 0.4 else 1.0
    return u


@pytest.mark.parametrize("layout", MAX_BLOB)
def test_get_set_reruns_identically(make_slave, layout):
    s = make_slave()
    s.init(layout, START, external=None)
    run_steps(s, 600, outputs=OUT, inputs=profile)
    state = s.getFMUstate()
    _, first = run_steps(s, 600, outputs=OUT, inputs=lambda k: profile(600 + k), t0=0.6)
    s.setFMUstate(state)
    _, again = run_steps(s, 600, outputs=OUT, inputs=lambda k: profile(600 + k), t0=0.6)
    assert np.array_equal(first, again)
    assert np.any(first[:, OUT.index("TM.SlipControl.RL")] >= 0), "slip control was live across the restore"
    s.freeFMUstate(state)


@pytest.mark.parametrize("layout", MAX_BLOB)
def test_serialized_state_continues_in_a_fresh_instance(make_slave, layout):
    a = make_slave("a")
    a.init(layout, START, external=None)
    run_steps(a, 800, outputs=OUT, inputs=profile)
    st = a.getFMUstate()
    blob = a.serializeFMUstate(st)
    assert 500 < len(blob) < MAX_BLOB[layout], len(blob)
    _, want = run_steps(a, 500, outputs=OUT, inputs=lambda k: profile(800 + k), t0=0.8)
    b = make_slave("b")  # fresh, default parameters, never initialized
    st_b = b.deSerializeFMUstate(blob)
    b.setFMUstate(st_b)
    _, got = run_steps(b, 500, outputs=OUT, inputs=lambda k: profile(800 + k), t0=0.8)
    assert np.array_equal(want[1:], got[1:])
    if layout == "losses.toml":
        assert np.all(np.diff(got[:, OUT.index("PT.LossEnergy")]) > 0), "losses accumulate across the restore"


@pytest.mark.parametrize("how", ["flip", "truncate", "foreign"])
def test_bad_serialized_state_is_rejected(make_slave, how):
    a = make_slave()
    a.init("rwd.toml", {}, external=None)
    run_steps(a, 10, outputs=OUT)
    blob = bytearray(a.serializeFMUstate(a.getFMUstate()))
    if how == "flip":
        blob[len(blob) // 2] ^= 0x10
    elif how == "truncate":
        blob = blob[: len(blob) - 20]
    else:
        blob = bytearray(b"\x00" * len(blob))
    with pytest.raises(FMICallException):
        a.deSerializeFMUstate(bytes(blob))
    assert any("FMU state" in m or "fmi2DeSerializeFMUstate" in m for m in a.errors()), a.log_text()
    run_steps(a, 10, outputs=OUT, t0=0.01)  # still usable


def test_a_motor_size_set_between_steps_continues_identically_after_a_restore(make_slave):
    """params/losses.toml: T_max_EM and P_max_EM of the rear motors (tunable; the loss map is scaled
    to them) set between two steps, then the state serialized: the instance and a fresh one
    restored from the state continue bit-identically (the loss map's scale is taken from the
    parameters before each step, in both)."""
    a = make_slave("a")
    a.init("losses.toml", START, external=None)
    run_steps(a, 700, outputs=OUT, inputs=profile)
    a.set_values({"PTparams.RearAxle.Motor.T_max_EM": 200.0, "PTparams.RearAxle.Motor.P_max_EM": 80e3})
    blob = a.serializeFMUstate(a.getFMUstate())
    _, want = run_steps(a, 300, outputs=OUT, inputs=lambda k: profile(700 + k), t0=0.7)
    b = make_slave("b")
    b.setFMUstate(b.deSerializeFMUstate(blob))
    _, got = run_steps(b, 300, outputs=OUT, inputs=lambda k: profile(700 + k), t0=0.7)
    assert np.array_equal(want[1:], got[1:])
