"""`make demo` (`python -m cosim.demo` from the repository root): the report's section-5 maneuvers
(5.1.1 main control unit, 5.2 complete vehicle) run through the packaged EvPropulsion FMU in closed
loop with the third-party CommonRoad multi-body chassis (cosim/chassis.py, fmpy FMU2Slave at 1 ms),
one data file per case in cosim/maneuvers/ (full durations; `make test` runs their [short] variants
with assertions).

Prints a table (case, metric, the two runs of the case, the report's value where it gives one),
writes one PNG per case in the style of the report's figures (wheel torques, slips, wheel and
vehicle speeds, split and L2R ratios over time) to out/report/ and an index page
out/report/index.html that shows them. Runs on 2 processes.
"""

import argparse
import html
import os
import pathlib
import sys
import time

import matplotlib
import numpy as np

matplotlib.use("Agg")  # before pyplot: no display needed
import matplotlib.pyplot as plt

from . import WHEELS, load_maneuver, maneuver_files, run_cases
from .chassis import load_parameters
from .metrics import (
    EXPECTED_SPIN_OUT,
    band_excess,
    low_mu_wheels,
    max_sideslip,
    moment_torque_difference,
    settling,
    sine_with_dwell,
    step_response,
    torque_difference,
    within_mu_limit,
    worst_episode,
    yaw_rate_reference,
    yaw_rate_rms_error,
)
from .paths import FMU_PATH, ROOT

KMH = 3.6
# what the report says in numbers (section 5), by case and metric
REPORT = {
    ("5211_split_awd1x1", "front share rises at [s]"): "~0.3 (active)",
    ("5231_split_mu_awd2x2", "peak wheel speed, low-mu wheels [rad/s]"): "~90 / ~60 (RL)",
    ("5231_split_mu_awd2x2", "v(12 s) [km/h]"): "~18 (without)",
    ("5231_split_mu_awd2x2", "peak slip, report's definition (wR - v)/v"): "0.9 / 0.3",
    ("5233_gradient_split_mu_awd2x2", "peak slip, report's definition (wR - v)/v"): "2.3 / 1.5",
}


# ------------------------------------------------------------------------------------ metrics


def wheel_radius(r):
    return load_parameters(r.maneuver.parameter_set).R_w


