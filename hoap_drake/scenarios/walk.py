"""The walk task (thesis 2.3.4): HOAP-3 walks a footstep plan in the contact simulation.

Footsteps (straight, or along a COM path) -> `AddWalkingStack` (ZMP reference, preview control
or linear MPC, whole-body IK and support inverse dynamics) -> the plant's in-plant PD
(``desired_state``) and its actuation (the feed-forward torques, or zero). Metrics and plots:
`hoap_drake.scenarios.walk_metrics`.
"""


import dataclasses

import numpy as np
from pydrake.systems.primitives import ConstantVectorSource

from hoap_drake.errors import ConfigError, HoapDrakeError, require_number
from hoap_drake.scenarios.station import (
    FLOOR_HALF_SIZE,
    Station,
    TaskHandles,
    initial_joint_angles,
)
from hoap_drake.scenarios.task_defaults import (  # noqa: F401  (the task interface)
    no_references as references,
    no_hook as before_finalize,
    no_preparation as prepare,
    nothing_needed as needs,
)
from hoap_drake.scenarios.walk_metrics import walk_failure, walk_metrics, walk_plots
from hoap_drake.walking.footstep_plans import plan_along_path, straight_plan
from hoap_drake.walking.footsteps import FootstepPlan, GaitConfig
from hoap_drake.seeds import derive_seeds
from hoap_drake.walking.planner import PlannerConfig
from hoap_drake.walking.stabiliser import StabiliserConfig
from hoap_drake.walking.stack import AddWalkingStack, WalkingStack

NAME = "walk"
USES_ROBOT = True
STANDALONE = False


@dataclasses.dataclass
class WalkTask:
    """A walk: footsteps from a straight line or a COM path, the COM planner, the controller.

    Attributes:
      gait: step length, width, time, double-support fraction, swing height, holds.
      n_steps: steps of a straight walk (used when `path` is empty).
      path: COM path waypoints [[x, y], ...] in m, starting at the robot's initial position;
        empty for a straight walk along the initial heading.
      first_swing: the foot that steps first on a straight walk, ``R`` or ``L``.
      planner: the COM planner (`hoap_drake.walking.planner.PlannerConfig`).
      feedforward: feed the inverse-dynamics torques to the actuators (else PD alone).
      stabiliser: the sensors, the state estimator and the DCM stabiliser
        (`hoap_drake.walking.stabiliser.StabiliserConfig`; off by default: docs/balance.md).
    """

    gait: GaitConfig = dataclasses.field(default_factory=GaitConfig)
    n_steps: int = 12
    path: list[list[float]] = dataclasses.field(default_factory=list)
    first_swing: str = "R"
    planner: PlannerConfig = dataclasses.field(default_factory=PlannerConfig)
    feedforward: bool = True
    stabiliser: StabiliserConfig = dataclasses.field(default_factory=StabiliserConfig)


@dataclasses.dataclass
class WalkHandles(TaskHandles):
    """The walk's stack (plan, planner, controller), for the metrics."""

    stack: WalkingStack | None = None


def validate(scenario, where: str) -> None:
    """The gait, the planner, the footsteps' source (n_steps, or a path on the floor), and a
    simulation_duration that holds the plan."""
    max_steps = 200  # the longest straight walk
    w = scenario.task
    try:
        w.gait.validate()
    except HoapDrakeError as e:
        raise ConfigError(f"{where}.gait: {e}") from e
    w.planner.validate(f"{where}.planner")
    w.stabiliser.validate(f"{where}.stabiliser")
    if w.first_swing not in ("R", "L"):
        raise ConfigError(f"{where}.first_swing must be 'R' or 'L', got {w.first_swing!r}")
    if not w.path:
        require_number(w.n_steps, f"{where}.n_steps", 1, max_steps, integer=True,
                       why="the steps of a straight walk")
    for k, point in enumerate(w.path):
        if len(point) != 2:
            raise ConfigError(f"{where}.path[{k}] must be [x, y] in m, got {point}")
        for i, value in enumerate(point):
            require_number(value, f"{where}.path[{k}][{i}]", -FLOOR_HALF_SIZE, FLOOR_HALF_SIZE,
                           unit="m", why="x, y on the 4 x 4 m floor")
    if w.path and len(w.path) < 2:
        raise ConfigError(f"{where}.path needs at least two waypoints")
    try:
        plan = walk_plan(scenario)
    except HoapDrakeError as e:
        raise ConfigError(f"{where}: {e}") from e
    if scenario.simulation_duration < plan.duration:
        raise ConfigError(
            f"{where}: simulation_duration {scenario.simulation_duration} s is shorter than the "
            f"walk's plan ({plan.duration:.2f} s for {plan.n_steps} steps); give at least that")


def describe(scenario) -> str:
    return scenario.description or f"HOAP-3 walks {walk_plan(scenario).n_steps} steps"


def walk_plan(scenario) -> FootstepPlan:
    """The footstep plan of the scenario's walk, from the robot's initial pose."""
    w = scenario.task
    x0, y0 = scenario.robot.initial_xy
    yaw0 = scenario.robot.initial_yaw
    if not w.path:
        return straight_plan(w.n_steps, w.gait, start=(x0, y0, yaw0), first_swing=w.first_swing)
    return plan_along_path(np.array(w.path, dtype=float), w.gait, start_yaw=yaw0)


