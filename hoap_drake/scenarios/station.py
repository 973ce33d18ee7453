"""The station: HOAP-3 and its world in one diagram, with what every run records and checks.

`BuildStation(scenario, task, prepared, meshcat)` adds the plant and scene graph (the
scenario's `plant_config` and model directives, the ``hoap_drake`` package registered), lets
the task add its systems (`task.build`), adds the CoP system and the loggers (`AddRobotLoggers`),
Drake's visualization into Meshcat (when recording), builds the diagram and the fall monitor,
and returns typed handles (`ScenarioHandles`). `AddPlantFromDirectives` is the plant part alone
(the perception and full-robot diagrams use it).

Fall and divergence detection (`FallMonitor`, at every simulator step): the robot's state is not
finite, the trunk frame is below ``fall.min_torso_height`` or tilts more than
``fall.max_torso_tilt`` from the vertical (only the feet and pelvis collide, so a fallen robot
sinks through the floor: contact cannot tell a fall); then each of the task's monitors.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import typing
from typing import Callable

import numpy as np
from pydrake.geometry import HalfSpace, Meshcat, MeshcatParams, Role, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Diagram, DiagramBuilder, EventStatus, OutputPort
from pydrake.systems.lcm import ApplyLcmBusConfig
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial
from pydrake.visualization import ApplyVisualizationConfig

from hoap_drake.errors import ConfigError
from hoap_drake.scenarios.disturbances import AddDisturbances
from hoap_drake.robot.contact import AddCenterOfPressure
from hoap_drake.robot.hoap3 import (
    BASE_BODY,
    TRUNK_BODY,
    RegisterHoap3Package,
    actuated_joints,
    posture,
    standing_base_pose,
)
from hoap_drake.scenarios.visualization import AddViewToStation, draw_task_scene


#: Half the side of the floor's visible square (models/floor.sdf: 4 m; its collision box is
#: larger), m: where a robot may start or walk.
FLOOR_HALF_SIZE = 2.0


@dataclasses.dataclass
class Station:
    """HOAP-3 and its world while the diagram is being built (what a task's `build` gets).

    Attributes:
      builder: the diagram builder.
      plant, scene_graph: the finalized plant and its scene graph.
      model: HOAP-3's model instance (`robot.model_instance`).
      joint_names: the actuated joints in actuator order.
      added: what the task's ``before_finalize`` hook returned (e.g. a constraint's id).
    """

    builder: DiagramBuilder
    plant: MultibodyPlant
    scene_graph: SceneGraph
    model: ModelInstanceIndex
    joint_names: list[str]
    added: typing.Any = None


@dataclasses.dataclass
class TaskHandles:
    """What every task returns from `build` (tasks subclass it with their own fields).

    Attributes:
      q_desired: the initial joint angles, actuator order, rad.
      log_ports: signal name -> output port, logged beside the station's signals.
      initial_positions: the robot's positions at t = 0 when the task sets them (a walk starts
        in its IK solution), else None (the initial posture standing on the floor).
      desired_state_traj: the commanded joint-space trajectory, when there is one.
      initialize: called with the plant's context once the initial state is set, or None.
      monitors: callables (root context) -> None or a failure sentence, checked at every step
        after the fall checks.
    """

    q_desired: np.ndarray
    log_ports: dict[str, OutputPort]
    initial_positions: np.ndarray | None = None
    desired_state_traj: PiecewisePolynomial | None = None
    initialize: Callable | None = None
    monitors: list[Callable] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class ScenarioHandles:
    """A built scenario: the diagram, the station, the task's handles, the loggers, the monitor."""

    diagram: Diagram
    station: Station
    task: TaskHandles
    loggers: dict[str, VectorLogSink]
    monitor: "FallMonitor"

    @property
    def plant(self) -> MultibodyPlant:
        return self.station.plant

    @property
    def scene_graph(self) -> SceneGraph:
        return self.station.scene_graph

    @property
    def model(self) -> ModelInstanceIndex:
        return self.station.model

    @property
    def joint_names(self) -> list[str]:
        return self.station.joint_names

    @property
    def q_desired(self) -> np.ndarray:
        return self.task.q_desired


def make_meshcat() -> Meshcat:
    """A Meshcat server on a free localhost port (never a fixed one: it may be taken)."""
    return Meshcat(MeshcatParams(host="localhost", port=0))


