"""Figures of a maneuver Result, shared by the tests, `make demo` and `make campaign`: which wheels
run on the low-mu patch, the allowed slip band, how far above it the slip stays, and per engagement
of the controller how fast the slip settles into the band and how far it overshoots (limit cycle);
the yaw-rate figures of the torque-vectoring cases; and per maneuver kind the figures of one run
that the demo prints and a campaign writes (FIGURES, run_metrics)."""

import tomllib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .chassis import WHEELS
from .paths import PARAMS_DIR

with open(PARAMS_DIR / "default.toml", "rb") as _f:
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
    with open(PARAMS_DIR / r.maneuver.layout, "rb") as f:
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


# ------------------------------------------------------------------- yaw rate (torque vectoring)

G = 9.80665  # m/s^2, standard gravity (the FMU's g in TV.MuMax g / vx; the chassis uses 9.81)
# used only where neither the run, the FMU's model description nor params/default.toml give them
TV_FALLBACK = {"UndersteerGradient": 0.0, "MuMax": 1.0, "RefTimeConstant": 0.0}


def run_parameter(r, name, fallback=None):
    """A parameter of the run by FMI name: the maneuver's [fmu] table, else what the run recorded
    from the FMU (Result.parameters: the model description's start value, or the chassis's vehicle
    parameters the harness set), else params/default.toml, else `fallback`."""
    if name in r.maneuver.fmu:
        return r.maneuver.fmu[name]
    params = getattr(r, "parameters", None) or {}
    if name in params:
        return params[name]
    node = _DEFAULTS
    for part in name.split("."):
        if not isinstance(node, dict) or part not in node:
            node = None
            break
        node = node[part]
    if node is not None and not isinstance(node, dict):
        return node
    if fallback is None:
        raise KeyError(name)
    return fallback


def tv_parameter(r, name):
    """TV.<name> of the run (run_parameter, with TV_FALLBACK as the last resort). An FMU with the
    closed loop (TV.YawRateRef) that lacks the parameter does not have what it sets: then the
    fallback (no lag, ...), not params/default.toml, which may be ahead of the FMU."""
    full = f"TV.{name}"
    params = getattr(r, "parameters", None) or {}
    if full not in r.maneuver.fmu and full not in params and "TV.YawRateRef" in r and params:
        return float(TV_FALLBACK[name])
    return float(run_parameter(r, full, TV_FALLBACK.get(name)))


def yaw_rate_reference_formula(vx, swa, steering_ratio, wheelbase, k_us, mu_max):
    """The closed-loop vectoring's reference yaw rate (rad/s, + left): vx delta / (L + K_us vx^2),
    delta = SWA / steering ratio (road-wheel angle), limited to |r| <= mu_max g / |vx|; 0 at vx = 0."""
    vx = np.asarray(vx, float)
    delta = np.asarray(swa, float) / steering_ratio
    r = vx * delta / (wheelbase + k_us * vx * vx)
    lim = mu_max * G / np.maximum(np.abs(vx), 1e-9)
    return np.clip(r, -lim, lim)


def wheelbase_of(r):
    return float(run_parameter(r, "VehicleParams.Wheelbase", _chassis_wheelbase(r)))


def _chassis_wheelbase(r):
    from .chassis import load_parameters

    p = load_parameters(r.maneuver.parameter_set)
    return p.a + p.b


def is_closed_loop(r):
    """Whether the run has the closed loop on (TV_active and TV_closed_loop)."""
    on = [run_parameter(r, n, False) for n in ("TV_active", "TV_closed_loop")]
    return all(v in (True, 1, 1.0, "true") for v in on)


