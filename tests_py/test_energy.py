"""The battery behind the motors (beyond the report; src/model/powertrain/battery.rs) through the
packaged FMU alone: external torque requests drive the motors against wheels held at a speed, so
the terminal power is known, and the battery's outputs are checked against the equivalent
circuit written here independently: I solves R I^2 - V_oc I + P = 0, V = V_oc - R I, loss R I^2,
SOC falls by the charge drawn. With the default (Battery.Model 0, the report's ideal battery)
nothing of the powertrain changes."""

import tomllib

import numpy as np
import pytest

from fmu_helpers import DEFAULTS, PARAMS_DIR, WHEELS, run_steps

R_WHEEL = DEFAULTS["VehicleParams"]["WheelRadius"]
BAT = DEFAULTS["Battery"]
OCV = [BAT[f"OCV_{k}"] for k in range(0, 101, 10)]
OUT = ["Battery.Power", "Battery.Energy", "Battery.SOC", "Battery.Voltage", "Battery.Current", "Battery.PowerLoss"]
C = {n: i for i, n in enumerate(OUT)}


def ocv(soc):
    return float(np.interp(soc, np.linspace(0.0, 1.0, 11), OCV))


def run(slave, model, torque_nm, n, speed_mps=20.0, soc0=None, extra=None):
    vals = {f"PT.W{w}.rotv": speed_mps / R_WHEEL for w in WHEELS}
    vals.update({f"TorqueRequest.{w}": torque_nm for w in WHEELS})
    vals["Battery.Model"] = model
    if soc0 is not None:
        vals["Battery.SOC_init"] = soc0
    vals.update(extra or {})
    slave.init("awd_2x2.toml", vals)
    return run_steps(slave, n, outputs=OUT)[1]


@pytest.mark.parametrize("torque", [400.0, -300.0])
def test_equivalent_circuit_current_voltage_loss_and_soc(slave, torque):
    """Battery.Model 1 at 20 m/s, 1 s of a constant request (after the motors' lag): I = P / V,
    V = V_oc(SOC) - R I (sags in traction, rises in regeneration), loss = R I^2, and the SOC moves by
    the integral of I over 3600 Battery.Capacity."""
    y = run(slave, 1, torque, 1000)
    r, cap = BAT["R_internal"], BAT["Capacity"]
    names = ("Battery.Power", "Battery.Voltage", "Battery.Current", "Battery.PowerLoss", "Battery.SOC")
    p, v, i, loss, soc = (y[-1, C[k]] for k in names)
    assert abs(p) > 20e3, p
    v_oc = ocv(soc)
    i_want = 2 * p / (v_oc + np.sqrt(v_oc**2 - 4 * r * p))
    assert i == pytest.approx(i_want, rel=1e-9)
    assert i == pytest.approx(p / v, rel=1e-9)
    assert v == pytest.approx(v_oc - r * i, rel=1e-12)
    assert loss == pytest.approx(r * i * i, rel=1e-9)
    if torque > 0:
        assert v < v_oc and i > 0 and soc < BAT["SOC_init"]
    else:
        assert v > v_oc and i < 0 and soc > BAT["SOC_init"]
    # SOC: the trapezoid of the current over the run
    charge = np.trapezoid(y[:, C["Battery.Current"]], dx=1e-3)
    assert BAT["SOC_init"] - soc == pytest.approx(charge / (3600 * cap), rel=2e-3)


def test_soc_falls_in_traction_and_rises_in_regeneration(slave):
    """One run: 2 s of traction then 2 s of regeneration: SOC falls, then rises."""
    vals = {f"PT.W{w}.rotv": 20.0 / R_WHEEL for w in WHEELS}
    vals.update({f"TorqueRequest.{w}": 400.0 for w in WHEELS})
    vals["Battery.Model"] = 1
    slave.init("awd_2x2.toml", vals)

    def inputs(k):
        return {f"TorqueRequest.{w}": -300.0 for w in WHEELS} if k == 2000 else None

    y = run_steps(slave, 4000, outputs=OUT, inputs=inputs)[1]
    soc = y[:, C["Battery.SOC"]]
    assert soc[2000] < soc[0] - 1e-4
    assert soc[4000] > soc[2000] + 1e-4
    assert np.all(np.diff(soc[100:2000]) <= 0) and np.all(np.diff(soc[2200:]) >= 0)


