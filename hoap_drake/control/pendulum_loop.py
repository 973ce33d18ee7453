"""The triple pendulum tracking the stand-up under a gain-scheduled controller, in Drake.

``BuildPendulumLoop`` wires ``TrajectorySource(q_ref) -> GainScheduledController ->
TriplePendulumPlant`` (fig. 5.1 with the PID or the PIDfr block) with loggers;
``simulate_pendulum_loop`` runs it from the reference's start state and returns a ``LoopRun``
(logs and the stability verdict).

Stability criterion: a joint is *unstable* in a run when ``|q_ref - q|`` exceeds ``max_error``
(default 0.1 rad) at any time or the state stops being finite; the run aborts once every joint
has failed or some error exceeds ``abort_error`` (default 1 rad). A controller is stable under a
load when all three joints are.

Derivations and findings: docs/chapter5.md#pendulum-loop-and-stability-criterion
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource

from hoap_drake.control.controllers import ApproximationConfig, FopidGains
from hoap_drake.control.reference import StandupReference
from hoap_drake.control.scheduling import GainScheduledController, Schedule
from hoap_drake.errors import SimulationError
from hoap_drake.robot.reduced import (
    TriplePendulumParams,
    triple_pendulum_gravity,
)
from hoap_drake.robot.reduced_systems import AddTriplePendulum

__all__ = [
    "DEFAULT_MAX_ERROR",
    "DEFAULT_ABORT_ERROR",
    "PendulumLoop",
    "BuildPendulumLoop",
    "LoopRun",
    "simulate_pendulum_loop",
    "joint_verdicts",
]

DEFAULT_MAX_ERROR = 0.1
DEFAULT_ABORT_ERROR = 1.0
#: Fixed-step RK3 at the controller period: the torque is held over each period, so the ODE
#: integrated between samples is the open-loop pendulum (natural frequencies below 20 rad/s).
INTEGRATOR = SimulatorConfig(integration_scheme="runge_kutta3", max_step_size=1e-3,
                             use_error_control=False, target_realtime_rate=0.0,
                             publish_every_time_step=False)


@dataclasses.dataclass
class PendulumLoop:
    """Handles of a built loop: the diagram and its parts and loggers."""

    diagram: object
    plant: object
    controller: GainScheduledController
    loggers: dict
    reference: StandupReference
    u_initial: np.ndarray


def BuildPendulumLoop(params: TriplePendulumParams, reference: StandupReference,
                      gains: list[FopidGains], schedule: Schedule,
                      approximation: ApproximationConfig, time_period: float = 1e-3,
                      model_params: TriplePendulumParams | None = None,
                      log_period: float = 0.01) -> PendulumLoop:
    """The loop of the plant ``params`` under the scheduled controller.

    ``model_params`` (default ``params``) is what the controller believes: its initial torque
    is ``G(q_ref(0))`` of that model (the torque that holds the start posture), so an
    overloaded plant starts with the nominal model's holding torque.
    """
    builder = DiagramBuilder()
    plant = AddTriplePendulum(builder, params, "triple_pendulum")
    source = builder.AddSystem(TrajectorySource(reference.trajectory))
    source.set_name("stand_up_reference")
    model = model_params or params
    u_initial = triple_pendulum_gravity(model, reference.sample([0.0])[0][0])
    controller = builder.AddSystem(GainScheduledController(gains, schedule, approximation,
                                                           time_period, u_initial))
    builder.Connect(source.get_output_port(), controller.GetInputPort("reference"))
    builder.Connect(plant.GetOutputPort("state"), controller.GetInputPort("state"))
    builder.Connect(controller.GetOutputPort("torque"), plant.GetInputPort("torque"))
    loggers = {
        "state": LogVectorOutput(plant.GetOutputPort("state"), builder, log_period),
        "reference": LogVectorOutput(source.get_output_port(), builder, log_period),
        "torque": LogVectorOutput(controller.GetOutputPort("torque"), builder, log_period),
        "active_region": LogVectorOutput(controller.GetOutputPort("active_region"), builder,
                                         log_period),
    }
    for name, logger in loggers.items():
        logger.set_name(f"log.{name}")
    diagram = builder.Build()
    diagram.set_name("pendulum_loop")
    return PendulumLoop(diagram, plant, controller, loggers, reference, u_initial)


@dataclasses.dataclass
class LoopRun:
    """One run: logs (``t``, ``q``, ``q_ref``, ``torque``, ``active_region``), errors and the
    verdict.

    Attributes:
      t: (N,) s; q, q_ref: (N, n) rad; torque: (N, n) N m; active_region: (N,).
      rms_error, peak_error: (n,) rad, over the samples run.
      joint_stable: (n,) the criterion of the module docstring per joint.
      stable: all joints stable; completed: the run reached the end (not aborted).
      failure: None or a sentence; wall_time: s.
    """

    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    torque: np.ndarray
    active_region: np.ndarray
    rms_error: np.ndarray
    peak_error: np.ndarray
    joint_stable: np.ndarray
    stable: bool
    completed: bool
    failure: str | None
    wall_time: float
    peak_torque: np.ndarray = None

    def summary(self) -> dict:
        return {
            "stable": self.stable,
            "completed": self.completed,
            "failure": self.failure,
            "joint_stable": [bool(v) for v in self.joint_stable],
            "rms_error_rad": self.rms_error.tolist(),
            "peak_error_rad": self.peak_error.tolist(),
            "peak_torque_Nm": self.peak_torque.tolist(),
            "wall_time_s": self.wall_time,
        }


def joint_verdicts(errors: np.ndarray, max_error: float = DEFAULT_MAX_ERROR) -> np.ndarray:
    """(n,) True where the joint's |error| stayed finite and within ``max_error`` rad."""
    e = np.asarray(errors, dtype=float)
    finite = np.all(np.isfinite(e), axis=0)
    with np.errstate(invalid="ignore"):
        within = np.all(np.abs(np.nan_to_num(e, nan=np.inf)) <= max_error, axis=0)
    return finite & within


