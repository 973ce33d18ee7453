"""The walking stack (thesis 2.3): footsteps -> ZMP reference -> COM planner -> whole-body IK.

`AddWalkingStack(builder, plant, model, footsteps, config)` is the one place the
`ZmpPreviewPlanner` (preview control or linear MPC) and the `WalkingController` are built and
wired to each other (``com_state``, ``com_jerk``); the caller connects the controller's
``desired_state`` and ``feedforward_torque`` to the plant (directly, or through an arm
controller) and, with ``upper_body_input``, feeds its ``upper_body_positions``. The COM height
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
from hoap_drake.walking.controller import AddWalkingController, WalkingController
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
    """

    plan: FootstepPlan
    zc: float
    T: float
    config: PlannerConfig
    t_ref: np.ndarray
    zmp_ref: np.ndarray
    planner: ZmpPreviewPlanner
    controller: WalkingController

    @property
    def initial_positions(self) -> np.ndarray:
        """The robot's positions at t = 0 (the controller's IK of the first sample)."""
        return self.controller.initial_positions


def AddWalkingStack(builder: DiagramBuilder, plant: MultibodyPlant, model: ModelInstanceIndex,
                    footsteps: FootstepPlan, config: PlannerConfig, *,
                    upper_body_input: bool = False) -> WalkingStack:
    """Adds the planner and the walking controller for `footsteps` and connects them.

    Args:
      plant, model: the finalized plant and HOAP-3's model instance (for ``zc = 0``).
      footsteps: the plan to walk.
      config: the COM planner's settings (``method``, ``zc``, ``T``...).
      upper_body_input: give the controller an ``upper_body_positions`` input (else the
        upper body holds the `standing` posture).
    """
    zc = config.zc if config.zc > 0 else standing_com_height(plant, model)
    t_ref, zmp_ref = zmp_reference(footsteps, config.T)
    support = support_halfplanes(footsteps, config.T) if config.method == "mpc" else None
    planner = AddZmpPreviewPlanner(builder, zmp_ref, support, zc, config)
    controller = AddWalkingController(builder, footsteps, config.T, zc,
                                      upper_body_input=upper_body_input)
    builder.Connect(planner.GetOutputPort("com_state"), controller.GetInputPort("com_state"))
    builder.Connect(planner.GetOutputPort("com_jerk"), controller.GetInputPort("com_jerk"))
    return WalkingStack(footsteps, zc, config.T, config, t_ref, zmp_ref, planner, controller)
