"""Pushes: a scenario's ``disturbances``, external forces on the robot's bodies at given times.

Each `Disturbance` is a constant force in World on a point of a body over [time, time +
duration), given as a force (N) or as an impulse (N s, applied as impulse / duration). The
`DisturbanceForces` system turns the list into Drake's `ExternallyAppliedSpatialForce`s for
the plant's ``applied_spatial_force`` input (through an `ExternallyAppliedSpatialForceMultiplexer`
when a task already feeds that input), and draws each push in Meshcat (and so in the
recording) as an arrow at the point, along the force, while it acts.

`validate_disturbances` checks a scenario's list when it loads (one-line ConfigError naming the
field): a finite force or impulse (exactly one of the two), a positive duration, the push
inside the run, a body of the named model.
"""

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Cylinder, Meshcat, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
from pydrake.multibody.plant import (
    ExternallyAppliedSpatialForce,
    ExternallyAppliedSpatialForceMultiplexer,
    MultibodyPlant,
)
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from hoap_drake.errors import ConfigError, require_number
from hoap_drake.robot.hoap3 import RegisterHoap3Package

#: Arrow length per newton in Meshcat, m/N (a 10 N push draws 10 cm).
ARROW_SCALE = 0.01


@dataclasses.dataclass
class Disturbance:
    """One push.

    Attributes:
      time: when it starts, s.
      body: the body pushed (a link name of `model`).
      force: the force in World, [fx, fy, fz] N; or empty, and `impulse` given.
      impulse: the impulse in World, [jx, jy, jz] N s, applied as impulse / duration; or empty.
      duration: how long it acts, s.
      point: where on the body, in the body frame, m.
      model: the model instance of the body; empty: the robot (``robot.model_instance``).
    """

    time: float = 0.0
    body: str = "BODY_LINK"
    force: list[float] = dataclasses.field(default_factory=list)
    impulse: list[float] = dataclasses.field(default_factory=list)
    duration: float = 0.1
    point: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    model: str = ""

    def force_W(self) -> np.ndarray:
        """The force (3,) N in World while the push acts."""
        if self.force:
            return np.asarray(self.force, dtype=float)
        return np.asarray(self.impulse, dtype=float) / self.duration


def push(time: float, impulse, *, body: str = "BODY_LINK", duration: float = 0.1,
         model: str = "") -> Disturbance:
    """A push of `impulse` (N s, 3-vector in World) starting at `time` for `duration`."""
    return Disturbance(time=float(time), body=body, impulse=[float(v) for v in impulse],
                       duration=float(duration), model=model)


def _model_bodies(scenario) -> dict[str, set[str]]:
    """Model instance name -> its body names, from the scenario's directives (a bare plant)."""
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    RegisterHoap3Package(parser)
    ProcessModelDirectives(ModelDirectives(directives=scenario.directives), plant, parser)
    out: dict[str, set[str]] = {}
    for m in range(plant.num_model_instances()):
        model = ModelInstanceIndex(m)
        out[plant.GetModelInstanceName(model)] = {plant.get_body(b).name()
                                                   for b in plant.GetBodyIndices(model)}
    return out


def validate_disturbances(scenario, where: str) -> None:
    """ConfigError naming ``disturbances[i].FIELD`` for a push that cannot be applied."""
    if not scenario.disturbances:
        return
    bodies = None
    for i, d in enumerate(scenario.disturbances):
        field = f"{where}: disturbances[{i}]"
        if bool(d.force) == bool(d.impulse):
            raise ConfigError(f"{field}: give exactly one of force (N) and impulse (N s), "
                              f"got force {d.force} and impulse {d.impulse}")
        name = "force" if d.force else "impulse"
        vector = d.force or d.impulse
        if len(vector) != 3:
            raise ConfigError(f"{field}.{name} must have 3 entries (x, y, z in World), got "
                              f"{len(vector)}")
        for k, v in enumerate(vector):
            require_number(v, f"{field}.{name}[{k}]", -1e4, 1e4,
                           unit="N" if d.force else "N s")
        if len(d.point) != 3:
            raise ConfigError(f"{field}.point must have 3 entries (m, in the body frame), got "
                              f"{len(d.point)}")
        for k, v in enumerate(d.point):
            require_number(v, f"{field}.point[{k}]", -1.0, 1.0, unit="m")
        require_number(d.duration, f"{field}.duration", 0.0, scenario.simulation_duration,
                       lo_open=True, unit="s", why="a push acts for a positive time in the run")
        require_number(d.time, f"{field}.time", 0.0,
                       scenario.simulation_duration - d.duration, unit="s",
                       why=f"the push must start and end inside the run (simulation_duration "
                           f"{scenario.simulation_duration} s, minus its duration)")
        if bodies is None:
            bodies = _model_bodies(scenario)
        model = d.model or scenario.robot.model_instance
        if model not in bodies:
            raise ConfigError(f"{field}.model {model!r} is not added by a directive (the "
                              f"directives add {sorted(bodies)})")
        if d.body not in bodies[model]:
            raise ConfigError(f"{field}.body {d.body!r} is not a body of {model!r}; its bodies "
                              f"are {', '.join(sorted(bodies[model]))}")