def metrics(case, runs):
    """[(metric, value of run A, value of run B)] for a case; runs = {name: Result}."""
    names = list(runs)
    rows = []

    def both(label, f, fmt="{:.1f}"):
        vals = []
        for n in names[:2]:
            try:
                vals.append(fmt.format(f(runs[n])))
            except Exception:
                vals.append("-")
        rows.append((label, *vals))

    def pair(label, a, b, f, fmt="{:.1f}"):
        vals = []
        for n in (a, b):
            try:
                vals.append(fmt.format(f(runs[n])))
            except Exception:
                vals.append("-")
        rows.append((label, *vals))

    def more(label, f, fmt="{:.1f}"):
        """The runs after the first two, one row each (the table has two run columns)."""
        for n in names[2:]:
            try:
                v = fmt.format(f(runs[n]))
            except Exception:
                v = "-"
            rows.append((f"{n}: {label}", v, ""))

    def all_runs(label, f, fmt="{:.1f}"):
        both(label, f, fmt)
        more(label, f, fmt)

    def settle(r):
        s, o = worst_episode(settling(r))
        return f"{s:.3f} / {o:.3f}"

    def engaged(r, after=0.0):
        k = r.t > after
        return 100 * max(np.mean(r[f"TM.SlipControl.{p}"][k] != -1.0) for p in WHEELS)

    kind = runs[names[0]].maneuver.plot
    if kind.startswith("yaw"):
        yaw_metrics(kind, all_runs)
        return rows
    both("status", lambda r: r.status, "{}")
    if kind == "mcu":
        both("v(5 s) [km/h]", lambda r: r.at("vx", 5.0) * KMH)
        both("v max [km/h]", lambda r: r["vx"].max() * KMH)
        both("Battery.Power max [kW]", lambda r: r["Battery.Power"].max() / 1e3)
        both("Battery.Power min [kW]", lambda r: r["Battery.Power"].min() / 1e3)
        both("TorqueDemand min (regen) [N m]", lambda r: r["MCU.TorqueDemand"].min(), "{:.0f}")
    elif kind == "traction":
        for n in names:
            r = runs[n]
            v = np.maximum.accumulate(r["vx"] * KMH)
            d = np.interp(10.0, v, r["MCU.TorqueDemand"]) if v.max() >= 10.0 else float("nan")
            rows.append((f"{n}: demand at 10 km/h [N m]; v(end) [km/h]", f"{d:.0f}", f"{r['vx'][-1] * KMH:.1f}"))
    elif kind == "split":
        both("F2R.Front at peak demand", lambda r: r["TM.F2R.Front"][np.argmax(r["MCU.TorqueDemand"])], "{:.3f}")
        both(
            "front share rises at [s]",
            lambda r: r.t[np.argmax((r["TM.F2R.Front"] > 1e-3) & (r["MCU.TorqueDemand"] > 1))],
            "{:.3f}",
        )
        both("peak demand [N m]", lambda r: r["MCU.TorqueDemand"].max(), "{:.0f}")
        both("v(end) [km/h]", lambda r: r["vx"][-1] * KMH)
        both("slip settles [s] / overshoot (worst engagement)", settle, "{}")
    elif kind == "tv":
        both("L2R.Front at end", lambda r: r["TM.L2R.Front"][-1], "{:.3f}")
        both("yaw rate at end [deg/s]", lambda r: np.degrees(r["yaw_rate"][-1]), "{:.2f}")
        both(
            "outer - inner torque, front, at end [N m]",
            lambda r: r["PT.WFR.Trq_Drive"][-1] - r["PT.WFL.Trq_Drive"][-1],
            "{:.1f}",
        )
        both("peak slip [-]", lambda r: max(r[f"TM.Slip.{p}"].max() for p in WHEELS), "{:.3f}")
        both("v(end) [km/h]", lambda r: r["vx"][-1] * KMH)
    elif kind == "turn":
        t_ped = lambda r: r.t[np.argmax(r["pedal"] > 0)]  # noqa: E731
        slip_err = lambda r: max(np.abs(r[f"TM.Slip.{p}"][1:] - r[f"slip.{p}"][:-1]).max() for p in WHEELS)  # noqa: E731
        peak = lambda r: max(r[f"slip.{p}"].max() for p in WHEELS)  # noqa: E731
        pair("dry: SC engaged after the pedal, worst wheel [%]", "dry", "dry_report", lambda r: engaged(r, t_ped(r)))
        pair("dry: v(end) [km/h]", "dry", "dry_report", lambda r: r["vx"][-1] * KMH)
        pair("dry: max |TM.Slip - chassis slip| [-]", "dry", "dry_report", slip_err, "{:.3f}")
        pair("dry_kinematic | low_mu: SC engaged [%]", "dry_kinematic", "low_mu", lambda r: engaged(r, t_ped(r)))
        pair("low_mu | low_mu_sc_off: peak slip [-]", "low_mu", "low_mu_sc_off", peak, "{:.3f}")
        pair("low_mu | low_mu_sc_off: v(end) [km/h]", "low_mu", "low_mu_sc_off", lambda r: r["vx"][-1] * KMH)
        pair("low_mu: slip settles [s] / overshoot", "low_mu", "low_mu_sc_off", settle, "{}")
    elif kind == "regen":

        def locked(r):
            R = wheel_radius(r)
            return ",".join(p for p in WHEELS if np.any((r[f"w.{p}"] * R < 0.05 * r["vx"]) & (r["vx"] > 3.0)))

        both("peak braking slip (TM.Slip min) [-]", lambda r: min(r[f"TM.Slip.{p}"].min() for p in WHEELS), "{:.3f}")
        both("wheels locked (below 5 % of vx)", lambda r: locked(r) or "none", "{}")
        both("TorqueDemand min (regen) [N m]", lambda r: r["MCU.TorqueDemand"].min(), "{:.0f}")
        both("rear share of the regen torque at 1 s [-]", lambda r: r.at("TM.F2R.Rear", 1.0), "{:.3f}")
        both("yaw rate at end [deg/s]", lambda r: np.degrees(r["yaw_rate"][-1]), "{:.2f}")
        both("v(end) [km/h]", lambda r: r["vx"][-1] * KMH)
    elif kind == "slip":
        both("peak slip, low-mu wheels", lambda r: max(r[f"TM.Slip.{p}"].max() for p in low_mu_wheels(r)), "{:.3f}")
        if all("TM.SlipReport.FL" in r for r in runs.values()):
            both(
                "peak slip, report's definition (wR - v)/v",
                lambda r: max(r[f"TM.SlipReport.{p}"].max() for p in low_mu_wheels(r)),
                "{:.3f}",
            )
        both(
            "peak wheel speed, low-mu wheels [rad/s]",
            lambda r: max(r[f"w.{p}"][r[f"mu.{p}"] < 0.5].max() for p in low_mu_wheels(r)),
        )
        both("slip above the band 0.5 s into the patch [-]", lambda r: band_excess(r, 0.5), "{:.3f}")
        both("slip settles [s] / overshoot (worst engagement)", settle, "{}")
        both("v(12 s) [km/h]", lambda r: r.at("vx", 12.0) * KMH)
        both("v(end) [km/h]", lambda r: r["vx"][-1] * KMH)
    return rows


