"""The reduced-model controllers on HOAP-3's MultibodyPlant (the thesis' future work, 7.3).

HOAP-3 stands on the floor (a robot scenario's plant config and directives, given by the
caller) and tracks the chapter-5 stand-up in joint space, from a deep crouch: ``pd`` (every
joint under the in-plant PD) or ``pid`` / ``fopid`` (the reduced model's gain-scheduled
controller drives the hip, knee and ankle pitch of both legs through the actuation input; the
other joints keep their PD), nominal and with a payload on the trunk. `BuildFullRobotLoop`,
`simulate_full_robot`; the pendulum <-> robot maps (angles ``q1 = -a``, ``q2 = -a - k``,
``q3 = -a - k - h + w``; torques ``tau = -u / 2`` per leg, ``u_i = sum_{j>=i} Q_j`` of eq.
2.34) are ``MatrixGain`` systems.
Derivations and findings: docs/chapter5.md#the-full-robot-loop

No ``from __future__ import annotations`` here: ``FullRobotConfig`` is loaded from YAML.
"""

import dataclasses
import math
import time
import typing

import numpy as np
from pydrake.geometry import Box, Meshcat, MeshcatParams
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
from pydrake.multibody.plant import AddMultibodyPlant
from pydrake.multibody.tree import PdControllerGains, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LogVectorOutput,
    MatrixGain,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.control.controllers import ApproximationConfig, FopidGains
from hoap_drake.control.reference import StandupReference
from hoap_drake.control.scheduling import GainScheduledController, Schedule
from hoap_drake.errors import ConfigError
from hoap_drake.robot.hoap3 import (
    BASE_BODY,
    TRUNK_BODY,
    RegisterHoap3Package,
    actuated_joints,
    posture,
    sagittal_posture,
    standing_base_pose,
)
from hoap_drake.robot.joints import joint as joint_spec
from hoap_drake.robot.reduced import TriplePendulumParams, triple_pendulum_gravity

__all__ = [
    "FullRobotConfig",
    "DRIVEN_JOINTS",
    "BuildFullRobotLoop",
    "FullRobotRun",
    "simulate_full_robot",
    "joint_reference",
    "zero_driven_pd_gains",
    "AddPendulumStateMap",
    "ConnectLegPitchController",
    "desired_pendulum_map",
]

#: The joints the reduced-model controller drives (per leg: hip, knee, ankle pitch).
DRIVEN_JOINTS = tuple(f"{s}LEG_JOINT{k}" for s in ("R", "L") for k in (3, 4, 5))
WAIST = "BODY_JOINT1"
CONTROLLER_MODES = ("pd", "pid", "fopid")


@dataclasses.dataclass
class FullRobotConfig:
    """Section 4 of the fractional experiment.

    Attributes:
      enabled: run it.
      scenario: the robot scenario (a ``sims/`` name or a path) whose plant config and
        directives give HOAP-3 on the floor.
      payload: mass welded to the trunk in the loaded runs, kg.
      payload_height: its position above the waist axis in the trunk frame, m (the trunk's
        own COM is 0.084 m above it).
      duration: simulated time, s; null: the reference's.
      log_period: s.
      max_torso_tilt: a run has fallen when the trunk tilts more than this, rad.
      min_torso_height: or when the trunk frame drops below this height, m.
      record: write a Meshcat recording of the loaded fractional run (recording.html).
    """

    enabled: bool = True
    scenario: str = "standing"
    payload: float = 1.0
    payload_height: float = 0.084
    duration: typing.Optional[float] = None
    log_period: float = 0.01
    max_torso_tilt: float = math.radians(45.0)
    min_torso_height: float = 0.15
    record: bool = True

    def validate(self, where: str = "full_robot") -> None:
        if not self.payload >= 0 or not math.isfinite(self.payload):
            raise ConfigError(f"{where}.payload: expected a mass >= 0 kg, got {self.payload}")
        if self.duration is not None and not self.duration > 0:
            raise ConfigError(f"{where}.duration: expected a positive time in s or null")
        if not self.log_period > 0:
            raise ConfigError(f"{where}.log_period: must be positive, s")