def test_the_ideal_default_battery_changes_nothing(slave, make_slave):
    """Battery.Model 0 (default): no loss, V = V_oc(SOC), I = P / V; Battery.Power and Energy equal
    those of the equivalent-circuit run (the battery model only reads the powertrain's power)."""
    y0 = run(slave, 0, 400.0, 500)
    assert np.all(y0[:, C["Battery.PowerLoss"]] == 0.0)
    soc = y0[-1, C["Battery.SOC"]]
    assert y0[-1, C["Battery.Voltage"]] == pytest.approx(ocv(soc), rel=1e-12)
    assert y0[-1, C["Battery.Current"]] == pytest.approx(y0[-1, C["Battery.Power"]] / ocv(soc), rel=1e-9)
    y1 = run(make_slave(), 1, 400.0, 500)
    for k in ("Battery.Power", "Battery.Energy"):
        assert np.array_equal(y0[:, C[k]], y1[:, C[k]]), k
    assert y1[-1, C["Battery.PowerLoss"]] > 0.0


def test_energy_balance_with_losses_in_traction_and_regeneration(slave):
    """params/losses.toml (every loss on): over 3 s of traction then 3 s of regeneration against
    wheels held at 20 m/s, the battery's terminal energy equals the wheel work plus PT.PowerLoss
    within 1 % in each phase; the motors' and inverters' efficiency (wheel work / battery energy in
    traction, battery energy / wheel work in regeneration) is 0.70-0.98; Battery.Current =
    Battery.Power / Battery.Voltage throughout."""
    outs = [*OUT, "PT.PowerLoss", "PT.LossEnergy", *[f"PT.W{w}.Trq_Drive" for w in WHEELS]]
    c = {n: i for i, n in enumerate(outs)}
    w = 20.0 / R_WHEEL
    vals = {f"PT.W{p}.rotv": w for p in WHEELS}
    vals.update({f"TorqueRequest.{p}": 400.0 for p in WHEELS})
    slave.init("losses.toml", vals)

    def inputs(k):
        return {f"TorqueRequest.{p}": -300.0 for p in WHEELS} if k == 3000 else None

    y = run_steps(slave, 6000, outputs=outs, inputs=inputs)[1]
    wheel = sum(y[:, c[f"PT.W{p}.Trq_Drive"]] for p in WHEELS) * w
    for lo, hi, kind in ((0, 3000, "traction"), (3000, 6000, "regeneration")):
        part = slice(lo, hi + 1)
        e_batt = np.trapezoid(y[part, c["Battery.Power"]], dx=1e-3)
        e_wheel = np.trapezoid(wheel[part], dx=1e-3)
        e_loss = np.trapezoid(y[part, c["PT.PowerLoss"]], dx=1e-3)
        assert e_loss > 0.0
        assert e_batt == pytest.approx(e_wheel + e_loss, rel=0.01), kind
        eff = e_wheel / e_batt if kind == "traction" else e_batt / e_wheel
        print(f"{kind}: battery {e_batt / 1e3:.2f} kJ, wheels {e_wheel / 1e3:.2f} kJ, losses {e_loss / 1e3:.2f} kJ, "
              f"balance error {(e_batt - e_wheel - e_loss) / abs(e_batt):.2e}, efficiency {eff:.3f}")
        assert 0.70 <= eff <= 0.98, (kind, eff)
        # the FMU's own integrals (per integration segment) say the same
        e_batt_fmu = y[hi, c["Battery.Energy"]] - y[lo, c["Battery.Energy"]]
        e_loss_fmu = y[hi, c["PT.LossEnergy"]] - y[lo, c["PT.LossEnergy"]]
        assert e_batt_fmu == pytest.approx(e_batt, rel=1e-9) and e_loss_fmu == pytest.approx(e_loss, rel=1e-9)
    i, p, v = (y[1:, c[k]] for k in ("Battery.Current", "Battery.Power", "Battery.Voltage"))
    assert np.allclose(i, p / v, rtol=1e-9)


