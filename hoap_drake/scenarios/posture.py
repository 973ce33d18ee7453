"""The posture task: HOAP-3 on the floor tracking joint-space keyframes under in-plant PD.

`standing` holds the knees-bent posture; `sway` moves the hips sideways and back with the feet
flat (hip and ankle roll), slowly enough that the ZMP and the centre of pressure should agree.
The posture source is a C1 cubic Hermite through the keyframes (`desired_posture_trajectory`),
or a constant without keyframes; the metrics and plots are the station's
(`hoap_drake.scenarios.metrics`), which every robot task reports too.
"""


import dataclasses
import math

import numpy as np
from pydrake.systems.primitives import ConstantVectorSource, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.errors import ConfigError, HoapDrakeError, require_number
from hoap_drake.robot.hoap3 import complete_posture, posture
from hoap_drake.robot.joints import JOINT_NAMES
from hoap_drake.scenarios.station import Station, TaskHandles
from hoap_drake.scenarios.task_defaults import (  # noqa: F401  (the task interface)
    no_references as references,
    no_failure as failure,
    no_hook as before_finalize,
    no_metrics as metrics,
    no_plots as plots,
    no_preparation as prepare,
    nothing_needed as needs,
)

NAME = "posture"
USES_ROBOT = True
STANDALONE = False


@dataclasses.dataclass
class Keyframe:
    """A posture target at a time: the initial posture plus joint offsets (rad by joint name)."""

    time: float = 0.0
    offsets: dict[str, float] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class PostureTask:
    """Hold the initial posture (`robot.initial_posture`), or move through keyframes.

    Attributes:
      motion: keyframes, in time order; empty: hold the initial posture.
    """

    motion: list[Keyframe] = dataclasses.field(default_factory=list)


def validate(scenario, where: str) -> None:
    """Keyframes in time order, known joints, postures inside the joint limits."""
    base = posture(scenario.robot.initial_posture)
    last = -math.inf
    for k, frame in enumerate(scenario.task.motion):
        field = f"{where}.motion[{k}]"
        require_number(frame.time, f"{field}.time", 0.0, scenario.simulation_duration,
                       unit="s", why="within simulation_duration")
        if not frame.time > last:
            raise ConfigError(f"{field}.time {frame.time} must be later than the previous "
                              "keyframe's")
        last = frame.time
        for name, offset in frame.offsets.items():
            if name not in JOINT_NAMES:
                raise ConfigError(f"{field}.offsets names unknown joint {name!r}")
            require_number(offset, f"{field}.offsets.{name}", -math.pi, math.pi, unit="rad")
        try:
            complete_posture({n: base[n] + frame.offsets.get(n, 0.0) for n in base}, where=field)
        except HoapDrakeError as e:
            raise ConfigError(str(e)) from e


def describe(scenario) -> str:
    return scenario.description or f"HOAP-3 holds the {scenario.robot.initial_posture} posture"


def desired_posture_trajectory(scenario, joint_names: list[str]) -> PiecewisePolynomial | None:
    """The keyframes as a C1 cubic Hermite through the postures, at rest at each one, or None.

    Each keyframe is the initial posture plus its offsets; a keyframe at t = 0 equal to the
    initial posture is added when the first one starts later.
    """
    motion = scenario.task.motion
    if not motion:
        return None
    base = posture(scenario.robot.initial_posture)
    times, columns = [], []
    if motion[0].time > 0:
        times.append(0.0)
        columns.append([base[n] for n in joint_names])
    for frame in motion:
        times.append(frame.time)
        columns.append([base[n] + frame.offsets.get(n, 0.0) for n in joint_names])
    if len(times) < 2:
        raise ConfigError("motion needs at least two keyframes (or one after t = 0)")
    samples = np.array(columns).T
    return PiecewisePolynomial.CubicHermite(np.array(times), samples, np.zeros_like(samples))


def build(station: Station, scenario, prepared) -> TaskHandles:
    """The posture source on the plant's desired-state input; logs ``desired_state``."""
    builder, plant, model = station.builder, station.plant, station.model
    names = station.joint_names
    q0 = posture(scenario.robot.initial_posture)
    q_desired = np.array([q0[n] for n in names])
    traj = desired_posture_trajectory(scenario, names)
    if traj is None:
        source = builder.AddSystem(ConstantVectorSource(np.r_[q_desired, np.zeros(len(names))]))
    else:
        source = builder.AddSystem(TrajectorySource(traj, output_derivative_order=1))
    source.set_name("hoap3.posture_source")
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(model))
    return TaskHandles(q_desired, {"desired_state": source.get_output_port()},
                       desired_state_traj=traj)


