"""The whole task (thesis 6.5, fig. 6.1): from an order, HOAP-3 stands up, walks to the door
around the obstacles it perceives, and opens the door, in one diagram and one run.

The prepare step (cached) does what comes before acting: it learns the stand-up (chapter 3,
`stand_up.prepare`) and the door plan (chapter 4, `door.prepare`); it perceives the room
(`room_perception.perceive_room`: the ceiling camera's rendered noisy depth, the robot's own
pixels masked, through the front end: the floor and the obstacle boxes, not the scene's ground
truth); it turns the order into skills on that world (`hoap_drake.planning`: the grammar and
the posture graph); and, for ``walk_to(door)``, plans the COM path by RRT-Connect from a point
just ahead of the chair to the door plan's approach pose, with the footsteps along it
(`plan_along_path`, turning where the path turns).

The diagram (`build`): the stand-up's joint trajectory, then a blend into the walk's first
posture, as one source; the walking stack (`AddWalkingStack`) over the path's footsteps and
then the door's (`door_walks`), with the door's arm controller, grasp and online behaviour
selector; a `CommandSwitch` choosing which command drives the plant, set by the
`SkillSequencer` (one skill at a time; each skill's end condition checked at its planned end,
a failure ends the run with the skill's name). The world frame is the door's frame D (as in
the door scenario): the room, the chair and the obstacles are placed around it.

Metrics: ``task_success``, ``order``, ``plan``, ``skills`` (per skill: name, success,
t_start_s, t_end_s, failure, wall_s), ``skills_succeeded`` of ``skills_planned``,
``stood_up`` and ``seat_off_time_s``, ``path_length_m``, ``path_clearance_min_m`` (the COM path
to the true obstacles but the chair it starts at; ``chair_clearance_start_m`` beside it),
``door_angle_max_deg`` / ``door_angle_final_deg`` against ``door_pass_angle_deg``, ``fell``,
the perception's accuracy, the prepare stages' wall times, and each skill's own metrics under
``stand_up``, ``walk`` and ``door``.
Derivations and findings: docs/whole_task.md
"""


import dataclasses
import math
import time
import typing

import numpy as np
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.errors import ConfigError, HoapDrakeError, require_number
from hoap_drake.robot.hoap3 import posture
from hoap_drake.planning.com_path import PathConfig
from hoap_drake.scenarios import door as door_task
from hoap_drake.scenarios import stand_up as stand_up_task
from hoap_drake.scenarios.door import DoorTask
from hoap_drake.scenarios.stand_up import StandUpTask
from hoap_drake.scenarios.perception import PerceptionTask
from hoap_drake.scenarios.room_perception import RoomPerception, perceive_room
from hoap_drake.scenarios.sequencer import (
    AddSkillSequencer,
    CommandSwitch,
    EndTolerances,
    ScheduledSkill,
    SequencerMonitor,
)
from hoap_drake.scenarios.station import Station, initial_joint_angles
from hoap_drake.scenarios.whole_task_metrics import (
    whole_task_failure,
    whole_task_metrics,
    whole_task_plots,
)
from hoap_drake.scenarios.task_defaults import no_references as references  # noqa: F401
from hoap_drake.seeds import derive_seeds
from hoap_drake.walking.footsteps import FootstepSequence, GaitConfig
from hoap_drake.walking.stack import AddWalkingStack

NAME = "whole_task"
USES_ROBOT = True
STANDALONE = False

#: Seconds after the last skill's planned end that the run must last (its end condition is
#: checked at the sequencer's next period).
SEQUENCER_CHECK = 0.05

#: The skills this task can carry out, in the only order a seated start allows.
SKILL_KINDS = ("stand_up", "walk_to", "open_door")


@dataclasses.dataclass
class PathSettings:
    """The COM path from the chair to the door (RRT-Connect on the perceived room).

    Attributes:
      robot_radius: HOAP-3's footprint disc, m.
      margin: the safety margin on top of it, m.
      max_iterations: RRT-Connect's budget.
      leave_chair: how far the robot walks straight ahead from where it stood up before the
        path planned around the obstacles begins (its start lies inside the chair's inflated
        box: the chair is right behind it), m.
      path: shortcutting, corner rounding and resampling (`PathConfig`).
    """

    robot_radius: float = 0.0  # 0: planning.com_path.HOAP3_FOOTPRINT_RADIUS
    margin: float = 0.05
    max_iterations: int = 5000
    leave_chair: float = 0.2
    path: PathConfig = dataclasses.field(default_factory=PathConfig)


