"""The model-in-the-loop (MiL) co-simulation two ways, (a) and (b), same answer.

(a) cosim/loop.py `run_maneuver`: EvPropulsion.fmu as an fmpy FMU2Slave and the
    CommonRoad chassis (cosim.Chassis) in one Python loop at 1 ms.
(b) cosim/chassis_fmu/: the same chassis built into a co-simulation FMU with pythonfmu 0.7.0
    (CommonRoadChassis.fmu, built here into a temporary directory), and both FMUs in DNV/OSP
    libcosim (libcosimpy 0.0.6), connected by cosim/chassis_fmu/SystemStructure.ssd, loaded with
    `CosimExecution.from_ssp_file` (libcosimpy 0.0.6 reads SSP; the same connections made with
    `connect_real_variables` give the identical run, checked below).

The coupling, step k from t_k to t_k+1 = t_k + h (h = 1 ms):

    (a) Gauss-Seidel, FMU first:  FMU inputs := chassis state(t_k); fmi2DoStep; torques(t_k+1)
        := FMU outputs; chassis.step(h, torques(t_k+1)).
    (b) Jacobi (libcosim's fixed-step master): both slaves step from the values exchanged at t_k;
        FMU inputs := chassis state(t_k), chassis inputs := torques(t_k); both fmi2DoStep; then the
        outputs at t_k+1 are transferred for the next step.

The FMU sees the same chassis state in both; the chassis integrates [t_k, t_k+1] with the FMU's
torques at t_k+1 in (a) and at t_k in (b): one communication step (1 ms) of delay on the torque
path in (b), none on the wheel-speed path. Also, libcosim hands each slave the step size
h_k = double(t_k+1) - double(t_k) from its integer-nanosecond clock, which differs from 0.001 by
an ulp at some steps.

1. Exact identity where the coupling is identical: (a)'s own loop, run with a chassis that holds
   the torques for one step and steps with libcosim's h_k (JacobiChassis, patched into
   cosim.loop for the run), reproduces (b) bit for bit, every column, every step - so (b)
   differs from (a) by the coupling and nothing else (no lost start value, sign or unit).
2. (a) vs (b), tolerance derived from that delay: delaying the torque by h shifts the car's
   response by about one step, so the speed differs by about h |ax| (checked: vx_b(t_k) is 4 to 10
   times closer to vx_a(t_k-1) than to vx_a(t_k)); measured 0.97 and 1.06 h max|ax|; asserted
   |vx_b - vx_a| <= 1.5 h max|ax| (margin for the closed loops) and <= 0.5 % of the top speed
   (measured 0.043 % and 0.019 %). The wheel torques differ by what the delay changes in the loops
   that feed back wheel speed (driveshaft damping, slip control on the slipping wheels): measured
   up to 4.6 % of the run's peak torque (front wheels of the AWD 1x1 ramp, slip-controlled at up
   to 18 % slip, where the controller engages and releases within the first 0.3 s; the faster the
   loop, the more one step of delay changes it: 1.4 % with the report's single 0.1 s filter in the
   loop instead of Arbitration.TauSlipControl = 0.02 s), asserted 6 % of the peak; in the
   cornering case the yaw rate within 1 % of its peak (measured 0.04 %).
"""

import dataclasses
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description

import cosim.loop as cosim_a
from cosim import Chassis, FmuHandle, load_maneuver, run_maneuver
from cosim.chassis_fmu import build_chassis_fmu, connections, run_maneuver_libcosim, ssd_text
from cosim.chassis_fmu.libcosim import STEP_NS

WHEELS = ("FL", "FR", "RL", "RR")
H = 1e-3

# (maneuver file, run, duration s): the straight-line ramp to 100 % pedal with the passive 40:60
# split on AWD 1x1 (slip control on), and the low-speed cornering with torque vectoring on, 2x2
CASES = [
    ("5211_split_awd1x1.toml", "passive", 3.0),
    ("5221_tv_low_speed.toml", "with", 6.0),
]


