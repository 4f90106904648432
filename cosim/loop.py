"""Co-simulation (a): the EvPropulsion FMU as an fmpy FMU2Slave and the CommonRoad chassis in one
Python loop at the maneuver's communication step (1 ms).

Per step k (t_k = k dt), Gauss-Seidel, FMU first:

    1. FMU inputs := driver (pedal, steering-wheel angle at t_k) and chassis state at t_k
       (Vehicle.vx, Vehicle.YawRate, PT.W*.rotv, and Vehicle.vy where the FMU has that input)
    2. fmi2DoStep(t_k, dt)            -> the FMU's outputs at t_{k+1}
    3. chassis.step(dt, PT.W*.Trq_Drive (+ brakes), SWA(t_k)) -> chassis state at t_{k+1}

So the chassis integrates over [t_k, t_{k+1}] with the torques the FMU produced over that
interval from the wheel speeds at t_k (held), and no step of delay is added. A master that steps
both FMUs in parallel (Jacobi, as libcosim does) instead feeds the chassis the torques of the
previous step: one dt of delay.

Before initialization ends the FMU gets the layout (`ParamsFile`), the chassis's vehicle
parameters (so both describe one car), the maneuver's `[fmu]` start values and the first inputs.

Speed (`python -m cosim.throughput`, `make bench-cosim`): per step the loop makes three plain
ctypes calls of the FMU's fmi2SetReal, fmi2DoStep and fmi2GetReal on arrays allocated once (an
error status ends the run with status "FMU error at t = ..."), reads the driver's inputs from
arrays sampled before the loop (`on_grid`, equal to calling the profiles per step), and the
chassis integrates in compiled code (cosim/chassis.py, "Speed").
"""

from __future__ import annotations

import ctypes
import math
import time
from dataclasses import dataclass, field

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from .chassis import WHEELS, Chassis, SpinOut, compiled_function

# FMU outputs recorded every step (those absent from the FMU are skipped)
FMU_OUTPUTS = (
    [f"PT.W{p}.Trq_Drive" for p in WHEELS]
    + ["PT.Trq_Supp2Bdy1.y", "Battery.Power", "Battery.Energy"]
    + ["MCU.AccelRequest", "MCU.TorqueDemand", "MCU.TorqueAvailPropulsion", "MCU.TorqueAvailRegen"]
    + ["TM.F2R.Front", "TM.F2R.Rear", "TM.L2R.Front", "TM.L2R.Rear"]
    + [f"TM.Slip.{p}" for p in WHEELS]
    + [f"TM.SlipControl.{p}" for p in WHEELS]
    + [f"TM.WheelRequest.{p}" for p in WHEELS]
    + [f"TM.RefSpeed.{p}" for p in WHEELS]
    + [f"TM.SlipReport.{p}" for p in WHEELS]
    + ["TV.YawRateRef", "TV.YawMomentRequest"]  # closed-loop torque vectoring (newer FMUs)
    + [f"Brake.W{p}.Trq_Req" for p in WHEELS]  # brake blending (newer FMUs): applied to the chassis
    + ["Brake.RegenShare", "PT.PowerLoss", "Battery.SOC"]
)
# chassis quantities recorded every step
CHASSIS_COLS = (
    ["vx", "vy", "yaw_rate", "yaw", "x", "y", "s", "steer", "ax", "grade"]
    + [f"w.{p}" for p in WHEELS]
    + [f"slip.{p}" for p in WHEELS]
    + [f"mu.{p}" for p in WHEELS]
    + [f"brake.{p}" for p in WHEELS]
    + ["pedal", "swa", "substeps"]
    + ["brake_pedal", "adas_accel", "lead_x", "lead_v", "gap"]  # the FMU's brake pedal; ACC following
    # the road loads acting over the step that starts at the row's time (N, along x)
    + ["F_grade", "F_aero", "F_roll"]
)
# recorded too in a run with a speed trace: the speed-following driver's target (m/s)
TRACE_COLS = ["v_ref"]
FMU_INPUTS = ["Driver.GasPedal", "Driver.SteeringWheelAngle", "Vehicle.vx", "Vehicle.YawRate"] + [
    f"PT.W{p}.rotv" for p in WHEELS
]
# fed too where the FMU has them (older FMUs do not): lateral speed of the CoG, ISO 8855 (+ left)
OPTIONAL_INPUTS = ["Vehicle.vy"]


