"""The FMU's drive-cycle figures (cosim/cycle.py) beside FASTSim 3's for the same car on the same
trace (cosim/fastsim_check.py): `python -m cosim.cycle` prints the table and writes it to
out/cycles/fastsim.md; the README quotes it.

The same car: `vehicle_from_summary` turns cosim.cycle.vehicle_summary (mass, rotating inertia of the
wheels and the rotors, road loads of the maneuver's [road_load], wheel radius, motors, transmission,
battery pack and resistance, regeneration fade) into fastsim_check's vehicle dict. What FASTSim
cannot take as the FMU has it, and how it is given instead:

- the motors' loss map (torque x speed): FASTSim's motor efficiency depends on the power fraction
  only, so the map is given as efficiency over power at the trace's mean moving speed
  (fastsim_check.loss_map_efficiency; all motors at the same share of their power);
- the transmission's drag torque: as the rolling resistance it equals, DragTorque / (R_w m g) per
  driven axle (g 9.81 as the chassis; FASTSim's own is 9.80665), so FASTSim's motor pays it through
  the transmission's efficiency too, which the FMU's drag at the rotor does not: about 1/eta - 1 =
  3 % of the drag's energy (1 Wh on the UDDS); the efficiency: the driven axles' mean;
- the equivalent-circuit battery: an efficiency over C-rate at the open-circuit voltage of
  Battery.SOC_init behind Battery.R_internal (no SOC dependence);
- one speed for the whole car (no tyre slip, no cornering, no suspension): FASTSim drives exactly
  the trace; the FMU's driver follows it within its tracking error.
"""

from __future__ import annotations

import numpy as np

from .fastsim_check import fastsim_cycle, loss_map_efficiency, mean_moving_speed_kmh

G = 9.81
SHIPPED_MAP = "loss_pmsm_100kw.toml"


def vehicle_from_summary(s: dict, loss_map_speed_kmh: float) -> dict:
    """fastsim_check's vehicle dict of cosim.cycle.vehicle_summary `s` (module doc)."""
    driven = [m for m in s["motors"] if m["n_motor"] > 0]
    if not driven:
        raise ValueError(f"{s['case']}: no motor")
    m0 = driven[0]
    if any(m["loss_map"] != m0["loss_map"] or m["p_max_w"] != m0["p_max_w"] for m in driven):
        raise ValueError(f"{s['case']}: FASTSim has one motor type; the axles differ")
    if m0["loss_map"]:
        if m0["loss_map"] != SHIPPED_MAP:
            raise ValueError(f"no FASTSim efficiency table for LossMap {m0['loss_map']!r}")
        w_rotor = loss_map_speed_kmh / 3.6 / s["wheel_radius_m"] * m0["trans_ratio"]
        efficiency: float | tuple = loss_map_efficiency(m0["p_max_w"], m0["t_max_nm"], w_rotor)
    else:
        efficiency = 1.0
    rotors = sum(m["n_motor"] * m["rotor_inertia_kgm2"] * m["trans_ratio"] ** 2 for m in s["motors"])
    drag_crr = sum(m["drag_torque_nm"] for m in driven) / (s["wheel_radius_m"] * s["mass_kg"] * G)
    n = [m["n_motor"] for m in s["motors"]]
    veh = {
        "mass_kg": s["mass_kg"],
        "drag_area_m2": s["drag_area_m2"],
        "air_density": s["air_density_kgm3"],
        "rolling_coefficient": s["rolling_coefficient"] + drag_crr,
        "wheel_radius_m": s["wheel_radius_m"],
        "motor_power_w": s["motor_power_total_w"],
        "motor_efficiency": efficiency,
        "battery_capacity_kwh": s["battery_energy_kwh"],
        "aux_power_w": 0.0,
        "wheel_inertia_kg_m2": s["n_wheels"] * s["wheel_inertia_kgm2"] + rotors,
        "transmission_efficiency": float(np.mean([m["trans_efficiency"] for m in driven])),
        "regen_fade_speed_ms": s["brake_regen_fade_speed_mps"],
        "soc_init": s["battery_soc_init"],
        "drive_type": "AWD" if all(n) else ("FWD" if n[0] else "RWD"),
    }
    if s["battery_model"] == 1:
        veh["battery_voltage_v"] = float(np.interp(s["battery_soc_init"], np.linspace(0, 1, 11), s["battery_ocv_v"]))
        veh["battery_resistance_ohm"] = s["battery_r_internal_ohm"]
    return veh