@pytest.fixture(scope="session")
def chassis_fmu(tmp_path_factory):
    return build_chassis_fmu(tmp_path_factory.mktemp("chassis_fmu"))


@pytest.fixture(scope="module")
def evp(fmu_path):
    return FmuHandle(fmu_path)


class JacobiChassis(Chassis):
    """cosim.Chassis stepped the way libcosim steps the chassis FMU: with the torques given one
    step earlier (the FMU's outputs after initialization, 0, at the first step) and the step size
    h_k = t_k+1 - t_k of libcosim's nanosecond clock."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._held = (0.0, 0.0, 0.0, 0.0)
        self._k = 0

    def step(self, dt, torques, steering_wheel_angle=0.0):
        held, self._held = self._held, tuple(torques)
        k, self._k = self._k, self._k + 1
        h = ((k + 1) * STEP_NS) / 1e9 - (k * STEP_NS) / 1e9
        return super().step(h, held, steering_wheel_angle)


def run_jacobi(man, evp, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(cosim_a, "Chassis", JacobiChassis)
        return run_maneuver(man, evp)


def maneuver(path, run, duration):
    return dataclasses.replace(load_maneuver(path)[run], duration=duration)


# ------------------------------------------------------------------------------------------ the FMU


def test_chassis_fmu_interface_matches_the_system(chassis_fmu, variables, fmu_path):
    """The built FMU passes `fmpy validate` (cosim.chassis_fmu adds the ModelStructure pythonfmu 0.7.0
    leaves out); every connection of SystemStructure.ssd is an output of one FMU to an input of
    the other, both Real."""
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(chassis_fmu)) == []
    cv = {v.name: v for v in read_model_description(str(chassis_fmu), validate=False).modelVariables}
    fmus = {"propulsion": variables, "chassis": cv}
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    root = ET.fromstring(ssd_text(fmu_path))
    conns = [
        (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        for c in root.iterfind(".//ssd:Connection", ns)
    ]
    conn = connections(variables)
    want = [("propulsion", a, "chassis", b) for a, b in conn["propulsion->chassis"]]
    want += [("chassis", a, "propulsion", b) for a, b in conn["chassis->propulsion"]]
    assert sorted(conns) == sorted(want)
    for e0, c0, e1, c1 in conns:
        assert (fmus[e0][c0].causality, fmus[e0][c0].type) == ("output", "Real"), (e0, c0)
        assert (fmus[e1][c1].causality, fmus[e1][c1].type) == ("input", "Real"), (e1, c1)
    # every EvPropulsion input the chassis provides is connected
    for n in ["Vehicle.vx", "Vehicle.YawRate", "Vehicle.vy"] + [f"PT.W{p}.rotv" for p in WHEELS]:
        if n in variables:
            assert ("chassis", n, "propulsion", n) in conns
    assert {"Maneuver", "Run", "Driver.SteeringWheelAngle"} <= set(cv)


def test_ssp_and_api_connections_give_the_same_run(chassis_fmu, fmu_path):
    man = maneuver("5211_split_awd1x1.toml", "active", 0.3)
    r1 = run_maneuver_libcosim(man, fmu_path, chassis_fmu, ssp=True)
    r2 = run_maneuver_libcosim(man, fmu_path, chassis_fmu, ssp=False)
    assert r1.status == r2.status == "ok", (r1.status, r2.status)
    assert r1.cols == r2.cols
    np.testing.assert_array_equal(r1.data, r2.data)
    assert r1["PT.WRL.Trq_Drive"][-1] > 1.0  # the run drove


# ------------------------------------------------------------------------------------------ (a) vs (b)


@pytest.fixture(scope="module", params=CASES, ids=[f"{c[0][:4]}-{c[1]}" for c in CASES])
def runs(request, chassis_fmu, fmu_path, evp):
    path, run, duration = request.param
    man = maneuver(path, run, duration)
    b = run_maneuver_libcosim(man, fmu_path, chassis_fmu)
    a = run_maneuver(man, evp)
    mp = pytest.MonkeyPatch()
    try:
        j = run_jacobi(man, evp, mp)
    finally:
        mp.undo()
    for r in (a, b, j):
        assert r.status == "ok", f"{r.case}:{r.run}: {r.status}"
        assert len(r.t) == man.n_steps + 1
    print(f"\n{man.case}:{man.run} {duration} s: wall (a) {a.wall_time:.1f} s, (b) {b.wall_time:.1f} s")
    return man, a, b, j


def test_b_is_a_with_jacobi_coupling_bit_for_bit(runs):
    """(b) = (a)'s loop with the chassis one torque step behind and libcosim's step sizes."""
    _man, _a, b, j = runs
    common = [c for c in b.cols if c in j.cols]
    fmu_cols = [c for c in common if c in cosim_a.FMU_OUTPUTS]
    assert len(fmu_cols) >= 20 and "vx" in common and "PT.WRR.Trq_Drive" in common
    diff = {}
    for c in common:
        first = 1 if c in fmu_cols else 0  # libcosim initializes in its first step: no t = 0 outputs
        if not np.array_equal(b[c][first:], j[c][first:]):
            k = first + int(np.nonzero(b[c][first:] != j[c][first:])[0][0])
            diff[c] = (k, b[c][k], j[c][k])
    assert diff == {}, f"(b) and Jacobi (a) differ (column: first row, b, a): {diff}"


def test_b_chassis_gets_the_torques_one_step_late(runs):
    """The delay itself, seen in (b): the torque the chassis integrated over [t_k, t_k+1] is the
    FMU's output at t_k (at the first step: the FMU's output after initialization, 0 - the same
    as (a)'s row 0)."""
    _man, a, b, _ = runs
    for p in WHEELS:
        applied, out = b[f"trq_applied.{p}"], b[f"PT.W{p}.Trq_Drive"]
        assert applied[1] == 0.0 == a[f"PT.W{p}.Trq_Drive"][0]
        np.testing.assert_array_equal(applied[2:], out[1:-1])