def yaw_rate_reference(r, source="auto", lag=None):
    """Per sample the reference yaw rate of the run.

    source "fmu": the FMU's TV.YawRateRef. "formula": yaw_rate_reference_formula with the run's
    parameters (TV.UndersteerGradient, TV.MuMax, VehicleParams.Wheelbase, the steering ratio),
    through the first-order lag TV.RefTimeConstant when `lag` (default: in a closed-loop run,
    where the FMU reports the lagged reference its controller follows; with the loop off it
    reports the steady-state one), discretized as the FMU does (backward Euler per 1 ms tick,
    starting at the first tick's value, restarted below TV.SpeedDeadBand), and shifted by one
    sample as the FMU's outputs are (the output at t_k+1 comes from the inputs at t_k). "auto"
    (the figures): the FMU's output in a closed-loop run, else the lagged formula, i.e. the same
    dynamic reference the closed loop would follow, so every run is measured against the same."""
    if source == "fmu" or (source == "auto" and is_closed_loop(r) and "TV.YawRateRef" in r):
        return r["TV.YawRateRef"]
    if source == "auto":
        lag = True
    if lag is None:
        lag = is_closed_loop(r)
    ref = yaw_rate_reference_formula(
        r["vx"], r["swa"], r.maneuver.steering_ratio, wheelbase_of(r),
        tv_parameter(r, "UndersteerGradient"), tv_parameter(r, "MuMax"),
    )  # fmt: skip
    tau = tv_parameter(r, "RefTimeConstant") if lag else 0.0
    if tau > 0.0:
        a = r.maneuver.dt / (tau + r.maneuver.dt)
        below = r["vx"] * 3.6 <= float(run_parameter(r, "TV.SpeedDeadBand", 16.0))
        out = np.empty_like(ref)
        y = None
        for i, u in enumerate(ref):
            y = None if below[i] else (u if y is None else y + a * (u - y))
            out[i] = u if y is None else y
        ref = out
    return np.concatenate(([0.0], ref[:-1]))


def steer_start(r):
    """Time (s) at which the steering wheel first leaves 0."""
    moving = np.abs(r["swa"]) > 1e-9
    return float(r.t[np.argmax(moving)]) if moving.any() else float(r.t[-1])


def yaw_rate_rms_error(r, skip=1.0, t_end=None, source="auto"):
    """RMS of yaw rate - reference (rad/s, yaw_rate_reference(r, source)) from `skip` s after the
    steering starts to t_end (default: the end of the run)."""
    ref = yaw_rate_reference(r, source)
    t0 = steer_start(r) + skip
    k = (r.t >= t0) & (r.t <= (r.t[-1] if t_end is None else t_end))
    return float(np.sqrt(np.mean((r["yaw_rate"][k] - ref[k]) ** 2)))


def step_response(r, band=0.05, ss_window=0.5):
    """Yaw-rate response to a steering step held to the end of the run: steady state (mean over the
    last ss_window s), peak, overshoot = peak / steady - 1, t_peak and settling time (s from the
    start of the step until the yaw rate stays within +/- band x steady), all in the direction of
    the final steering angle."""
    sign = np.sign(r["swa"][-1]) or 1.0
    y = sign * r["yaw_rate"]
    t0 = steer_start(r)
    k = r.t >= t0
    ss = float(np.mean(y[r.t >= r.t[-1] - ss_window]))
    i_peak = int(np.argmax(np.where(k, y, -np.inf)))
    out = np.flatnonzero(k & (np.abs(y - ss) > band * abs(ss)))
    settle = float(r.t[out[-1]] + r.maneuver.dt - t0) if out.size else 0.0
    return {
        "steady": ss,
        "peak": float(y[i_peak]),
        "t_peak": float(r.t[i_peak] - t0),
        "overshoot": float(y[i_peak] / ss - 1.0),
        "settle": settle,
    }