@dataclass
class Result:
    """One run: `t` (s) and columns by name (`r["vx"]`, `r["PT.WRL.Trq_Drive"]`, ...), row i at t[i].
    status: "ok", or why it ended early (spin-out, rolled backwards, NaN, FMU error).
    parameters: the value of every numeric FMU parameter in the run: its start value in the model
    description, replaced by the chassis's vehicle parameters and the maneuver's [fmu] table (not
    what the layout file sets)."""

    case: str
    run: str
    maneuver: object
    t: np.ndarray
    data: np.ndarray
    cols: dict
    status: str = "ok"
    wall_time: float = 0.0
    fmu_log: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.data[:, self.cols[name]]

    def __contains__(self, name):
        return name in self.cols

    def at(self, name, t):
        """Value of column `name` at time t (nearest sample)."""
        i = min(round(t / self.maneuver.dt), len(self.t) - 1)
        return self.data[i, self.cols[name]]

    @property
    def completed(self):
        return self.status == "ok"


class FmuHandle:
    """The packaged FMU, extracted once, for many runs."""

    def __init__(self, fmu_path, unzip_dir=None):
        self.path = str(fmu_path)
        self.md = read_model_description(self.path, validate=False)
        self.unzip_dir = unzip_dir or extract(self.path)
        self.var = {v.name: v for v in self.md.modelVariables}


def _set(slave, var, values):
    by_type = {}
    for name, value in values.items():
        v = var[name]
        by_type.setdefault(v.type, ([], []))
        by_type[v.type][0].append(v.valueReference)
        by_type[v.type][1].append(value)
    for ty, (vrs, vals) in by_type.items():
        if ty == "Boolean":
            vals = [bool(x) for x in vals]
        setter = {
            "Real": slave.setReal,
            "Integer": slave.setInteger,
            "Boolean": slave.setBoolean,
            "String": slave.setString,
        }
        setter[ty](vrs, vals)


def _raw(slave, name, argtypes):
    """The FMI function `name` of the slave's library as a plain ctypes function (a new function
    pointer: fmpy's own, with its argument types, stay as they are)."""
    f = slave.dll[name]
    f.argtypes = argtypes
    f.restype = ctypes.c_int
    return f


def on_grid(profile, t):
    """[profile(t_k) for t_k in t] as an array, equal to it element for element, without a call
    per element: the piecewise-linear part with one np.interp over the array (the same
    arithmetic as the scalar call) and its clamp, and the elements inside a sine's window from
    the profile itself."""
    v = np.interp(t, profile.t, profile.v)
    np.clip(v, profile.lo, profile.hi, out=v)
    for t0, t1, *_ in profile.sines:
        for k in np.nonzero((t >= t0) & (t < t1))[0]:
            v[k] = profile(float(t[k]))
    return v