def yaw_metrics(kind, add):
    """Rows of the closed-loop torque-vectoring cases (x3..x7), through add(label, f, fmt): TV off |
    open loop in the two run columns, the closed-loop runs as extra rows."""
    add("status", lambda r: r.status, "{}")
    if kind == "yaw_ramp":
        add("RMS yaw-rate error vs TV.YawRateRef, from 1 s into the ramp [rad/s]", yaw_rate_rms_error, "{:.4f}")
        add("yaw rate at end [deg/s]", lambda r: np.degrees(r["yaw_rate"][-1]), "{:.2f}")
    elif kind == "yaw_step":
        add("yaw-rate overshoot (peak / steady - 1) [%]", lambda r: 100 * step_response(r)["overshoot"], "{:.1f}")
        add("settling time to +/-5 % from the step [s]", lambda r: step_response(r)["settle"], "{:.3f}")
        add("steady yaw rate [deg/s]", lambda r: np.degrees(step_response(r)["steady"]), "{:.2f}")
    elif kind == "yaw_sdw":
        add(
            "first yaw-rate peak after the sign change [deg/s]",
            lambda r: np.degrees(sine_with_dwell(r)["psi_peak"]),
            "{:.1f}",
        )
        add("yaw rate at COS + 1.0 s / peak (FMVSS <= 0.35)", lambda r: sine_with_dwell(r)["ratio_1s"], "{:.3f}")
        add("yaw rate at COS + 1.75 s / peak (FMVSS <= 0.20)", lambda r: sine_with_dwell(r)["ratio_175s"], "{:.3f}")
        add("lateral displacement at BOS + 1.07 s [m] (>= 1.83)", lambda r: sine_with_dwell(r)["lateral_107"], "{:.2f}")
    elif kind == "yaw_mu":
        add("max |r| / (TV.MuMax g / vx)", lambda r: within_mu_limit(r)[0], "{:.3f}")
        add("max |vx r| / (mu g)", lambda r: within_mu_limit(r)[1], "{:.3f}")
        add("yaw rate at end [deg/s]", lambda r: np.degrees(r["yaw_rate"][-1]), "{:.2f}")
    add("max |sideslip| [deg]", max_sideslip, "{:.1f}")
    add("max |TV.YawMomentRequest| [N m]", lambda r: np.abs(r["TV.YawMomentRequest"]).max(), "{:.0f}")
    add("v(end) [km/h]", lambda r: r["vx"][-1] * KMH, "{:.1f}")


# ------------------------------------------------------------------------------------ plots


def _wheels(ax, r, fmt, ylabel, scale=1.0):
    for p in WHEELS:
        ax.plot(r.t, r[fmt.format(p)] * scale, lw=0.9, label=p)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7, ncol=4, loc="best")