def sine_with_dwell(r):
    """FMVSS 126 figures of a sine-with-dwell run (the first [[steering.sine]] with a dwell):
    beginning (bos) and completion of steer (cos = bos + 1/hz + dwell), the first yaw-rate peak
    after the steering wheel changes sign (psi_peak, in the direction of the second steering peak),
    the ratios yaw rate / psi_peak at cos + 1.0 s and cos + 1.75 s (S5.2.1 <= 0.35, S5.2.2 <= 0.20;
    NaN when the run ended before) and the lateral displacement of the centre of gravity 1.07 s
    after bos, along the first steering direction, from the path at bos (S5.3: >= 1.83 m)."""
    sines = [s for s in r.maneuver.raw["steering"].get("sine", []) if s.get("dwell", 0.0) > 0.0]
    s = sines[0]
    bos, hz, dwell, amp = s["t_start"], s["hz"], s["dwell"], s["amplitude"]
    cos_ = bos + 1.0 / hz + dwell
    sign2 = -np.sign(amp)
    y = sign2 * r["yaw_rate"]
    k = (r.t >= bos + 0.5 / hz) & (r.t <= cos_)
    peak = float(y[k].max()) if k.any() else float("nan")

    def ratio(dt):
        t = cos_ + dt
        return float(r.at("yaw_rate", t) * sign2 / peak) if t <= r.t[-1] + 1e-9 else float("nan")

    lat = float("nan")
    if bos + 1.07 <= r.t[-1]:
        psi0 = r.at("yaw", bos)
        dx, dy = r.at("x", bos + 1.07) - r.at("x", bos), r.at("y", bos + 1.07) - r.at("y", bos)
        lat = float(np.sign(amp) * (-np.sin(psi0) * dx + np.cos(psi0) * dy))
    return {
        "bos": bos,
        "cos": cos_,
        "psi_peak": peak,
        "ratio_1s": ratio(1.0),
        "ratio_175s": ratio(1.75),
        "lateral_107": lat,
    }


def within_mu_limit(r, t_from=None):
    """How close the run comes to the friction limit, from t_from (default: the start of the steer)
    while vx > 1 m/s: (max |yaw rate| / (TV.MuMax g / vx), max |vx r| / (mu g)) with mu the lowest
    road friction under the four wheels at each sample. Both at most about 1 in a controlled turn."""
    t0 = steer_start(r) if t_from is None else t_from
    vx, yr = r["vx"], r["yaw_rate"]
    k = (r.t >= t0) & (vx > 1.0)
    mu = np.min([r[f"mu.{p}"] for p in WHEELS], axis=0)
    yaw = np.abs(yr[k]) / (tv_parameter(r, "MuMax") * G / vx[k])
    ay = np.abs(vx[k] * yr[k]) / (mu[k] * G)
    return float(yaw.max()), float(ay.max())


def torque_difference(r, axle=None):
    """Right minus left wheel drive torque (N m) per sample, of one axle ("F", "R") or summed."""
    axles = (axle,) if axle else ("F", "R")
    return sum(r[f"PT.W{a}R.Trq_Drive"] - r[f"PT.W{a}L.Trq_Drive"] for a in axles)


def moment_torque_difference(r):
    """The right-minus-left torque difference TV.YawMomentRequest asks: M 2 R / track (N m)."""
    R = float(run_parameter(r, "VehicleParams.WheelRadius"))
    track = float(run_parameter(r, "VehicleParams.TrackWidth"))
    return r["TV.YawMomentRequest"] * 2.0 * R / track


def max_sideslip(r):
    """Largest |sideslip angle| atan(vy / vx) of the run (deg), while vx > 1 m/s."""
    k = r["vx"] > 1.0
    return float(np.degrees(np.abs(np.arctan2(r["vy"][k], r["vx"][k]))).max()) if k.any() else 0.0


# Runs that end early by design: the feature under test is off (slip control, the closed-loop
# torque vectoring), so the car spins; `make demo` accepts these.
EXPECTED_SPIN_OUT = {
    ("5212a_split_awd2x2", "active_sc_off"),
    ("x1_tight_turn_launch_awd2x2", "low_mu_sc_off"),
    # beyond the limit without the closed loop (see the files)
    ("x5_sine_dwell_awd2x2", "open_loop"),
    ("x7_ramp_to_limit_awd2x2", "tv_off"),
    ("x7_ramp_to_limit_awd2x2", "open_loop"),
}


