"""Whole-body inverse kinematics for walking: COM and sole poses -> joint angles (thesis 2.3.4).

- `WholeBodyIK`: the pelvis position that puts the COM on target (upper body fixed, pelvis
  level) by Newton / chord steps with an exact Jacobian, legs from `walking.ik`'s closed form;
  1e-9 m, about 0.14 ms per sample along a trajectory (`solve`, `solve_trajectory`).
- `drake_ik_reference`: the same problem for Drake's ``InverseKinematics`` (SNOPT / IPOPT), a
  check, 15-40 times slower; `hoap_drake.bench.walking.bench_ik` times the routes.

Derivations and findings: docs/chapter2.md#whole-body-inverse-kinematics
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (BodyIndex, JacobianWrtVariable, ModelInstanceIndex,
                                    world_model_instance)

from hoap_drake.errors import DataError, ModelError
from hoap_drake.robot.hoap3 import (BASE_BODY, SOLE_FRAMES, actuated_joints, complete_posture,
                                    posture)
from hoap_drake.robot.joints import leg_joint_names
from hoap_drake.walking.ik import (_SIDE_NAME, _as_array, _check_limits, _leg_angles_scalar,
                                   _pose_arrays, _reach_error, _where, sole_pose)

__all__ = [
    "WholeBodyIK",
    "drake_ik_reference",
]

#: Newton tolerance on the COM, m (Euclidean norm of the error).
COM_TOLERANCE = 1e-9


def _yaw_of(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def _mean_yaw(a: float, b: float) -> float:
    d = math.atan2(math.sin(b - a), math.cos(b - a))
    return a + 0.5 * d


def _rotz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _straight_note(side: str | None) -> str:
    if side is None:
        return ""
    return f" (the {_SIDE_NAME[side]} leg straightens on the way: out of reach)"


class _Unreachable(Exception):
    def __init__(self, side: str, dist: float):
        self.side, self.dist = side, dist


class WholeBodyIK:
    """COM and sole poses -> pelvis pose and 28 joint angles (legs closed-form, upper body fixed).

    Args:
      plant: a finalized MultibodyPlant holding HOAP-3 with its floating base (e.g.
        `MakeHoap3DynamicsPlant()`); the COM is that of `model`'s bodies, with the URDF's masses.
      model: HOAP-3's model instance.
      upper_body: joint angles (rad) by manual name for the arms, head and waist (leg entries
        are ignored; joints left out are zero); default the ``standing`` posture.

    Attributes:
      iterations: the Newton (or chord) steps of the last `solve`; each costs one COM
        evaluation, the start another.
      jacobian_evaluations: the Jacobians the last `solve` evaluated (0 when the previous one
        still contracted the error tenfold per step).
    """

    def __init__(self, plant: MultibodyPlant, model: ModelInstanceIndex, *,
                 upper_body: Mapping[str, float] | None = None):
        if not plant.is_finalized():
            raise ModelError("WholeBodyIK: the plant is not finalized; call plant.Finalize() first")
        self.plant, self.model = plant, model
        self._base = plant.GetBodyByName(BASE_BODY, model)
        if not self._base.is_floating_base_body() or not self._base.has_quaternion_dofs():
            raise ModelError(f"WholeBodyIK: {BASE_BODY} is not a quaternion floating body; "
                             "build the plant with a floating base "
                             "(MakeHoap3DynamicsPlant(weld_base=False))")
        self.upper_body = complete_posture(
            posture("standing") if upper_body is None else upper_body,
            where="WholeBodyIK upper_body")
        self._context = plant.CreateDefaultContext()
        self._joints = actuated_joints(plant, model)
        self.joint_names: list[str] = [j.name() for j in self._joints]  # actuator order
        self._q_pos = np.array([j.position_start() for j in self._joints])
        self._q0 = plant.GetPositions(self._context).copy()
        for j in self._joints:
            self._q0[j.position_start()] = self.upper_body[j.name()]
        self._qb = self._base.floating_positions_start()  # qw qx qy qz x y z
        vb = self._base.floating_velocities_start_in_v()  # wx wy wz vx vy vz
        self._v_base_trans = np.arange(vb + 3, vb + 6)
        by_name = {j.name(): j for j in self._joints}
        self._leg_q = {}
        self._leg_v = {}
        for s in _SIDE_NAME:
            names = leg_joint_names(s)
            self._leg_q[s] = np.array([by_name[n].position_start() for n in names])
            self._leg_v[s] = np.array([by_name[n].velocity_start() for n in names])
        self._sole = {s: plant.GetFrameByName(SOLE_FRAMES[s], model) for s in _SIDE_NAME}
        self._upper_mask = np.array(["LEG" not in n for n in self.joint_names])
        self._world = plant.world_frame()
        self._instances = [model]
        # Pelvis offset from the COM (pelvis frame) in the standing posture: the cold start.
        self._cold_offset_P = self._standing_offset()
        self._warm_offset_P: np.ndarray | None = None
        self._J: np.ndarray | None = None
        self.iterations = 0
        self.jacobian_evaluations = 0

    # -- the composed map ------------------------------------------------------------------

    def _standing_offset(self) -> np.ndarray:
        from hoap_drake.robot.hoap3 import standing_base_pose

        ctx = self.plant.CreateDefaultContext()
        angles = dict(self.upper_body)
        angles.update({n: v for n, v in posture("standing").items() if "LEG" in n})
        X_WP = standing_base_pose(self.plant, ctx, self.model, angles)
        self.plant.SetFreeBodyPose(ctx, self._base, X_WP)
        com = self.plant.CalcCenterOfMassPositionInWorld(ctx, self._instances)
        return X_WP.translation() - com

    def _legs(self, p_WP, R_WP, soles) -> dict:
        out = {}
        for s, (p_WS, R_WS) in soles.items():
            q, dist = _leg_angles_scalar(s, p_WP, R_WP, p_WS, R_WS)
            if q is None:
                raise _Unreachable(s, dist)
            out[s] = q
        return out

    def _set(self, p_WP, quat_WP, legs) -> np.ndarray:
        q = self._q0.copy()
        q[self._qb:self._qb + 4] = quat_WP
        q[self._qb + 4:self._qb + 7] = p_WP
        for s, ql in legs.items():
            q[self._leg_q[s]] = ql
        self.plant.SetPositions(self._context, q)
        return q

    def _com(self) -> np.ndarray:
        return self.plant.CalcCenterOfMassPositionInWorld(self._context, self._instances)

    def _jacobian(self) -> np.ndarray:
        """dCOM/dp at the context's configuration (soles fixed, pelvis orientation fixed)."""
        kV = JacobianWrtVariable.kV
        J_com = self.plant.CalcJacobianCenterOfMassTranslationalVelocity(
            self._context, self._instances, kV, self._world, self._world)
        J = J_com[:, self._v_base_trans].copy()
        for s, frame in self._sole.items():
            J_S = self.plant.CalcJacobianSpatialVelocity(
                self._context, kV, frame, np.zeros(3), self._world, self._world)
            dq_dp = -np.linalg.solve(J_S[:, self._leg_v[s]], J_S[:, self._v_base_trans])
            J += J_com[:, self._leg_v[s]] @ dq_dp
        self.jacobian_evaluations += 1
        return J

    # -- public ----------------------------------------------------------------------------

    def set_upper_body_positions(self, q_joints) -> None:
        """Sets the arms, head and waist from a (28,) vector in actuator order (rad); the leg
        entries are ignored (the legs are solved). The standing cold start is kept: the warm
        start absorbs the upper body's COM shift at the next `solve`."""
        q_joints = np.asarray(q_joints, dtype=float)
        if q_joints.shape != (len(self._joints),) or not np.all(np.isfinite(q_joints)):
            raise DataError(f"WholeBodyIK.set_upper_body_positions: expected {len(self._joints)} "
                            f"finite joint angles in actuator order, got shape {q_joints.shape}")
        upper = self._upper_mask
        self._q0[self._q_pos[upper]] = q_joints[upper]
        for j, v, u in zip(self._joints, q_joints, upper):
            if u:
                self.upper_body[j.name()] = float(v)

    def reset(self) -> None:
        """Forgets the warm start (the next solve starts from the standing posture's offset)."""
        self._warm_offset_P = None
        self._J = None

    def solve(self, p_WCom, X_WS_R: RigidTransform, X_WS_L: RigidTransform, *,
              pelvis_yaw: float | None = None, where: str = "",
              max_iterations: int = 30) -> tuple[RigidTransform, np.ndarray]:
        """The pelvis pose and joint angles that put the COM at `p_WCom` and the soles at X_WS.

        Args:
          p_WCom: (3,) COM target in world, m.
          X_WS_R, X_WS_L: the right and left sole poses in world.
          pelvis_yaw: the pelvis yaw, rad; default the mean of the two soles' yaws.
          where: added to error messages (e.g. ``"t = 1.200 s"``).
          max_iterations: Newton iterations before giving up.

        Returns:
          (X_WP, q_joints): the pelvis (WAIST_LINK) pose and the (28,) joint angles in the
          plant's actuator order (`actuated_joints`), rad. The COM matches to 1e-9 m.

        Raises:
          DataError: a non-finite input, a sole out of reach (naming the foot), a joint beyond
            its limit, or a COM target no pelvis position reaches.
        """
        p_target = _as_array("p_WCom (COM target)", p_WCom, (3,), where)
        soles = {"R": _pose_arrays("X_WS_R (right sole pose)", X_WS_R, where),
                 "L": _pose_arrays("X_WS_L (left sole pose)", X_WS_L, where)}
        if pelvis_yaw is None:
            pelvis_yaw = _mean_yaw(_yaw_of(soles["R"][1]), _yaw_of(soles["L"][1]))
        else:
            pelvis_yaw = float(pelvis_yaw)
            if not math.isfinite(pelvis_yaw):
                raise DataError(f"pelvis_yaw{_where(where)} is {pelvis_yaw}; give a finite yaw "
                                "(rad)")
        R_WP = _rotz(pelvis_yaw)
        quat = np.array([math.cos(pelvis_yaw / 2), 0.0, 0.0, math.sin(pelvis_yaw / 2)])
        self.iterations = 0
        self.jacobian_evaluations = 0

        offset_P = self._warm_offset_P if self._warm_offset_P is not None else self._cold_offset_P
        p = p_target + R_WP @ offset_P
        try:
            legs = self._legs(p, R_WP, soles)
        except _Unreachable:
            # The warm start does not fit these soles: try the standing offset.
            p = p_target + R_WP @ self._cold_offset_P
            try:
                legs = self._legs(p, R_WP, soles)
            except _Unreachable as e:
                raise _reach_error(e.side, e.dist, where) from None
        self._set(p, quat, legs)
        err = self._com() - p_target
        J = self._J
        fresh = False
        straightened = None  # the last leg that ran out of reach on the way, for the messages
        e_norm = float(np.linalg.norm(err))
        while e_norm > COM_TOLERANCE:
            if self.iterations >= max_iterations:
                raise DataError(
                    f"WholeBodyIK{_where(where)}: the COM stays {e_norm:.2e} m from the target "
                    f"{p_target.round(4).tolist()} after {max_iterations} iterations"
                    f"{_straight_note(straightened)}; the target is probably not reachable with "
                    "these soles (move it towards the feet or lower it)")
            if J is None:
                J = self._jacobian()
                fresh = True
            step = -np.linalg.solve(J, err)
            alpha = 1.0
            accepted = False
            while True:
                p_try = p + alpha * step
                try:
                    legs_try = self._legs(p_try, R_WP, soles)
                    self._set(p_try, quat, legs_try)
                    err_try = self._com() - p_target
                    e_try = float(np.linalg.norm(err_try))
                    failure = None
                except _Unreachable as e:
                    failure, e_try, straightened = e, math.inf, e.side
                if e_try < e_norm:
                    accepted = True
                    break
                if not fresh:
                    break  # a stale Jacobian: re-evaluate it and retry from p
                alpha *= 0.5  # backtrack along the Newton step
                if alpha < 1e-6:
                    if failure is not None:
                        raise _reach_error(failure.side, failure.dist, where) from None
                    raise DataError(
                        f"WholeBodyIK{_where(where)}: no pelvis position brings the COM closer "
                        f"than {e_norm:.2e} m to the target {p_target.round(4).tolist()}"
                        f"{_straight_note(straightened)}; move the target towards the feet or "
                        "lower it")
            self.iterations += 1
            fresh = False
            if accepted:
                if e_try > 0.1 * e_norm:
                    J = None  # slow contraction: re-evaluate the Jacobian at the new point
                p, legs, err, e_norm = p_try, legs_try, err_try, e_try
            else:
                J = None
                self._set(p, quat, legs)  # the Jacobian is evaluated at the context's q
        self._set(p, quat, legs)
        if J is not None:
            self._J = J
        for s, q in legs.items():
            _check_limits(s, q, lambda idx: where)
        self._warm_offset_P = R_WP.T @ (p - p_target)
        q_joints = np.empty(len(self._joints))
        q_full = self.plant.GetPositions(self._context)
        q_joints[:] = q_full[self._q_pos]
        return RigidTransform(RotationMatrix(R_WP), p), q_joints

    def solve_trajectory(self, p_WCom, feet: Mapping[str, tuple], pelvis_yaw=None, t=None
                         ) -> tuple[np.ndarray, np.ndarray]:
        """`solve` along a trajectory, warm-started sample to sample.

        Args:
          p_WCom: (K, 3) COM targets, m.
          feet: ``{"R": (p (K, 3), yaw (K,)), "L": (...)}``: flat sole positions and yaws.
          pelvis_yaw: (K,) pelvis yaws, rad, or None for the mean of the soles' yaws.
          t: (K,) times, s, for error messages (default: the sample index).

        Returns:
          (base_q, q_joints): (K, 7) floating-base positions [qw, qx, qy, qz, x, y, z] of
          WAIST_LINK and (K, 28) joint angles in actuator order.
        """
        p_WCom = np.asarray(p_WCom, dtype=float)
        if p_WCom.ndim != 2 or p_WCom.shape[1] != 3 or p_WCom.shape[0] < 1:
            raise DataError(f"solve_trajectory: p_WCom has shape {p_WCom.shape}; expected (K, 3)")
        K = p_WCom.shape[0]
        if t is not None:
            t = _as_array("solve_trajectory: t", t, (K,), "")
        if set(feet) != {"R", "L"}:
            raise DataError(f"solve_trajectory: feet has keys {sorted(feet)}; give 'R' and 'L', "
                            "each (p (K, 3), yaw (K,))")
        p_f, yaw_f = {}, {}
        for s in ("R", "L"):
            try:
                p_s, y_s = feet[s]
            except (TypeError, ValueError):
                raise DataError(f"solve_trajectory: feet[{s!r}] is not a pair (p (K, 3), yaw (K,))"
                                ) from None
            p_f[s] = _as_array(f"solve_trajectory: {_SIDE_NAME[s]} sole positions", p_s, (K, 3), "")
            yaw_f[s] = _as_array(f"solve_trajectory: {_SIDE_NAME[s]} sole yaws", y_s, (K,), "")
        if pelvis_yaw is not None:
            pelvis_yaw = _as_array("solve_trajectory: pelvis_yaw", pelvis_yaw, (K,), "")
        base_q = np.empty((K, 7))
        q_joints = np.empty((K, len(self._joints)))
        for k in range(K):
            where = f"t = {t[k]:.3f} s" if t is not None else f"sample {k}"
            X_WP, qj = self.solve(
                p_WCom[k], sole_pose(p_f["R"][k], yaw_f["R"][k]),
                sole_pose(p_f["L"][k], yaw_f["L"][k]),
                pelvis_yaw=None if pelvis_yaw is None else pelvis_yaw[k], where=where)
            base_q[k, :4] = X_WP.rotation().ToQuaternion().wxyz()
            base_q[k, 4:] = X_WP.translation()
            q_joints[k] = qj
        return base_q, q_joints

    def full_positions(self, X_WP: RigidTransform, q_joints) -> np.ndarray:
        """The plant's (nq,) positions for a pelvis pose and (28,) joint angles (actuator order)."""
        q = self._q0.copy()
        q[self._qb:self._qb + 4] = X_WP.rotation().ToQuaternion().wxyz()
        q[self._qb + 4:self._qb + 7] = X_WP.translation()
        q[self._q_pos] = q_joints
        return q


