"""fmpy run of the packaged FMU for `make memcheck` (its third part, after tests/host.rs and
tests/fuzz_calls.rs): run under valgrind, it must report no memory error and no definitely lost
block. A program, not a pytest module: the Makefile runs it as `python -m cosim.memcheck_fmpy`.

What it does: two instances alive at once (one of them freed early), every layout, the internal
chain and external requests, rejected calls (NaN input, out-of-range parameter, illegal order,
unknown value reference, bad ParamsFile) whose messages go through fmpy's logger, out-of-range
inputs (clamped with a warning), strings read back, reset and rerun, fmpy.simulate_fmu.
"""

import shutil
import sys
import tempfile

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from .chassis import WHEELS
from .paths import FMU_PATH as FMU

LAYOUTS = ("default.toml", "rwd.toml", "fwd.toml", "awd_1x1.toml", "awd_2x2.toml", "trimotor_1f2r.toml")
H = 1e-3

def expect_error(call, *args):
    try:
        call(*args)
    except FMICallException as e:
        assert e.status == 3, e.status
        return
    raise AssertionError(f"{call.__name__}{args} did not fail")


def run(slave, vr, layout, external, steps):
    slave.setString([vr["ParamsFile"]], [layout])
    expect_error(slave.setString, [vr["ParamsFile"]], ["nope.toml"])
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setBoolean([vr["TorqueRequest.External"]], [external])
    expect_error(slave.setReal, [vr["PTparams.RearAxle.Motor.J_EM"]], [-1.0])
    slave.exitInitializationMode()
    outs = [vr[f"PT.W{p}.Trq_Drive"] for p in WHEELS] + [vr["Battery.Power"], vr["PT.Trq_Supp2Bdy1.y"]]
    wheels = [vr[f"PT.W{p}.rotv"] for p in WHEELS]
    reqs = [vr[f"TorqueRequest.{p}"] for p in WHEELS]
    for k in range(steps):
        w = 10.0 + 0.01 * k
        slave.setReal(wheels, [w, w, w, w])
        slave.setReal([vr["Driver.GasPedal"], vr["Vehicle.vx"]], [0.3 + 0.6 * (k % 100) / 100, w * 0.344])
        slave.setReal(reqs, [300.0, 250.0, 200.0, 150.0])
        if k % 50 == 0:
            expect_error(slave.setReal, [vr["Driver.GasPedal"]], [float("nan")])
            slave.setReal([vr["Driver.GasPedal"]], [1.5])  # clamped, warning
            expect_error(slave.getReal, [999_999])
            expect_error(slave.enterInitializationMode)
        slave.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        y = slave.getReal(outs)
        assert all(abs(x) < 1e9 for x in y), y
    assert slave.getString([vr["ParamsFile"]]) == [layout.encode()]
    slave.terminate()
    expect_error(slave.doStep, steps * H, H)


def main():
    md = read_model_description(str(FMU))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = tempfile.mkdtemp(prefix="evp_memcheck_")
    try:
        extract(str(FMU), d)
        slaves = []
        for name in ("a", "b"):
            s = FMU2Slave(
                guid=md.guid,
                unzipDirectory=d,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=name,
            )
            s.instantiate(loggingOn=False)  # errors and warnings are still logged
            slaves.append(s)
        a, b = slaves
        run(b, vr, "rwd.toml", False, 100)
        b.freeInstance()
        for i, layout in enumerate(LAYOUTS):
            run(a, vr, layout, i % 2 == 0, 300)
            a.reset()
        a.freeInstance()
        del a, b, slaves
    finally:
        shutil.rmtree(d, ignore_errors=True)
    r = simulate_fmu(
        str(FMU),
        stop_time=0.5,
        output_interval=H,
        start_values={"ParamsFile": "awd_2x2.toml", "Driver.GasPedal": 0.5, "Vehicle.vx": 10.0},
        output=["PT.WFL.Trq_Drive", "Battery.Power"],
    )
    assert len(r) > 100
    print(f"memcheck_fmpy: ok ({len(r)} rows from simulate_fmu)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