# ------------------------------------------------------------------ the figures of one run, by kind
#
# What `make demo` prints for a case and `make campaign` writes per run come from these tables: per
# maneuver kind (the file's `plot`), the figures of one run. `key` is the campaign's column name,
# `label` and `fmt` the demo's row; `fn(Result)` gives a number (a text for a few), or a tuple when
# `key` is a tuple (one row in the demo, one column each in a campaign).

KMH = 3.6


@dataclass(frozen=True)
class Figure:
    key: str | tuple
    label: str
    fn: Callable
    fmt: str = "{:.1f}"
    needs: str | None = None  # an output the FMU must have (the demo leaves the row out without it)

    def keys(self):
        return self.key if isinstance(self.key, tuple) else (self.key,)

    def format(self, value):
        return self.fmt.format(*value) if isinstance(self.key, tuple) else self.fmt.format(value)


def value_at(r, name, t):
    """Column `name` at time t (nearest sample); NaN when the run ended before t."""
    return float(r.at(name, t)) if t <= r.t[-1] + 0.5 * r.maneuver.dt else float("nan")


def wheel_radius(r):
    from .chassis import load_parameters

    return load_parameters(r.maneuver.parameter_set).R_w


def v_end(r):
    return r["vx"][-1] * KMH


def worst_settling(r):
    """(longest settling time s, largest overshoot) of the run's slip-control episodes."""
    return worst_episode(settling(r))


def sc_engaged_pct(r, after=0.0):
    """Share of the samples after `after` s in which slip control acts, worst wheel (%)."""
    k = r.t > after
    return 100 * max(np.mean(r[f"TM.SlipControl.{p}"][k] != -1.0) for p in WHEELS)


def pedal_start(r):
    return r.t[np.argmax(r["pedal"] > 0)]


def demand_at_speed(r, kmh):
    """MCU.TorqueDemand (N m) where the (running maximum of the) speed first reaches `kmh`."""
    v = np.maximum.accumulate(r["vx"] * KMH)
    return np.interp(kmh, v, r["MCU.TorqueDemand"]) if v.max() >= kmh else float("nan")


def wheels_locked(r):
    """The wheels that turn slower than 5 % of vx above 3 m/s, "none" if none."""
    R = wheel_radius(r)
    locked = [p for p in WHEELS if np.any((r[f"w.{p}"] * R < 0.05 * r["vx"]) & (r["vx"] > 3.0))]
    return ",".join(locked) or "none"


_V_END = Figure("v_end_kmh", "v(end) [km/h]", v_end)
_SETTLE = Figure(
    ("slip_settle_s", "slip_overshoot"),
    "slip settles [s] / overshoot (worst engagement)",
    worst_settling,
    "{:.3f} / {:.3f}",
)
_YAW_END = Figure("yaw_rate_end_degs", "yaw rate at end [deg/s]", lambda r: np.degrees(r["yaw_rate"][-1]), "{:.2f}")
_YAW_COMMON = [
    Figure("max_sideslip_deg", "max |sideslip| [deg]", max_sideslip, "{:.1f}"),
    Figure(
        "max_yaw_moment_nm",
        "max |TV.YawMomentRequest| [N m]",
        lambda r: np.abs(r["TV.YawMomentRequest"]).max(),
        "{:.0f}",
    ),
    Figure("v_end_kmh", "v(end) [km/h]", v_end, "{:.1f}"),
]

