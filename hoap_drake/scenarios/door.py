"""The door task (thesis 4.3, fig. 4.10): HOAP-3 walks to a hinged door, grasps the knob,
walks backwards pulling it open with the arm passive, and releases it, in the contact simulation.

The prepare step learns the `DoorPlan` from demonstrations (cached; or reads `door learn`
output): its approach and pull-back COM via points become one `FootstepSequence` walked by the
walking stack (`AddWalkingStack`), standing still while the hand reaches and lets go;
`DoorArmController` drives the arm (`door_control`). The grasp is a SAP ball constraint between
the hand's grasp point and the knob, switched on at the end of the reach when the hand is within
``grasp_tolerance`` (else "missed the knob") and off at the release (`DoorGrasp`). The
`BehaviourSelector` runs online on the task state xi of `DoorTaskState`, and its temporal model,
the `BehaviourFilter` (an HMM forward filter over the behaviours, left to right, each expected to
last as long as the timeline gives it), on the selector's probabilities: the selected behaviour
is the filter's, the selector's own is kept for comparison.
Metrics (`door_metrics`, besides the walk's): door angles against the pass angle, grasp times
and distances, the online behaviour sequence and its agreement with the executed one (filtered,
and the selector's own as ``*_unfiltered``), reward
means per behaviour and episode (eq. 4.10), the executed motion's rewards, ``fell``.
Derivations and findings: docs/chapter4.md#the-door-in-contact
"""


import dataclasses
import json
import math
from pathlib import Path

import numpy as np
from pydrake.multibody.tree import ModelInstanceIndex, RevoluteJoint

from hoap_drake.errors import ConfigError, DataError, HoapDrakeError, require_number
from hoap_drake.learning.door.config import DoorLearnConfig
from hoap_drake.learning.door.plan import DoorPlan, load_door_plan
from hoap_drake.learning.door.selector import (
    AddBehaviourFilter,
    AddBehaviourSelector,
    SelectorMatrix,
)
from hoap_drake.learning.door.task import DoorTask as DoorTaskModel
from hoap_drake.robot.hoap3 import GRASP_POINT_H, hand_link_name, posture, posture_vector
from hoap_drake.scenarios.door_control import (
    AddDoorArmController,
    AddDoorTaskState,
    DoorArmController,
    DoorTimeline,
)
from hoap_drake.scenarios.door_metrics import door_failure, door_metrics, door_plots
from hoap_drake.scenarios.prepare import hash_files
from hoap_drake.scenarios.station import Station, TaskHandles, initial_joint_angles
from hoap_drake.scenarios.task_defaults import (  # noqa: F401  (the task interface)
    no_references as references,
    nothing_needed as needs,
)
from hoap_drake.scenarios.walk_metrics import walk_metrics, walk_plots
from hoap_drake.seeds import derive_seeds
from hoap_drake.walking.footstep_plans import plan_through_poses
from hoap_drake.walking.footsteps import FootstepSequence, GaitConfig
from hoap_drake.walking.planner import PlannerConfig
from hoap_drake.walking.stack import AddWalkingStack, WalkingStack

NAME = "door"
USES_ROBOT = True
STANDALONE = False


