"""The dance task (thesis 2.4): HOAP-3 dances what a person danced, in the contact simulation.

Prepare (`hoap_drake.scenarios.dance_motion.dance_motion`, cached): the clip(s) -> tags ->
tracker -> Kalman + spline -> scaled to HOAP-3 -> arms and waist by eq. 2.76-2.79, footsteps
from the foot contacts, time scaling; the QP retargeter on the same tracks for the comparison.
A clip HOAP-3 cannot follow (a flight in a ``steps`` period, a step beyond its reach) is
refused there: a SimulationError naming the period and the time, never a silent fall.

Build: `AddWalkingStack` carries the lower body over the footsteps (ZMP preview planner, whole-
body IK, inverse-dynamics feed-forward), its ``upper_body_positions`` input fed by the
retargeted arms and waist (a FirstOrderHold trajectory); the scaled human skeleton
(`hoap_drake.mimic.skeleton_geometry`) dances beside the robot in Meshcat.

Metrics: per tag, the mean and max distance between the robot's tags and the scaled human's,
for the simulated robot and, kinematically, for both retargeters; the CoP's fraction inside the
support; peak torque over the manual's peak per joint; joint-limit violations (the manual's
limits); the time scale and the clipped footsteps per period; the tracker's errors. Plots:
thesis fig. 2.18 (arm joint angles), 2.19 (arm torques by RNEA), 2.20 (CRBA vs ABA).

Derivations and findings: docs/dance.md
"""


import dataclasses
import hashlib
import math
from pathlib import Path

import numpy as np
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.errors import ConfigError, HoapDrakeError, SimulationError, require_number
from hoap_drake.io import save_figure_atomic
from hoap_drake.mimic.clip import DATA_DIR, TAG_NAMES
from hoap_drake.mimic.primitives import PRIMITIVES, primitive
from hoap_drake.mimic.retarget import Hoap3Tags, trunk_frames
from hoap_drake.mimic.skeleton_geometry import AddHumanSkeleton
from hoap_drake.mimic.tracker import TrackerConfig
from hoap_drake.robot.joints import joint
from hoap_drake.scenarios.dance_figures import dance_dynamics, dance_figures
from hoap_drake.scenarios.dance_motion import DanceMotion, clip_path, dance_motion
from hoap_drake.scenarios.station import Station, TaskHandles, initial_joint_angles
from hoap_drake.scenarios.task_defaults import (  # noqa: F401  (the task interface)
    no_hook as before_finalize,
    no_references as references,
    nothing_needed as needs,
)
from hoap_drake.seeds import derive_seeds
from hoap_drake.walking.footsteps import GaitConfig
from hoap_drake.walking.planner import PlannerConfig
from hoap_drake.walking.stack import AddWalkingStack, WalkingStack

NAME = "dance"
USES_ROBOT = True
STANDALONE = False

#: The CoP counts once the plant has taken this many steps (the first contact solve).
_SETTLE_STEPS = 2
#: An actuator at this fraction of its peak torque counts as saturated (the plant clamps at 1).
SATURATION = 0.999


@dataclasses.dataclass
class StepLimits:
    """How far a dance footstep may go from its nominal place beside the stance foot.

    Attributes:
      max_forward: forward or backward, m (below the walk's 0.04 m: the dance's upper body
        moves the COM too).
      max_lateral: outwards beyond the nominal step width, m (a wider stance left the
        whole-body IK out of reach on the outer leg in single support).
      refuse_beyond: a scaled human step further than this from its nominal place is refused
        (the clip is not followed), m: about what HOAP-3's legs reach stretched (0.3 m).
    """

    max_forward: float = 0.03
    max_lateral: float = 0.02
    refuse_beyond: float = 0.3