FIGURES = {
    "mcu": [
        Figure("v_5s_kmh", "v(5 s) [km/h]", lambda r: value_at(r, "vx", 5.0) * KMH),
        Figure("v_max_kmh", "v max [km/h]", lambda r: r["vx"].max() * KMH),
        Figure("battery_power_max_kw", "Battery.Power max [kW]", lambda r: r["Battery.Power"].max() / 1e3),
        Figure("battery_power_min_kw", "Battery.Power min [kW]", lambda r: r["Battery.Power"].min() / 1e3),
        Figure(
            "torque_demand_min_nm", "TorqueDemand min (regen) [N m]", lambda r: r["MCU.TorqueDemand"].min(), "{:.0f}"
        ),
    ],
    "traction": [
        Figure("demand_at_10kmh_nm", "demand at 10 km/h [N m]", lambda r: demand_at_speed(r, 10.0), "{:.0f}"),
        _V_END,
    ],
    "split": [
        Figure(
            "f2r_front_at_peak_demand",
            "F2R.Front at peak demand",
            lambda r: r["TM.F2R.Front"][np.argmax(r["MCU.TorqueDemand"])],
            "{:.3f}",
        ),
        Figure(
            "front_share_rises_s",
            "front share rises at [s]",
            lambda r: r.t[np.argmax((r["TM.F2R.Front"] > 1e-3) & (r["MCU.TorqueDemand"] > 1))],
            "{:.3f}",
        ),
        Figure("peak_demand_nm", "peak demand [N m]", lambda r: r["MCU.TorqueDemand"].max(), "{:.0f}"),
        _V_END,
        _SETTLE,
    ],
    "tv": [
        Figure("l2r_front_end", "L2R.Front at end", lambda r: r["TM.L2R.Front"][-1], "{:.3f}"),
        _YAW_END,
        Figure(
            "outer_minus_inner_front_nm",
            "outer - inner torque, front, at end [N m]",
            lambda r: r["PT.WFR.Trq_Drive"][-1] - r["PT.WFL.Trq_Drive"][-1],
            "{:.1f}",
        ),
        Figure("peak_slip", "peak slip [-]", lambda r: max(r[f"TM.Slip.{p}"].max() for p in WHEELS), "{:.3f}"),
        _V_END,
    ],
    "turn": [  # (the demo pairs these of particular runs)
        Figure(
            "sc_engaged_pct",
            "SC engaged after the pedal, worst wheel [%]",
            lambda r: sc_engaged_pct(r, pedal_start(r)),
        ),
        _V_END,
        Figure(
            "slip_error_max",
            "max |TM.Slip - chassis slip| [-]",
            lambda r: max(np.abs(r[f"TM.Slip.{p}"][1:] - r[f"slip.{p}"][:-1]).max() for p in WHEELS),
            "{:.3f}",
        ),
        Figure("peak_chassis_slip", "peak slip [-]", lambda r: max(r[f"slip.{p}"].max() for p in WHEELS), "{:.3f}"),
        _SETTLE,
    ],
    "regen": [
        Figure(
            "peak_braking_slip",
            "peak braking slip (TM.Slip min) [-]",
            lambda r: min(r[f"TM.Slip.{p}"].min() for p in WHEELS),
            "{:.3f}",
        ),
        Figure("wheels_locked", "wheels locked (below 5 % of vx)", wheels_locked, "{}"),
        Figure(
            "torque_demand_min_nm", "TorqueDemand min (regen) [N m]", lambda r: r["MCU.TorqueDemand"].min(), "{:.0f}"
        ),
        Figure(
            "rear_share_regen_1s",
            "rear share of the regen torque at 1 s [-]",
            lambda r: value_at(r, "TM.F2R.Rear", 1.0),
            "{:.3f}",
        ),
        _YAW_END,
        _V_END,
    ],
    "slip": [
        Figure(
            "peak_slip_low_mu",
            "peak slip, low-mu wheels",
            lambda r: max(r[f"TM.Slip.{p}"].max() for p in low_mu_wheels(r)),
            "{:.3f}",
        ),
        Figure(
            "peak_slip_report",
            "peak slip, report's definition (wR - v)/v",
            lambda r: max(r[f"TM.SlipReport.{p}"].max() for p in low_mu_wheels(r)),
            "{:.3f}",
            needs="TM.SlipReport.FL",
        ),
        Figure(
            "peak_wheel_speed_low_mu",
            "peak wheel speed, low-mu wheels [rad/s]",
            lambda r: max(r[f"w.{p}"][r[f"mu.{p}"] < 0.5].max() for p in low_mu_wheels(r)),
        ),
        Figure(
            "band_excess_05s", "slip above the band 0.5 s into the patch [-]", lambda r: band_excess(r, 0.5), "{:.3f}"
        ),
        _SETTLE,
        Figure("v_12s_kmh", "v(12 s) [km/h]", lambda r: value_at(r, "vx", 12.0) * KMH),
        _V_END,
    ],
    "yaw_ramp": [
        Figure(
            "yaw_rate_rms_error",
            "RMS yaw-rate error vs TV.YawRateRef, from 1 s into the ramp [rad/s]",
            yaw_rate_rms_error,
            "{:.4f}",
        ),
        _YAW_END,
        *_YAW_COMMON,
    ],
    "yaw_step": [
        Figure(
            "yaw_overshoot_pct",
            "yaw-rate overshoot (peak / steady - 1) [%]",
            lambda r: 100 * step_response(r)["overshoot"],
            "{:.1f}",
        ),
        Figure(
            "yaw_settle_s", "settling time to +/-5 % from the step [s]", lambda r: step_response(r)["settle"], "{:.3f}"
        ),
        Figure(
            "yaw_steady_degs", "steady yaw rate [deg/s]", lambda r: np.degrees(step_response(r)["steady"]), "{:.2f}"
        ),
        *_YAW_COMMON,
    ],
    "yaw_sdw": [
        Figure(
            "yaw_peak_degs",
            "first yaw-rate peak after the sign change [deg/s]",
            lambda r: np.degrees(sine_with_dwell(r)["psi_peak"]),
            "{:.1f}",
        ),
        Figure(
            "ratio_1s",
            "yaw rate at COS + 1.0 s / peak (FMVSS <= 0.35)",
            lambda r: sine_with_dwell(r)["ratio_1s"],
            "{:.3f}",
        ),
        Figure(
            "ratio_175s",
            "yaw rate at COS + 1.75 s / peak (FMVSS <= 0.20)",
            lambda r: sine_with_dwell(r)["ratio_175s"],
            "{:.3f}",
        ),
        Figure(
            "lateral_107_m",
            "lateral displacement at BOS + 1.07 s [m] (>= 1.83)",
            lambda r: sine_with_dwell(r)["lateral_107"],
            "{:.2f}",
        ),
        *_YAW_COMMON,
    ],
    "yaw_mu": [
        Figure("yaw_mu_ratio", "max |r| / (TV.MuMax g / vx)", lambda r: within_mu_limit(r)[0], "{:.3f}"),
        Figure("ay_mu_ratio", "max |vx r| / (mu g)", lambda r: within_mu_limit(r)[1], "{:.3f}"),
        _YAW_END,
        *_YAW_COMMON,
    ],
    "brake": [
        Figure("stop_time_s", "time to 1 m/s [s]", lambda r: stop_figures(r)["t"], "{:.2f}"),
        Figure("stop_distance_m", "distance to 1 m/s [m]", lambda r: stop_figures(r)["s"], "{:.1f}"),
        Figure(
            "energy_recovered_kj", "energy recovered to 1 m/s [kJ]", lambda r: stop_figures(r)["recovered"] / 1e3,
            "{:.0f}", needs="Brake.RegenShare",
        ),
        Figure("min_braking_slip", "lowest wheel slip while braking [-]", lambda r: stop_figures(r)["slip"], "{:.3f}"),
        Figure("regen_share_mean", "mean Brake.RegenShare while braking", lambda r: stop_figures(r)["share"], "{:.2f}",
               needs="Brake.RegenShare"),
    ],
    "acc": [
        Figure("acc_min_gap_m", "smallest gap [m]", lambda r: float(r["gap"][:-1].min()), "{:.1f}"),
        Figure("acc_end_gap_m", "gap at end [m] (5 m + 1.5 s v)", lambda r: float(r["gap"][-2]), "{:.1f}"),
        Figure("acc_v_end_kmh", "v(end) [km/h] (lead at the end)", lambda r: r["vx"][-1] * KMH, "{:.1f}"),
        Figure(
            "acc_max_friction_nm",
            "largest friction-brake request, all wheels [N m]",
            lambda r: float(sum(r[f"Brake.W{p}.Trq_Req"] for p in WHEELS).max()),
            "{:.0f}",
            needs="Brake.RegenShare",
        ),
        Figure("acc_energy_kj", "Battery.Energy at end [kJ]", lambda r: r["Battery.Energy"][-1] / 1e3, "{:.0f}"),
    ],
}