@dataclasses.dataclass
class WholeTask:
    """The order and how each skill is carried out.

    Attributes:
      order: what the robot is told, in plain English (`hoap_drake.planning.orders`).
      start_posture: the posture it starts in (the scene seats it on the chair: ``seated``).
      chair_model: the chair's model instance (``chair::chair`` is its frame C).
      obstacles: the models scored as the true obstacles (the chair among them).
      perception: the ceiling camera, its noise and the front end (the perception task's
        settings; its ``planner`` and ``targets`` are not used here).
      path: the COM path's settings.
      walk_gait: the gait of the walk along the path (the door's own walks use ``door.gait``).
      blend_duration: seconds from the stand-up's last posture to the walk's first one.
      settle: seconds standing in the walk's first posture before the first step.
      stand_up: the stand-up skill (chapter 3).
      door: the door skill (chapter 4), including the planner of every walk.
    """

    order: str = "stand up, walk to the door and open it"
    start_posture: str = "seated"
    chair_model: str = "chair"
    obstacles: typing.List[str] = dataclasses.field(default_factory=list)
    perception: PerceptionTask = dataclasses.field(default_factory=PerceptionTask)
    path: PathSettings = dataclasses.field(default_factory=PathSettings)
    walk_gait: GaitConfig = dataclasses.field(default_factory=GaitConfig)
    blend_duration: float = 1.5
    settle: float = 0.5
    stand_up: StandUpTask = dataclasses.field(default_factory=StandUpTask)
    door: DoorTask = dataclasses.field(default_factory=DoorTask)


def _sub(scenario, task):
    """The scenario with another task (a skill's own view of it)."""
    return dataclasses.replace(scenario, task=task)


def validate(scenario, where: str) -> None:
    from hoap_drake.planning.orders import parse_order
    from hoap_drake.scenarios import perception

    w = scenario.task
    if w.start_posture != "seated":
        raise ConfigError(f"{where}.start_posture {w.start_posture!r}: the whole task starts "
                          "seated on the chair (its scene seats HOAP-3 there); give 'seated'")
    if scenario.robot.initial_posture != "seated":
        raise ConfigError(f"{where}: robot.initial_posture is {scenario.robot.initial_posture!r};"
                          " the whole task starts seated on the chair: give 'seated'")
    names = [d.add_model.name for d in scenario.directives if d.add_model is not None]
    for name in [w.chair_model, *w.obstacles]:
        if name not in names:
            raise ConfigError(f"{where}: model {name!r} is not added by a directive (the "
                              f"directives add {names})")
    parse_order(w.order)  # OrderError (a ConfigError) naming the word
    p = w.path
    require_number(p.robot_radius, f"{where}.path.robot_radius", 0.0, 0.5, unit="m")
    require_number(p.margin, f"{where}.path.margin", 0.0, 0.5, unit="m")
    require_number(p.leave_chair, f"{where}.path.leave_chair", 0.0, 1.0, unit="m")
    if not 1 <= p.max_iterations <= 1_000_000:
        raise ConfigError(f"{where}.path.max_iterations {p.max_iterations} must be in "
                          "[1, 1000000]")
    p.path.validate()
    require_number(w.blend_duration, f"{where}.blend_duration", 0.0, 10.0, lo_open=True, unit="s")
    require_number(w.settle, f"{where}.settle", 0.0, 10.0, unit="s")
    try:
        w.walk_gait.validate()
    except HoapDrakeError as e:
        raise ConfigError(f"{where}.walk_gait: {e}") from e
    if w.walk_gait.swing_height != w.door.gait.swing_height:
        raise ConfigError(f"{where}.walk_gait.swing_height {w.walk_gait.swing_height} must equal "
                          f"door.gait.swing_height {w.door.gait.swing_height} (one walk)")
    stand_up_task.validate(_sub(scenario, w.stand_up), f"{where}.stand_up")
    door_task.validate(_sub(scenario, w.door), f"{where}.door")
    perception.validate(_sub(scenario, w.perception), f"{where}.perception")


