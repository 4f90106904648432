"""The CommonRoad chassis of cosim/chassis.py as an FMI 2.0 co-simulation slave (pythonfmu 0.7.0).

Model identifier `CommonRoadChassis`. Built by `cosim.chassis_fmu.build_chassis_fmu()` (which runs
`pythonfmu build` on this file); the FMU carries this script and, as a package `cosim` without the
fmpy loop, a copy of `cosim/chassis.py`, `cosim/maneuver.py` and the maneuver files in its
resources. Like every pythonfmu FMU it runs only inside a Python host process that has numpy and
commonroad-vehicle-models (libcosimpy and fmpy in this venv are such hosts).

Variable names are those of the EvPropulsion variables they connect to, so every connection of the
MiL system is "same name, other side" (SystemStructure.ssd):

  inputs      PT.W<pos>.Trq_Drive (N.m, <pos> = FL FR RL RR)   drive torque on each wheel
              Driver.SteeringWheelAngle (rad, ISO 8855: + left)
  outputs     Vehicle.vx (m/s), Vehicle.YawRate (rad/s, + left), PT.W<pos>.rotv (rad/s)
              and for plots/tests: Vehicle.vy, .yaw, .x, .y, .s (road coordinate), .ax, .steer,
              .grade, Slip.<pos> (FMU convention: traction +), Mu.<pos>, Brake.<pos> (N.m, the
              friction-brake torque applied over the last step), Trq_Applied.<pos> (N.m, the drive
              torque the last step integrated with), SubstepsUsed (RK4 substeps of the last step),
              Ok (false once the car spun out or rolled backwards)
  parameters  Maneuver (String): a file of cosim/maneuvers/ (name or path); it sets the road,
              the start speed v0, the CommonRoad parameter set, the steering ratio and the
              friction-brake profile. "" = a dry flat road with the parameters below.
              Run (String, "" = the file's first run), Short (Boolean: the file's [short] variant),
              Substeps (Integer, 0 = the wrapper's "auto"), and, used only without a maneuver:
              ParameterSet (Integer, 2), SteeringRatio (Real, 15), v0 (Real, 0.5 m/s).

do_step(t, h) is one `Chassis.step(h, torques + brakes, steering_wheel_angle)` with the inputs
held over [t, t + h], exactly what cosim/loop.py calls per step; the friction brakes
are computed here as there (`Chassis.brake_torques(decel(t))` while vx > the maneuver's
release_below). A spin-out ends the step with an error (the master stops), logged with its reason.
"""

from __future__ import annotations

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

WHEELS = ("FL", "FR", "RL", "RR")