def plot_case(case, runs, path):
    names = list(runs)
    kind = runs[names[0]].maneuver.plot
    man = runs[names[0]].maneuver
    if kind == "traction":
        fig, ax = plt.subplots(1, 1, figsize=(9, 5.5))
        for n, r in runs.items():
            ax.plot(r["vx"] * KMH, r["MCU.TorqueDemand"], lw=1, label=f"pedal {n[1:]} %")
        r = runs[names[-1]]
        ax.plot(r["vx"] * KMH, r["MCU.TorqueAvailPropulsion"], "k--", lw=0.8, label="TorqueAvailPropulsion")
        ax.set_xlabel("vehicle speed [km/h]")
        ax.set_ylabel("MCU.TorqueDemand [N m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.suptitle(f"{man.report}: {man.title}", fontsize=9)
        fig.tight_layout()
        fig.savefig(path, dpi=80)
        plt.close(fig)
        return
    rows = {
        "mcu": ["inputs", "mcu", "speeds", "torques"],
        "split": ["torques", "demand", "split", "slips"],
        "tv": ["torques", "swa", "l2r", "slips", "speeds"],
        "slip": ["slips", "torques", "speeds", "sc"],
        "turn": ["slips", "sc", "torques", "speeds"],
        "regen": ["slips", "torques", "speeds", "sc"],
    }.get(kind) or ["yawref", "swa", "dtrq", "torques", "slips"]  # yaw_*: closed-loop vectoring
    fig, axes = plt.subplots(
        len(rows), len(names), figsize=(6.2 * len(names), 2.3 * len(rows)), sharex=True, squeeze=False
    )
    for j, n in enumerate(names):
        r = runs[n]
        for i, what in enumerate(rows):
            ax = axes[i, j]
            if what == "torques":
                _wheels(ax, r, "PT.W{}.Trq_Drive", "wheel torque [N m]")
            elif what == "slips":
                _wheels(ax, r, "TM.Slip.{}", "wheel slip [-]")
            elif what == "sc":
                _wheels(ax, r, "TM.SlipControl.{}", "slip control [N m]")
            elif what == "speeds":
                _wheels(ax, r, "w.{}", "wheel speed [rad/s]")
                ax2 = ax.twinx()
                ax2.plot(r.t, r["vx"] * KMH, "k", lw=1.2)
                ax2.set_ylabel("vx [km/h] (black)")
            elif what == "split":
                ax.plot(r.t, r["TM.F2R.Front"], label="F2R.Front")
                ax.plot(r.t, r["TM.F2R.Rear"], label="F2R.Rear")
                ax.set_ylabel("split ratio [-]")
                ax.set_ylim(-0.05, 1.05)
                ax.legend(fontsize=7)
            elif what == "l2r":
                ax.plot(r.t, r["TM.L2R.Front"], label="L2R.Front")
                ax.plot(r.t, r["TM.L2R.Rear"], "--", label="L2R.Rear")
                ax.set_ylabel("left-to-right ratio [-]")
                ax.legend(fontsize=7)
            elif what == "demand":
                ax.plot(r.t, r["MCU.TorqueDemand"], label="TorqueDemand")
                ax.plot(r.t, r["MCU.TorqueAvailPropulsion"], "--", label="TorqueAvailPropulsion")
                ax.set_ylabel("torque [N m]")
                ax.legend(fontsize=7)
            elif what == "swa":
                ax.plot(r.t, np.degrees(r["swa"]), label="steering-wheel angle [deg]")
                ax.set_ylabel("SWA [deg]")
                ax2 = ax.twinx()
                ax2.plot(r.t, r["vx"] * KMH, "k", lw=1.0)
                ax2.plot(r.t, np.degrees(r["yaw_rate"]), "r", lw=0.8)
                ax2.set_ylabel("vx [km/h] (black), yaw rate [deg/s] (red)", fontsize=7)
            elif what == "yawref":
                ax.plot(r.t, np.degrees(r["yaw_rate"]), "r", lw=1.0, label="yaw rate")
                ax.plot(r.t, np.degrees(yaw_rate_reference(r)), "k--", lw=0.9, label="reference (TV.YawRateRef)")
                ax.set_ylabel("yaw rate [deg/s]")
                ax.legend(fontsize=7)
            elif what == "dtrq":
                for a in ("F", "R"):
                    ax.plot(r.t, torque_difference(r, a), lw=0.9, label=f"{a}R - {a}L")
                if "TV.YawMomentRequest" in r and np.any(r["TV.YawMomentRequest"] != 0):
                    ax.plot(r.t, moment_torque_difference(r), "k--", lw=0.8, label="M 2R / track (both axles)")
                ax.set_ylabel("right - left torque [N m]")
                ax.legend(fontsize=7, ncol=3)
            elif what == "inputs":
                ax.plot(r.t, r["pedal"] * 100, label="gas pedal [%]")
                ax.set_ylabel("gas pedal [%]")
                ax2 = ax.twinx()
                ax2.plot(r.t, r["vx"] * KMH, "k", lw=1.0)
                ax2.set_ylabel("vx [km/h] (black)")
            elif what == "mcu":
                ax.plot(r.t, r["MCU.AccelRequest"], label="AccelRequest [-]")
                ax.set_ylabel("AccelRequest [-]")
                ax2 = ax.twinx()
                ax2.plot(r.t, r["MCU.TorqueAvailPropulsion"], "g--", lw=0.8, label="AvailPropulsion")
                ax2.plot(r.t, r["MCU.TorqueAvailRegen"], "m--", lw=0.8, label="AvailRegen")
                ax2.plot(r.t, r["MCU.TorqueDemand"], "k", lw=0.9, label="TorqueDemand")
                ax2.set_ylabel("torque [N m]")
                ax2.legend(fontsize=6, loc="upper right")
            ax.grid(alpha=0.3)
        axes[0, j].set_title(f"{n}" + ("" if r.status == "ok" else f"  [{r.status}]"), fontsize=9)
        axes[-1, j].set_xlabel("time [s]")
    fig.suptitle(f"{man.report}: {man.title}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


# ------------------------------------------------------------------------------------ output


def print_table(rows):
    head = ("case", "metric", "run A", "run B", "report")
    widths = [max(len(h), *(len(str(r[i])) for r in rows)) for i, h in enumerate(head)]
    line = "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))
    print(line)
    print("-" * len(line))
    for r in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)))