def build(station: Station, scenario, prepared) -> WalkHandles:
    """The walking stack on the plant. Logs ``desired_state``, ``feedforward_torque``,
    ``positions_desired`` (the controller's), ``com_state``, ``zmp_reference``, ``zmp_planned``
    (the planner's, describing the next sample; see `ZmpPreviewPlanner`); with the sensors,
    the estimator's ``com_estimate``, ``com_velocity_estimate``, ``zmp_measured``; with the
    stabiliser, its ``zmp_desired``, ``dcm_error``, ``com_offset``, ``footstep_shifts``."""
    w = scenario.task
    builder, plant, model = station.builder, station.plant, station.model
    stack = add_walking_stack(station, scenario, walk_plan(scenario), w.planner, w.stabiliser)
    controller, planner = stack.controller, stack.planner
    builder.Connect(controller.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(model))
    if w.feedforward:
        builder.Connect(controller.GetOutputPort("feedforward_torque"),
                        plant.get_actuation_input_port(model))
    else:
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuated_dofs(model))))
        zero.set_name("hoap3.no_feedforward")
        builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(model))
    ports = {
        "desired_state": controller.GetOutputPort("desired_state"),
        "feedforward_torque": controller.GetOutputPort("feedforward_torque"),
        "positions_desired": controller.GetOutputPort("positions_desired"),
        "com_state": planner.GetOutputPort("com_state"),
        "zmp_reference": planner.GetOutputPort("zmp_reference"),
        "zmp_planned": planner.GetOutputPort("zmp_planned"),
        **feedback_log_ports(stack),
    }
    return WalkHandles(initial_joint_angles(station, stack.initial_positions), ports,
                       initial_positions=stack.initial_positions, stack=stack)


def add_walking_stack(station: Station, scenario, plan: FootstepPlan, planner: PlannerConfig,
                      stabiliser: StabiliserConfig, **kwargs) -> WalkingStack:
    """`AddWalkingStack` on the station, with what the feedback needs from the scenario (the
    scene graph, the ground model for the sole sensors, the ``imu_noise`` seed)."""
    ground = (station.plant.GetModelInstanceByName(scenario.ground_model)
              if scenario.ground_model else None)
    return AddWalkingStack(station.builder, station.plant, station.model, plan, planner,
                           stabiliser=stabiliser, scene_graph=station.scene_graph,
                           ground_model=ground,
                           seed=derive_seeds(scenario.random_seed).imu_noise, **kwargs)


def feedback_log_ports(stack: WalkingStack) -> dict:
    """The estimator's and the stabiliser's output ports to log (none when not added)."""
    ports = {}
    if stack.estimator is not None:
        ports |= {name: stack.estimator.GetOutputPort(name)
                  for name in ("com_estimate", "com_velocity_estimate", "zmp_measured")}
    if stack.stabiliser is not None:
        ports |= {name: stack.stabiliser.GetOutputPort(name)
                  for name in ("zmp_desired", "dcm_error", "com_offset", "footstep_shifts")}
    return ports


def estimator_metrics(handles, logs: dict) -> dict:
    """The state estimate against the plant (with the sensors in the diagram): the largest and
    rms COM error (m) and COM velocity error (m/s), and the measured ZMP against the contact
    CoP (median, largest, m), each estimate against the truth one log sample earlier (the
    estimator reads the sensors' previous samples)."""
    plant, model = handles.plant, handles.model
    context = plant.CreateDefaultContext()
    com, vcom = [], []
    for x in logs["state"]:
        plant.SetPositionsAndVelocities(context, x)
        com.append(plant.CalcCenterOfMassPositionInWorld(context, [model]))
        vcom.append(plant.CalcCenterOfMassTranslationalVelocityInWorld(context, [model]))
    e = np.linalg.norm(logs["com_estimate"][1:] - np.array(com)[:-1], axis=1)
    ev = np.linalg.norm(logs["com_velocity_estimate"][1:] - np.array(vcom)[:-1], axis=1)
    z, cop = logs["zmp_measured"][1:], logs["cop_W"][:-1]
    ok = np.all(np.isfinite(z), axis=1) & np.all(np.isfinite(cop), axis=1)
    ez = np.linalg.norm(z[ok] - cop[ok], axis=1)
    return {
        "com_max_error_m": float(np.max(e)),
        "com_rms_error_m": float(np.sqrt(np.mean(e ** 2))),
        "com_velocity_max_error_m_s": float(np.max(ev)),
        "com_velocity_rms_error_m_s": float(np.sqrt(np.mean(ev ** 2))),
        "zmp_median_error_m": float(np.median(ez)) if ez.size else None,
        "zmp_max_error_m": float(np.max(ez)) if ez.size else None,
    }


def metrics(handles, logs: dict) -> dict:
    out = walk_metrics(handles, handles.task.stack, logs)
    if "com_estimate" in logs:
        out["estimator"] = estimator_metrics(handles, logs)
    return out


def failure(handles, metrics: dict) -> str | None:
    return walk_failure(metrics)


def plots(handles, logs: dict, plots_dir) -> list:
    return walk_plots(handles, handles.task.stack, logs, plots_dir)