@dataclasses.dataclass
class DoorTask:
    """Opening a door (thesis ch. 4): the learned plan and how the robot carries it out.

    Attributes:
      plan: a DoorPlan file (``plan_imitation.json`` / ``plan_innovation.json`` of `hoap-drake
        door learn`); empty: learn the plans in the prepare step (see `learning`).
      plan_source: which learned plan to execute: ``imitation`` or ``innovation``.
      demos_dir: the demonstrations to learn from; empty: the synthetic set of the learning's
        seed.
      door_model: the door's model instance (its frame is the task frame D; weld it at the
        world's origin).
      gait: the walking gait of the approach; the pull-back walks it backwards.
      planner: the COM planner (as in a walk).
      reach_settle: seconds between the end of the hand's reach and the start of the pull-back.
      pull_initial_hold: seconds holding the knob, arm passive, before the first backward step.
      release_settle: seconds standing at the end of the pull-back with the arm holding its
        angles again, before the hand lets go (see `DoorTimeline`).
      final_hold: seconds standing after the release.
      grasp_tolerance: the grasp switches on only if the grasp point is this close to the
        knob's centre at the end of the reach, m; otherwise the run fails ("missed the knob").
      reach_gain: the arm's task-space gain, 1/s.
      pull_arm: the arm during the pull-back: ``passive`` (the thesis: motors off) or
        ``compensated`` (its weight carried by feed-forward torques); see
        `door_control.PULL_ARM_MODES`.
      pass_margin: the clearance the robot needs on top of its width to pass the door, m (the
        simulation's criterion; the learning's own margin is ``learning.pass_margin``).
      selector_period: the update period of the selector's temporal model (`BehaviourFilter`),
        s.
      learning: the door learning's settings (`hoap-drake door learn --config` reads them too);
        its seed is derived from the scenario's ``random_seed`` (`learning_config`).
    """

    plan: str = ""
    plan_source: str = "innovation"
    demos_dir: str = ""
    door_model: str = "door"
    gait: GaitConfig = dataclasses.field(default_factory=GaitConfig)
    planner: PlannerConfig = dataclasses.field(default_factory=PlannerConfig)
    reach_settle: float = 0.5
    pull_initial_hold: float = 0.5
    release_settle: float = 0.5
    final_hold: float = 1.0
    grasp_tolerance: float = 0.015
    reach_gain: float = 10.0
    pull_arm: str = "passive"
    pass_margin: float = 0.02
    selector_period: float = 0.01
    learning: DoorLearnConfig = dataclasses.field(default_factory=DoorLearnConfig)


@dataclasses.dataclass
class DoorPrepared:
    """The plan to execute, every plan known by source, the robot-scaled SelectorMatrix, and
    the learning's DoorTask model (rewards) when learned here, else None."""

    plan: DoorPlan
    plans: dict
    selector: SelectorMatrix
    task: DoorTaskModel | None


@dataclasses.dataclass
class DoorHandles(TaskHandles):
    """The door task's plan, timeline and systems, for the metrics."""

    stack: WalkingStack | None = None
    plan: DoorPlan | None = None
    plans: dict = dataclasses.field(default_factory=dict)
    timeline: DoorTimeline | None = None
    sequence: FootstepSequence | None = None
    grasp: "DoorGrasp | None" = None
    door_model: ModelInstanceIndex | None = None
    hinge: RevoluteJoint | None = None
    arm: DoorArmController | None = None
    pass_angle: float = 0.0
    task: DoorTaskModel | None = None  # the learning's task model (rewards), when learned here


def validate(scenario, where: str) -> None:
    d = scenario.task
    names = [m.add_model.name for m in scenario.directives if m.add_model is not None]
    if d.plan_source not in ("imitation", "innovation"):
        raise ConfigError(f"{where}.plan_source {d.plan_source!r} must be 'imitation' or "
                          "'innovation'")
    if d.pull_arm not in ("passive", "compensated"):
        raise ConfigError(f"{where}.pull_arm {d.pull_arm!r} must be 'passive' or 'compensated'")
    if d.door_model not in names:
        raise ConfigError(f"{where}.door_model {d.door_model!r} is not added by a directive "
                          f"(the directives add {names})")
    for field in ("reach_settle", "pull_initial_hold", "release_settle", "final_hold"):
        require_number(getattr(d, field), f"{where}.{field}", 0.0, 60.0, lo_open=True, unit="s")
    for field, hi, unit in (("grasp_tolerance", 0.1, "m"), ("reach_gain", 1000.0, "1/s"),
                            ("pass_margin", 0.5, "m")):
        require_number(getattr(d, field), f"{where}.{field}", 0.0, hi, lo_open=True, unit=unit)
    require_number(d.selector_period, f"{where}.selector_period", 0.0, 0.1, lo_open=True, unit="s")
    if d.plan and not Path(d.plan).expanduser().is_file():
        raise ConfigError(f"{where}.plan {d.plan!r} is not a file; give a DoorPlan from "
                          "`hoap-drake door learn --out DIR` (DIR/plan_innovation.json) or '' to "
                          "learn it in the prepare step")
    try:
        d.gait.validate()
    except HoapDrakeError as e:
        raise ConfigError(f"{where}.gait: {e}") from e
    d.planner.validate(f"{where}.planner")
    if d.learning.seed != DoorLearnConfig().seed:
        raise ConfigError(f"{where}.learning.seed: the door learning's seed is derived from the "
                          "scenario's random_seed (one seed root); remove learning.seed and set "
                          "random_seed")
    try:
        d.learning.validate()
    except HoapDrakeError as e:
        raise ConfigError(f"{where}.learning: {e}") from e