# (label, FMU figure from cycle.analyse's dict, FASTSim figure from fastsim_cycle's dict, decimals)
KWH = 3.6e6
ROWS = (
    ("distance [km]", lambda f: f["distance_m"] / 1e3, lambda r: r["distance_km"], 2),
    ("consumption at the battery terminals [Wh/km]", lambda f: f["wh_per_km"], lambda r: r["wh_per_km"], 1),
    ("battery energy out [kWh]", lambda f: f["battery_out_j"] / KWH, lambda r: r["battery_traction_wh"] / 1e3, 3),
    ("battery energy back (regeneration) [kWh]", lambda f: f["battery_in_j"] / KWH,
     lambda r: r["regen_energy_wh"] / 1e3, 3),
    ("recovered share (back / out)", lambda f: f["recovered_share"], lambda r: r["recovered_share"], 3),
    ("aerodynamic drag [kWh]", lambda f: -f["aero_j"] / KWH, lambda r: r["aero_wh"] / 1e3, 3),
    ("rolling resistance [kWh]", lambda f: -f["rolling_j"] / KWH, lambda r: r["rolling_wh"] / 1e3, 3),
    ("friction brakes [kWh]", lambda f: -f["friction_brake_j"] / KWH, lambda r: r["friction_brake_wh"] / 1e3, 3),
    ("motors and inverters [kWh]", lambda f: f["motor_loss_j"] / KWH, lambda r: r["motor_loss_wh"] / 1e3, 3),
    ("transmissions and drag [kWh]", lambda f: f["driveline_loss_j"] / KWH,
     lambda r: r["transmission_loss_wh"] / 1e3, 3),
    ("battery internal loss [kWh]", lambda f: f["battery_internal_loss_j"] / KWH,
     lambda r: r["battery_loss_wh"] / 1e3, 3),
)  # fmt: skip


def compare(figs: dict, summary: dict, t, v) -> list[tuple[str, float, float, int]]:
    """[(label, FMU, FASTSim, decimals)] for one cycle run: `figs` = cosim.cycle.analyse of the run,
    `summary` its vehicle_summary, (t, v) the trace it followed (s, m/s)."""
    veh = vehicle_from_summary(summary, mean_moving_speed_kmh((np.asarray(t, float), np.asarray(v, float))))
    r = fastsim_cycle(veh, (np.asarray(t, float), np.asarray(v, float)))
    # FASTSim's drag torque sits in its rolling resistance: move it back to the driveline row
    crr = summary["rolling_coefficient"]
    share = (veh["rolling_coefficient"] - crr) / veh["rolling_coefficient"]
    r = {**r, "rolling_wh": r["rolling_wh"] * (1 - share), "transmission_loss_wh": r["transmission_loss_wh"]
         + r["rolling_wh"] * share}  # fmt: skip
    return [(label, fmu(figs), fs(r), nd) for label, fmu, fs, nd in ROWS]


def markdown(case: str, rows) -> str:
    """A markdown table of compare()'s rows with the difference in %."""
    lines = [f"| {case} | FMU + chassis | FASTSim 3.1 | difference |", "|---|---:|---:|---:|"]
    for label, a, b, nd in rows:
        diff = f"{100 * (b - a) / a:+.1f} %" if abs(a) > 1e-9 else "-"
        lines.append(f"| {label} | {a:.{nd}f} | {b:.{nd}f} | {diff} |")
    return "\n".join(lines)