class CommonRoadChassis(Fmi2Slave):
    author = "EvPropulsion tests"
    description = (
        "CommonRoad multi-body chassis (commonroad-vehicle-models 3.0.2, vehicle_dynamics_mb) driven "
        "by four wheel drive torques; ISO 8855 signs; cosim/chassis.py"
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # parameters
        self.maneuver = ""
        self.run = ""
        self.short = False
        self.substeps = 0
        self.parameter_set = 2
        self.steering_ratio = 15.0
        self.v0 = 0.5
        # inputs
        self.trq = [0.0, 0.0, 0.0, 0.0]
        self.swa = 0.0
        # model (built lazily from the parameters, rebuilt if they change before the first step)
        self._chassis = None
        self._man = None
        self._config = None
        self._stepped = False
        self._brake = (0.0, 0.0, 0.0, 0.0)
        self._applied = (0.0, 0.0, 0.0, 0.0)

        def par(var, attr):
            var.getter = lambda: getattr(self, attr)
            var.setter = lambda v: setattr(self, attr, v)
            self.register_variable(var, nested=False)

        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        par(String("Maneuver", description="maneuver file (cosim/maneuvers/), '' = none", **fixed), "maneuver")
        par(String("Run", description="run of the maneuver file, '' = its first", **fixed), "run")
        par(Boolean("Short", description="the maneuver file's [short] variant", **fixed), "short")
        par(Integer("Substeps", description="RK4 substeps per step, 0 = auto", **fixed), "substeps")
        par(Integer("ParameterSet", description="CommonRoad parameter set (no maneuver)", **fixed), "parameter_set")
        par(Real("SteeringRatio", description="steering ratio (no maneuver)", **fixed), "steering_ratio")
        par(Real("v0", description="initial speed, m/s (no maneuver)", **fixed), "v0")

        inp = dict(causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        for i, p in enumerate(WHEELS):
            self.register_variable(
                Real(
                    f"PT.W{p}.Trq_Drive",
                    description=f"drive torque on the {p} wheel, N.m",
                    getter=lambda i=i: self.trq[i],
                    setter=lambda v, i=i: self.trq.__setitem__(i, v),
                    **inp,
                ),
                nested=False,
            )
        self.register_variable(
            Real(
                "Driver.SteeringWheelAngle",
                description="steering-wheel angle, rad, + left",
                getter=lambda: self.swa,
                setter=lambda v: setattr(self, "swa", v),
                **inp,
            ),
            nested=False,
        )

        def out(name, fn, kind=Real, desc=None):
            # (an Integer or Boolean must not be continuous, FMI's default variability)
            var = Fmi2Variability.continuous if kind is Real else Fmi2Variability.discrete
            self.register_variable(
                kind(name, causality=Fmi2Causality.output, variability=var, description=desc, getter=fn),
                nested=False,
            )

        st = lambda: self._model().state  # noqa: E731
        out("Vehicle.vx", lambda: st().vx, desc="longitudinal speed, m/s")
        out("Vehicle.YawRate", lambda: st().yaw_rate, desc="yaw rate, rad/s, + left")
        for i, p in enumerate(WHEELS):
            out(f"PT.W{p}.rotv", lambda i=i: st().wheel_speed[i], desc=f"{p} wheel speed, rad/s")
        for name in ("vy", "yaw", "x", "y", "s", "ax", "steer", "grade"):
            out(f"Vehicle.{name}", lambda name=name: getattr(st(), name))
        for i, p in enumerate(WHEELS):
            out(f"Slip.{p}", lambda i=i: st().slip[i], desc="slip, traction positive")
            out(f"Mu.{p}", lambda i=i: st().mu[i], desc="road friction under the wheel")
            out(f"Brake.{p}", lambda i=i: self._brake[i], desc="friction-brake torque of the last step, N.m")
            out(f"Trq_Applied.{p}", lambda i=i: self._applied[i], desc="drive torque of the last step, N.m")
        out("SubstepsUsed", lambda: int(self._model().last_substeps), Integer)
        out("Ok", lambda: self._model().status == "ok", Boolean)

    # -- model ---------------------------------------------------------------------------------

    def _model(self):
        config = (self.maneuver, self.run, bool(self.short), int(self.substeps), int(self.parameter_set),
                  float(self.steering_ratio), float(self.v0))  # fmt: skip
        if self._chassis is None or (config != self._config and not self._stepped):
            from cosim.chassis import Chassis, Road

            substeps = int(self.substeps) or "auto"
            if self.maneuver:
                from cosim.maneuver import load_maneuver

                runs = load_maneuver(self.maneuver, short=bool(self.short))
                man = runs[self.run] if self.run else next(iter(runs.values()))
                self._man = man
                self._chassis = Chassis(
                    parameter_set=man.parameter_set,
                    road=man.road,
                    steering_ratio=man.steering_ratio,
                    v0=man.v0,
                    substeps=substeps,
                )
            else:
                self._man = None
                self._chassis = Chassis(
                    parameter_set=int(self.parameter_set),
                    road=Road(),
                    steering_ratio=float(self.steering_ratio),
                    v0=float(self.v0),
                    substeps=substeps,
                )
            self._config = config
        return self._chassis

    # -- FMI -----------------------------------------------------------------------------------

    def exit_initialization_mode(self):
        self._model()

    def do_step(self, current_time, step_size):
        from cosim.chassis import SpinOut

        ch = self._model()
        self._stepped = True
        man = self._man
        if man is not None:
            decel = man.brake(current_time)
            self._brake = ch.brake_torques(decel if ch.state.vx > man.brake_release_below else 0.0)
        self._applied = tuple(float(v) for v in self.trq)
        try:
            ch.step(step_size, [a + b for a, b in zip(self._applied, self._brake, strict=True)], float(self.swa))
        except SpinOut as e:
            self.log(f"{e.reason} at t = {e.t:.3f} s", Fmi2Status.error)
            return False
        return True