def describe(scenario) -> str:
    return scenario.description or "HOAP-3 opens a door"


def door_pass_angle(scenario) -> float:
    """The least door angle (rad) that lets HOAP-3 pass, with the simulation's
    `pass_margin` (`hoap_drake.learning.door.robot.pass_angle` on the model's width and the
    door's panel)."""
    from hoap_drake.learning.door.robot import pass_angle, robot_body, robot_door

    d = scenario.task
    return pass_angle(robot_body(d.learning), robot_door(), d.pass_margin)


def learning_config(scenario) -> DoorLearnConfig:
    """The task's learning settings with the seed derived from the scenario's random_seed."""
    return dataclasses.replace(scenario.task.learning,
                               seed=derive_seeds(scenario.random_seed).door_learning)


def prepare(scenario, context) -> DoorPrepared:
    """The plans from `plan` (with its sibling file of the other source, if present, and the
    ``selector.json`` beside it, which `hoap-drake door learn` writes at the robot's scale) or
    learned (cached by the demonstrations' contents and the learning's settings)."""
    d = scenario.task
    if d.plan:
        path = Path(d.plan).expanduser()
        plan = load_door_plan(path)
        plans = {plan.source: plan}
        for source in ("imitation", "innovation"):
            sibling = path.with_name(f"plan_{source}.json")
            if source not in plans and sibling.is_file():
                plans[source] = load_door_plan(sibling)
        selector_file = path.with_name("selector.json")
        if not selector_file.is_file():
            raise ConfigError(f"door plan {path}: no selector.json beside it; the behaviour "
                              "selector runs online, so give a `hoap-drake door learn` output "
                              "folder's plan")
        try:
            selector = SelectorMatrix.from_dict(json.loads(selector_file.read_text()))
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise ConfigError(f"{selector_file}: not a selector file ({e})") from e
        return DoorPrepared(plan, plans, selector, None)
    from pydrake.common.yaml import yaml_dump_typed

    demos = Path(d.demos_dir).expanduser() if d.demos_dir else None
    learning = learning_config(scenario)
    inputs = {"demos": hash_files(demos), "learning": yaml_dump_typed(learning)}

    def learn():
        from hoap_drake.learning.door.learn import learn_door

        result = learn_door(demos, learning, quiet=True)
        return {"imitation": result.imitation, "innovation": result.innovation,
                "selector": result.selector, "task": result.task}

    learned = context.cached("door_learning", inputs, learn)
    plans = {"imitation": learned["imitation"], "innovation": learned["innovation"]}
    return DoorPrepared(plans[d.plan_source], plans, learned["selector"], learned["task"])


def before_finalize(scenario, prepared: DoorPrepared):
    """The hand-knob ball constraint (returns its id into `Station.added`)."""
    return lambda plant: AddGraspConstraint(plant, scenario.robot.model_instance,
                                            scenario.task.door_model, prepared.plan.hand)


