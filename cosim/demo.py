"""`make demo` (`python -m cosim.demo` from the repository root): the report's section-5 maneuvers
(5.1.1 main control unit, 5.2 complete vehicle), the cases beyond the report and the drive cycles
run through the packaged EvPropulsion FMU in closed loop with the third-party CommonRoad multi-body
chassis (cosim/chassis.py, fmpy FMU2Slave at 1 ms), one data file per case in cosim/maneuvers/
(full durations, except a case's [demo] variant where it has one: the UDDS's first 505 s, its
FTP "transient" phase, while `python -m cosim.cycle` runs the whole cycle; `make test` runs their
[short] variants with assertions).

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
from .metrics import (
    EXPECTED_SPIN_OUT,
    KMH,
    figures,
    moment_torque_difference,
    torque_difference,
    yaw_rate_reference,
)
from .paths import FMU_PATH, ROOT

# what the report says in numbers (section 5), by case and metric
REPORT = {
    ("5211_split_awd1x1", "front share rises at [s]"): "~0.3 (active)",
    ("5231_split_mu_awd2x2", "peak wheel speed, low-mu wheels [rad/s]"): "~90 / ~60 (RL)",
    ("5231_split_mu_awd2x2", "v(12 s) [km/h]"): "~18 (without)",
    ("5231_split_mu_awd2x2", "peak slip, report's definition (wR - v)/v"): "0.9 / 0.3",
    ("5233_gradient_split_mu_awd2x2", "peak slip, report's definition (wR - v)/v"): "2.3 / 1.5",
}


# ------------------------------------------------------------------------------------ metrics


def metrics(case, runs):
    """[(metric, value of run A, value of run B)] for a case; runs = {name: Result}. The figures of
    one run are cosim.metrics.FIGURES (the ones `make campaign` writes per run)."""
    names = list(runs)
    rows = []

    def both(label, f, fmt="{:.1f}"):
        vals = []
        for n in names[:2]:
            try:
                vals.append(fmt.format(f(runs[n])))
            except Exception:
                vals.append("-")
        vals += [""] * (2 - len(vals))  # a case with one run (a drive cycle)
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

    def formatted(fig):
        """fig's value of a run as the demo prints it: fig.fmt applied to fig.fn(r)."""
        return lambda r: fig.format(fig.fn(r))

    kind = runs[names[0]].maneuver.plot
    figs = {f.keys()[0]: f for f in figures(kind)}
    if kind.startswith("yaw"):
        all_runs("status", lambda r: r.status, "{}")
        for f in figures(kind):
            all_runs(f.label, formatted(f), "{}")
        return rows
    both("status", lambda r: r.status, "{}")
    if kind == "traction":
        demand, v = figs["demand_at_10kmh_nm"], figs["v_end_kmh"]
        for n in names:
            r = runs[n]
            rows.append((f"{n}: {demand.label}; {v.label}", demand.format(demand.fn(r)), v.format(v.fn(r))))
    elif kind == "turn":
        engaged, speed, err, peak, settle = (
            figs[k] for k in ("sc_engaged_pct", "v_end_kmh", "slip_error_max", "peak_chassis_slip", "slip_settle_s")
        )
        pair(f"dry: {engaged.label}", "dry", "dry_report", formatted(engaged), "{}")
        pair("dry: v(end) [km/h]", "dry", "dry_report", formatted(speed), "{}")
        pair(f"dry: {err.label}", "dry", "dry_report", formatted(err), "{}")
        pair("dry_kinematic | low_mu: SC engaged [%]", "dry_kinematic", "low_mu", formatted(engaged), "{}")
        pair(f"low_mu | low_mu_sc_off: {peak.label}", "low_mu", "low_mu_sc_off", formatted(peak), "{}")
        pair("low_mu | low_mu_sc_off: v(end) [km/h]", "low_mu", "low_mu_sc_off", formatted(speed), "{}")
        pair("low_mu: slip settles [s] / overshoot", "low_mu", "low_mu_sc_off", formatted(settle), "{}")
    else:
        for f in figures(kind):
            if f.needs and not all(f.needs in r for r in runs.values()):
                continue
            both(f.label, formatted(f), "{}")
    return rows


# ------------------------------------------------------------------------------------ plots


def _wheels(ax, r, fmt, ylabel, scale=1.0):
    for p in WHEELS:
        ax.plot(r.t, r[fmt.format(p)] * scale, lw=0.9, label=p)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7, ncol=4, loc="best")


def plot_braking(kind, runs, man, path):
    """Brake blending: per run, the speeds (and, following, the gap), and the braking split:
    regeneration (the wheels' negative drive torque) and the friction-brake requests."""
    fig, axes = plt.subplots(2, len(runs), figsize=(5.5 * len(runs), 6.5), squeeze=False, sharex="col")
    for j, (n, r) in enumerate(runs.items()):
        ax = axes[0, j]
        ax.plot(r.t, r["vx"] * KMH, "k", lw=1.1, label="vx [km/h]")
        if kind == "acc":
            ax.plot(r.t[:-1], r["lead_v"][:-1] * KMH, "b--", lw=0.9, label="lead [km/h]")
            ax2 = ax.twinx()
            ax2.plot(r.t[:-1], r["gap"][:-1], "g", lw=0.9)
            ax2.plot(r.t[:-1], 5.0 + 1.5 * r["vx"][:-1], "g:", lw=0.8)
            ax2.set_ylabel("gap [m] (green; dotted: 5 m + 1.5 s v)")
        else:
            ax.plot(r.t, r["brake_pedal"] * 100, "r", lw=0.9, label="brake pedal [%]")
        ax.legend(fontsize=7, loc="lower left")
        ax.grid(alpha=0.3)
        ax.set_title(f"{n}" + ("" if r.status == "ok" else f"  [{r.status}]"), fontsize=9)
        ax = axes[1, j]
        regen = -sum(r[f"PT.W{p}.Trq_Drive"] for p in WHEELS)
        friction = sum(r[f"Brake.W{p}.Trq_Req"] for p in WHEELS)
        ax.plot(r.t, np.maximum(regen, 0.0), "g", lw=1.0, label="regeneration (-sum of drive torques)")
        ax.plot(r.t, friction, "r", lw=1.0, label="friction-brake requests")
        ax.plot(r.t, np.maximum(regen, 0.0) + friction, "k--", lw=0.8, label="total")
        ax.set_ylabel("braking torque, all wheels [N m]")
        ax.set_xlabel("time [s]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{man.report}: {man.title}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_case(case, runs, path):
    names = list(runs)
    kind = runs[names[0]].maneuver.plot
    man = runs[names[0]].maneuver
    if kind in ("brake", "acc"):
        plot_braking(kind, runs, man, path)
        return
    if kind == "cycle":
        from .cycle import plot_cycle

        plot_cycle(runs, path)
        return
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
    results = run_cases(files, args.fmu, short=args.short, workers=args.workers, progress=progress, demo=True)
    print()
    cases, table = {}, []
    for f in files:
        man = next(iter(load_maneuver(f, short=args.short, demo=True).values()))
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
