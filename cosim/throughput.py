"""`make bench-cosim` (`python -m cosim.throughput` from the repository root): throughput of the
closed loop (fmpy + the EvPropulsion FMU + the CommonRoad chassis, `loop.run_maneuver`) on one
core, in simulated seconds per second.

Runs every run of the chosen maneuver files one after the other in this one process, pinned to
one CPU (`--cpu`, default the last one this process may use; `--cpu -1` leaves the affinity as
it is), full length (`--short`: the [short] variants). Two groups by default: the report's
section-5 suite (cosim/maneuvers/5*.toml) and the closed-loop torque-vectoring cases (x3..x7).
Per run it measures the wall time and the process's CPU time; a machine shared with other work
shows it as wall > CPU, and the CPU figure is then the one to compare. Writes a Markdown table to
`--out` (default out/bench_cosim.md) and prints it. `--save DIR` also writes each run's recorded
columns to DIR/<case>.<run>.npz, to compare trajectories between two versions of the code.

The one-off costs (extracting the FMU, compiling the chassis's right-hand side) happen before the
clock starts and are reported on their own line.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import sys
import time

import numpy as np

from .loop import FmuHandle, run_maneuver
from .maneuver import MANEUVER_DIR, load_maneuver
from .paths import FMU_PATH, ROOT

GROUPS = {
    "section 5 (5*.toml)": ["5*.toml"],
    "closed-loop yaw (x3..x7)": ["x3_*.toml", "x4_*.toml", "x5_*.toml", "x6_*.toml", "x7_*.toml"],
}


def _files(patterns):
    out = []
    for pat in patterns:
        out += sorted(MANEUVER_DIR.glob(pat))
    return out


def _pin(cpu):
    if cpu == -1 or not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    cpu = allowed[-1] if cpu is None else cpu
    os.sched_setaffinity(0, {cpu})
    return cpu


def run_group(files, fmu, short=False, save=None, log=print):
    """[(case, run, simulated s, wall s, cpu s, status)] for every run of `files`, one by one."""
    rows = []
    for f in files:
        for run, man in load_maneuver(f, short=short).items():
            w0, c0 = time.perf_counter(), time.process_time()
            r = run_maneuver(man, fmu)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            sim = float(r.t[-1])
            rows.append((r.case, run, sim, wall, cpu, r.status))
            log(f"  {r.case}:{run:<16} {sim:6.1f} s simulated, {wall:6.2f} s wall, {cpu:6.2f} s CPU")
            if save is not None:
                np.savez_compressed(
                    pathlib.Path(save) / f"{r.case}.{run}.npz",
                    t=r.t,
                    data=r.data,
                    cols=np.array(list(r.cols)),
                    status=np.array(r.status),
                )
    return rows


def warm_up(fmu):
    """The one-off costs before any timed run: a 10 ms run of the first section-5 file (loads the
    FMU's library, compiles or loads the chassis's compiled functions)."""
    man = next(iter(load_maneuver(_files(["5*.toml"])[0]).values()))
    man.duration = 0.01
    run_maneuver(man, fmu)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", default=str(FMU_PATH))
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_cosim.md"))
    ap.add_argument("--cpu", type=int, default=None, help="the CPU to pin to (-1: no pinning)")
    ap.add_argument("--short", action="store_true", help="the [short] variants")
    ap.add_argument("--save", default=None, help="directory for each run's columns (.npz)")
    ap.add_argument("--group", action="append", choices=list(GROUPS), help="only these groups")
    args = ap.parse_args(argv)
    if not os.path.isfile(args.fmu):
        sys.exit(f"{args.fmu} not found: run `make fmu` first")
    cpu = _pin(args.cpu)
    if args.save:
        pathlib.Path(args.save).mkdir(parents=True, exist_ok=True)

    w0, c0 = time.perf_counter(), time.process_time()
    fmu = FmuHandle(args.fmu)
    warm_up(fmu)
    setup = (time.perf_counter() - w0, time.process_time() - c0)

    lines = [
        "# Closed-loop throughput (fmpy + EvPropulsion FMU + CommonRoad chassis)",
        "",
        f"One process, {'pinned to CPU ' + str(cpu) if cpu is not None else 'not pinned'}; "
        f"{'[short] variants' if args.short else 'full length'}; Python {platform.python_version()}, "
        f"{platform.machine()}; load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs.",
        f"One-off setup (extract the FMU, first run, compile/load the chassis): {setup[0]:.2f} s wall, "
        f"{setup[1]:.2f} s CPU.",
        "",
        "| group | runs | simulated [s] | wall [s] | CPU [s] | x real time (wall) | x real time (CPU) |",
        "|---|---|---|---|---|---|---|",
    ]
    detail = [
        "",
        "| case | run | simulated [s] | wall [s] | CPU [s] | x real time (CPU) | status |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in args.group or list(GROUPS):
        print(f"{name}:")
        rows = run_group(_files(GROUPS[name]), fmu, short=args.short, save=args.save)
        sim = sum(r[2] for r in rows)
        wall = sum(r[3] for r in rows)
        cpu_s = sum(r[4] for r in rows)
        lines.append(
            f"| {name} | {len(rows)} | {sim:.1f} | {wall:.2f} | {cpu_s:.2f} | {sim / wall:.1f} | {sim / cpu_s:.1f} |"
        )
        for case, run, s, w, c, status in rows:
            detail.append(f"| {case} | {run} | {s:.1f} | {w:.2f} | {c:.2f} | {s / c:.1f} | {status} |")
    text = "\n".join(lines + detail) + "\n"
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print()
    print(text)
    print(f"written to {out}")


if __name__ == "__main__":
    main()