class DoorGrasp:
    """Switches the hand-knob ball constraint on at the grasp time and off at the release.

    Called by the runner's monitor at every step; returns a failure sentence when the hand is
    not at the knob at the grasp time. Records ``grasp_time``, ``grasp_distance``,
    ``release_time``.
    """

    def __init__(self, plant, constraint_id, hand_frame, knob_frame, timeline: DoorTimeline,
                 tolerance: float):
        self._plant, self._id = plant, constraint_id
        self._hand, self._knob = hand_frame, knob_frame
        self._timeline, self._tol = timeline, tolerance
        self.grasp_time = self.grasp_distance = self.release_time = None

    def distance(self, plant_context) -> float:
        p_hand = self._plant.CalcPointsPositions(plant_context, self._hand, GRASP_POINT_H[:, None],
                                                 self._plant.world_frame())[:, 0]
        p_knob = self._knob.CalcPoseInWorld(plant_context).translation()
        return float(np.linalg.norm(p_hand - p_knob))

    def initialize(self, plant_context) -> None:
        self._plant.SetConstraintActiveStatus(plant_context, self._id, False)
        self.grasp_time = self.grasp_distance = self.release_time = None

    def __call__(self, root_context):
        t = root_context.get_time()
        tl = self._timeline
        if self.grasp_time is None and tl.grasp_time <= t < tl.release:
            ctx = self._plant.GetMyMutableContextFromRoot(root_context)
            d = self.distance(ctx)
            if d > self._tol:
                return (f"missed the knob at t = {t:.3f} s: the hand was {d * 1e3:.1f} mm from "
                        f"its centre (grasp tolerance {self._tol * 1e3:.1f} mm)")
            self._plant.SetConstraintActiveStatus(ctx, self._id, True)
            self.grasp_time, self.grasp_distance = t, d
        elif self.grasp_time is not None and self.release_time is None and t >= tl.release:
            ctx = self._plant.GetMyMutableContextFromRoot(root_context)
            self._plant.SetConstraintActiveStatus(ctx, self._id, False)
            self.release_time = t
        return None


def AddGraspConstraint(plant, robot_model: str, door_model: str, hand: str = "R"):
    """Adds (before Finalize) the ball constraint between the hand's grasp point and the knob's
    centre that stands for the grip; returns its id. It is active by default: switch it off in
    the initial context (`DoorGrasp.initialize`)."""
    door = plant.GetModelInstanceByName(door_model)
    robot = plant.GetModelInstanceByName(robot_model)
    knob = plant.GetFrameByName("knob", door)
    link = plant.GetBodyByName(hand_link_name(hand), robot)
    p_PK = knob.GetFixedPoseInBodyFrame().translation()
    return plant.AddBallConstraint(link, GRASP_POINT_H, knob.body(), p_PK)


def _first_swing(poses: np.ndarray) -> str:
    """The foot to move first along body poses: the one on the side the body moves (or turns)
    to, so that the swing foot never crosses in front of the stance foot."""
    d = poses[1] - poses[0]
    c, s_ = math.cos(poses[0, 2]), math.sin(poses[0, 2])
    lateral = -s_ * d[0] + c * d[1]
    if abs(lateral) > 1e-6:
        return "L" if lateral > 0 else "R"
    return "L" if d[2] > 0 else "R"


#: Passes of the [1/4, 1/2, 1/4] filter on the plan's COM poses before they become footsteps.
SMOOTHING_PASSES = 2


def smooth_poses(poses: np.ndarray, passes: int = SMOOTHING_PASSES) -> np.ndarray:
    """The COM poses (K x 3) with their interior points low-passed by a [1/4, 1/2, 1/4] filter
    (`passes` times; the first and last pose kept, yaw unwrapped first).

    The learned COM via points are the human's COM scaled to the robot, and a walking human's
    COM sways from foot to foot at the step rate (and turns with it); as the centres of the
    robot's footsteps that sway would make the robot side-step and twist at every step. The
    filter keeps the path's course and removes the alternation (a [1/4, 1/2, 1/4] pass cancels a
    (-1)^k alternation exactly)."""
    P = np.asarray(poses, dtype=float).copy()
    P[:, 2] = np.unwrap(P[:, 2])
    for _ in range(int(passes)):
        if len(P) < 3:
            break
        P[1:-1] = 0.25 * P[:-2] + 0.5 * P[1:-1] + 0.25 * P[2:]
    return P