def joint_reference(plant, model, reference: StandupReference, sample_period: float = 0.02):
    """The desired joint state trajectory ``[q; v]`` in actuator order: ``sagittal_posture``
    of the pendulum reference for the legs and the waist, the standing posture's arms, head
    and rolls; clamped to the joint limits (velocity zeroed where clamped). A cubic Hermite
    through samples every ``sample_period`` s, with the reference's own velocities."""
    names = [j.name() for j in actuated_joints(plant, model)]
    base = posture("standing")
    t = np.arange(0.0, reference.duration + 1e-9, sample_period)
    if t[-1] < reference.duration - 1e-9:
        t = np.append(t, reference.duration)
    q, qd, _ = reference.sample(t)
    Q = np.empty((len(names), t.size))
    V = np.zeros((len(names), t.size))
    for k in range(t.size):
        angles = {**base, **sagittal_posture(*q[k])}
        rates = sagittal_posture(*qd[k])
        for i, n in enumerate(names):
            Q[i, k] = angles[n]
            V[i, k] = rates.get(n, 0.0)
    for i, n in enumerate(names):
        spec = joint_spec(n)
        clamped = (Q[i] < spec.lower) | (Q[i] > spec.upper)
        Q[i] = np.clip(Q[i], spec.lower, spec.upper)
        V[i, clamped] = 0.0
    return PiecewisePolynomial.CubicHermite(t, Q, V), names


def _pendulum_state_map(plant, model) -> np.ndarray:
    """(6, nq + nv) matrix: plant state -> (q1, q1dot, q2, q2dot, q3, q3dot)."""
    nq = plant.num_positions()
    D = np.zeros((6, nq + plant.num_velocities()))
    coeff = {  # pendulum angle -> {joint: coefficient}
        0: {"RLEG_JOINT5": -0.5, "LLEG_JOINT5": -0.5},
        1: {"RLEG_JOINT5": -0.5, "LLEG_JOINT5": -0.5, "RLEG_JOINT4": -0.5, "LLEG_JOINT4": -0.5},
        2: {"RLEG_JOINT5": -0.5, "LLEG_JOINT5": -0.5, "RLEG_JOINT4": -0.5, "LLEG_JOINT4": -0.5,
            "RLEG_JOINT3": -0.5, "LLEG_JOINT3": -0.5, WAIST: 1.0},
    }
    for i, terms in coeff.items():
        for name, c in terms.items():
            j = plant.GetJointByName(name, model)
            D[2 * i, j.position_start()] = c
            D[2 * i + 1, nq + j.velocity_start()] = c
    return D


def _torque_map(plant, model) -> np.ndarray:
    """(n_actuators, 3) matrix: generalised forces Q -> joint torques of the driven joints."""
    names = [j.name() for j in actuated_joints(plant, model)]
    # u = S^-T Q: u1 = Q1 + Q2 + Q3, u2 = Q2 + Q3, u3 = Q3.
    rows = {5: np.array([1.0, 1.0, 1.0]), 4: np.array([0.0, 1.0, 1.0]), 3: np.array([0.0, 0.0, 1.0])}
    M = np.zeros((len(names), 3))
    for side in ("R", "L"):
        for k, row in rows.items():
            M[names.index(f"{side}LEG_JOINT{k}")] = -0.5 * row
    return M


def zero_driven_pd_gains(plant, joints=DRIVEN_JOINTS) -> None:
    """Remove the in-plant PD of the actuators of ``joints`` (before ``Finalize``): both gains
    zero removes the controller; the actuator order and effort limits stay."""
    for a in plant.GetJointActuatorIndices():
        act = plant.get_mutable_joint_actuator(a)
        if act.joint().name() in joints:
            act.set_controller_gains(PdControllerGains(p=0.0, d=0.0))