def describe(scenario) -> str:
    return scenario.description or f"HOAP-3 carries out {scenario.task.order!r}"


def perceived_environment(scenario):
    """The room as the robot perceives it at the start (`perceive_room`, cached), for
    `hoap-drake plan-order --scenario`."""
    from hoap_drake.scenarios.runner import RunOptions, prepare_context

    return perceive_room(scenario, scenario.task.perception,
                         prepare_context(RunOptions())).environment


def needs(scenario) -> str | None:
    return stand_up_task.needs(_sub(scenario, scenario.task.stand_up))


@dataclasses.dataclass
class WholeTaskPrepared:
    """What the run needs before its diagram: the plan, each skill's learned parts, the
    perceived room, the path and the footsteps of the walk along it."""

    plan: typing.Any  # planning.skills.Plan
    standup: stand_up_task.StandUpPrepared
    door: door_task.DoorPrepared | None
    perception: RoomPerception
    path: np.ndarray | None  # (P, 2) m, from where the robot stood up to the door
    path_stats: dict
    walk_plan: typing.Any  # walking.footsteps.FootstepPlan or None
    t_standup_end: float
    t_walk_start: float
    timings: dict  # wall seconds of each prepare stage (cached ones: reading the cache)


def _standing_pose(scenario) -> tuple[np.ndarray, float]:
    r = scenario.robot
    return np.array(r.initial_xy, dtype=float), float(r.initial_yaw)


def _plan_order(scenario, env, door_plan):
    from hoap_drake.planning.skills import plan_order
    from hoap_drake.scenarios.order_world import scene_world

    w = scenario.task
    world = scene_world(scenario, environment=env, door_plan=door_plan,
                        door_model=w.door.door_model, chair_model=w.chair_model,
                        name="whole_task")
    plan = plan_order(w.order, world, w.start_posture)
    kinds = [s.name for s in plan.skills]
    allowed = [k for k in SKILL_KINDS[:len(kinds)]]
    places = [s.arguments.get("place") for s in plan.skills if s.name == "walk_to"]
    if kinds != allowed or any(p != "door" for p in places):
        raise ConfigError(f"order {w.order!r}: its plan {list(plan.names())} is not one the "
                          "whole task carries out from the chair (stand_up, then "
                          "walk_to(door), then open_door, in that order)")
    return plan


def _walk_path(scenario, env, goal_pose, t_walk_start):
    """The COM path (RRT-Connect on the perceived `env`) and the footsteps along it."""
    from hoap_drake.planning.com_path import (
        HOAP3_FOOTPRINT_RADIUS,
        free_space,
        plan_com_path_detailed,
    )
    from hoap_drake.planning.rrt import PlanningError
    from hoap_drake.walking.footstep_plans import plan_along_path

    w = scenario.task
    p = w.path
    radius = p.robot_radius or HOAP3_FOOTPRINT_RADIUS
    start_xy, yaw = _standing_pose(scenario)
    ahead = start_xy + p.leave_chair * np.array([math.cos(yaw), math.sin(yaw)])
    space = free_space(env, radius, p.margin, p.path.grid_resolution)
    try:
        result = plan_com_path_detailed(env, ahead, goal_pose[:2], robot_radius=radius,
                                        margin=p.margin,
                                        seed=derive_seeds(scenario.random_seed).rrt,
                                        max_iterations=p.max_iterations, config=p.path,
                                        space=space)
    except PlanningError as e:
        raise PlanningFailure(f"walk_to(door): no COM path from ({ahead[0]:.2f}, "
                              f"{ahead[1]:.2f}) to the door's approach pose ({goal_pose[0]:.2f}, "
                              f"{goal_pose[1]:.2f}) in the perceived room: {e}") from e
    path = np.vstack([start_xy, result.path])
    gait = dataclasses.replace(w.walk_gait, initial_hold=t_walk_start,
                               final_hold=w.walk_gait.final_hold)
    walk = plan_along_path(path, gait, start_yaw=yaw, final_yaw=float(goal_pose[2]))
    stats = {"rrt_iterations": result.stats["iterations"], "rrt_ms": result.stats["rrt_ms"],
             "path_clearance_perceived_m": result.clearance_min, "robot_radius_m": radius,
             "margin_m": p.margin}
    return path, stats, walk