def test_without_loss_maps_nothing_is_lost(slave):
    """The default (no loss map): PT.PowerLoss = 0 and Battery.Power = the sum of T x w of the
    motors exactly, as in the report."""
    motors = [f"PT.Motor.{p}.{q}" for p in ("FL", "FR", "RL", "RR") for q in ("Trq", "rotv")]
    outs = ["PT.PowerLoss", "Battery.Power", *motors, "PT.LossEnergy"]
    vals = {f"PT.W{p}.rotv": 20.0 / R_WHEEL for p in WHEELS}
    vals.update({f"TorqueRequest.{p}": 400.0 for p in WHEELS})
    slave.init("awd_2x2.toml", vals)
    y = run_steps(slave, 500, outputs=outs)[1]
    assert np.all(y[:, 0] == 0.0) and np.all(y[:, -1] == 0.0)
    mech = sum(y[:, 2 + 2 * k] * y[:, 3 + 2 * k] for k in range(4))
    assert np.array_equal(y[:, 1], mech)


def test_the_shipped_loss_map_is_its_stated_model():
    """params/loss_pmsm_100kw.toml is what cosim/loss_map.py's loss model writes, and that model
    has the efficiencies its docstring states (rated point 95.4 %, 50 N m at 1000 rad/s 97 %)."""
    from cosim import loss_map

    assert loss_map.FILE.read_text() == loss_map.text()
    eff = lambda t, w: t * w / (t * w + loss_map.loss_w(t, w))  # noqa: E731
    assert eff(250.0, 400.0) == pytest.approx(0.954, abs=0.001)
    assert eff(50.0, 1000.0) == pytest.approx(0.970, abs=0.001)


LOSSES = tomllib.loads((PARAMS_DIR / "losses.toml").read_text())
ETA = LOSSES["PTparams"]["FrontAxle"]["Trans_efficiency"]
DRAG = LOSSES["PTparams"]["FrontAxle"]["DragTorque"]  # N m per axle at the wheels


def test_the_driveline_loses_eta_and_drag_and_the_wheel_still_gets_its_request(slave):
    """params/losses.toml, 400 N m asked at each wheel held at 20 m/s: the motor control makes up
    for the transmission, so each wheel gets its request (steady state); the part of PT.PowerLoss
    that is not the motors' is the gear's (1/eta - 1) of the wheel power plus the drag's
    DragTorque x wheel speed per axle, and the motors' torque is the request / (eta ratio) plus
    the drag at the rotor."""
    motors = [f"PT.Motor.{p}.{q}" for p in ("FL", "FR", "RL", "RR") for q in ("Trq", "PowerLoss")]
    outs = ["PT.PowerLoss", *[f"PT.W{p}.Trq_Drive" for p in WHEELS], *motors]
    c = {n: i for i, n in enumerate(outs)}
    w = 20.0 / R_WHEEL
    vals = {f"PT.W{p}.rotv": w for p in WHEELS}
    vals.update({f"TorqueRequest.{p}": 400.0 for p in WHEELS})
    slave.init("losses.toml", vals)
    y = run_steps(slave, 3000, outputs=outs)[1][-1]  # the shaft's ringing has decayed to 1e-8
    for p in WHEELS:
        assert y[c[f"PT.W{p}.Trq_Drive"]] == pytest.approx(400.0, rel=1e-6), p
    ratio = DEFAULTS["PTparams"]["FrontAxle"]["Trans_ratio"]
    drag_rotor = 0.5 * DRAG / ratio  # one unit of a two-motor axle
    for p in ("FL", "FR", "RL", "RR"):
        assert y[c[f"PT.Motor.{p}.Trq"]] == pytest.approx(400.0 / (ETA * ratio) + drag_rotor, rel=1e-6)
    motor_loss = sum(y[c[f"PT.Motor.{p}.PowerLoss"]] for p in ("FL", "FR", "RL", "RR"))
    driveline = y[c["PT.PowerLoss"]] - motor_loss
    want = 4 * 400.0 * w * (1.0 / ETA - 1.0) + 2 * DRAG * w
    print(f"driveline loss {driveline:.1f} W (gear + drag: {want:.1f} W), motors {motor_loss:.1f} W")
    assert driveline == pytest.approx(want, rel=1e-6)


