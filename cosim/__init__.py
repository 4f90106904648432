"""The Python co-simulation harness of the EvPropulsion FMU: the third-party CommonRoad multi-body
chassis driven by the FMU's wheel torques (`chassis`), the fmpy co-simulation loop (`loop`), the
maneuver files of `cosim/maneuvers/` (`maneuver`) and their metrics (`metrics`); the drive cycles'
speed-following driver (`driver`, traces in `cosim/cycles/`) and energy figures (`cycle`); the chassis as a
co-simulation FMU of its own in libcosim (`chassis_fmu`); where the repository's files are
(`paths`: the FMU, `EVPROPULSION_FMU` to use another one).

    from cosim import Chassis, Road, load_maneuver, run_maneuver

Programs, run from the repository root: `python -m cosim.demo` (`make demo`), `python -m cosim.cycle`
(`make cycles`), `python -m cosim.maps`
(`make maps`), `python -m cosim.memcheck_fmpy` (part of `make memcheck`).
"""

from .chassis import WHEELS, Chassis, ChassisState, Road, SpinOut, fmu_vehicle_params
from .loop import FmuHandle, Result, run_cases, run_maneuver
from .maneuver import Maneuver, load_maneuver, maneuver_files

__all__ = [
    "WHEELS",
    "Chassis",
    "ChassisState",
    "FmuHandle",
    "Maneuver",
    "Result",
    "Road",
    "SpinOut",
    "fmu_vehicle_params",
    "load_maneuver",
    "maneuver_files",
    "run_cases",
    "run_maneuver",
]