def drake_ik_reference(plant: MultibodyPlant, model: ModelInstanceIndex, p_WCom,
                       X_WS_R: RigidTransform, X_WS_L: RigidTransform, pelvis_yaw: float,
                       upper_body: Mapping[str, float], q_guess, *, solver: str = "snopt",
                       orientation: str = "constraint", tolerance: float = 1e-10) -> np.ndarray:
    """The whole-body problem posed with Drake's InverseKinematics; returns the plant's q (nq,).

    COM, both sole poses and the pelvis orientation (zero roll and pitch, `pelvis_yaw`) are
    constrained, the upper-body joints fixed by bounds to `upper_body`; no cost, solved from
    `q_guess` by SNOPT or IPOPT.

    Orientation, two formulations (docs/chapter2.md#drake-reference-ik):

    - ``"constraint"``: Drake's ``OrientationConstraint`` with a zero angle bound; good to only
      about 1e-6 rad (SNOPT) or 1e-4-1e-3 rad (IPOPT).
    - ``"points"``: six well-conditioned position equalities per sole in the target sole frame and
      the pelvis quaternion fixed by bounds; agrees with the analytic route to about 1e-9 rad.

    Raises:
      DataError if the solver does not report success; ModelError for a plant with other
      massive models (pydrake's ComPositionConstraint counts every body).
    """
    from pydrake.multibody.inverse_kinematics import ComPositionConstraint, InverseKinematics
    from pydrake.solvers import IpoptSolver, SnoptSolver

    p_WCom = _as_array("p_WCom", p_WCom, (3,), "drake_ik_reference")
    if orientation not in ("constraint", "points"):
        raise ModelError(f"drake_ik_reference: orientation {orientation!r} is not 'constraint' "
                         "or 'points'")
    ik = InverseKinematics(plant, with_joint_limits=True)
    prog = ik.get_mutable_prog()
    q = ik.q()
    world = plant.world_frame()
    # pydrake 1.51 accepts only model_instances=None (every body but the world's): the plant must
    # hold no other massive model, or the two COMs differ.
    others = [plant.GetModelInstanceName(plant.get_body(b).model_instance())
              for b in (BodyIndex(i) for i in range(plant.num_bodies()))
              if plant.get_body(b).model_instance() not in (model, world_model_instance())
              and plant.get_body(b).default_mass() > 0.0]
    if others:
        raise ModelError(f"drake_ik_reference: the plant holds other massive models "
                         f"({sorted(set(others))}) that Drake's ComPositionConstraint would count; "
                         "use a plant holding HOAP-3 alone (MakeHoap3DynamicsPlant())")
    com_context = plant.CreateDefaultContext()  # the constraint's own context, kept alive by ik
    com = prog.NewContinuousVariables(3, "p_WCom")
    com_constraint = ComPositionConstraint(plant, None, world, com_context)
    prog.AddConstraint(com_constraint, np.concatenate([q, com]))
    prog.AddBoundingBoxConstraint(p_WCom, p_WCom, com)
    inf = np.inf
    for side, X in (("R", X_WS_R), ("L", X_WS_L)):
        frame = plant.GetFrameByName(SOLE_FRAMES[side], model)
        if orientation == "constraint":
            p = X.translation()
            ik.AddPositionConstraint(frame, np.zeros(3), world, p, p)
            ik.AddOrientationConstraint(world, X.rotation(), frame, RotationMatrix(), 0.0)
        else:
            L = 0.05
            ik.AddPositionConstraint(frame, np.zeros(3), world, X, np.zeros(3), np.zeros(3))
            ik.AddPositionConstraint(frame, [L, 0.0, 0.0], world, X, [-inf, 0.0, 0.0],
                                     [inf, 0.0, 0.0])
            ik.AddPositionConstraint(frame, [0.0, L, 0.0], world, X, [-inf, -inf, 0.0],
                                     [inf, inf, 0.0])
    R_WP = RotationMatrix.MakeZRotation(float(pelvis_yaw))
    base = plant.GetBodyByName(BASE_BODY, model)
    if orientation == "constraint":
        ik.AddOrientationConstraint(world, R_WP, base.body_frame(), RotationMatrix(), 0.0)
    else:
        i = base.floating_positions_start()
        wxyz = R_WP.ToQuaternion().wxyz()
        prog.AddBoundingBoxConstraint(wxyz, wxyz, q[i:i + 4])
    full = complete_posture(upper_body, where="drake_ik_reference upper_body")
    for j in actuated_joints(plant, model):
        if "LEG" not in j.name():
            i = j.position_start()
            prog.AddBoundingBoxConstraint(full[j.name()], full[j.name()], q[i])
    prog.SetInitialGuess(q, np.asarray(q_guess, dtype=float))
    prog.SetInitialGuess(com, p_WCom)
    if solver == "snopt":
        s = SnoptSolver()
        for key in ("Major feasibility tolerance", "Minor feasibility tolerance"):
            prog.SetSolverOption(s.solver_id(), key, tolerance)
        prog.SetSolverOption(s.solver_id(), "Major optimality tolerance", 1e-10)
    elif solver == "ipopt":
        s = IpoptSolver()
        prog.SetSolverOption(s.solver_id(), "tol", tolerance)
        prog.SetSolverOption(s.solver_id(), "constr_viol_tol", tolerance)
        prog.SetSolverOption(s.solver_id(), "print_level", 0)
    else:
        raise ModelError(f"drake_ik_reference: solver {solver!r} is not 'snopt' or 'ipopt'")
    result = s.Solve(prog)
    if not result.is_success():
        raise DataError(f"drake_ik_reference: {solver} did not solve the COM {p_WCom.tolist()} "
                        f"problem ({result.get_solution_result()}); try another guess")
    return result.GetSolution(q)
