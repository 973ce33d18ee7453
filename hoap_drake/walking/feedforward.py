"""Inverse dynamics of a motion on one or two feet: joint torques and foot wrenches.

Thesis 2.3.4 (fig. 2.13, 2.14) checks a walk by the inverse dynamics of the support and the
swing leg. For a floating-base robot the joint torques are not determined by the motion alone:
the floor's wrenches on the feet carry the base. We split the generalised forces of the motion

    tau_full = M(q) vdot + C(q, v) v - tau_g(q)        (Drake's CalcInverseDynamics)

into the actuated part and the foot wrenches F_i (spatial forces on each supporting sole frame,
about its origin, in World):

    tau_full = S^T tau + sum_i J_i^T F_i,

whose six floating-base rows, sum_i J_i,base^T F_i = tau_full,base, fix the total wrench. On one
foot that is the wrench. On two feet we take the weighted minimum-norm split,

    min sum_i ||F_i||^2 / w_i   s.t.  sum_i J_i,base^T F_i = tau_full,base,

with w_R + w_L = 1 the share of the right foot (from where the ZMP reference lies between the
feet), solved in closed form: F = W A^T (A W A^T)^-1 b with A = [J_R,base^T  J_L,base^T],
W = diag(w_R I_6, w_L I_6). The joint torques follow as tau = (tau_full - sum_i J_i^T F_i) on the
actuated rows. These torques are the quasi-static and dynamic feed-forward of the walk, and the
figures the thesis checks against the motors' peaks.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from hoap_drake.errors import DataError
from hoap_drake.robot.hoap3 import BASE_BODY, SOLE_FRAMES, actuated_joints


class SupportInverseDynamics:
    """Joint torques and sole wrenches of a motion on the given support (module docstring).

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