def AddPendulumStateMap(builder, plant, model):
    """A ``MatrixGain`` named ``pendulum_angles``: plant state -> the pendulum state
    ``(q1, q1dot, q2, q2dot, q3, q3dot)`` (the module docstring's angle map)."""
    state_map = builder.AddSystem(MatrixGain(_pendulum_state_map(plant, model)))
    state_map.set_name("pendulum_angles")
    builder.Connect(plant.get_state_output_port(), state_map.get_input_port())
    return state_map


def ConnectLegPitchController(builder, plant, model, controller, state_map):
    """Wire a controller with ports ``state`` (the pendulum state) and ``torque`` (the
    generalised forces ``Q``, N m) to the six driven joints: ``state_map`` (from
    `AddPendulumStateMap`) into ``state``; ``torque`` through the ``joint_torques``
    ``MatrixGain`` (``tau = -u / 2`` per leg) into the plant's actuation input. Returns the
    torque map (its output: the commanded joint torques before the plant's effort clamp)."""
    builder.Connect(state_map.get_output_port(), controller.GetInputPort("state"))
    torque_map = builder.AddSystem(MatrixGain(_torque_map(plant, model)))
    torque_map.set_name("joint_torques")
    builder.Connect(controller.GetOutputPort("torque"), torque_map.get_input_port())
    builder.Connect(torque_map.get_output_port(), plant.get_actuation_input_port(model))
    return torque_map


def desired_pendulum_map(plant, model) -> np.ndarray:
    """(3, 2 n_actuators) matrix: a desired joint state ``[q; v]`` in actuator order -> the
    pendulum angles ``(q1, q2, q3)`` (the same angle map as the measured state)."""
    names = [j.name() for j in actuated_joints(plant, model)]
    D = _pendulum_state_map(plant, model)
    out = np.zeros((3, 2 * len(names)))
    for k, n in enumerate(names):
        out[:, k] = D[0::2, plant.GetJointByName(n, model).position_start()]
    return out


def _add_plant(builder, scenario, payload: float, payload_height: float, driven: bool):
    plant, scene_graph = AddMultibodyPlant(scenario.plant_config, builder)
    parser = Parser(plant)
    RegisterHoap3Package(parser)
    try:
        ProcessModelDirectives(ModelDirectives(directives=scenario.directives), plant, parser)
    except (RuntimeError, ValueError) as e:
        raise ConfigError(f"full_robot directives: {' '.join(str(e).split())}") from e
    model = plant.GetModelInstanceByName(scenario.robot.model_instance)
    if payload > 0:
        instance = plant.AddModelInstance("payload")
        size = 0.06
        body = plant.AddRigidBody("payload", instance,
                                  SpatialInertia.SolidBoxWithMass(payload, size, size, size))
        X = RigidTransform([0.0, 0.0, payload_height])
        plant.WeldFrames(plant.GetBodyByName(TRUNK_BODY, model).body_frame(), body.body_frame(), X)
        plant.RegisterVisualGeometry(body, RigidTransform(), Box(size, size, size), "payload_visual",
                                     np.array([0.9, 0.6, 0.1, 1.0]))
    if driven:
        zero_driven_pd_gains(plant)
    plant.Finalize()
    return plant, scene_graph, model


@dataclasses.dataclass
class FullRobotLoop:
    diagram: object
    plant: object
    model: object
    controller: object
    loggers: dict
    reference: StandupReference
    initial_angles: dict
    u_initial: object
    meshcat: object
    visualizer: object
    mode: str = "pd"
    payload: float = 0.0


