"""Where the harness finds the repository's files: the repository root (the directory that holds
this package), the parameter files and the packaged FMU.

FMU_PATH is `target/fmu/EvPropulsion.fmu` of the repository (built by `make fmu`), or the file the
environment variable EVPROPULSION_FMU names.
"""

import os
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PARAMS_DIR = ROOT / "params"
DEFAULT_FMU = ROOT / "target" / "fmu" / "EvPropulsion.fmu"
FMU_PATH = pathlib.Path(os.environ.get("EVPROPULSION_FMU", DEFAULT_FMU))