@dataclasses.dataclass
class DanceTask:
    """A dance: a whole clip, one primitive, or the seeded choreography.

    Attributes:
      clip: a clip file (the format of data/dance/README.md; a bare name is looked up in
        data/dance/); empty for the primitives.
      primitive: one primitive's name (`hoap_drake.mimic.primitives.PRIMITIVES`), used when
        `clip` is empty; empty for the choreography.
      lower_body: for `clip`: ``steps`` (footsteps from the contacts) or ``arms`` (feet still).
      n_periods, n_primitives: the choreography: n_primitives distinct primitives in
        n_periods periods (thesis: 9 in 17).
      tracker: the camera's noise and dropouts.
      kalman_q: the constant-velocity Kalman filter's acceleration spectral density, m^2/s^3.
      arm_gain: K of eq. 2.76, 1/s; null_gain: k_l of eq. 2.79, 1/s.
      waist_range: [lo, hi] of the waist (trunk lean) angle, rad: a dancer bends over further
        than HOAP-3 can and keep its ZMP in its small soles (docs/dance.md).
      time_scale: robot time over human time; 0: automatic (module docstring of dance_motion),
        at most max_time_scale (the arms' rate limits then clip what is still too fast).
      min_step_time: the shortest robot step, s (the automatic time scale keeps it).
      transition_time: the blend between periods, s; hold_time: the hold after each, s.
      smoothing_time: the Gaussian smoothing of the upper body's joint trajectory, s.
      step_limits: the footsteps' clipping.
      gait: step width, double-support fraction, swing height, reach (step_time and the holds
        are set per period).
      planner: the COM planner.
      feedforward: feed the inverse-dynamics torques (else PD alone).
      skeleton_offset: where the scaled human skeleton dances, relative to the robot, m.
    """

    clip: str = ""
    primitive: str = ""
    lower_body: str = "steps"
    n_periods: int = 17
    n_primitives: int = 9
    tracker: TrackerConfig = dataclasses.field(default_factory=TrackerConfig)
    kalman_q: float = 10.0
    arm_gain: float = 30.0
    null_gain: float = 2.0
    waist_range: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.35])
    time_scale: float = 0.0
    max_time_scale: float = 3.0
    min_step_time: float = 0.6
    transition_time: float = 0.8
    hold_time: float = 0.3
    smoothing_time: float = 0.05
    step_limits: StepLimits = dataclasses.field(default_factory=StepLimits)
    gait: GaitConfig = dataclasses.field(default_factory=GaitConfig)
    planner: PlannerConfig = dataclasses.field(default_factory=PlannerConfig)
    feedforward: bool = True
    skeleton_offset: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.4, 0.0])


@dataclasses.dataclass
class DanceHandles(TaskHandles):
    """The dance's motion and walking stack, for the metrics."""

    motion: DanceMotion | None = None
    stack: WalkingStack | None = None


def validate(scenario, where: str) -> None:
    d = scenario.task
    if d.clip:
        p = clip_path(d.clip)
        if not p.is_file():
            raise ConfigError(f"{where}.clip = {d.clip!r}: no such file (a bare name is looked "
                              f"up in {DATA_DIR})")
        if d.lower_body not in ("steps", "arms"):
            raise ConfigError(f"{where}.lower_body = {d.lower_body!r}: expected 'steps' or "
                              "'arms'")
    elif d.primitive:
        try:
            primitive(d.primitive)
        except HoapDrakeError as e:
            raise ConfigError(f"{where}.primitive: {e}") from e
    else:
        require_number(d.n_primitives, f"{where}.n_primitives", 1, len(PRIMITIVES),
                       integer=True)
        require_number(d.n_periods, f"{where}.n_periods", d.n_primitives, 200, integer=True,
                       why="at least n_primitives")
    d.tracker.validate(f"{where}.tracker")
    require_number(d.kalman_q, f"{where}.kalman_q", 0.0, 1e6, lo_open=True, unit="m^2/s^3")
    require_number(d.arm_gain, f"{where}.arm_gain", 0.0, 1000.0, unit="1/s")
    require_number(d.null_gain, f"{where}.null_gain", 0.0, 1000.0, unit="1/s")
    if len(d.waist_range) != 2:
        raise ConfigError(f"{where}.waist_range must be [lo, hi] in rad")
    require_number(d.waist_range[0], f"{where}.waist_range[0]", joint("BODY_JOINT1").lower,
                   joint("BODY_JOINT1").upper, unit="rad", why="within BODY_JOINT1's limits")
    require_number(d.waist_range[1], f"{where}.waist_range[1]", d.waist_range[0],
                   joint("BODY_JOINT1").upper, unit="rad", why="at least waist_range[0]")
    require_number(d.time_scale, f"{where}.time_scale", 0.0, 20.0,
                   why="0 for automatic, else robot time over human time")
    require_number(d.max_time_scale, f"{where}.max_time_scale", 1.0, 20.0)
    require_number(d.min_step_time, f"{where}.min_step_time", 0.2, 5.0, unit="s")
    require_number(d.transition_time, f"{where}.transition_time", 0.0, 5.0, unit="s")
    require_number(d.hold_time, f"{where}.hold_time", 0.0, 5.0, unit="s")
    require_number(d.smoothing_time, f"{where}.smoothing_time", 0.0, 1.0, unit="s")
    require_number(d.step_limits.max_forward, f"{where}.step_limits.max_forward", 0.0,
                   d.gait.max_step_length, unit="m", why="within the legs' reach")
    require_number(d.step_limits.max_lateral, f"{where}.step_limits.max_lateral", 0.0,
                   d.gait.max_step_length, unit="m", why="within the legs' reach")
    require_number(d.step_limits.refuse_beyond, f"{where}.step_limits.refuse_beyond", 0.0, 1.0,
                   lo_open=True, unit="m")
    try:
        d.gait.validate()
    except HoapDrakeError as e:
        raise ConfigError(f"{where}.gait: {e}") from e
    d.planner.validate(f"{where}.planner")
    if len(d.skeleton_offset) != 3:
        raise ConfigError(f"{where}.skeleton_offset must be [x, y, z] in m")
    for i, v in enumerate(d.skeleton_offset):
        require_number(v, f"{where}.skeleton_offset[{i}]", -2.0, 2.0, unit="m")


