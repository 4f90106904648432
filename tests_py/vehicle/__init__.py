"""Vehicle side of the maneuver tests: the third-party CommonRoad multi-body chassis driven by
the FMU's wheel torques (`chassis`), the fmpy co-simulation loop (`cosim`) and the maneuver files
of `tests_py/maneuvers/` (`maneuver`).

    from vehicle import Chassis, Road, load_maneuver, run_maneuver
"""

from .chassis import Chassis, ChassisState, Road, SpinOut, fmu_vehicle_params
from .cosim import FmuHandle, Result, run_cases, run_maneuver
from .maneuver import Maneuver, load_maneuver, maneuver_files

__all__ = [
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