def _cycle(r, key):
    from .cycle import analyse

    return analyse(r)[key]


FIGURES["cycle"] = [
    Figure("cycle_distance_km", "distance [km]", lambda r: _cycle(r, "distance_m") / 1e3, "{:.3f}"),
    Figure("cycle_wh_per_km", "consumption, battery terminals [Wh/km]", lambda r: _cycle(r, "wh_per_km"), "{:.1f}"),
    Figure(
        "cycle_recovered_share",
        "regeneration: energy into / out of the battery",
        lambda r: _cycle(r, "recovered_share"),
        "{:.3f}",
    ),
    Figure(
        ("cycle_tracking_rms_mps", "cycle_tracking_max_mps"),
        "speed error RMS / max [m/s] (EPA: 2 mph = 0.894)",
        lambda r: (_cycle(r, "tracking_rms_mps"), _cycle(r, "tracking_max_mps")),
        "{:.3f} / {:.3f}",
    ),
    Figure(
        ("cycle_soc_start", "cycle_soc_end"),
        "SOC start -> end",
        lambda r: (_cycle(r, "soc_start"), _cycle(r, "soc_end")),
        "{:.4f} -> {:.4f}",
    ),
    Figure(
        "cycle_pt_balance_pct",
        "terminal energy - wheel work - losses [% of terminal]",
        lambda r: 100 * _cycle(r, "pt_balance_error"),
        "{:+.3f}",
    ),
]