def describe(scenario) -> str:
    d = scenario.task
    what = (f"the clip {Path(d.clip).name}" if d.clip else f"the primitive {d.primitive}"
            if d.primitive else f"{d.n_primitives} primitives in {d.n_periods} periods")
    return scenario.description or f"HOAP-3 dances {what}"


def _file_hash(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def prepare(scenario, context) -> DanceMotion:
    """The dance's motion (cached by the task, the seed, the start and the clips' contents);
    raises SimulationError with the refusal if HOAP-3 cannot follow the clip."""
    d = scenario.task
    seed = derive_seeds(scenario.random_seed).dance_tracking
    start = (*scenario.robot.initial_xy, scenario.robot.initial_yaw)
    files = sorted(DATA_DIR.glob("*.txt")) + ([clip_path(d.clip)] if d.clip else [])
    inputs = {"task": dataclasses.asdict(d), "seed": seed, "start": list(start),
              "files": {str(f): _file_hash(f) for f in files}}
    motion = context.cached("dance", inputs, lambda: dance_motion(d, seed, start))
    if motion.refusal is not None:
        raise SimulationError(f"dance refused: {motion.refusal}")
    return motion


def build(station: Station, scenario, prepared: DanceMotion) -> DanceHandles:
    """The walking stack with the retargeted upper body, and the human skeleton beside it.
    Logs ``desired_state``, ``feedforward_torque``, ``positions_desired``, ``com_state``,
    ``zmp_reference``, ``upper_body_reference``."""
    d = scenario.task
    builder, plant, model = station.builder, station.plant, station.model
    motion = prepared
    stack = AddWalkingStack(builder, plant, model, motion.plan, d.planner, upper_body_input=True)
    controller, planner = stack.controller, stack.planner
    names = station.joint_names
    if list(names) != list(motion.joint_names):
        raise SimulationError("dance: the station's actuator order differs from the "
                              "retargeter's; rebuild the prepare cache (--no-cache)")
    upper = builder.AddSystem(TrajectorySource(
        PiecewisePolynomial.FirstOrderHold(motion.t, motion.upper_body.T)))
    upper.set_name("dance.upper_body")
    builder.Connect(upper.get_output_port(), controller.GetInputPort("upper_body_positions"))
    builder.Connect(controller.GetOutputPort("desired_state"),
                    plant.get_desired_state_input_port(model))
    if d.feedforward:
        builder.Connect(controller.GetOutputPort("feedforward_torque"),
                        plant.get_actuation_input_port(model))
    else:
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuated_dofs(model))))
        zero.set_name("hoap3.no_feedforward")
        builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(model))
    targets = PiecewisePolynomial.FirstOrderHold(
        motion.t, motion.targets.reshape(len(motion.t), -1).T)
    AddHumanSkeleton(builder, station.scene_graph, targets, d.skeleton_offset)
    ports = {
        "desired_state": controller.GetOutputPort("desired_state"),
        "feedforward_torque": controller.GetOutputPort("feedforward_torque"),
        "positions_desired": controller.GetOutputPort("positions_desired"),
        "com_state": planner.GetOutputPort("com_state"),
        "zmp_reference": planner.GetOutputPort("zmp_reference"),
        "upper_body_reference": upper.get_output_port(),
    }
    return DanceHandles(initial_joint_angles(station, stack.initial_positions), ports,
                        initial_positions=stack.initial_positions, motion=motion, stack=stack)