def run_maneuver(man, fmu, progress=None, substeps="auto"):
    """Runs one Maneuver through the FMU (an FmuHandle) and the chassis; returns a Result.
    progress(frac) is called every 0.5 s of simulated time."""
    wall0 = time.perf_counter()
    dt, n = man.dt, man.n_steps
    rl = man.road_load
    chassis = Chassis(
        parameter_set=man.parameter_set,
        road=man.road,
        steering_ratio=man.steering_ratio,
        v0=man.v0,
        substeps=substeps,
        cda=rl["cda"],
        rho=rl["rho"],
        c_rr=rl["c_rr"],
    )
    var = fmu.var
    unknown = [k for k in man.fmu if k not in var]
    if unknown:
        raise KeyError(f"{man.case}: unknown FMU variables {unknown}")
    out_names = [nm for nm in FMU_OUTPUTS if nm in var]
    if man.speed_trace is not None:
        # a drive cycle: every battery output and every power loss the FMU has, for the energy split
        energy = [nm for nm in var if nm.startswith("Battery.") or nm.endswith("PowerLoss")]
        out_names += [nm for nm in energy if var[nm].causality == "output" and nm not in out_names]
    s = FMU2Slave(
        guid=fmu.md.guid,
        unzipDirectory=fmu.unzip_dir,
        modelIdentifier=fmu.md.coSimulation.modelIdentifier,
        instanceName=f"{man.case}:{man.run}",
    )
    log = []
    s.instantiate()
    try:
        s.setString([var["ParamsFile"].valueReference], [man.layout])
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        start = dict(chassis.fmu_parameters())
        start.update({k: v for k, v in chassis.fmu_inputs().items() if k in var})
        start["Driver.GasPedal"] = man.pedal(0.0)
        start["Driver.SteeringWheelAngle"] = man.steering(0.0)
        if man.brake_pedal is not None or man.acc is not None or man.speed_trace is not None:
            missing = [nm for nm in ("Driver.BrakePedal", "ADAS.Active", "ADAS.AccelRequest") if nm not in var]
            if missing:
                raise KeyError(f"{man.case}: the FMU has no {missing} (brake pedal, ACC)")
        if man.acc is not None:
            start["ADAS.Active"] = True
        start.update(man.fmu)
        _set(s, var, start)
        s.exitInitializationMode()
        parameters = {}
        for nm, v in var.items():
            if v.causality == "parameter" and v.type in ("Real", "Integer", "Boolean") and v.start is not None:
                try:
                    parameters[nm] = float(v.start) if v.type != "Boolean" else v.start in (True, "true", "1")
                except (TypeError, ValueError):
                    pass
        parameters.update({k: v for k, v in start.items() if k in parameters})

        # the FMI functions called directly, on preallocated arrays by address: fmpy's
        # setReal/getReal build the arrays per call, and its checked and logged wrappers cost
        # as much again (an error status is handled here instead)
        in_names = FMU_INPUTS + [nm for nm in OPTIONAL_INPUTS if nm in var]
        has_vy = "Vehicle.vy" in in_names
        # the brake pedal and the ACC's request, where the maneuver has them
        i_bp = i_acc = None
        if man.brake_pedal is not None or man.speed_trace is not None:
            i_bp = len(in_names)
            in_names.append("Driver.BrakePedal")
        if man.acc is not None:
            i_acc = len(in_names)
            in_names.append("ADAS.AccelRequest")
        in_vr = (ctypes.c_uint * len(in_names))(*[var[nm].valueReference for nm in in_names])
        in_val = (ctypes.c_double * len(in_names))()
        out_vr = (ctypes.c_uint * len(out_names))(*[var[nm].valueReference for nm in out_names])
        out_val = (ctypes.c_double * len(out_names))()
        out_np = np.frombuffer(out_val, dtype=np.float64)  # the same memory
        n_in, n_out = len(in_names), len(out_names)
        comp = s.component
        vp, sz = ctypes.c_void_p, ctypes.c_size_t
        set_real = _raw(s, "fmi2SetReal", [vp, vp, sz, vp])
        get_real = _raw(s, "fmi2GetReal", [vp, vp, sz, vp])
        do_step = _raw(s, "fmi2DoStep", [vp, ctypes.c_double, ctypes.c_double, ctypes.c_int])
        a_in_vr, a_in_val = ctypes.addressof(in_vr), ctypes.addressof(in_val)
        a_out_vr, a_out_val = ctypes.addressof(out_vr), ctypes.addressof(out_val)

        chassis_cols = CHASSIS_COLS + (TRACE_COLS if man.speed_trace is not None else [])
        cols = {nm: i for i, nm in enumerate(chassis_cols + out_names)}
        nc = len(chassis_cols)
        data = np.full((n + 1, len(cols)), np.nan)
        i_trq = [cols[f"PT.W{p}.Trq_Drive"] - nc for p in WHEELS]
        i_fric = [cols[f"Brake.W{p}.Trq_Req"] - nc for p in WHEELS] if f"Brake.W{WHEELS[0]}.Trq_Req" in cols else None
        # the driver's inputs at every t_k = k dt, as the maneuver's profiles give them
        t_grid = np.arange(n + 1) * dt
        pedals = on_grid(man.pedal, t_grid).tolist()
        swas = on_grid(man.steering, t_grid).tolist()
        decels = on_grid(man.brake, t_grid).tolist()
        release = man.brake_release_below
        brake_pedals = on_grid(man.brake_pedal, t_grid).tolist() if man.brake_pedal is not None else None
        acc = man.acc
        lead_vs = on_grid(acc["lead"], t_grid).tolist() if acc is not None else None
        # the lead vehicle's position along the path, trapezoidal in its speed profile
        lead_xs = None
        if acc is not None:
            lv = np.asarray(lead_vs)
            lead_xs = (acc["gap0"] + np.concatenate(([0.0], np.cumsum(0.5 * (lv[1:] + lv[:-1]) * dt)))).tolist()
        extra = [0.0, 0.0, 0.0, 0.0, 0.0]  # brake pedal, ACC request, lead x, lead v, gap (0 without ACC)
        # the speed-following driver (cosim/driver.py), updated every driver.dt
        follower = _follower(man, fmu, chassis) if man.speed_trace is not None else None
        if follower is not None:
            n_drv = max(1, round(follower.dt / dt))
            i_avail = (cols["MCU.TorqueAvailPropulsion"] - nc, cols["MCU.TorqueAvailRegen"] - nc)
            gas = bp = 0.0

        def record(k, st, pedal, swa, brake, nsub):
            v_ref = (follower.target(k * dt),) if follower is not None else ()
            data[k, :nc] = (
                st.vx, st.vy, st.yaw_rate, st.yaw, st.x, st.y, st.s, st.steer, st.ax, st.grade,
                *st.wheel_speed, *st.slip, *st.mu, *brake, pedal, swa, nsub, *extra, 0.0, 0.0, 0.0, *v_ref,
            )  # fmt: skip

        s.fmi2GetReal(comp, out_vr, n_out, out_val)  # (fmpy's: raises on an error status)
        data[0, nc:] = out_np
        st = chassis.state
        status = "ok"
        last = 0
        brake = (0.0, 0.0, 0.0, 0.0)
        for k in range(n):
            t = k * dt
            pedal = pedals[k]
            swa = swas[k]
            in_val[0] = pedal
            in_val[1] = swa
            in_val[2] = st.vx
            in_val[3] = st.yaw_rate
            in_val[4], in_val[5], in_val[6], in_val[7] = st.wheel_speed
            if has_vy:
                in_val[8] = st.vy
            if follower is not None:
                if k % n_drv == 0:
                    gas, bp = follower.update(t, st.vx, out_val[i_avail[0]], out_val[i_avail[1]])
                pedal = pedals[k] = gas
                in_val[0] = pedal
                in_val[i_bp] = extra[0] = bp
            elif i_bp is not None:
                bp = brake_pedals[k] if st.vx > man.brake_pedal_release_below else 0.0
                in_val[i_bp] = extra[0] = bp
            if acc is not None:
                # the harness's ACC law: speed and gap errors to an acceleration request
                gap = lead_xs[k] - st.s
                want = acc["standstill"] + acc["time_gap"] * st.vx
                a = acc["k_speed"] * (lead_vs[k] - st.vx) + acc["k_gap"] * (gap - want)
                in_val[i_acc] = extra[1] = min(max(a, acc["a_min"]), acc["a_max"])
                extra[2], extra[3], extra[4] = lead_xs[k], lead_vs[k], gap
            record(k, st, pedal, swa, brake, chassis.last_substeps)
            if (
                set_real(comp, a_in_vr, n_in, a_in_val) > 1
                or do_step(comp, t, dt, 1) > 1
                or get_real(comp, a_out_vr, n_out, a_out_val) > 1
            ):
                status = f"FMU error at t = {t:.3f} s"
                break
            data[k + 1, nc:] = out_np
            trq = [out_val[i] for i in i_trq]
            if math.isnan(out_np.sum()) and np.isnan(out_np).any():  # (the sum: NaN or +-inf)
                status = f"NaN in the FMU outputs at t = {t + dt:.3f} s"
                last = k + 1
                break
            decel = decels[k]
            brake = chassis.brake_torques(decel if st.vx > release else 0.0)
            if i_fric is not None:
                # the FMU's friction-brake requests, fading as a wheel stops (never driving it back)
                ws = st.wheel_speed
                brake = tuple(
                    b - out_val[i] * math.tanh(w / 1.0) for b, i, w in zip(brake, i_fric, ws, strict=True)
                )
            try:
                st = chassis.step(dt, [a + b for a, b in zip(trq, brake, strict=True)], swa)
            except SpinOut as e:
                status = e.reason + f" at t = {e.t:.3f} s"
                last = k
                break
            if math.isnan(st.vx):
                status = f"NaN in the chassis at t = {t + dt:.3f} s"
                last = k
                break
            last = k + 1
            if progress is not None and (k + 1) % 500 == 0:
                progress((k + 1) / n)
        else:
            if follower is not None:
                pedals[n] = gas
            record(n, st, pedals[n], swas[n], brake, chassis.last_substeps)
        if status == "ok":
            last = n
        else:
            record(last, st, pedals[last], swas[last], brake, chassis.last_substeps)
        s.terminate()
    finally:
        s.freeInstance()
    data = data[: last + 1]
    # the road loads of each step, from the speed and gradient at its start as the chassis takes
    # them, for all rows at once (no cost per step)
    forces = chassis.road_load_forces(data[:, cols["vx"]], data[:, cols["grade"]], xp=np)
    for name, f in zip(("F_grade", "F_aero", "F_roll"), forces, strict=True):
        data[:, cols[name]] = f
    if progress is not None:
        progress(1.0)
    return Result(
        case=man.case,
        run=man.run,
        maneuver=man,
        t=dt * np.arange(last + 1),
        data=data,
        cols=cols,
        status=status,
        wall_time=time.perf_counter() - wall0,
        fmu_log=log,
        parameters=parameters,
    )


