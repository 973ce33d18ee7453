"""Inverse dynamics of a motion on one or two feet: joint torques and foot wrenches.

Thesis 2.3.4 (fig. 2.13, 2.14). `SupportInverseDynamics` splits Drake's inverse dynamics of a
floating-base motion, ``tau_full = S^T tau + sum_i J_i^T F_i``, into joint torques ``tau`` and
the wrenches ``F_i`` on the supporting soles; on two feet the split is the weighted
minimum-norm one, with the right foot's share ``w_R`` (``w_R + w_L = 1``).

Derivations and findings: docs/chapter2.md#support-inverse-dynamics
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from hoap_drake.errors import DataError
from hoap_drake.robot.hoap3 import BASE_BODY, SOLE_FRAMES, actuated_joints


class SupportInverseDynamics:
    """Joint torques and sole wrenches of a motion on the given support.

    See docs/chapter2.md#support-inverse-dynamics for the split.

    Args:
      plant: a finalized plant holding the robot (floating base), e.g. from
        `MakeHoap3DynamicsPlant()`.
      model: the robot's model instance.
    """

    def __init__(self, plant, model):
        self._plant = plant
        self._model = model
        self._context = plant.CreateDefaultContext()
        base = plant.GetBodyByName(BASE_BODY, model)
        if not base.is_floating_base_body():
            raise DataError("SupportInverseDynamics needs the floating-base model; the base "
                            f"{BASE_BODY} is welded")
        v0 = base.floating_velocities_start_in_v()
        self._base_rows = np.arange(v0, v0 + 6)
        self._joint_rows = np.array([j.velocity_start() for j in actuated_joints(plant, model)])
        self._soles = {side: plant.GetFrameByName(name, model) for side, name in SOLE_FRAMES.items()}
        self._forces = MultibodyForces(plant)

    @property
    def joint_rows(self) -> np.ndarray:
        """Indices in v of the actuated joints, in actuator order."""
        return self._joint_rows

    def solve(self, q: np.ndarray, v: np.ndarray, vdot: np.ndarray,
              right_share: float, *, where: str = "") -> tuple[np.ndarray, dict]:
        """Joint torques (28, actuator order, N m) and sole wrenches {side: (6,) [torque, force]}.

        `right_share` in [0, 1] is the right foot's share w_R (1: only the right foot supports,
        0: only the left).
        """
        if not 0.0 <= right_share <= 1.0:
            raise DataError(f"{where}: right_share {right_share} must lie in [0, 1]")
        plant, context = self._plant, self._context
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        plant.CalcForceElementsContribution(context, self._forces)  # gravity
        tau_full = plant.CalcInverseDynamics(context, vdot, self._forces)
        shares = {"R": right_share, "L": 1.0 - right_share}
        active = [s for s in ("R", "L") if shares[s] > 1e-9]
        J = {s: plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, self._soles[s], np.zeros(3),
            plant.world_frame(), plant.world_frame()) for s in active}
        b = tau_full[self._base_rows]
        A = np.hstack([J[s][:, self._base_rows].T for s in active])  # 6 x 6n
        w = np.concatenate([np.full(6, shares[s]) for s in active])
        F = w * (A.T @ np.linalg.solve((A * w) @ A.T, b))
        wrenches = {s: F[6 * k:6 * k + 6] for k, s in enumerate(active)}
        tau = tau_full.copy()
        for s in active:
            tau -= J[s].T @ wrenches[s]
        for s in ("R", "L"):
            wrenches.setdefault(s, np.zeros(6))
        return tau[self._joint_rows], wrenches
