"""The walking stack (thesis 2.3): footsteps -> ZMP reference -> COM planner -> whole-body IK.

`AddWalkingStack(builder, plant, model, footsteps, config)` is the one place the
`ZmpPreviewPlanner` (preview control or linear MPC) and the `WalkingController` are built and
wired to each other (``com_state``, ``com_jerk``); the caller connects the controller's
``desired_state`` and ``feedforward_torque`` to the plant (directly, or through an arm
controller) and, with ``upper_body_input``, feeds its ``upper_body_positions``. With a `StabiliserConfig` whose
``enabled`` is set, HOAP-3's sensors (`hoap_drake.robot.sensors`), the state estimator
(`estimator.WalkingStateEstimator`) and the DCM stabiliser (`stabiliser.DcmStabiliser`) are
added, and the stabiliser sits between the planner's ``com_state`` and the controller's; with
``estimate`` alone, the sensors and the estimator are added but nothing is fed back (with
``step_adjustment``, on a `FootstepPlan`, the stabiliser's ``footstep_shifts`` re-plan the
planner's ZMP reference and the controller's feet); with
neither (the default), the diagram is the open-loop walk, unchanged. The COM height
``zc = 0`` of a `PlannerConfig` means the model's standing COM height
(`hoap_drake.robot.hoap3.standing_com_height`), resolved here only.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from hoap_drake.robot.hoap3 import standing_com_height
from hoap_drake.robot.sensors import AddHoap3Sensors, Hoap3Sensors
from hoap_drake.walking.controller import AddWalkingController, WalkingController
from hoap_drake.walking.estimator import AddWalkingStateEstimator, WalkingStateEstimator
from hoap_drake.walking.stabiliser import AddDcmStabiliser, DcmStabiliser, StabiliserConfig
from hoap_drake.walking.footsteps import FootstepPlan
from hoap_drake.walking.support import support_halfplanes, zmp_reference
from hoap_drake.walking.planner import AddZmpPreviewPlanner, PlannerConfig, ZmpPreviewPlanner


@dataclasses.dataclass
class WalkingStack:
    """The walk's plan and systems.

    Attributes:
      plan: the footsteps (a `FootstepPlan` or a `FootstepSequence` of them).
      zc: the COM height the planner used, m.
      T: the planner's sample period, s.
      config: the planner's settings.
      t_ref, zmp_ref: the ZMP reference, (K,) s and (K, 2) m.
      planner, controller: the two systems in the diagram.
      sensors, estimator, stabiliser: the feedback's systems, or None when not added.
    """

    plan: FootstepPlan
    zc: float
    T: float
    config: PlannerConfig
    t_ref: np.ndarray
    zmp_ref: np.ndarray
    planner: ZmpPreviewPlanner
    controller: WalkingController
    sensors: Hoap3Sensors | None = None
    estimator: WalkingStateEstimator | None = None
    stabiliser: DcmStabiliser | None = None

    @property
    def initial_positions(self) -> np.ndarray:
        """The robot's positions at t = 0 (the controller's IK of the first sample)."""
        return self.controller.initial_positions


def AddWalkingStack(builder: DiagramBuilder, plant: MultibodyPlant, model: ModelInstanceIndex,
                    footsteps: FootstepPlan, config: PlannerConfig, *,
                    upper_body_input: bool = False, stabiliser: StabiliserConfig | None = None,
                    scene_graph=None, ground_model=None, seed: int = 0) -> WalkingStack:
    """Adds the planner and the walking controller for `footsteps` and connects them.

    Args:
      plant, model: the finalized plant and HOAP-3's model instance (for ``zc = 0``).
      footsteps: the plan to walk.
      config: the COM planner's settings (``method``, ``zc``, ``T``...).
      upper_body_input: give the controller an ``upper_body_positions`` input (else the
        upper body holds the `standing` posture).
      stabiliser: the feedback layer's settings (None or neither ``enabled`` nor ``estimate``:
        open loop); then `scene_graph` (the plant's), `ground_model` (the floor's model
        instance, for the sole sensors) and `seed` (the run's ``imu_noise`` seed) are used.
    """
    zc = config.zc if config.zc > 0 else standing_com_height(plant, model)
    t_ref, zmp_ref = zmp_reference(footsteps, config.T)
    support = support_halfplanes(footsteps, config.T) if config.method == "mpc" else None
    adjust = (stabiliser is not None and stabiliser.enabled and stabiliser.step_adjustment
              and isinstance(footsteps, FootstepPlan))
    planner = AddZmpPreviewPlanner(builder, zmp_ref, support, zc, config,
                                   plan=footsteps if adjust else None)
    controller = AddWalkingController(builder, footsteps, config.T, zc,
                                      upper_body_input=upper_body_input, shift_input=adjust)
    builder.Connect(planner.GetOutputPort("com_jerk"), controller.GetInputPort("com_jerk"))
    stack = WalkingStack(footsteps, zc, config.T, config, t_ref, zmp_ref, planner, controller)
    if stabiliser is None or not (stabiliser.enabled or stabiliser.estimate):
        builder.Connect(planner.GetOutputPort("com_state"), controller.GetInputPort("com_state"))
        return stack
    stabiliser.validate()
    stack.sensors = AddHoap3Sensors(builder, plant, model, scene_graph, stabiliser.sensors,
                                    seed=seed, ground_model=ground_model)
    stack.estimator = AddWalkingStateEstimator(builder, stack.sensors.ports,
                                               controller.initial_positions,
                                               stabiliser.sensors.period)
    if not stabiliser.enabled:
        builder.Connect(planner.GetOutputPort("com_state"), controller.GetInputPort("com_state"))
        return stack
    stack.stabiliser = AddDcmStabiliser(builder, footsteps,
                                        support_halfplanes(footsteps, config.T), config.T, zc,
                                        stabiliser)
    if adjust:
        for system in (planner, controller):
            builder.Connect(stack.stabiliser.GetOutputPort("footstep_shifts"),
                            system.GetInputPort("footstep_shifts"))
    builder.Connect(planner.GetOutputPort("com_state"),
                    stack.stabiliser.GetInputPort("com_state_planned"))
    for name in ("com_estimate", "com_velocity_estimate"):
        builder.Connect(stack.estimator.GetOutputPort(name), stack.stabiliser.GetInputPort(name))
    builder.Connect(stack.stabiliser.GetOutputPort("com_state"),
                    controller.GetInputPort("com_state"))
    return stack