_THROTTLE_MAPS = {}  # (fmu path, layout, start values) -> ThrottleMap, once per process


def _follower(man, fmu, chassis):
    """The SpeedFollower of a maneuver with a [speed_trace]: the throttle map read from the FMU
    with the run's layout and [fmu] table, the chassis' mass and inertias, the FMU's
    Brake.MaxDecel and PedalDeadBandLimit."""
    from .driver import SpeedFollower, ThrottleMap, fmu_parameter_values, rotating_mass

    key = (fmu.path, man.layout, tuple(sorted((k, repr(v)) for k, v in man.fmu.items())))
    if key not in _THROTTLE_MAPS:
        _THROTTLE_MAPS[key] = ThrottleMap.from_fmu(fmu, man.layout, start={**chassis.fmu_parameters(), **man.fmu})
    values = fmu_parameter_values(man.layout, man.fmu)
    p = chassis.params
    return SpeedFollower(
        man.speed_trace,
        _THROTTLE_MAPS[key],
        m=p.m,
        m_eff=p.m + rotating_mass(values, p.R_w, p.I_y_w),
        wheel_radius=p.R_w,
        max_decel=values["Brake.MaxDecel"],
        road_load=man.road_load,
        pedal_dead_band=values["PedalDeadBandLimit"],
        **man.driver,
    )