def AddPlantFromDirectives(builder: DiagramBuilder, plant_config, directives, *,
                           before_finalize: Callable[[MultibodyPlant], None] | None = None):
    """Adds a plant and scene graph (`plant_config`), loads the model `directives` (with the
    ``hoap_drake`` package registered), calls ``before_finalize(plant)`` if given (to add
    constraints or frames) and finalizes the plant. Returns (plant, scene_graph, what the hook
    returned)."""
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    parser = Parser(plant)
    RegisterHoap3Package(parser)
    try:
        ProcessModelDirectives(ModelDirectives(directives=directives), plant, parser)
    except (RuntimeError, ValueError) as e:
        raise ConfigError(f"directives: {' '.join(str(e).split())}") from e
    added = before_finalize(plant) if before_finalize is not None else None
    plant.Finalize()
    check_bounded_collision_geometry(plant, scene_graph)
    return plant, scene_graph, added


def check_bounded_collision_geometry(plant: MultibodyPlant, scene_graph: SceneGraph) -> None:
    """Refuses a collision plane (HalfSpace) on any body but the world's.

    MultibodyPlant registers the geometry of every other body as dynamic, welded to the world
    or not, and FCL's broad phase cannot hold an unbounded box among dynamic geometries (Drake
    issue #19263): its tree update reads out of bounds and the process dies by a segfault at a
    random step (docs/architecture.md#the-floor).
    """
    inspector = scene_graph.model_inspector()
    world = inspector.world_frame_id()
    for g in inspector.GetAllGeometryIds(Role.kProximity):
        if isinstance(inspector.GetShape(g), HalfSpace) and inspector.GetFrameId(g) != world:
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(g))
            raise ConfigError(
                f"directives: the collision plane {inspector.GetName(g)!r} is on the body "
                f"{body.scoped_name().get_full()!r}, where Drake keeps it among the moving "
                "geometries and its unbounded extent crashes the broad phase at random (Drake "
                "issue #19263); give it a finite box instead (as models/floor.sdf does: a box "
                "whose top face is the floor)")


def AddRobotLoggers(builder: DiagramBuilder, scenario, plant: MultibodyPlant,
                    scene_graph: SceneGraph, model: ModelInstanceIndex,
                    extra_ports: dict[str, OutputPort]) -> dict[str, VectorLogSink]:
    """Adds the CoP system and the loggers every scenario records (at `scenario.log_period`).

    Logs ``state`` (the plant's state), ``net_actuation`` (the robot's joint torques, PD
    included, N m), ``generalized_acceleration`` (the plant's, of the last step), ``cop_W``,
    ``normal_force``, ``foot_normal_forces``, ``support_margin``, ``other_normal_force`` (see
    `CenterOfPressure`; the ground is `scenario.ground_model`), plus `extra_ports`.
    """
    ground = (plant.GetModelInstanceByName(scenario.ground_model)
              if scenario.ground_model else None)
    cop = AddCenterOfPressure(builder, plant, model, scene_graph, ground_model=ground)
    ports = {
        "state": plant.get_state_output_port(),
        "net_actuation": plant.get_net_actuation_output_port(model),
        "generalized_acceleration": plant.get_generalized_acceleration_output_port(),
        **{name: cop.GetOutputPort(name)
           for name in ("cop_W", "normal_force", "foot_normal_forces", "support_margin",
                        "other_normal_force")},
        **extra_ports,
    }
    loggers = {}
    for name, port in ports.items():
        loggers[name] = LogVectorOutput(port, builder, scenario.log_period)
        loggers[name].set_name(f"log.{name}")
    return loggers


def AddMeshcatVisualization(builder: DiagramBuilder, visualization, plant: MultibodyPlant,
                            scene_graph: SceneGraph, meshcat: Meshcat | None, *,
                            lcm_buses=None, view=None, model=None) -> None:
    """Drake's `VisualizationConfig` into `meshcat` (nothing without one), on null LCM buses:
    Meshcat only, no LCM traffic (runs are headless). With a `view` (`ViewConfig`) and the
    robot's `model`: the view's camera and contact-force scale
    (`hoap_drake.scenarios.visualization.AddViewToStation`)."""
    if meshcat is None:
        return
    if lcm_buses is None:
        lcm_buses = ApplyLcmBusConfig({visualization.lcm_bus: None}, builder)
    drake_config = visualization
    if view is not None:
        drake_config = copy.copy(visualization)
        drake_config.publish_contacts = False  # drawn at the view's scale instead
    ApplyVisualizationConfig(drake_config, builder, lcm_buses=lcm_buses, plant=plant,
                             scene_graph=scene_graph, meshcat=meshcat)
    if view is not None:
        AddViewToStation(builder, view, visualization, plant, model, BASE_BODY, meshcat)


def initial_base_pose(scenario, plant: MultibodyPlant,
                      model: ModelInstanceIndex) -> RigidTransform:
    """The base pose that stands the initial posture flat on the floor at `robot.initial_xy`."""
    context = plant.CreateDefaultContext()
    X_OB = standing_base_pose(plant, context, model, posture(scenario.robot.initial_posture))
    X_WO = RigidTransform(RotationMatrix.MakeZRotation(scenario.robot.initial_yaw),
                          [*scenario.robot.initial_xy, 0.0])
    return X_WO @ X_OB