def door_walks(plan: DoorPlan, d, *, before=None) -> tuple[FootstepSequence, DoorTimeline]:
    """The approach and pull-back footstep plans chained, and the task's timeline.

    Both walks go through the plan's COM poses, smoothed (`smooth_poses`), by
    `plan_through_poses`: the body keeps each pose's yaw, so the pull-back steps backwards,
    sideways and turning with the door. `before`: footstep plans walked first (e.g. to the
    door's approach pose); the approach then starts from their final feet and the timeline
    from their end.
    """
    gait = d.gait
    reach_T = plan["grasp"].duration
    release_T = plan["release"].duration
    a_com = plan["approach"].com()
    b_com = plan["pull_back"].com()
    for name, com in (("approach", a_com), ("pull_back", b_com)):
        if len(com) < 2 or np.allclose(com[0], com[-1]):
            raise DataError(f"door plan: the {name} COM does not move ({com[0].round(3)} to "
                            f"{com[-1].round(3)}); the plan must walk in {name}")
    a_com, b_com = smooth_poses(a_com), smooth_poses(b_com)
    gait_a = dataclasses.replace(gait, final_hold=reach_T + d.reach_settle)
    before = list(before or [])
    approach = plan_through_poses(a_com, gait_a, first_swing=_first_swing(a_com),
                                  initial_feet=before[-1].final_feet() if before else None)
    gait_b = dataclasses.replace(gait, initial_hold=d.pull_initial_hold,
                                 final_hold=d.release_settle + release_T + d.final_hold)
    pull = plan_through_poses(b_com, gait_b, first_swing=_first_swing(b_com),
                              initial_feet=approach.final_feet())
    seq = FootstepSequence(before + [approach, pull])
    t0 = float(sum(p.duration for p in before))
    t_grasp = t0 + approach.duration - gait_a.final_hold
    t_pull = t0 + approach.duration
    t_release = t0 + approach.duration + pull.duration - gait_b.final_hold + d.release_settle
    timeline = DoorTimeline(t0, t_grasp, reach_T, t_pull, t_release, release_T, seq.duration,
                            d.release_settle)
    return seq, timeline


def timeline_durations(timeline: DoorTimeline) -> np.ndarray:
    """Each behaviour's duration on the timeline (s, `BEHAVIOURS` order): the expected
    durations of the selector's temporal model."""
    t = [timeline.approach, timeline.grasp, timeline.pull_back, timeline.release, timeline.end]
    return np.diff(t)


@dataclasses.dataclass
class DoorSkill:
    """The door skill's systems beside a walking stack (`AddDoorSkill`)."""

    arm: DoorArmController
    grasp: "DoorGrasp"
    door_model: ModelInstanceIndex
    hinge: RevoluteJoint
    ports: dict  # the door's logged signals (module docstring of `build`)


def AddDoorSkill(station: Station, d: "DoorTask", prepared: DoorPrepared, stack: WalkingStack,
                 timeline: DoorTimeline) -> DoorSkill:
    """Adds the door skill around a walking stack built with ``upper_body_input``: the arm
    controller (between the walking controller and the plant: the caller connects its
    ``desired_state`` and ``feedforward_torque``), the task state, the online selector and its
    temporal model, and the grasp monitor, on `timeline` (the door's, possibly shifted after
    other walks)."""
    builder, plant, model = station.builder, station.plant, station.model
    plan = prepared.plan
    door_model = plant.GetModelInstanceByName(d.door_model)
    knob_frame = plant.GetFrameByName("knob", door_model)
    hinge = plant.GetJointByName("hinge", door_model)
    knob_W = knob_frame.CalcPoseInWorld(plant.CreateDefaultContext()).translation()
    walking = stack.controller
    upper = posture_vector(plant, model, posture("standing"))
    arm = AddDoorArmController(builder, plan, timeline, knob_W, upper, T=d.planner.T,
                               gain=d.reach_gain, pull_arm=d.pull_arm)
    builder.Connect(arm.GetOutputPort("upper_body_positions"),
                    walking.GetInputPort("upper_body_positions"))
    builder.Connect(plant.get_state_output_port(model), arm.GetInputPort("robot_state"))
    builder.Connect(walking.GetOutputPort("desired_state"),
                    arm.GetInputPort("walking_desired_state"))
    builder.Connect(walking.GetOutputPort("feedforward_torque"),
                    arm.GetInputPort("walking_feedforward"))
    task_state = AddDoorTaskState(builder, plan.hand)
    builder.Connect(plant.get_state_output_port(model), task_state.GetInputPort("robot_state"))
    ports = {
        "xi": task_state.GetOutputPort("xi"),
        "behaviour_executed": arm.GetOutputPort("behaviour"),
        "hand_position": arm.GetOutputPort("hand_position"),
        "hand_target": arm.GetOutputPort("hand_target"),
        "door_state": plant.get_state_output_port(door_model),
    }
    selector = AddBehaviourSelector(builder, prepared.selector)
    builder.Connect(task_state.GetOutputPort("xi"), selector.GetInputPort("state"))
    behaviour_filter = AddBehaviourFilter(builder, selector, timeline_durations(timeline),
                                          d.selector_period, start_time=timeline.approach)
    ports["behaviour_selected"] = behaviour_filter.GetOutputPort("behaviour")
    ports["behaviour_belief"] = behaviour_filter.GetOutputPort("belief")
    ports["behaviour_selected_unfiltered"] = selector.GetOutputPort("behaviour")
    ports["behaviour_probabilities"] = selector.GetOutputPort("probabilities")
    grasp = DoorGrasp(plant, station.added,
                      plant.GetBodyByName(hand_link_name(plan.hand), model).body_frame(),
                      knob_frame, timeline, d.grasp_tolerance)
    return DoorSkill(arm, grasp, door_model, hinge, ports)


