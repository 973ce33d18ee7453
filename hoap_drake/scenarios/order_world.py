"""The decision module's `World` from a scenario: its scene, its environment and the door plan.

`scene_world(scenario, ...)` builds the scenario's plant from its directives and reads the
door's frame D (``door::frame``) and the chair's frame C (``chair::chair``) in World; the door's
approach pose is the door plan's approach start (``DoorPlan["approach"].com()[0]``, in D) and
its after-use pose the pull-back's end; without a plan, the approach start the door learning is
given (``DoorTask.learning.robot_start`` of the shipped ``door`` scenario: every learned plan's
approach starts there, `learn_from_trajectories`), and no after-use pose. The robot's pose after
the stand-up, in C: where the seated robot's soles are (``robot.initial_xy`` / ``initial_yaw``,
the soles do not move while it stands up) relative to the chair, from this scenario when it
seats HOAP-3, else from the shipped ``stand_up`` scenario. The environment: the one given (a
perceived one), else the scene's ground truth (the listed obstacle models' boxes,
`perception.ground_truth.true_obstacles`, and the floor z = 0).

`perceived_world(scenario)`: the world of a scenario with a perceived environment (the
``perception`` task: its frames rendered through the front end, the last frame's environment).

Derivations: docs/orders.md#the-world
"""

import dataclasses
import typing

import numpy as np
from pydrake.math import RollPitchYaw
from pydrake.multibody.parsing import ModelDirective
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder

from hoap_drake.environment import Environment, Plane
from hoap_drake.errors import ConfigError
from hoap_drake.planning.world import Pose2, World, make_world
from hoap_drake.scenarios.config import RobotConfig

__all__ = ["scene_world", "perceived_world", "scene_poses", "standing_pose_in_chair",
           "DOOR_BODY", "CHAIR_BODY"]

#: The bodies whose frames are the door's D and the chair's C.
DOOR_BODY = "frame"
CHAIR_BODY = "chair"


def _pose2(X) -> Pose2:
    p = X.translation()
    return Pose2(p[0], p[1], float(RollPitchYaw(X.rotation()).yaw_angle()))


def _plant(scenario):
    from hoap_drake.scenarios.station import AddPlantFromDirectives

    builder = DiagramBuilder()
    plant, scene_graph, _ = AddPlantFromDirectives(builder, scenario.plant_config,
                                                   scenario.directives)
    return plant, scene_graph


def scene_poses(scenario, *, door_model: str = "door", chair_model: str = "chair") -> dict:
    """{"door": X_WD, "chair": X_WC} as `Pose2` (None for a model the scene lacks)."""
    plant, _ = _plant(scenario)
    context = plant.CreateDefaultContext()
    out = {}
    for key, model, body in (("door", door_model, DOOR_BODY), ("chair", chair_model, CHAIR_BODY)):
        if not plant.HasModelInstanceNamed(model):
            out[key] = None
            continue
        b = plant.GetBodyByName(body, plant.GetModelInstanceByName(model))
        out[key] = _pose2(plant.EvalBodyPoseInWorld(context, b))
    return out


def _seats_robot(scenario) -> bool:
    names = [d.add_model.name for d in scenario.directives if d.add_model is not None]
    return scenario.robot.model_instance in names and scenario.robot.initial_posture == "seated"


@dataclasses.dataclass
class _Scene:
    """The part of a scenario file that places the models and the robot (the rest ignored)."""

    plant_config: MultibodyPlantConfig = dataclasses.field(
        default_factory=lambda: MultibodyPlantConfig(time_step=0.001))
    directives: typing.List[ModelDirective] = dataclasses.field(default_factory=list)
    robot: RobotConfig = dataclasses.field(default_factory=RobotConfig)


def _load_scene(path) -> _Scene:
    from pydrake.common.yaml import yaml_load_typed

    try:
        return yaml_load_typed(schema=_Scene, filename=str(path), defaults=_Scene(),
                               allow_yaml_with_no_schema=True)
    except (RuntimeError, ValueError, TypeError, AssertionError) as e:
        raise ConfigError(f"{path}: cannot read its directives and robot ("
                          f"{' '.join(str(e).split())})") from e