def initial_joint_angles(station: Station, q0: np.ndarray) -> np.ndarray:
    """The actuated joint angles (actuator order) of the robot's positions `q0`."""
    plant = station.plant
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, station.model, q0)
    return np.array([plant.GetJointByName(n, station.model).get_angle(context)
                     for n in station.joint_names])


def BuildStation(scenario, task, prepared=None,
                 meshcat: Meshcat | None = None) -> ScenarioHandles:
    """The scenario's whole diagram: the station of the module docstring around `task` (the
    scenario's task module, `hoap_drake.scenarios.tasks.task_module`), given what its prepare
    step produced."""
    builder = DiagramBuilder()
    hook = task.before_finalize(scenario, prepared)
    plant, scene_graph, added = AddPlantFromDirectives(builder, scenario.plant_config,
                                                       scenario.directives, before_finalize=hook)
    model = plant.GetModelInstanceByName(scenario.robot.model_instance)
    station = Station(builder, plant, scene_graph, model,
                      [j.name() for j in actuated_joints(plant, model)], added)
    task_handles = task.build(station, scenario, prepared)
    if meshcat is not None:
        draw_task_scene(meshcat, task_handles)
    loggers = AddRobotLoggers(builder, scenario, plant, scene_graph, model,
                              task_handles.log_ports)
    AddMeshcatVisualization(builder, scenario.visualization, plant, scene_graph, meshcat,
                            view=scenario.view, model=model)
    AddDisturbances(builder, plant, scenario.disturbances, scenario.robot.model_instance, meshcat,
                    scenario.visualization.publish_period)
    diagram = builder.Build()
    diagram.set_name(task.NAME)
    monitor = FallMonitor(diagram, plant, model, scenario.fall, task_handles.monitors)
    return ScenarioHandles(diagram, station, task_handles, loggers, monitor)


def set_initial_state(scenario, handles: ScenarioHandles, plant_context,
                      rng: np.random.Generator) -> None:
    """The initial posture (with the seeded joint noise) standing on the floor, at rest.

    A task that sets its own initial positions (a walk: its IK at t = 0) keeps its base pose;
    the joint noise still applies.
    """
    plant, model, task = handles.plant, handles.model, handles.task
    if task.initial_positions is not None:
        plant.SetPositions(plant_context, model, task.initial_positions)
    q = task.q_desired.copy()
    if scenario.robot.initial_joint_noise > 0:
        q = q + rng.normal(0.0, scenario.robot.initial_joint_noise, size=q.shape)
    for joint, angle in zip(actuated_joints(plant, model), q):
        joint.set_angle(plant_context, float(angle))
    if task.initial_positions is None:
        base = plant.GetBodyByName(BASE_BODY, model)
        plant.SetFreeBodyPose(plant_context, base, initial_base_pose(scenario, plant, model))
    if task.initialize is not None:
        task.initialize(plant_context)


class FallMonitor:
    """The simulator monitor of the module docstring; `failure` holds the reason, if any."""

    def __init__(self, diagram: Diagram, plant: MultibodyPlant, model: ModelInstanceIndex,
                 fall, extra=()):
        self._diagram = diagram
        self._extra = list(extra)
        self._plant = plant
        self._model = model
        self._trunk = plant.GetBodyByName(TRUNK_BODY, model)
        self._min_height = fall.min_torso_height
        self._cos_tilt = math.cos(fall.max_torso_tilt)
        self._fall = fall
        self.failure: str | None = None
        self.failure_time: float | None = None

    def __call__(self, root_context):
        context = self._plant.GetMyContextFromRoot(root_context)
        t = root_context.get_time()
        x = self._plant.GetPositionsAndVelocities(context, self._model)
        reason = None
        if not np.all(np.isfinite(x)):
            reason = f"diverged at t = {t:.3f} s: the robot's state is not finite"
        else:
            X_WT = self._plant.EvalBodyPoseInWorld(context, self._trunk)
            z = X_WT.translation()[2]
            if z < self._min_height:
                reason = (f"fell at t = {t:.3f} s: torso at {z:.3f} m, below "
                          f"{self._min_height:.3f} m")
            else:
                cos_tilt = X_WT.rotation().matrix()[2, 2]
                if cos_tilt < self._cos_tilt:
                    tilt = math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))
                    reason = (f"fell at t = {t:.3f} s: torso tilted {tilt:.1f} deg, more than "
                              f"{math.degrees(self._fall.max_torso_tilt):.1f} deg")
        for monitor in self._extra:
            if reason is not None:
                break
            reason = monitor(root_context)
        if reason is None:
            return EventStatus.Succeeded()
        self.failure, self.failure_time = reason, t
        return EventStatus.ReachedTermination(self._diagram, reason)
