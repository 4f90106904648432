"""`make demo`: the five shipped layouts driven through the packaged FMU with fmpy.

A stand-in until the vehicle maneuvers (CommonRoad chassis) exist. For each layout file an fmpy
FMU2Slave runs 10 s at a 1 ms communication step with TorqueRequest.External = true and this
torque-request profile (total wheel torque, split equally over the layout's powered wheels):

    0 - 1 s    ramp 0 -> +2000 N m        (drive)
    1 - 5 s    hold +2000 N m
    5 - 8 s    step to -800 N m           (regeneration)
    8 - 10 s   0 N m                      (released, coasting)

The wheel speeds come from a simple longitudinal car in Python, so the run is a CLOSED LOOP:
after each step the FMU's four wheel drive torques accelerate a 1100 kg car with wheels of
0.344 m radius (no tyre slip: all four wheels turn at v / R; the wheels' inertia 4 x 1.7 kg m^2
adds to the mass), against aerodynamic drag (c_d A = 0.6 m^2, air 1.2 kg/m^3) and rolling
resistance (0.01 m g); explicit Euler with the torques of the step just done. The battery
limits stay at their defaults (250 kW discharge, -75 kW charge).

What to look for: the one-motor layouts reach their motor's 100 kW limit at about 60 km/h; every
motor adds rotor inertia (0.05 kg m^2 at ratio 9 is 4 kg m^2 at the wheels), which takes part of
the wheel torque while the car accelerates, so awd_2x2 (four rotors) is the slowest; a torque step
rings in the lightly damped driveshafts.

Prints a summary table, writes out/demo/<layout>.png and out/demo/all_layouts.png.
"""

import argparse
import os
import pathlib
import sys
import time

import matplotlib
import numpy as np

matplotlib.use("Agg")  # before pyplot: no display needed
import matplotlib.pyplot as plt  # noqa: E402
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
LAYOUTS = ("rwd.toml", "fwd.toml", "awd_1x1.toml", "awd_2x2.toml", "trimotor_1f2r.toml")
WHEELS = ("FL", "FR", "RL", "RR")
MOTORS = ("F", "R", "FL", "FR", "RL", "RR")

# the car (see the module doc)
MASS = 1100.0  # kg
R_WHEEL = 0.344  # m
J_WHEEL = 1.7  # kg m^2 per wheel
CDA = 0.6  # m^2
RHO = 1.2  # kg/m^3
F_ROLL = 0.01 * MASS * 9.81  # N
M_EFF = MASS + 4 * J_WHEEL / R_WHEEL**2

H = 1e-3
T_END = 10.0


def torque_demand(t):
    """Total wheel-torque request (N m) at time t."""
    if t < 1.0:
        return 2000.0 * t
    if t < 5.0:
        return 2000.0
    if t < 8.0:
        return -800.0
    return 0.0


def resistance(v):
    """Drag and rolling resistance (N), opposing the motion; smooth through v = 0."""
    return 0.5 * RHO * CDA * v * abs(v) + F_ROLL * np.tanh(v / 0.1)


def run(fmu_path, md, unzip_dir, layout, progress):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(
        guid=md.guid, unzipDirectory=unzip_dir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=layout
    )
    s.instantiate()
    s.setString([vr["ParamsFile"]], [layout])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setBoolean([vr["TorqueRequest.External"]], [True])
    front = s.getInteger([vr["PTparams.FrontAxle.N_motor"]])[0]
    rear = s.getInteger([vr["PTparams.RearAxle.N_motor"]])[0]
    s.exitInitializationMode()
    powered = [bool(front)] * 2 + [bool(rear)] * 2
    n_powered = sum(powered)

    in_vrs = [vr[f"PT.W{p}.rotv"] for p in WHEELS] + [vr[f"TorqueRequest.{p}"] for p in WHEELS]
    names = [f"PT.W{p}.Trq_Drive" for p in WHEELS] + ["PT.Trq_Supp2Bdy1.y", "Battery.Power", "Battery.Energy"]
    names += [f"PT.Motor.{m}.Trq" for m in MOTORS]
    out_vrs = [vr[n] for n in names]
    n = round(T_END / H)
    t = H * np.arange(n + 1)
    y = np.zeros((n + 1, len(names)))
    req = np.zeros((n + 1, 4))
    v = np.zeros(n + 1)
    y[0] = s.getReal(out_vrs)
    for k in range(n):
        per_wheel = torque_demand(t[k]) / n_powered
        req[k] = [per_wheel if p else 0.0 for p in powered]
        w = v[k] / R_WHEEL
        s.setReal(in_vrs, [w] * 4 + list(req[k]))
        s.doStep(t[k], H)
        y[k + 1] = s.getReal(out_vrs)
        drive = y[k + 1, :4].sum() / R_WHEEL
        v[k + 1] = v[k] + H * (drive - resistance(v[k])) / M_EFF
        if k % 500 == 0 or k == n - 1:
            progress(layout, (k + 1) / n)
    req[n] = req[n - 1]
    s.terminate()
    s.freeInstance()
    col = {name: i for i, name in enumerate(names)}
    motors = [m for m in MOTORS if np.any(y[:, col[f"PT.Motor.{m}.Trq"]] != 0.0)]
    return {"t": t, "y": y, "col": col, "req": req, "v": v, "front": front, "rear": rear, "motors": motors}


