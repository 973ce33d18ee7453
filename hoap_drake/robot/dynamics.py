"""Inverse and forward dynamics of the full multibody model: thesis section 2.1, eq. 2.1.

``M(q) vdot + C(q, v) v = tau_g(q) + tau`` by three routes:

- `inverse_dynamics`: RNEA (eq. 2.5-2.6, 2.48-2.52), Drake's ``CalcInverseDynamics``.
- `forward_dynamics_crba`: composite-body mass matrix and a Cholesky solve.
- `forward_dynamics_aba`: a continuous plant's time derivatives (articulated-body algorithm).
- `compare_forward_dynamics`, `plot_forward_dynamics_comparison`: fig. 2.20;
  `MakeHoap3DynamicsPlant`: a contact-free plant for all of these.

The routes model gravity, force elements and tau only (no contact, PD, damping or joint
limits). Trajectories have one row per sample: t (N,), q (N, nq), v / vdot / tau (N, nv);
bad shapes, non-finite values or non-unit quaternions raise DataError. SI units.

Derivations and findings: docs/chapter2.md#multibody-dynamics
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np
import scipy.linalg
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, MultibodyForces

from hoap_drake.errors import DataError, ModelError
from hoap_drake.io import save_figure_atomic

__all__ = [
    "MakeHoap3DynamicsPlant",
    "inverse_dynamics",
    "forward_dynamics_crba",
    "forward_dynamics_aba",
    "compare_forward_dynamics",
    "plot_forward_dynamics_comparison",
]

_QUATERNION_TOLERANCE = 1e-6


def MakeHoap3DynamicsPlant(time_step: float = 0.0, *, weld_base: RigidTransform | bool = False,
                           foot_contact: str = "hydroelastic"):
    """A finalized plant holding HOAP-3 alone, with no SceneGraph (so no contact at all).

    The plant for dynamics computations: continuous by default (time_step = 0), so that
    `forward_dynamics_aba` can use it.

    Args:
      time_step: the plant's time step (s); 0 for a continuous plant.
      weld_base: False keeps the floating base (nq = 35, nv = 34); True welds ``WAIST_LINK`` to
        the world at the identity, a RigidTransform welds it at that pose X_WB (nq = nv = 28).
      foot_contact: passed to `AddHoap3` (only the collision geometry differs, which a plant
        without SceneGraph ignores).

    Returns:
      (plant, model): the finalized plant and the robot's model instance.
    """
    from hoap_drake.robot.hoap3 import BASE_BODY, AddHoap3

    if not (math.isfinite(time_step) and time_step >= 0.0):
        raise ModelError(f"MakeHoap3DynamicsPlant: time_step = {time_step}; give 0 (continuous) "
                         "or a positive step in s")
    plant = MultibodyPlant(time_step)
    model = AddHoap3(plant, foot_contact=foot_contact)
    if weld_base is not False:
        X_WB = RigidTransform() if weld_base is True else weld_base
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(BASE_BODY, model), X_WB)
    plant.Finalize()
    return plant, model


# ---------------------------------------------------------------------------------------------
# validation

def _require_finalized(plant: MultibodyPlant, where: str) -> None:
    if not plant.is_finalized():
        raise ModelError(f"{where}: the plant is not finalized; call plant.Finalize() first")


def _as_rows(name: str, value, n_rows: int | None, n_cols: int, where: str,
             what: str) -> np.ndarray:
    """A finite float array of shape (n_rows, n_cols); n_rows None means any N >= 1."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise DataError(f"{where}: {name} is not a numeric array ({e}); give an array of "
                        f"shape (N, {n_cols}) of {what}") from e
    rows = "N" if n_rows is None else str(n_rows)
    if a.ndim != 2 or a.shape[1] != n_cols or (n_rows is not None and a.shape[0] != n_rows) \
            or a.shape[0] == 0:
        raise DataError(f"{where}: {name} has shape {a.shape}; expected ({rows}, {n_cols}), one "
                        f"row of {what} per sample")
    bad = ~np.isfinite(a)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise DataError(f"{where}: {name}[{i}, {j}] is {a[i, j]}; give finite {what}")
    return a