class PlanningFailure(HoapDrakeError):
    """The whole task cannot be planned in this room (no path): a named failure of the run."""


def prepare(scenario, context) -> WholeTaskPrepared:
    """Learning, perception, the order's plan, the path and its footsteps (module docstring)."""
    w = scenario.task
    clock = [time.perf_counter()]
    timings = {}

    def lap(name):
        now = time.perf_counter()
        timings[name] = now - clock[0]
        clock[0] = now

    standup = stand_up_task.prepare(_sub(scenario, w.stand_up), context)
    lap("stand_up_learning")
    door = door_task.prepare(_sub(scenario, w.door), context)
    lap("door_learning")
    room = perceive_room(scenario, w.perception, context)
    lap("perception")
    plan = _plan_order(scenario, room.environment, door.plan)
    lap("order")
    kinds = [s.name for s in plan.skills]
    t_standup_end = (w.stand_up.start_hold + float(standup.t[-1] - standup.t[0])
                     + w.stand_up.end_hold)
    t_walk = t_standup_end + w.blend_duration + w.settle
    path = walk = None
    stats = {}
    if "walk_to" in kinds:
        goal = np.array(plan.skills[kinds.index("walk_to")].arguments["goal_pose"], dtype=float)
        path, stats, walk = _walk_path(scenario, room.environment, goal, t_walk)
    lap("path_and_footsteps")
    return WholeTaskPrepared(plan, standup, door if "open_door" in kinds else None, room, path,
                             stats, walk, t_standup_end, t_standup_end + w.blend_duration,
                             timings)


def plan_duration(scenario, prepared: WholeTaskPrepared) -> float:
    """When the planned skills end, s (the run must last `SEQUENCER_CHECK` longer)."""
    kinds = [s.name for s in prepared.plan.skills]
    if "open_door" in kinds:
        _, timeline = door_task.door_walks(prepared.door.plan, scenario.task.door,
                                           before=[prepared.walk_plan])
        return float(timeline.end)
    if "walk_to" in kinds:
        return float(prepared.walk_plan.duration)
    return float(prepared.t_standup_end)


def before_finalize(scenario, prepared: WholeTaskPrepared):
    if prepared.door is None:
        return None
    return door_task.before_finalize(_sub(scenario, scenario.task.door), prepared.door)


@dataclasses.dataclass
class WholeTaskHandles(door_task.DoorHandles):
    """The door's handles (for its metrics), the stand-up's trajectory (for its metrics), the
    plan, the schedule and the sequencer."""

    t: np.ndarray | None = None
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    recorded_zmp: np.ndarray | None = None
    params: typing.Any = None
    identification: typing.Any = None
    setup: str = ""
    zmp_margin: float = 0.0
    order_plan: typing.Any = None
    schedule: list = dataclasses.field(default_factory=list)
    sequencer: typing.Any = None
    prepared: WholeTaskPrepared | None = None

    def draw_scene(self, meshcat) -> None:
        """What the robot perceived and planned, into the recording: the perceived boxes
        (see-through, under ``perceived/``) and the COM path (``plan/com_path``)."""
        from pydrake.math import RigidTransform, RotationMatrix

        from hoap_drake.meshcat_draw import draw_box, draw_polyline

        p = self.prepared
        for o in p.perception.environment.obstacles:
            draw_box(meshcat, f"perceived/{o.id}", o.size,
                     RigidTransform(RotationMatrix(o.rotation), o.center))
        if p.path is not None:
            draw_polyline(meshcat, "plan/com_path", p.path, z=0.012)