# ----------------------------------------------------------------------------------------- many runs

_WORKER_FMU = {}  # per worker process: fmu path -> FmuHandle (extracted once per process)


def _run_one(task):
    path, run, short, fmu_path, unzip_dir, demo = task
    from .maneuver import load_maneuver

    fmu = _WORKER_FMU.get(fmu_path)
    if fmu is None:
        fmu = _WORKER_FMU[fmu_path] = FmuHandle(fmu_path, unzip_dir)
    man = load_maneuver(path, short=short, demo=demo)[run]
    return run_maneuver(man, fmu)


def run_cases(paths, fmu_path, short=False, workers=None, progress=None, demo=False):
    """Runs every run of every maneuver file in `paths`, on `workers` processes (default: the
    CPU count, at most 2 here), and returns {(case, run): Result} in file order (short, demo: the
    files' [short] or [demo] variants, cosim/maneuver.py). The longest runs start first.
    progress(done, total, label) is called as runs finish."""
    import concurrent.futures as cf
    import multiprocessing as mp
    import os

    from .maneuver import load_maneuver

    handle = FmuHandle(fmu_path)  # extracted once, shared by the workers
    compiled_function()  # compiled (or loaded from the cache) once, here: forked workers inherit it
    tasks = []
    for p in paths:
        for run, man in load_maneuver(p, short=short, demo=demo).items():
            tasks.append((str(p), run, short, str(fmu_path), handle.unzip_dir, demo, man.duration))
    order = [(pathlib_stem(t[0]), t[1]) for t in tasks]
    # the longest first (a drive cycle takes minutes, the rest seconds: started last, it would run
    # alone at the end), in file order among equals
    tasks = [t[:6] for t in sorted(tasks, key=lambda t: -t[6])]
    workers = workers or min(2, os.cpu_count() or 1)
    results = {}
    done = 0
    if progress:
        progress(0, len(tasks), "")
    if workers <= 1:
        for task in tasks:
            r = _run_one(task)
            results[(r.case, r.run)] = r
            done += 1
            if progress:
                progress(done, len(tasks), f"{r.case}:{r.run}")
    else:
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork")) as ex:
            futures = [ex.submit(_run_one, t) for t in tasks]
            for fut in cf.as_completed(futures):
                r = fut.result()
                results[(r.case, r.run)] = r
                done += 1
                if progress:
                    progress(done, len(tasks), f"{r.case}:{r.run}")
    return {k: results[k] for k in order}


def pathlib_stem(p):
    import pathlib

    return pathlib.Path(p).stem