def BuildFullRobotLoop(scenario, reference: StandupReference, mode: str, *,
                       gains: list[FopidGains] | None = None, schedule: Schedule | None = None,
                       approximation: ApproximationConfig | None = None,
                       time_period: float = 1e-3, model_params: TriplePendulumParams | None = None,
                       payload: float = 0.0, payload_height: float = 0.084,
                       log_period: float = 0.01, meshcat: Meshcat | None = None) -> FullRobotLoop:
    """HOAP-3 on the floor tracking ``reference`` under ``mode`` (``pd``, ``pid`` or ``fopid``;
    see the module docstring). ``gains``/``schedule``/``approximation`` are the reduced
    model's controllers (required unless ``mode == "pd"``); ``model_params`` the reduced model
    the controller's starting torque comes from."""
    if mode not in CONTROLLER_MODES:
        raise ConfigError(f"full robot mode {mode!r} is not one of {', '.join(CONTROLLER_MODES)}")
    driven = mode != "pd"
    if driven and (gains is None or schedule is None):
        raise ConfigError(f"full robot mode {mode!r} needs the reduced model's gains and schedule")
    builder = DiagramBuilder()
    plant, scene_graph, model = _add_plant(builder, scenario, payload, payload_height, driven)
    traj, _ = joint_reference(plant, model, reference)
    desired = builder.AddSystem(TrajectorySource(traj, output_derivative_order=1))
    desired.set_name("hoap3.joint_reference")
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(model))
    na = plant.num_actuators(model)
    state_map = AddPendulumStateMap(builder, plant, model)
    controller = None
    u_initial = None
    if driven:
        source = builder.AddSystem(TrajectorySource(reference.trajectory))
        source.set_name("stand_up_reference")
        u_initial = triple_pendulum_gravity(model_params, reference.sample([0.0])[0][0])
        controller = builder.AddSystem(GainScheduledController(
            gains, schedule, approximation or ApproximationConfig(), time_period, u_initial))
        builder.Connect(source.get_output_port(), controller.GetInputPort("reference"))
        ConnectLegPitchController(builder, plant, model, controller, state_map)
    else:
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(na)))
        builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(model))
    loggers = {
        "state": LogVectorOutput(plant.get_state_output_port(), builder, log_period),
        "pendulum_state": LogVectorOutput(state_map.get_output_port(), builder, log_period),
        "net_actuation": LogVectorOutput(plant.get_net_actuation_output_port(model), builder,
                                         log_period),
    }
    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer

        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    diagram = builder.Build()
    diagram.set_name(f"full_robot_{mode}")
    q0 = reference.sample([0.0])[0][0]
    angles = {**posture("standing"), **sagittal_posture(*q0)}
    angles[WAIST] = float(np.clip(angles[WAIST], joint_spec(WAIST).lower, joint_spec(WAIST).upper))
    return FullRobotLoop(diagram, plant, model, controller, loggers, reference, angles, u_initial,
                         meshcat, visualizer, mode, float(payload))


@dataclasses.dataclass
class FullRobotRun:
    """One full-robot run.

    Attributes:
      mode, payload: what ran. fell: whether it fell; failure: the sentence or None.
      t: (N,) s; q_pend: (N, 3) the robot's pendulum angles, rad; q_ref: (N, 3) rad.
      rms_error, peak_error: (3,) rad; peak_torque: (n_driven,) N m on the driven joints;
      max_foot_tilt: rad; wall_time: s; realtime_factor.
    """

    mode: str
    payload: float
    fell: bool
    failure: str | None
    t: np.ndarray
    q_pend: np.ndarray
    q_ref: np.ndarray
    rms_error: np.ndarray
    peak_error: np.ndarray
    peak_torque: dict
    max_foot_tilt: float
    wall_time: float
    realtime_factor: float

    def summary(self) -> dict:
        return {
            "mode": self.mode, "payload_kg": self.payload, "fell": self.fell,
            "failure": self.failure, "rms_error_rad": self.rms_error.tolist(),
            "peak_error_rad": self.peak_error.tolist(), "peak_torque_Nm": self.peak_torque,
            "max_foot_tilt_rad": self.max_foot_tilt, "wall_time_s": self.wall_time,
            "realtime_factor": self.realtime_factor,
        }