def stop_figures(r, v_end=1.0):
    """A brake-to-stop run up to the first sample below v_end (m/s): its time, distance, the energy
    the battery took back, the lowest wheel slip (braking: negative) and the mean regeneration share
    while the brake pedal is on."""
    vx = r["vx"]
    below = np.nonzero(vx < v_end)[0]
    k = int(below[0]) if below.size else len(vx) - 1
    on = r["brake_pedal"][:k] > 0.0
    share = float(np.mean(r["Brake.RegenShare"][:k][on])) if "Brake.RegenShare" in r and on.any() else float("nan")
    return {
        "t": float(r.t[k]),
        "s": float(r["s"][k]),
        "recovered": float(-r["Battery.Energy"][k]),
        "slip": float(min(r[f"slip.{p}"][:k].min() for p in WHEELS)),
        "share": share,
    }


def figures(kind):
    """The Figures of a maneuver kind (its file's `plot`); [] for a kind without any."""
    return FIGURES.get(kind, [])


def run_metrics(r):
    """{key: value} of one run: its kind's figures (the numbers `make demo` prints), a float (NaN
    where it cannot be computed, e.g. no low-mu wheel, or the run ended too early) or a text."""
    out = {}
    for f in figures(r.maneuver.plot):
        try:
            v = f.fn(r)
            vals = tuple(v) if isinstance(f.key, tuple) else (v,)
        except Exception:
            vals = (float("nan"),) * len(f.keys())
        for k, x in zip(f.keys(), vals, strict=True):
            out[k] = x if isinstance(x, str) else float(x)
    return out