def standing_pose_in_chair(scenario=None, *, chair_model: str = "chair") -> tuple[Pose2, str]:
    """The robot's pose after the stand-up in the chair's frame C, and which scenario it came
    from (module docstring)."""
    from hoap_drake.scenarios.config import resolve_scenario

    source = scenario
    name = "this scenario"
    if scenario is None or not _seats_robot(scenario):
        name, path = resolve_scenario("stand_up")
        source = _load_scene(path)
    X_WC = scene_poses(source, chair_model=chair_model)["chair"]
    if X_WC is None:
        raise ConfigError(f"scenario {name}: no chair model {chair_model!r} to stand up from")
    r = source.robot
    X_WR = Pose2(r.initial_xy[0], r.initial_xy[1], r.initial_yaw)
    return X_WC.inverse().compose(X_WR), name


def _door_plan_poses(door_plan):
    """(approach start, pull-back end) in D of a DoorPlan, or the learning's start and None."""
    if door_plan is not None:
        return door_plan["approach"].com()[0], door_plan["pull_back"].com()[-1], "the door plan"
    from hoap_drake.scenarios.config import load_scenario, resolve_scenario

    _, path = resolve_scenario("door")
    start = load_scenario(path).task.learning.robot_start
    return np.asarray(start, dtype=float), None, "the door learning's robot_start"


def _ground_truth(scenario, obstacle_models) -> Environment:
    from hoap_drake.perception.ground_truth import true_obstacles

    plant, scene_graph = _plant(scenario)
    context = plant.CreateDefaultContext()
    boxes = true_obstacles(plant, scene_graph, context, list(obstacle_models))
    bounds = None
    pipeline = getattr(scenario.task, "pipeline", None)
    if pipeline is not None:
        bounds = tuple(pipeline.room_bounds)
    return Environment(Plane(np.array([0.0, 0.0, 1.0]), 0.0), tuple(boxes), bounds)


def scene_world(scenario, *, environment: Environment | None = None, door_plan=None,
                obstacle_models=None, door_model: str = "door", chair_model: str = "chair",
                name: str = "") -> World:
    """The World of `scenario` (module docstring). `obstacle_models`: the models whose true
    boxes make the environment when none is given (default: the task's ``obstacles`` list,
    without the chair, which the robot starts on)."""
    poses = scene_poses(scenario, door_model=door_model, chair_model=chair_model)
    env_note = "perceived environment"
    if environment is None:
        if obstacle_models is None:
            obstacle_models = [m for m in getattr(scenario.task, "obstacles", [])
                               if m != chair_model]
        environment = _ground_truth(scenario, obstacle_models)
        env_note = "ground-truth obstacles"
    kwargs = {}
    notes = []
    if poses["door"] is not None:
        approach, after, door_note = _door_plan_poses(door_plan)
        kwargs.update(door_X_WD=poses["door"], door_approach_D=approach, door_after_D=after)
        notes.append(f"door approach from {door_note}")
    if poses["chair"] is not None:
        standing, standing_from = standing_pose_in_chair(scenario, chair_model=chair_model)
        kwargs.update(chair_X_WC=poses["chair"], chair_standing_C=standing)
        notes.append(f"standing pose from {standing_from}'s seated robot")
    source = f"scenario {name or '(file)'}: {env_note}; " + "; ".join(notes)
    return make_world(environment, source=source, **kwargs)


def perceived_world(scenario, name: str = "", *, door_plan=None) -> World:
    """The World of a scenario whose task perceives the room (the ``perception`` task): the
    camera's frames through the front end, the last frame's environment."""
    from hoap_drake.scenarios.perception import PerceptionTask, simulate_frames

    if not isinstance(scenario.task, PerceptionTask):
        raise ConfigError(f"scenario {name or '(file)'} has no perceived environment (its task "
                          f"is {type(scenario.task).__name__}; the perception scenario has one)")
    handles, _, _ = simulate_frames(scenario, None, name or "perception")
    env = handles.front_end.results[-1].environment
    return scene_world(scenario, environment=env, door_plan=door_plan, name=name)