@pytest.mark.parametrize("layout", ["losses.toml", "awd_2x2.toml"])
@pytest.mark.parametrize("kind", ["propulsion", "regeneration"])
def test_the_availability_is_what_the_wheels_get_at_the_battery_limit(slave, layout, kind):
    """At 40 m/s the battery's limits bind: full gas pedal against Battery.PowerLimitDischarge
    (250 kW), full brake pedal (regeneration first) against Battery.PowerLimitCharge (-75 kW). The
    availability the main control unit reports (MCU.TorqueAvailPropulsion / ...Regen) is what the
    wheels get (within 0.5 %) while the battery is at its limit. With losses the propulsion
    availability is less than P / w (the motors, inverters and transmissions take their part on
    the way) and the regeneration availability more (the wheel gives the losses too)."""
    avail_name = "MCU.TorqueAvailPropulsion" if kind == "propulsion" else "MCU.TorqueAvailRegen"
    outs = [avail_name, "Battery.Power", *[f"PT.W{p}.Trq_Drive" for p in WHEELS]]
    c = {n: i for i, n in enumerate(outs)}
    w = 40.0 / R_WHEEL
    vals = {f"PT.W{p}.rotv": w for p in WHEELS}
    vals["Vehicle.vx"] = 40.0
    vals.update({"Driver.GasPedal": 1.0} if kind == "propulsion" else {"Driver.BrakePedal": 1.0})
    slave.init(layout, vals, external=None)
    y = run_steps(slave, 2000, outputs=outs)[1][-1]
    p_lim = 250e3 if kind == "propulsion" else -75e3
    wheel = sum(y[c[f"PT.W{p}.Trq_Drive"]] for p in WHEELS)
    avail = y[c[avail_name]]
    print(f"{layout} {kind}: availability {avail:.1f} N m, wheels {wheel:.1f} N m, "
          f"battery {y[c['Battery.Power']] / 1e3:.2f} kW, P/w {p_lim / w:.1f} N m")
    assert y[c["Battery.Power"]] == pytest.approx(p_lim, rel=0.005)
    assert wheel == pytest.approx(avail, rel=0.005)
    if layout == "losses.toml":
        assert abs(avail) < 0.97 * abs(p_lim / w) if kind == "propulsion" else abs(avail) > abs(p_lim / w) / 0.97
    else:
        assert avail == pytest.approx(p_lim / w, rel=1e-12)