def write_index(out, cases, table, wall):
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>EvPropulsion maneuvers</title>",
        "<style>body{font-family:sans-serif;max-width:1400px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px}img{max-width:100%}</style></head><body>",
        "<h1>EvPropulsion: report section 5 maneuvers with the CommonRoad multi-body chassis</h1>",
        f"<p>fmpy FMU2Slave + CommonRoad vehicle_dynamics_mb (parameter set 2) at 1 ms; {wall:.0f} s wall time."
        " Maneuver files: <code>cosim/maneuvers/</code>.</p>",
        "<table><tr><th>case</th><th>metric</th><th>run A</th><th>run B</th><th>report</th></tr>",
    ]
    for row in table:
        parts.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>")
    parts.append("</table>")
    for case, (man, runs) in cases.items():
        parts.append(f"<h2 id='{case}'>{html.escape(man.report)}: {html.escape(man.title)}</h2>")
        parts.append(f"<p>runs: {html.escape(', '.join(runs))}; layout {html.escape(man.layout)}</p>")
        parts.append(f"<img src='{case}.png' alt='{case}'>")
    parts.append("</body></html>")
    (out / "index.html").write_text("\n".join(parts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--fmu",
        default=str(FMU_PATH),
        help="the FMU (default: $EVPROPULSION_FMU, else target/fmu/EvPropulsion.fmu)",
    )
    ap.add_argument("--out", default=str(ROOT / "out" / "report"))
    ap.add_argument("--short", action="store_true", help="the [short] variants (as `make test`)")
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args(argv)
    if not os.path.isfile(args.fmu):
        sys.exit(f"{args.fmu} not found: run `make fmu` first")
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    files = maneuver_files()
    start = time.perf_counter()

    def progress(done, total, label):
        n = 30
        k = int(n * done / max(total, 1))
        el = time.perf_counter() - start
        print(f"\r[{'#' * k}{'.' * (n - k)}] {done}/{total} {el:5.0f} s  {label:<55}", end="", flush=True)

    print(f"EvPropulsion demo: {len(files)} cases (report section 5 and beyond), FMU + CommonRoad chassis at 1 ms")
    results = run_cases(files, args.fmu, short=args.short, workers=args.workers, progress=progress)
    print()
    cases, table = {}, []
    for f in files:
        man = next(iter(load_maneuver(f, short=args.short).values()))
        runs = {run: r for (c, run), r in results.items() if c == f.stem}
        cases[f.stem] = (man, runs)
        names = list(runs)
        label = f"{f.stem} ({' | '.join(names[:2])})"
        for metric, *vals in metrics(f.stem, runs):
            table.append((label, metric, *vals, REPORT.get((f.stem, metric), "")))
            label = ""
        if not man.plot.startswith("yaw"):  # (the yaw cases list every run's rows themselves)
            for n in names[2:]:
                table.append(("", f"{n}: status", runs[n].status, "", ""))
        plot_case(f.stem, runs, out / f"{f.stem}.png")
    wall = time.perf_counter() - start
    print()
    print_table(table)
    write_index(out, cases, table, wall)
    sim = sum(r.t[-1] for r in results.values())
    print(
        f"\n{len(results)} runs, {sim:.0f} s simulated in {wall:.0f} s wall; "
        f"{len(cases)} PNG files and index.html in {out}/"
    )
    bad = [k for k, r in results.items() if r.status != "ok" and k not in EXPECTED_SPIN_OUT]
    if bad:
        sys.exit(f"unexpected early ends: {bad}")


if __name__ == "__main__":
    main()
