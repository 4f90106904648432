"""Slip-control figures of a maneuver Result, shared by the tests and `make demo`: which wheels run
on the low-mu patch, the allowed slip band, and how far above it the slip stays."""

import pathlib
import tomllib

import numpy as np

WHEELS = ("FL", "FR", "RL", "RR")

with open(pathlib.Path(__file__).resolve().parents[2] / "params" / "default.toml", "rb") as _f:
    _DEFAULTS = tomllib.load(_f)


def low_mu_wheels(r):
    """The wheels that meet the patch (mu below 0.5) somewhere in the run, in FL, FR, RL, RR order."""
    return [p for p in WHEELS if r[f"mu.{p}"].min() < 0.5]


def allowed_slip(r):
    """Allowed slip per sample, as the FMU computes it: Slip_threshold + SC.MaxSlipError x pedal,
    with the run's own values where its maneuver file sets them."""
    threshold = r.maneuver.fmu.get("Slip_threshold", _DEFAULTS["Slip_threshold"])
    max_error = r.maneuver.fmu.get("SC.MaxSlipError", _DEFAULTS["SC"]["MaxSlipError"])
    return threshold + max_error * np.clip(r["pedal"], 0.0, 1.0)


def on_patch_after(r, p, settle):
    """Samples on which wheel `p` is on the patch, from `settle` s after it first entered it."""
    on = r[f"mu.{p}"] < 0.5
    return on & (r.t >= r.t[np.argmax(on)] + settle)


def band_excess(r, settle):
    """Largest slip of the low-mu wheels above the allowed band, from `settle` s after each
    enters the patch until it leaves it."""
    allowed = allowed_slip(r)
    return max((r[f"TM.Slip.{p}"] - allowed)[on_patch_after(r, p, settle)].max() for p in low_mu_wheels(r))