@pytest.mark.parametrize("kind", ["propulsion", "regeneration"])
def test_the_packs_current_limit_binds_when_tighter_than_the_hosts_power_limit(slave, kind):
    """params/losses.toml with Battery.CurrentMaxDischarge 400 A (full gas pedal) or
    Battery.CurrentMaxCharge 100 A (full brake pedal) at 40 m/s: the limit in force
    (Battery.DischargeLimit / ChargeLimit) is the terminal power at that current,
    (V_oc - R I) I and -(V_oc + R I) I, below the host's 250 / -75 kW; the battery delivers it within
    0.5 % and its current stays within 0.5 % of the limit; the wheels get the availability."""
    limit_name = "Battery.DischargeLimit" if kind == "propulsion" else "Battery.ChargeLimit"
    avail_name = "MCU.TorqueAvailPropulsion" if kind == "propulsion" else "MCU.TorqueAvailRegen"
    outs = [limit_name, avail_name, "Battery.Power", "Battery.Current", "Battery.SOC",
            *[f"PT.W{p}.Trq_Drive" for p in WHEELS]]  # fmt: skip
    c = {n: i for i, n in enumerate(outs)}
    w = 40.0 / R_WHEEL
    vals = {f"PT.W{p}.rotv": w for p in WHEELS}
    vals["Vehicle.vx"] = 40.0
    if kind == "propulsion":
        vals.update({"Driver.GasPedal": 1.0, "Battery.CurrentMaxDischarge": 400.0})
    else:
        vals.update({"Driver.BrakePedal": 1.0, "Battery.CurrentMaxCharge": 100.0})
    slave.init("losses.toml", vals, external=None)
    y = run_steps(slave, 2000, outputs=outs)[1][-1]
    r, v_oc = BAT["R_internal"], ocv(y[c["Battery.SOC"]])
    want = (v_oc - r * 400.0) * 400.0 if kind == "propulsion" else -(v_oc + r * 100.0) * 100.0
    print(f"{kind}: limit {y[c[limit_name]] / 1e3:.2f} kW (pack: {want / 1e3:.2f}), battery "
          f"{y[c['Battery.Power']] / 1e3:.2f} kW, {y[c['Battery.Current']]:.1f} A")
    assert y[c[limit_name]] == pytest.approx(want, rel=1e-3)  # V_oc of the tick's SOC
    assert abs(want) < (250e3 if kind == "propulsion" else 75e3)
    assert y[c["Battery.Power"]] == pytest.approx(want, rel=0.005)
    assert abs(y[c["Battery.Current"]]) == pytest.approx(400.0 if kind == "propulsion" else 100.0, rel=0.005)
    wheel = sum(y[c[f"PT.W{p}.Trq_Drive"]] for p in WHEELS)
    assert wheel == pytest.approx(y[c[avail_name]], rel=0.005)


def test_without_pack_limits_the_hosts_limits_are_in_force(slave):
    """The default (all four pack limits 0): Battery.DischargeLimit and ChargeLimit are the host's
    inputs, whatever they are."""
    vals = {"Battery.PowerLimitDischarge": 123e3, "Battery.PowerLimitCharge": -45e3, "Driver.GasPedal": 0.5}
    slave.init("awd_2x2.toml", vals, external=None)
    y = run_steps(slave, 10, outputs=["Battery.DischargeLimit", "Battery.ChargeLimit"])[1][-1]
    assert list(y) == [123e3, -45e3]


def test_regression_a_torque_held_against_stopped_wheels_settles_with_losses(slave):
    """params/losses.toml (eta 0.97), wheels held at 0, 800 N m asked at each: the transmissions
    hold the torque without chattering (the direction of flow flipped with the rotor's creep
    before the gear counted as still below 0.1 rad/s: the body torque swung by 22 N m step to step):
    over the last second the body torque and the motor torques only settle (by less than 0.05 N m),
    the rotors stand, and the wheels get their request."""
    outs = ["PT.Trq_Supp2Bdy1.y", "PT.Motor.RL.Trq", "PT.Motor.RL.rotv", *[f"PT.W{p}.Trq_Drive" for p in WHEELS]]
    c = {n: i for i, n in enumerate(outs)}
    vals = {f"PT.W{p}.rotv": 0.0 for p in WHEELS}
    vals.update({f"TorqueRequest.{p}": 800.0 for p in WHEELS})
    slave.init("losses.toml", vals)
    y = run_steps(slave, 3000, outputs=outs)[1][2000:]
    for k in ("PT.Trq_Supp2Bdy1.y", "PT.Motor.RL.Trq"):
        assert np.ptp(y[:, c[k]]) < 0.05, (k, np.ptp(y[:, c[k]]))
        assert np.abs(np.diff(y[-200:, c[k]])).max() < 1e-5, k
    assert np.abs(y[:, c["PT.Motor.RL.rotv"]]).max() < 1e-3
    assert y[-1, c["PT.Trq_Supp2Bdy1.y"]] == pytest.approx(-3200.0, rel=1e-6)
    for p in WHEELS:
        assert y[-1, c[f"PT.W{p}.Trq_Drive"]] == pytest.approx(800.0, rel=1e-6)