def _robot_positions(handles, logs) -> np.ndarray:
    plant, model = handles.plant, handles.model
    ctx = plant.CreateDefaultContext()
    out = []
    for x in logs["state"]:
        plant.SetPositionsAndVelocities(ctx, x)
        out.append(plant.GetPositions(ctx, model).copy())
    return np.array(out)


def _interp_targets(motion: DanceMotion, t: np.ndarray) -> np.ndarray:
    P = motion.targets.reshape(len(motion.t), -1)
    out = np.stack([np.interp(t, motion.t, P[:, j]) for j in range(P.shape[1])], axis=1)
    return out.reshape(len(t), len(TAG_NAMES), 3)


def _in_pelvis_frame(p: np.ndarray) -> np.ndarray:
    """Tags (N, 12, 3) in the pelvis frame of `trunk_frames` (hips' midpoint, hip-line yaw)."""
    R_P = trunk_frames(p)[1]
    i, j = TAG_NAMES.index("r_hip"), TAG_NAMES.index("l_hip")
    mid = 0.5 * (p[:, i] + p[:, j])
    return np.einsum("nji,nkj->nki", R_P, p - mid[:, None, :])


def metrics(handles, logs: dict) -> dict:
    """The metrics of the module docstring."""
    task = handles.task
    motion = task.motion
    t = logs["t"]
    q = _robot_positions(handles, logs)
    logs["robot_positions"] = q
    tags = Hoap3Tags()
    p_robot = np.array([tags.positions(qk) for qk in q])
    p_human = _interp_targets(motion, t)
    d = np.linalg.norm(p_robot - p_human, axis=-1)
    simulated = {n: {"mean": float(d[:, k].mean()), "max": float(d[:, k].max())}
                 for k, n in enumerate(TAG_NAMES)}
    # The posture alone: both sets of tags in their own pelvis frame (origin the hips'
    # midpoint, x the heading square to the hip line): the clipped steps leave the robot
    # behind a travelling dancer, and it keeps its heading where the dancer turns.
    hips = [TAG_NAMES.index("r_hip"), TAG_NAMES.index("l_hip")]
    d_rel = np.linalg.norm(_in_pelvis_frame(p_robot) - _in_pelvis_frame(p_human), axis=-1)
    relative = {n: {"mean": float(d_rel[:, k].mean()), "max": float(d_rel[:, k].max())}
                for k, n in enumerate(TAG_NAMES)}
    def travel(p):
        return float(np.linalg.norm(p[-1, hips].mean(axis=0)[:2] - p[0, hips].mean(axis=0)[:2]))

    travel_robot, travel_human = travel(p_robot), travel(p_human)
    margin = logs["support_margin"][:, 0]
    # The CoP exists where the floor pushes (not in the first instants, before the soles touch).
    loaded = (t > _SETTLE_STEPS * handles.plant.time_step()) & (logs["normal_force"][:, 0] > 0)
    inside = float(np.mean(margin[loaded] > 0.0)) if loaded.any() else None
    tau = logs["net_actuation"]
    names = handles.joint_names
    ratios = {n: float(np.max(np.abs(tau[:, k])) / joint(n).torque_peak)
              for k, n in enumerate(names)}
    qj = q[:, tags.q_index]
    lower = np.array([math.radians(joint(n).manual_lower_deg) for n in names])
    upper = np.array([math.radians(joint(n).manual_upper_deg) for n in names])
    outside = (qj < lower - 1e-6) | (qj > upper + 1e-6)
    violations = {n: int(outside[:, k].sum()) for k, n in enumerate(names) if outside[:, k].any()}
    worst = max(ratios, key=ratios.get)
    saturated = {n: int(np.sum(np.abs(tau[:, k]) >= SATURATION * joint(n).torque_peak))
                 for k, n in enumerate(names)}
    dyn = dance_dynamics(handles, logs)
    logs["_dance_dynamics"] = dyn
    vel_names = [n.removesuffix("_w") for n in dyn["velocity_names"]]
    rnea = {}
    for n in names:
        if "LEG" in n:
            continue  # RNEA on a floating base puts the contact at the base: legs not exact
        j = [i for i, m in enumerate(vel_names) if m.endswith(n)][0]
        rnea[n] = float(np.max(np.abs(dyn["tau_rnea"][:, j])) / joint(n).torque_peak)
    rnea_worst = max(rnea, key=rnea.get)
    return {
        "choreography": list(motion.names),
        "periods": [{"name": p.name, "mode": p.mode, "clip": p.clip, "window_s": [p.t0, p.t1],
                     "start_s": p.start, "duration_s": p.duration, "time_scale": p.time_scale,
                     "steps": p.n_steps, "clipped_m": p.clipped_m} for p in motion.periods],
        "dance_duration_s": float(motion.t[-1]),
        "time_scale_max": max(p.time_scale for p in motion.periods),
        "steps_planned": int(sum(p.n_steps for p in motion.periods)),
        "tag_error_simulated_m": simulated,
        "tag_error_simulated_mean_m": float(d.mean()),
        "tag_error_simulated_pelvis_frame_m": relative,
        "tag_error_simulated_pelvis_frame_mean_m": float(d_rel.mean()),
        "hips_travel_robot_m": travel_robot,
        "hips_travel_scaled_dancer_m": travel_human,
        "tag_error_pinv_m": motion.retargeting["pinv"],
        "tag_error_qp_m": motion.retargeting["qp"],
        "retarget_pinv_ms_per_frame": motion.retargeting["pinv_ms_per_frame"],
        "retarget_qp_ms_per_frame": motion.retargeting["qp_ms_per_frame"],
        "tracking": motion.tracking,
        "fraction_cop_inside": inside,
        "samples_without_floor_contact": int(np.sum(logs["normal_force"][:, 0] <= 0)),
        "peak_torque_ratio_per_joint": ratios,
        "peak_torque_ratio_max": ratios[worst],
        "peak_torque_ratio_max_joint": worst,
        "saturated_samples_per_joint": {n: c for n, c in saturated.items() if c},
        "rnea_peak_torque_ratio_upper_body": rnea,
        "rnea_peak_torque_ratio_upper_body_max": rnea[rnea_worst],
        "rnea_peak_torque_ratio_upper_body_max_joint": rnea_worst,
        "crba_aba_max_abs_diff": dyn["max_abs_diff"],
        "crba_aba_max_rel_diff": dyn["max_rel_diff"],
        "crba_max_abs_error_vs_simulated": dyn["max_abs_error_crba"],
        "joint_limit_violations": int(outside.any(axis=1).sum()),
        "joint_limit_violations_per_joint": violations,
        "fell": handles.monitor.failure is not None,
    }