def test_a_and_b_agree_within_the_coupling_tolerance(runs):
    man, a, b, _ = runs
    k = slice(1, None)
    # the run did what the case is about
    assert a["vx"][-1] > 10.0
    if man.steering(man.duration) != 0.0:
        assert a["yaw_rate"].max() > 0.05
        assert np.abs(a["TM.L2R.Rear"] - 0.5).max() > 0.005  # torque vectoring acted
    # vehicle speed: one step of response shift, ~ h |ax|
    dvx = np.abs(b["vx"][k] - a["vx"][k]).max()
    ax_max = np.abs(a["ax"][k]).max()
    assert dvx <= 1.5 * H * ax_max, (dvx, H * ax_max)
    assert dvx <= 0.005 * a["vx"].max()
    # the shift: (b) at t_k is closer to (a) at t_k-1 than to (a) at t_k
    assert np.abs(b["vx"][2:] - a["vx"][1:-1]).max() < 0.5 * dvx
    # wheel torques, per wheel, relative to the run's peak
    for p in WHEELS:
        ta, tb = a[f"PT.W{p}.Trq_Drive"][k], b[f"PT.W{p}.Trq_Drive"][k]
        peak = np.abs(ta).max()
        assert peak > 50.0
        assert np.abs(tb - ta).max() <= 0.06 * peak, (p, np.abs(tb - ta).max() / peak)
    # yaw rate, when cornering (straight ahead it is a few mrad/s of model asymmetry)
    if man.steering(man.duration) != 0.0:
        peak = np.abs(a["yaw_rate"][k]).max()
        assert np.abs(b["yaw_rate"][k] - a["yaw_rate"][k]).max() <= 0.01 * peak
    assert all(math.isfinite(v) for v in b.data[1:].ravel())