class DisturbanceForces(LeafSystem):
    """The pushes as the plant's externally applied spatial forces, drawn in Meshcat.

    .. pydrake_system::

        name: DisturbanceForces
        input_ports:
        - body_poses
        output_ports:
        - spatial_forces

    Input ports:
      body_poses: the plant's body poses (abstract vector<RigidTransform>), for the arrows.

    Output ports:
      spatial_forces: vector<ExternallyAppliedSpatialForce>, the pushes acting at the time
        (each on its body, at its point, in World).

    Args:
      plant: the finalized plant; disturbances: the list; robot_model: the robot's model name
        (for pushes whose ``model`` is empty); meshcat: draw the arrows there (None: none);
      publish_period: how often the arrows are redrawn, s.
    """

    def __init__(self, plant: MultibodyPlant, disturbances, robot_model: str,
                 meshcat: Meshcat | None = None, publish_period: float = 1 / 32):
        super().__init__()
        self._pushes = []
        for d in disturbances:
            model = plant.GetModelInstanceByName(d.model or robot_model)
            if not plant.HasBodyNamed(d.body, model):
                raise ConfigError(f"disturbance on {d.body!r}: no such body in "
                                  f"{d.model or robot_model!r}")
            body = plant.GetBodyByName(d.body, model)
            self._pushes.append((d.time, d.time + d.duration, body.index(),
                                 np.asarray(d.point, dtype=float), d.force_W()))
        self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc, prerequisites_of_calc={self.time_ticket()})
        self._meshcat = meshcat
        if meshcat is not None and self._pushes:
            for i, (*_, f) in enumerate(self._pushes):
                path = f"/disturbances/{i}"
                length = max(ARROW_SCALE * float(np.linalg.norm(f)), 1e-3)
                meshcat.SetObject(f"{path}/shaft", Cylinder(0.004, length), Rgba(1, 0.1, 0.6, 1))
                meshcat.SetTransform(f"{path}/shaft", RigidTransform([0, 0, -length / 2]))
                meshcat.SetProperty(path, "visible", False)
            self.DeclarePeriodicPublishEvent(publish_period, 0.0, self._draw)

    def _calc(self, context, output):
        t = context.get_time()
        forces = []
        for t0, t1, index, point, f in self._pushes:
            # Half-open [t0, t1) against the plant's step times, robust to their rounding.
            if t0 - 1e-9 <= t < t1 - 1e-9:
                F = ExternallyAppliedSpatialForce()
                F.body_index = index
                F.p_BoBq_B = point
                F.F_Bq_W = SpatialForce(np.zeros(3), f)
                forces.append(F)
        output.set_value(forces)

    def _draw(self, context):
        t = context.get_time()
        poses = self.get_input_port(0).Eval(context)
        for i, (t0, t1, index, point, f) in enumerate(self._pushes):
            path = f"/disturbances/{i}"
            on = t0 <= t < t1 + 0.1  # kept a little longer than the push, to be seen
            self._meshcat.SetProperty(path, "visible", on, time_in_recording=t)
            if on:
                p_WQ = poses[int(index)] @ point
                # The arrow's cylinder runs along its frame's -z to the point: z along -f.
                z = -f / max(float(np.linalg.norm(f)), 1e-12)
                R = RotationMatrix.MakeFromOneVector(z, 2)
                self._meshcat.SetTransform(path, RigidTransform(R, p_WQ), time_in_recording=t)


def AddDisturbances(builder: DiagramBuilder, plant: MultibodyPlant, disturbances,
                    robot_model: str, meshcat: Meshcat | None = None,
                    publish_period: float = 1 / 32) -> DisturbanceForces | None:
    """Adds a DisturbanceForces for `disturbances` (nothing when the list is empty) into the
    plant's ``applied_spatial_force`` input, beside what already feeds it (a multiplexer)."""
    if not disturbances:
        return None
    system = builder.AddSystem(DisturbanceForces(plant, disturbances, robot_model, meshcat,
                                                 publish_period))
    system.set_name("disturbances")
    builder.Connect(plant.get_body_poses_output_port(), system.get_input_port(0))
    port = plant.get_applied_spatial_force_input_port()
    if not builder.IsConnectedOrExported(port):
        builder.Connect(system.get_output_port(0), port)
        return system
    source = None
    for (dest_system, dest_index), (src_system, src_index) in builder.connection_map().items():
        if dest_system is plant and int(dest_index) == int(port.get_index()):
            source = src_system.get_output_port(int(src_index))
    if source is None:
        raise ConfigError("disturbances: the plant's applied_spatial_force input is exported; "
                          "cannot add the pushes beside it")
    builder.Disconnect(source, port)
    mux = builder.AddSystem(ExternallyAppliedSpatialForceMultiplexer(2))
    mux.set_name("disturbances.multiplexer")
    builder.Connect(source, mux.get_input_port(0))
    builder.Connect(system.get_output_port(0), mux.get_input_port(1))
    builder.Connect(mux.get_output_port(0), port)
    return system