def _as_vector(name: str, value, n: int, where: str, what: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise DataError(f"{where}: {name} is not a numeric array ({e}); give ({n},) {what}") from e
    if a.shape != (n,):
        raise DataError(f"{where}: {name} has shape {a.shape}; expected ({n},) {what}")
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise DataError(f"{where}: {name}[{k}] is {a[k]}; give finite {what}")
    return a


def _check_quaternions(plant: MultibodyPlant, q_full: np.ndarray, where: str,
                       row: int | None = None) -> None:
    for b in plant.GetFloatingBaseBodies():
        body = plant.get_body(b)
        if not body.has_quaternion_dofs():
            continue
        s = body.floating_positions_start()
        norm = float(np.linalg.norm(q_full[s:s + 4]))
        if abs(norm - 1.0) > _QUATERNION_TOLERANCE:
            at = "" if row is None else f" in row {row}"
            raise DataError(f"{where}: the quaternion of floating body {body.name()} "
                            f"(q[{s}:{s + 4}]){at} has norm {norm:.9g}; give unit quaternions "
                            "(w, x, y, z)")


def _check_no_damping(plant: MultibodyPlant, context, where: str) -> None:
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.num_velocities() and np.any(joint.GetDampingVector(context) != 0.0):
            raise ModelError(f"{where}: joint {joint.name()} has damping; these routes model "
                             "gravity and tau only, so use a plant without joint damping")


# ---------------------------------------------------------------------------------------------
# inverse dynamics (RNEA)

def inverse_dynamics(plant: MultibodyPlant, model: ModelInstanceIndex | None, t, q, v, vdot,
                     external=None, *, context=None) -> np.ndarray:
    """Generalized forces tau(t) that produce the trajectory (q, v, vdot): RNEA, per sample.

    tau = M(q) vdot + C(q, v) v - tau_g(q) - tau_ext, from Drake's ``CalcInverseDynamics`` with
    gravity (and any force elements) from ``CalcForceElementsContribution``. For a floating
    base the first six entries are the wrench the base would need (zero for a motion the robot
    can make in free flight; with the feet on the floor, the contact wrench it stands for).

    Args:
      plant: a finalized MultibodyPlant (discrete or continuous).
      model: None for the whole plant; a model instance for its positions and velocities only
        (the rest of the plant stays at its state in `context`, or the default state, with
        zero acceleration).
      t: (N,) sample times (s), finite and non-decreasing (set on the context; our forces do
        not depend on time).
      q: (N, nq) positions; v: (N, nv) velocities; vdot: (N, nv) accelerations, in the plant's
        (or `model`'s) order. Floating-base quaternions must be unit.
      external: None; an (N, nv) array of generalized forces applied to the same coordinates
        (e.g. contact forces mapped to joint space); or a sequence of N ``MultibodyForces`` of
        this plant (spatial forces on bodies and generalized forces), added to gravity.
      context: a plant context to work in (modified); None makes one.

    Returns:
      (N, nv) array of generalized forces (N m for joints; base: torque about the base origin
      and force, both in World).
    """
    where = "inverse_dynamics"
    _require_finalized(plant, where)
    if model is None:
        nq, nv = plant.num_positions(), plant.num_velocities()
    else:
        if not 0 <= int(model) < plant.num_model_instances():
            raise ModelError(f"{where}: model instance {int(model)} is not in the plant; pass the "
                             "index AddHoap3 returned, or None for the whole plant")
        nq, nv = plant.num_positions(model), plant.num_velocities(model)
    t = np.asarray(t, dtype=float) if not isinstance(t, (int, float)) else np.array([t], float)
    if t.ndim != 1 or t.size == 0:
        raise DataError(f"{where}: t has shape {t.shape}; expected (N,), one time (s) per sample")
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise DataError(f"{where}: t[{k}] is {t[k]}; give finite times (s)")
    if np.any(np.diff(t) < 0):
        k = int(np.flatnonzero(np.diff(t) < 0)[0])
        raise DataError(f"{where}: t decreases at sample {k + 1} ({t[k]} -> {t[k + 1]} s); give "
                        "samples in time order")
    N = t.size
    q = _as_rows("q", q, N, nq, where, "positions (rad, m, unit quaternions)")
    v = _as_rows("v", v, N, nv, where, "velocities (rad/s, m/s)")
    vdot = _as_rows("vdot", vdot, N, nv, where, "accelerations (rad/s^2, m/s^2)")
    ext_array = None
    ext_forces = None
    if external is not None:
        if isinstance(external, (list, tuple)) and external \
                and all(isinstance(f, MultibodyForces) for f in external):
            ext_forces = list(external)
            if len(ext_forces) != N:
                raise DataError(f"{where}: external has {len(ext_forces)} MultibodyForces for {N} "
                                "samples; give one per sample")
            for k, f in enumerate(ext_forces):
                if (f.num_bodies(), f.num_velocities()) != (plant.num_bodies(),
                                                            plant.num_velocities()):
                    raise DataError(f"{where}: external[{k}] is a MultibodyForces of another "
                                    "plant; make it with MultibodyForces(plant)")
        else:
            ext_array = _as_rows("external", external, N, nv, where,
                                 "generalized forces (N m, N)")

    ctx = context if context is not None else plant.CreateDefaultContext()
    nv_all = plant.num_velocities()
    tau = np.empty((N, nv))
    forces = MultibodyForces(plant)
    vdot_full = np.zeros(nv_all)
    for k in range(N):
        ctx.SetTime(t[k])
        if model is None:
            plant.SetPositions(ctx, q[k])
            plant.SetVelocities(ctx, v[k])
            vdot_full = vdot[k]
        else:
            plant.SetPositions(ctx, model, q[k])
            plant.SetVelocities(ctx, model, v[k])
            plant.SetVelocitiesInArray(model, vdot[k], vdot_full)
        _check_quaternions(plant, plant.GetPositions(ctx), where, row=k)
        plant.CalcForceElementsContribution(ctx, forces)  # resets, then gravity etc.
        if ext_forces is not None:
            forces.AddInForces(ext_forces[k])  # forces += external[k]
        if ext_array is not None:
            if model is None:
                forces.mutable_generalized_forces()[:] += ext_array[k]
            else:
                g_full = np.zeros(nv_all)
                plant.SetVelocitiesInArray(model, ext_array[k], g_full)
                forces.mutable_generalized_forces()[:] += g_full
        tau_full = plant.CalcInverseDynamics(ctx, vdot_full, forces)
        tau[k] = tau_full if model is None else plant.GetVelocitiesFromArray(model, tau_full)
    return tau


# ---------------------------------------------------------------------------------------------
# forward dynamics: CRBA and ABA

def forward_dynamics_crba(plant: MultibodyPlant, context, tau) -> np.ndarray:
    """vdot from the mass matrix: M vdot = tau + tau_g - C v (composite-body M, Cholesky solve).

    Args:
      plant: a finalized MultibodyPlant.
      context: its context holding (q, v).
      tau: (nv,) generalized forces (N m, N) in plant velocity order, besides gravity.

    Returns:
      (nv,) generalized accelerations.
    """
    where = "forward_dynamics_crba"
    _require_finalized(plant, where)
    nv = plant.num_velocities()
    tau = _as_vector("tau", tau, nv, where, "generalized forces (N m, N) in plant velocity order")
    M = plant.CalcMassMatrix(context)
    rhs = tau + plant.CalcGravityGeneralizedForces(context) - plant.CalcBiasTerm(context)
    try:
        factor = scipy.linalg.cho_factor(M, lower=True, check_finite=True)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise DataError(f"{where}: the mass matrix at this state is not positive definite ({e}); "
                        "check the state (finite q, unit quaternions)") from e
    return scipy.linalg.cho_solve(factor, rhs)


def _check_aba_inputs(plant: MultibodyPlant, context, where: str) -> None:
    if plant.time_step() > 0.0:
        raise ModelError(f"{where}: the plant is discrete (time_step = {plant.time_step()} s); "
                         "the articulated-body route needs a continuous plant, e.g. "
                         "MakeHoap3DynamicsPlant(time_step=0.0)")
    _check_no_damping(plant, context, where)
    if plant.get_applied_spatial_force_input_port().HasValue(context):
        raise ModelError(f"{where}: the context's applied_spatial_force input has a value, which "
                         "the CRBA route would not see; use a context without it")
    for i in range(plant.num_model_instances()):
        port = plant.get_desired_state_input_port(ModelInstanceIndex(i))
        if port.size() and port.HasValue(context):
            raise ModelError(f"{where}: the desired_state input of model "
                             f"{plant.GetModelInstanceName(ModelInstanceIndex(i))} has a value "
                             "(in-plant PD on); use a context where it is not fixed")
    if plant.num_collision_geometries() and plant.geometry_source_is_registered():
        raise ModelError(f"{where}: the plant has collision geometry in a SceneGraph (contact "
                         "forces would enter ABA but not CRBA); use a plant without SceneGraph, "
                         "e.g. MakeHoap3DynamicsPlant()")


def forward_dynamics_aba(plant: MultibodyPlant, context, tau) -> np.ndarray:
    """vdot from Drake's articulated-body algorithm (a continuous plant's time derivatives).

    Fixes the plant's ``applied_generalized_force`` input to `tau` and its ``actuation`` input
    to zero in `context` (a side effect: pass a context of the plant itself that you own), then
    reads vdot from ``EvalTimeDerivatives``.

    Args:
      plant: a finalized continuous MultibodyPlant (time_step = 0) without contact (see the
        docs/chapter2.md#what-the-routes-include).
      context: the plant's own context (not a diagram's) holding (q, v).
      tau: (nv,) generalized forces (N m, N) in plant velocity order, besides gravity.

    Returns:
      (nv,) generalized accelerations.
    """
    where = "forward_dynamics_aba"
    _require_finalized(plant, where)
    nv = plant.num_velocities()
    tau = _as_vector("tau", tau, nv, where, "generalized forces (N m, N) in plant velocity order")
    _check_aba_inputs(plant, context, where)
    plant.get_applied_generalized_force_input_port().FixValue(context, tau)
    plant.get_actuation_input_port().FixValue(context, np.zeros(plant.num_actuated_dofs()))
    derivatives = plant.EvalTimeDerivatives(context)
    return derivatives.get_generalized_velocity().CopyToVector()


def compare_forward_dynamics(plant: MultibodyPlant, q, v, tau, *, t=None,
                             vdot_reference=None) -> dict:
    """CRBA and ABA accelerations along a trajectory, and how far apart they are (fig. 2.20).

    Args:
      plant: a finalized continuous plant without contact (see `forward_dynamics_aba`).
      q: (N, nq), v: (N, nv), tau: (N, nv) plant-wide arrays.
      t: optional (N,) times for plotting (default: the sample index).
      vdot_reference: optional (N, nv) accelerations to compare with (the thesis' "real"
        acceleration, e.g. the trajectory's own vdot).

    Returns:
      dict with ``t`` (N,), ``vdot_crba`` and ``vdot_aba`` (N, nv), ``vdot_reference`` (N, nv)
      or None, ``velocity_names`` (nv names), ``max_abs_diff`` (max |crba - aba|, rad/s^2 or
      m/s^2), ``max_rel_diff`` (max over samples of ||crba - aba||_inf / max(||crba||_inf,
      ||aba||_inf), or the absolute difference where both are below 1e-12),
      ``max_abs_diff_per_velocity`` (nv,), and, with a reference, ``max_abs_error_crba`` /
      ``max_abs_error_aba`` against it.
    """
    where = "compare_forward_dynamics"
    _require_finalized(plant, where)
    nq, nv = plant.num_positions(), plant.num_velocities()
    q = _as_rows("q", q, None, nq, where, "positions (rad, m, unit quaternions)")
    N = q.shape[0]
    v = _as_rows("v", v, N, nv, where, "velocities (rad/s, m/s)")
    tau = _as_rows("tau", tau, N, nv, where, "generalized forces (N m, N)")
    t_label = "time (s)"
    if t is None:
        t = np.arange(N, dtype=float)
        t_label = "sample"
    else:
        t = np.asarray(t, dtype=float)
        if t.shape != (N,) or not np.all(np.isfinite(t)):
            raise DataError(f"{where}: t has shape {t.shape} or non-finite values; expected ({N},) "
                            "finite times (s)")
    ref = None
    if vdot_reference is not None:
        ref = _as_rows("vdot_reference", vdot_reference, N, nv, where,
                       "accelerations (rad/s^2, m/s^2)")
    context = plant.CreateDefaultContext()
    a_crba = np.empty((N, nv))
    a_aba = np.empty((N, nv))
    for k in range(N):
        _check_quaternions(plant, q[k], where, row=k)
        plant.SetPositions(context, q[k])
        plant.SetVelocities(context, v[k])
        a_crba[k] = forward_dynamics_crba(plant, context, tau[k])
        a_aba[k] = forward_dynamics_aba(plant, context, tau[k])
    diff = np.abs(a_crba - a_aba)
    scale = np.maximum(np.abs(a_crba).max(axis=1), np.abs(a_aba).max(axis=1))
    per_sample = diff.max(axis=1)
    rel = np.where(scale > 1e-12, per_sample / np.where(scale > 1e-12, scale, 1.0), per_sample)
    result = {
        "t": t,
        "t_label": t_label,
        "vdot_crba": a_crba,
        "vdot_aba": a_aba,
        "vdot_reference": ref,
        "velocity_names": list(plant.GetVelocityNames()),
        "max_abs_diff": float(diff.max()),
        "max_rel_diff": float(rel.max()),
        "max_abs_diff_per_velocity": diff.max(axis=0),
    }
    if ref is not None:
        result["max_abs_error_crba"] = float(np.abs(a_crba - ref).max())
        result["max_abs_error_aba"] = float(np.abs(a_aba - ref).max())
    return result


# ---------------------------------------------------------------------------------------------
# fig. 2.20

def _default_groups(names: list[str]) -> dict[str, list[int]]:
    groups = {
        "(a) left arm": [i for i, n in enumerate(names) if "LARM_JOINT" in n],
        "(b) right arm": [i for i, n in enumerate(names) if "RARM_JOINT" in n],
    }
    groups = {k: v for k, v in groups.items() if v}
    return groups or {"generalized accelerations": list(range(min(len(names), 8)))}


def plot_forward_dynamics_comparison(result: dict, path, *,
                                     groups: dict[str, Sequence[int]] | None = None) -> Path:
    """Fig. 2.20: joint accelerations by CRBA (solid) and ABA (dashed), and the reference.

    Args:
      result: the dict `compare_forward_dynamics` returns.
      path: the image file to write (format from its suffix, e.g. ``.png``); written atomically.
      groups: panel title -> velocity indices; default the left and right arm joints (as the
        thesis' panels a and b), or the first eight velocities if there are no arm joints.

    Returns:
      The path written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    where = "plot_forward_dynamics_comparison"
    for key in ("t", "vdot_crba", "vdot_aba", "velocity_names"):
        if key not in result:
            raise DataError(f"{where}: result has no {key!r}; pass what compare_forward_dynamics "
                            "returned")
    names = list(result["velocity_names"])
    nv = len(names)
    groups = dict(groups) if groups is not None else _default_groups(names)
    for title, idx in groups.items():
        bad = [i for i in idx if not 0 <= int(i) < nv]
        if bad or not len(idx):
            raise DataError(f"{where}: group {title!r} has indices {list(idx)}; give indices in "
                            f"[0, {nv})")
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if not fmt:
        raise DataError(f"{where}: path {path} has no suffix; give e.g. a .png file name")
    t = np.asarray(result["t"], dtype=float)
    ref = result.get("vdot_reference")
    fig = Figure(figsize=(6.0 * len(groups), 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(groups), squeeze=False)[0]
    for ax, (title, idx) in zip(axes, groups.items()):
        for c, i in enumerate(idx):
            colour = f"C{c % 10}"
            label = names[i].split("_", 1)[-1] if "_" in names[i] else names[i]
            label = label[:-2] if label.endswith("_w") else label
            ax.plot(t, result["vdot_crba"][:, i], "-", color=colour, lw=1.4, label=f"{label} CRBA")
            ax.plot(t, result["vdot_aba"][:, i], "--", color="k", lw=0.8,
                    label="ABA" if c == 0 else None)
            if ref is not None:
                ax.plot(t, ref[:, i], ":", color=colour, lw=2.0,
                        label="reference" if c == 0 else None)
        ax.set_title(title)
        ax.set_xlabel(result.get("t_label", "time (s)"))
        ax.set_ylabel("joint acceleration (rad/s$^2$)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.suptitle(f"CRBA vs ABA: max |diff| {result.get('max_abs_diff', float('nan')):.2e}, "
                 f"max rel {result.get('max_rel_diff', float('nan')):.2e}", fontsize=9)
    return save_figure_atomic(fig, path)