def _standup_and_blend(names, prepared, w, q_walk) -> PiecewisePolynomial:
    """The stand-up's desired state, then a smoothstep blend (`blend_duration`) into `q_walk`
    (actuator order), held after."""
    p = prepared.standup
    traj = stand_up_task.joint_trajectory(names, p.t, p.q, w.stand_up.start_hold,
                                          w.stand_up.end_hold)
    times = list(traj.get_segment_times())
    X = np.column_stack([traj.value(t)[:, 0] for t in times])
    n = len(names)
    q_end = X[:n, -1]
    t0 = times[-1]
    s = np.linspace(0.0, 1.0, 26)[1:]
    h = s * s * (3.0 - 2.0 * s)
    hd = 6.0 * s * (1.0 - s) / w.blend_duration
    Q = q_end[:, None] + (q_walk - q_end)[:, None] * h[None]
    V = (q_walk - q_end)[:, None] * hd[None]
    tt = np.r_[times, t0 + s * w.blend_duration]
    return PiecewisePolynomial.FirstOrderHold(tt, np.hstack([X, np.vstack([Q, V])]))


def build(station: Station, scenario, prepared: WholeTaskPrepared) -> WholeTaskHandles:
    """The skills' systems, the command switch and the sequencer (module docstring)."""
    w = scenario.task
    builder, plant, model = station.builder, station.plant, station.model
    names = station.joint_names
    n = len(names)
    kinds = [s.name for s in prepared.plan.skills]
    su = prepared.standup
    seated = posture("seated")
    q_seated = np.array([seated[k] for k in names])
    schedule = []
    ports = {}
    stack = arm = sequence = timeline = grasp = hinge = door_model = None
    pass_angle = 0.0

    if "walk_to" in kinds:
        plans = [prepared.walk_plan]
        if "open_door" in kinds:
            sequence, timeline = door_task.door_walks(prepared.door.plan, w.door, before=plans)
        else:
            sequence = FootstepSequence(plans)
        stack = AddWalkingStack(builder, plant, model, sequence, w.door.planner,
                                upper_body_input="open_door" in kinds)
        q_walk = initial_joint_angles(station, stack.initial_positions)
        command = stack.controller
        if "open_door" in kinds:
            skill = door_task.AddDoorSkill(station, w.door, prepared.door, stack, timeline)
            arm, grasp = skill.arm, skill.grasp
            door_model, hinge = skill.door_model, skill.hinge
            pass_angle = door_task.door_pass_angle(_sub(scenario, w.door))
            command = arm
            ports.update(skill.ports)
        ports.update({
            "positions_desired": stack.controller.GetOutputPort("positions_desired"),
            "com_state": stack.planner.GetOutputPort("com_state"),
            "zmp_reference": stack.planner.GetOutputPort("zmp_reference"),
            "zmp_planned": stack.planner.GetOutputPort("zmp_planned"),
        })
        standup_traj = _standup_and_blend(names, prepared, w, q_walk)
    else:
        standup_traj = stand_up_task.joint_trajectory(names, su.t, su.q, w.stand_up.start_hold,
                                                      w.stand_up.end_hold)
        command = None

    source = builder.AddSystem(TrajectorySource(standup_traj))
    source.set_name("whole_task.standup_source")
    # The stand-up's least trunk height: its last posture's, less 15 mm.
    z_min = _trunk_height_of(plant, model, names, standup_traj.value(prepared.t_walk_start
                                                                     if command else
                                                                     prepared.t_standup_end
                                                                     )[:n, 0]) - 0.015
    t_su_end = prepared.t_walk_start if command is not None else prepared.t_standup_end
    schedule.append(ScheduledSkill("stand_up", "stand_up", 0.0, t_su_end, 0,
                                   min_trunk_height=z_min))
    if command is None:
        builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(model))
        ports["desired_state"] = source.get_output_port()
        seq_sys = AddSkillSequencer(builder, plant, model, schedule)
    else:
        walk = prepared.walk_plan
        feet = {f.side: (f.x, f.y) for f in walk.final_feet()}
        t_walk_end = walk.duration  # the walk's plan starts at t = 0 (held until t_su_end)
        schedule.append(ScheduledSkill("walk_to(door)", "walk_to", t_su_end, t_walk_end, 1,
                                       final_feet=feet))
        if timeline is not None:
            schedule.append(ScheduledSkill("open_door", "open_door", t_walk_end, timeline.end, 1,
                                           pass_angle=pass_angle))
        switch_q = builder.AddSystem(CommandSwitch(2 * n, 2))
        switch_q.set_name("whole_task.desired_state_switch")
        switch_u = builder.AddSystem(CommandSwitch(n, 2))
        switch_u.set_name("whole_task.feedforward_switch")
        zeros = builder.AddSystem(ConstantVectorSource(np.zeros(n)))
        zeros.set_name("whole_task.no_feedforward")
        builder.Connect(source.get_output_port(), switch_q.GetInputPort("u0"))
        builder.Connect(zeros.get_output_port(), switch_u.GetInputPort("u0"))
        builder.Connect(command.GetOutputPort("desired_state"), switch_q.GetInputPort("u1"))
        builder.Connect(command.GetOutputPort("feedforward_torque"), switch_u.GetInputPort("u1"))
        builder.Connect(switch_q.get_output_port(), plant.get_desired_state_input_port(model))
        builder.Connect(switch_u.get_output_port(), plant.get_actuation_input_port(model))
        seq_sys = AddSkillSequencer(builder, plant, model, schedule,
                                    door_state_port=(plant.get_state_output_port(door_model)
                                                     if door_model is not None else None))
        for switch in (switch_q, switch_u):
            builder.Connect(seq_sys.GetOutputPort("command_input"),
                            switch.GetInputPort("selector"))
        ports["desired_state"] = switch_q.get_output_port()
        ports["feedforward_torque"] = switch_u.get_output_port()
    end = schedule[-1].t_end
    if scenario.simulation_duration < end + SEQUENCER_CHECK:
        raise ConfigError(f"simulation_duration {scenario.simulation_duration} s is shorter than "
                          f"the plan of {w.order!r} ({end:.2f} s, its last end condition checked "
                          f"{SEQUENCER_CHECK} s later); give at least "
                          f"{math.ceil(end + SEQUENCER_CHECK)} s")
    ports["skill"] = seq_sys.GetOutputPort("skill")
    monitors = [SequencerMonitor(seq_sys)]
    initialize = None
    if grasp is not None:
        monitors.insert(0, grasp)
        initialize = grasp.initialize
    return WholeTaskHandles(
        q_seated, ports, initial_positions=None, desired_state_traj=standup_traj,
        initialize=initialize, monitors=monitors, stack=stack,
        plan=None if prepared.door is None else prepared.door.plan,
        plans={} if prepared.door is None else prepared.door.plans, timeline=timeline,
        sequence=sequence, grasp=grasp, door_model=door_model, hinge=hinge, arm=arm,
        pass_angle=pass_angle, task=None if prepared.door is None else prepared.door.task,
        t=w.stand_up.start_hold + su.t, q=su.q, qd=su.qd, qdd=su.qdd,
        recorded_zmp=su.recorded_zmp, params=su.params, identification=su.identification,
        setup=w.stand_up.learning_model, zmp_margin=w.stand_up.zmp_margin,
        order_plan=prepared.plan, schedule=schedule, sequencer=seq_sys, prepared=prepared)


def _trunk_height_of(plant, model, names, q_joints) -> float:
    """The trunk frame's height with joint angles `q_joints` standing flat on the floor."""
    from hoap_drake.robot.hoap3 import TRUNK_BODY, standing_base_pose

    context = plant.CreateDefaultContext()
    angles = dict(zip(names, q_joints))
    X_WB = standing_base_pose(plant, context, model, angles)
    plant.SetFreeBodyPose(context, plant.GetBodyByName("WAIST_LINK", model), X_WB)
    for name, a in angles.items():
        plant.GetJointByName(name, model).set_angle(context, float(a))
    return float(plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(TRUNK_BODY, model))
                 .translation()[2])


def metrics(handles, logs: dict) -> dict:
    return whole_task_metrics(handles, logs)


def failure(handles, metrics: dict) -> str | None:
    return whole_task_failure(metrics)


def plots(handles, logs: dict, plots_dir) -> list:
    return whole_task_plots(handles, logs, plots_dir)