def simulate_pendulum_loop(loop: PendulumLoop, duration: float | None = None, *,
                           max_error: float = DEFAULT_MAX_ERROR,
                           abort_error: float = DEFAULT_ABORT_ERROR,
                           chunk: float = 0.25) -> LoopRun:
    """Run ``loop`` from the reference's start (at rest on ``q_ref(0)``) for ``duration`` s
    (default: the reference's), checking the errors every ``chunk`` s."""
    duration = loop.reference.duration if duration is None else float(duration)
    if not duration > 0 or not math.isfinite(duration):
        raise SimulationError(f"duration {duration}: must be a positive number of seconds")
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(INTEGRATOR, simulator)
    root = simulator.get_mutable_context()
    loop.plant.GetMyMutableContextFromRoot(root).SetContinuousState(loop.reference.state(0.0))
    loop.controller.SetInitial(root, loop.u_initial, _initial_region(loop))
    simulator.Initialize()
    start = time.perf_counter()
    t = 0.0
    completed = True
    failure = None
    plant_ctx = loop.plant.GetMyContextFromRoot(root)
    while t < duration - 1e-12:
        t = min(duration, t + chunk)
        try:
            # A diverging loop overflows the pendulum's dynamics before the check below
            # stops it; the verdict reports that, numpy's warnings would only repeat it.
            with np.errstate(over="ignore", invalid="ignore"):
                simulator.AdvanceTo(t)
        except RuntimeError as e:
            completed = False
            failure = f"integration failed near t = {root.get_time():.3f} s: {' '.join(str(e).split())[:120]}"
            break
        x = plant_ctx.get_continuous_state_vector().CopyToVector()
        q_ref = loop.reference.sample([root.get_time()])[0][0]
        err = np.abs(q_ref - x[0::2])
        if not np.all(np.isfinite(x)) or np.max(err) > abort_error:
            completed = False
            failure = (f"diverged at t = {root.get_time():.2f} s: tracking error "
                       f"{np.max(err):.3g} rad > {abort_error:g} rad")
            break
    wall = time.perf_counter() - start
    logs = {name: logger.FindLog(root) for name, logger in loop.loggers.items()}
    ts = logs["state"].sample_times()
    state = logs["state"].data().T
    q = state[:, 0::2]
    q_ref = logs["reference"].data().T
    torque = logs["torque"].data().T
    active = logs["active_region"].data()[0]
    err = q_ref - q
    verdict = joint_verdicts(err, max_error)
    if failure is not None:
        bad = ~np.all(np.isfinite(err), axis=0) | (np.nanmax(np.abs(err), axis=0) > max_error)
        verdict &= ~bad
    with np.errstate(invalid="ignore", over="ignore"):
        rms = np.sqrt(np.nanmean(err * err, axis=0))
        peak = np.nanmax(np.abs(err), axis=0)
        peak_tau = np.nanmax(np.abs(torque), axis=0)
    stable = bool(np.all(verdict)) and completed
    if failure is None and not stable:
        worst = int(np.argmax(peak))
        failure = (f"joint {worst + 1} tracking error reached {peak[worst]:.3g} rad > "
                   f"{max_error:g} rad")
    return LoopRun(ts, q, q_ref, torque, active, rms, peak, verdict, stable, completed, failure,
                   wall, peak_tau)


def _initial_region(loop: PendulumLoop) -> int:
    schedule = loop.controller.schedule()
    if schedule.mode == "time":
        return schedule.region_at_time(0.0)
    q0 = loop.reference.sample([0.0])[0][0]
    return int(np.argmin(np.linalg.norm(schedule.q_centres - q0[None, :], axis=1)))
