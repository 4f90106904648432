"""Slip-control figures of a maneuver Result, shared by the tests and `make demo`: which wheels run
on the low-mu patch, the allowed slip band, how far above it the slip stays, and per engagement of
the controller how fast the slip settles into the band and how far it overshoots (limit cycle)."""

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


# ------------------------------------------------------------------------------------ limit cycle

SETTLE_BAND = 0.03  # slip within the allowed slip +/- this counts as settled
SETTLE_MAX_S = 0.3  # criterion: settled within 0.3 s of the engagement
OVERSHOOT_MAX = 0.1  # criterion: at most 0.1 above the allowed slip after the engagement


def _regen_threshold(r):
    return r.maneuver.fmu.get("SC.RegenSlipThreshold", _DEFAULTS.get("SC", {}).get("RegenSlipThreshold", 0.08))


def engagement_episodes(r, p, gap=0.5):
    """Slip-control episodes of wheel `p`: (i0, i1) sample ranges from an engagement
    (TM.SlipControl.<p> != -1 exactly; a regeneration-limited torque is negative, so not >= 0)
    to the last engaged sample, releases shorter than `gap` s merged in (a limit cycle that releases
    and re-engages is one episode). An episode also ends where the friction under the wheel
    changes (it leaves the patch) and at the end of the run."""
    engaged = r[f"TM.SlipControl.{p}"] != -1.0
    engaged[0] = False  # row 0: the outputs after initialization
    idx = np.flatnonzero(engaged)
    if idx.size == 0:
        return []
    n_gap = max(1, round(gap / r.maneuver.dt))
    out = []
    start = prev = idx[0]
    for i in idx[1:]:
        if i - prev > n_gap:
            out.append((start, prev))
            start = i
        prev = i
    out.append((start, prev))
    mu = r[f"mu.{p}"]
    clipped = []
    for i0, i1 in out:
        change = np.flatnonzero(mu[i0 : i1 + 1] != mu[i0])
        clipped.append((i0, i0 + change[0] - 1 if change.size else i1))
    return clipped


def one_motor_axles(r):
    """The axles ("F", "R") of the run's layout that have one motor (an open differential: one
    slip controller acts on the axle, on its larger slip), from the layout file and the run's
    [fmu] overrides."""
    with open(pathlib.Path(__file__).resolve().parents[2] / "params" / r.maneuver.layout, "rb") as f:
        layout = tomllib.load(f)
    out = []
    for ax, name in (("F", "FrontAxle"), ("R", "RearAxle")):
        n = layout.get("PTparams", {}).get(name, {}).get("N_motor", _DEFAULTS["PTparams"][name]["N_motor"])
        n = r.maneuver.fmu.get(f"PTparams.{name}.N_motor", n)
        if n == 1:
            out.append(ax)
    return out


def settling(r, band=SETTLE_BAND, gap=0.5):
    """Per engagement episode of every wheel: how long the slip takes to settle and how far it
    overshoots. A traction episode (slip > 0 at the engagement) is measured against the allowed
    slip (allowed_slip), a braking one (slip < 0, regeneration) against -SC.RegenSlipThreshold,
    mirrored. Settled: from then to the end of the episode the slip never exceeds the target by
    more than `band`, and, while the controller is engaged, is never more than `band` below it
    (released below the target is fine: the driver asks for less than the grip).
    Returns a list of dicts: wheel, kind ("traction"/"braking"), t0, t1 (s), settle (s from t0 to
    one sample after the last violation; the whole episode if it never settles), overshoot (max
    slip above the target after t0, >= 0), hz (crossings of the target per second / 2 over the
    unsettled part: the limit cycle's frequency), slip_min, slip_max (TM.Slip, first 0.6 s)."""
    dt = r.maneuver.dt
    allowed = allowed_slip(r)
    shared = one_motor_axles(r)
    rows = []
    for p in WHEELS:
        slip = r[f"TM.Slip.{p}"]
        if p[0] in shared:
            # one controller per axle, on the wheel slipping most: the axle's slip of the larger
            # magnitude, reported once under the axle's name
            if p[1] == "R":
                continue
            other = r[f"TM.Slip.{p[0]}R"]
            slip = np.where(np.abs(slip) >= np.abs(other), slip, other)
        engaged = r[f"TM.SlipControl.{p}"] != -1.0
        for i0, i1 in engagement_episodes(r, p, gap):
            braking = slip[i0] < 0
            sl = -slip[i0 : i1 + 1] if braking else slip[i0 : i1 + 1]
            target = np.full(sl.size, _regen_threshold(r)) if braking else allowed[i0 : i1 + 1]
            err = sl - target
            bad = (err > band) | ((err < -band) & engaged[i0 : i1 + 1])
            viol = np.flatnonzero(bad)
            settle = 0.0 if viol.size == 0 else (viol[-1] + 1) * dt
            unsettled = err[: (viol[-1] + 1) if viol.size else 1]
            crossings = np.count_nonzero(np.diff(np.sign(unsettled)) != 0)
            first = slip[i0 : min(i1 + 1, i0 + round(0.6 / dt))]
            rows.append(
                dict(
                    wheel=p[0] if p[0] in shared else p,
                    kind="braking" if braking else "traction",
                    t0=float(r.t[i0]),
                    t1=float(r.t[i1]),
                    settle=float(settle),
                    overshoot=max(0.0, float(err.max())),
                    hz=float(crossings / 2 / max(unsettled.size * dt, dt)),
                    slip_min=float(first.min()),
                    slip_max=float(first.max()),
                )
            )
    return rows


def settles(rows, settle_max=SETTLE_MAX_S, overshoot_max=OVERSHOOT_MAX):
    """The episodes of `settling` that break the criterion (settled within settle_max s, at most
    overshoot_max above the target); [] = all fine."""
    return [e for e in rows if e["settle"] > settle_max or e["overshoot"] > overshoot_max]


def worst_episode(rows):
    """(longest settling time, largest overshoot) over the episodes, (0, 0) without any."""
    if not rows:
        return 0.0, 0.0
    return max(e["settle"] for e in rows), max(e["overshoot"] for e in rows)