def build(station: Station, scenario, prepared: DoorPrepared) -> DoorHandles:
    """The walking stack, the arm controller, the task state and the online selector.

    Logs, besides the walk's signals: ``xi`` (the task state), ``behaviour_executed``,
    ``behaviour_selected`` (the temporal model's), ``behaviour_selected_unfiltered`` (the
    selector's own), ``behaviour_probabilities`` (the selector's), ``behaviour_belief`` (the
    filter's), ``hand_position``, ``hand_target``, ``door_state`` (hinge angle, rad, and rate).
    """
    d = scenario.task
    plan = prepared.plan
    sequence, timeline = door_walks(plan, d)
    if scenario.simulation_duration < timeline.end - 1e-9:
        raise ConfigError(f"simulation_duration {scenario.simulation_duration} s is shorter than "
                          f"the door task ({timeline.end:.2f} s with its holds); give at least "
                          "that")
    cfg = d.planner
    stack = AddWalkingStack(station.builder, station.plant, station.model, sequence, cfg,
                            upper_body_input=True)
    skill = AddDoorSkill(station, d, prepared, stack, timeline)
    plant, model, arm = station.plant, station.model, skill.arm
    station.builder.Connect(arm.GetOutputPort("desired_state"),
                            plant.get_desired_state_input_port(model))
    station.builder.Connect(arm.GetOutputPort("feedforward_torque"),
                            plant.get_actuation_input_port(model))
    ports = {
        "desired_state": arm.GetOutputPort("desired_state"),
        "feedforward_torque": arm.GetOutputPort("feedforward_torque"),
        "positions_desired": stack.controller.GetOutputPort("positions_desired"),
        "com_state": stack.planner.GetOutputPort("com_state"),
        "zmp_reference": stack.planner.GetOutputPort("zmp_reference"),
        "zmp_planned": stack.planner.GetOutputPort("zmp_planned"),
        **skill.ports,
    }
    grasp, door_model, hinge = skill.grasp, skill.door_model, skill.hinge
    q0 = stack.initial_positions
    return DoorHandles(initial_joint_angles(station, q0), ports, initial_positions=q0,
                       initialize=grasp.initialize, monitors=[grasp], stack=stack, plan=plan,
                       plans=prepared.plans, timeline=timeline, sequence=sequence, grasp=grasp,
                       door_model=door_model, hinge=hinge, arm=arm,
                       pass_angle=door_pass_angle(scenario), task=prepared.task)


def metrics(handles, logs: dict) -> dict:
    out = walk_metrics(handles, handles.task.stack, logs)
    out.update(door_metrics(handles, logs))
    fall = handles.monitor.failure
    out["fell"] = fall is not None and fall.startswith("fell")
    return out


def failure(handles, metrics: dict) -> str | None:
    return door_failure(metrics)


def plots(handles, logs: dict, plots_dir) -> list:
    return walk_plots(handles, handles.task.stack, logs, plots_dir) + door_plots(handles, logs,
                                                                                 plots_dir)


__all__ = ["DoorTask", "build", "prepare", "AddGraspConstraint", "DoorHandles", "DoorGrasp",
           "DoorSkill", "AddDoorSkill",
           "door_walks", "smooth_poses", "door_pass_angle", "learning_config",
           "timeline_durations"]