def failure(handles, metrics: dict) -> str | None:
    """Torque beyond the manual's peak, a joint beyond its limits, or the CoP leaving the
    support (the fall monitor's failures come first)."""
    if metrics["rnea_peak_torque_ratio_upper_body_max"] > 1.0:
        return (f"joint {metrics['rnea_peak_torque_ratio_upper_body_max_joint']} needed "
                f"{metrics['rnea_peak_torque_ratio_upper_body_max']:.2f} x the manual's peak "
                "torque (RNEA)")
    if metrics["peak_torque_ratio_max"] > 1.0 + 1e-9:
        return (f"joint {metrics['peak_torque_ratio_max_joint']} gave "
                f"{metrics['peak_torque_ratio_max']:.2f} x the manual's peak torque")
    if metrics["joint_limit_violations"] > 0:
        return (f"joints beyond the manual's limits in {metrics['joint_limit_violations']} "
                f"samples: {metrics['joint_limit_violations_per_joint']}")
    if metrics["fraction_cop_inside"] is not None and metrics["fraction_cop_inside"] < 1.0:
        return (f"the CoP left the support polygon ({100 * metrics['fraction_cop_inside']:.1f} "
                "% of samples inside)")
    return None


def plots(handles, logs: dict, plots_dir) -> list:
    """Fig. 2.18-2.20 on the dance (arm joints, RNEA torques, CRBA vs ABA)."""
    return dance_figures(handles, logs, Path(plots_dir))