def summarize(layout, r):
    y, c = r["y"], r["col"]
    p = y[:, c["Battery.Power"]]
    front = np.abs(y[:, [c["PT.WFL.Trq_Drive"], c["PT.WFR.Trq_Drive"]]]).max()
    rear = np.abs(y[:, [c["PT.WRL.Trq_Drive"], c["PT.WRR.Trq_Drive"]]]).max()
    return {
        "layout": layout.removesuffix(".toml"),
        "motors F+R": f"{r['front']}+{r['rear']}",
        "T peak front [N m]": front,
        "T peak rear [N m]": rear,
        "P peak [kW]": p.max() / 1e3,
        "P min [kW]": p.min() / 1e3,
        "P mean [kW]": np.mean(p) / 1e3,
        "energy [Wh]": y[-1, c["Battery.Energy"]] / 3.6e3,
        "v(5 s) [km/h]": r["v"][round(5.0 / H)] * 3.6,
        "v(10 s) [km/h]": r["v"][-1] * 3.6,
    }


def print_table(rows):
    keys = list(rows[0])
    widths = [max(len(k), max(len(_fmt(row[k])) for row in rows)) for k in keys]
    print("  ".join(k.ljust(w) if i == 0 else k.rjust(w) for i, (k, w) in enumerate(zip(keys, widths))))
    for row in rows:
        cells = [_fmt(row[k]) for k in keys]
        print("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths))))


def _fmt(x):
    return f"{x:.1f}" if isinstance(x, float) else str(x)


def plot_layout(layout, r, path):
    t, y, c = r["t"], r["y"], r["col"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    for i, p in enumerate(WHEELS):
        (line,) = ax[0].plot(t, y[:, c[f"PT.W{p}.Trq_Drive"]], label=f"PT.W{p}.Trq_Drive", lw=1)
        ax[0].plot(t, r["req"][:, i], "--", color=line.get_color(), lw=0.8, label=f"TorqueRequest.{p}")
    ax[0].set_ylabel("wheel torque [N m]")
    ax[0].legend(ncol=4, fontsize=7)
    for m in r["motors"]:
        ax[1].plot(t, y[:, c[f"PT.Motor.{m}.Trq"]], label=f"PT.Motor.{m}.Trq", lw=1)
    ax[1].plot(t, y[:, c["PT.Trq_Supp2Bdy1.y"]] / 10.0, "k:", lw=0.8, label="PT.Trq_Supp2Bdy1.y / 10")
    ax[1].set_ylabel("torque [N m]")
    ax[1].legend(fontsize=7)
    ax[2].plot(t, y[:, c["Battery.Power"]] / 1e3, label="Battery.Power")
    ax[2].axhline(250.0, color="r", ls=":", lw=0.8, label="limits")
    ax[2].axhline(-75.0, color="r", ls=":", lw=0.8)
    ax[2].set_ylabel("battery power [kW]")
    ax[2].legend(fontsize=7)
    ax[3].plot(t, r["v"] * 3.6, label="speed")
    ax[3].set_ylabel("speed [km/h]")
    ax3 = ax[3].twinx()
    ax3.plot(t, y[:, c["Battery.Energy"]] / 3.6e6 * 1e3, "g", lw=1, label="Battery.Energy")
    ax3.set_ylabel("energy [Wh]", color="g")
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"EvPropulsion {layout}: torque-request profile, closed loop with a 1100 kg car")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_all(results, path):
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for layout, r in results.items():
        t, y, c = r["t"], r["y"], r["col"]
        name = layout.removesuffix(".toml")
        ax[0].plot(t, r["v"] * 3.6, label=name)
        ax[1].plot(t, y[:, c["Battery.Power"]] / 1e3, label=name, lw=1)
        ax[2].plot(t, y[:, c["Battery.Energy"]] / 3.6e3, label=name)
    ax[0].set_ylabel("speed [km/h]")
    ax[1].set_ylabel("battery power [kW]")
    ax[2].set_ylabel("battery energy [Wh]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("EvPropulsion: the five layouts, same torque-request profile")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu", default=str(ROOT / "target" / "fmu" / "EvPropulsion.fmu"))
    ap.add_argument("--out", default=str(ROOT / "out" / "demo"))
    args = ap.parse_args(argv)
    if not os.path.isfile(args.fmu):
        sys.exit(f"{args.fmu} not found: run `make fmu` first")
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    md = read_model_description(args.fmu)
    unzip_dir = extract(args.fmu)
    tty = sys.stdout.isatty()

    def progress(layout, frac):
        if tty:
            bar = "#" * int(30 * frac)
            print(f"\r  {layout:<20} [{bar:<30}] {100 * frac:5.1f} %", end="", flush=True)

    print(f"EvPropulsion demo: {len(LAYOUTS)} layouts x {T_END:g} s at {H * 1e3:g} ms (fmpy, closed loop)")
    results = {}
    start = time.perf_counter()
    for i, layout in enumerate(LAYOUTS):
        t0 = time.perf_counter()
        results[layout] = run(args.fmu, md, unzip_dir, layout, progress)
        plot_layout(layout, results[layout], out / f"{layout.removesuffix('.toml')}.png")
        end = "\n" if tty else ""
        print(f"{end}  [{i + 1}/{len(LAYOUTS)}] {layout:<20} done in {time.perf_counter() - t0:.1f} s", flush=True)
    plot_all(results, out / "all_layouts.png")
    print()
    print_table([summarize(layout, r) for layout, r in results.items()])
    print(f"\nplots in {out}/ ({len(LAYOUTS) + 1} PNG files); total {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