def simulate_full_robot(loop: FullRobotLoop, duration: float | None = None, *,
                        max_torso_tilt: float = math.radians(45.0),
                        min_torso_height: float = 0.15, chunk: float = 0.1) -> FullRobotRun:
    """Run ``loop`` from the crouch (soles flat on the floor, at rest), checking for a fall
    every ``chunk`` s (trunk lower than ``min_torso_height`` or tilted more than
    ``max_torso_tilt``)."""
    duration = loop.reference.duration if duration is None else float(duration)
    plant, model = loop.plant, loop.model
    simulator = Simulator(loop.diagram)
    root = simulator.get_mutable_context()
    ctx = plant.GetMyMutableContextFromRoot(root)
    X_WB = standing_base_pose(plant, ctx, model, loop.initial_angles)
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName(BASE_BODY, model), X_WB)
    if loop.controller is not None:
        loop.controller.SetInitial(root, loop.u_initial, 0)
    if loop.visualizer is not None:
        loop.visualizer.StartRecording()
    simulator.Initialize()
    trunk = plant.GetBodyByName(TRUNK_BODY, model)
    feet = [plant.GetBodyByName(f"{s}LEG_LINK6", model) for s in ("R", "L")]
    cos_tilt = math.cos(max_torso_tilt)
    failure = None
    max_tilt = 0.0
    start = time.perf_counter()
    t = 0.0
    while t < duration - 1e-12:
        t = min(duration, t + chunk)
        try:
            simulator.AdvanceTo(t)
        except RuntimeError as e:
            failure = f"simulation failed near t = {root.get_time():.2f} s: {' '.join(str(e).split())[:120]}"
            break
        x = plant.GetPositionsAndVelocities(ctx, model)
        if not np.all(np.isfinite(x)):
            failure = f"diverged at t = {root.get_time():.2f} s: the robot's state is not finite"
            break
        X_WT = plant.EvalBodyPoseInWorld(ctx, trunk)
        for foot in feet:
            R = plant.EvalBodyPoseInWorld(ctx, foot).rotation().matrix()
            max_tilt = max(max_tilt, math.acos(min(1.0, max(-1.0, R[2, 2]))))
        if X_WT.translation()[2] < min_torso_height:
            failure = (f"fell at t = {root.get_time():.2f} s: trunk at "
                       f"{X_WT.translation()[2]:.3f} m, below {min_torso_height} m")
            break
        if X_WT.rotation().matrix()[2, 2] < cos_tilt:
            failure = (f"fell at t = {root.get_time():.2f} s: trunk tilted more than "
                       f"{math.degrees(max_torso_tilt):.0f} deg")
            break
    wall = time.perf_counter() - start
    if loop.visualizer is not None:
        loop.visualizer.StopRecording()
        loop.visualizer.PublishRecording()
    log = loop.loggers["pendulum_state"].FindLog(root)
    ts = log.sample_times()
    q_pend = log.data().T[:, 0::2]
    q_ref = loop.reference.sample(ts)[0]
    err = q_ref - q_pend
    act = loop.loggers["net_actuation"].FindLog(root).data().T
    names = [j.name() for j in actuated_joints(plant, model)]
    peak_torque = {n: float(np.max(np.abs(act[:, names.index(n)]))) if act.size else 0.0
                   for n in DRIVEN_JOINTS}
    sim_time = root.get_time()
    return FullRobotRun(
        mode=loop.mode, payload=loop.payload,
        fell=failure is not None, failure=failure, t=ts, q_pend=q_pend, q_ref=q_ref,
        rms_error=np.sqrt(np.mean(err * err, axis=0)), peak_error=np.max(np.abs(err), axis=0),
        peak_torque=peak_torque, max_foot_tilt=max_tilt, wall_time=wall,
        realtime_factor=sim_time / wall if wall > 0 else float("nan"))


def make_meshcat() -> Meshcat:
    """A Meshcat on a free localhost port."""
    return Meshcat(MeshcatParams(host="localhost", port=0))
