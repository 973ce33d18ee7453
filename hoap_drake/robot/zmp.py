"""The multi-body Zero Moment Point: thesis section 2.3.1, eq. 2.55-2.56.

- `multibody_zmp(plant, context, vdot)`: the ZMP on the floor plane z = h, with the full
  rotational terms ``I_i alpha_i + w_i x (I_i w_i)`` (the thesis' ``I_iy alpha_iy`` is the
  diagonal, non-gyroscopic special case).
- `zmp_from_wrench`, `zmp_from_body_terms`, `body_zmp_terms`: the numerical pieces.
- `MultibodyZmp` (Drake system; ports ``state``, ``generalized_acceleration`` -> ``zmp_W``)
  and `AddMultibodyZmp`, which wires it to a plant.

Where ``F_z <= 1e-6 M g`` the ZMP is undefined: DataError (``undefined="raise"``) or NaN
(``undefined="nan"``, the system's default).

Derivations and findings: docs/chapter2.md#multibody-zmp
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from hoap_drake.errors import DataError, ModelError

__all__ = [
    "zmp_from_wrench",
    "zmp_from_body_terms",
    "body_zmp_terms",
    "multibody_zmp",
    "MultibodyZmp",
    "AddMultibodyZmp",
]

#: F_z below this fraction of the total weight M g makes the ZMP undefined.
MIN_NORMAL_FORCE_FRACTION = 1e-6

_UNDEFINED_CHOICES = ("raise", "nan")


def _check_undefined(undefined: str, where: str) -> None:
    if undefined not in _UNDEFINED_CHOICES:
        raise DataError(f"{where}: undefined={undefined!r} is not one of "
                        f"{', '.join(_UNDEFINED_CHOICES)}")


def zmp_from_wrench(F_W: np.ndarray, N_WO_W: np.ndarray, *, floor_height: float = 0.0,
                    min_normal_force: float = 0.0, undefined: str = "raise",
                    where: str = "zmp_from_wrench") -> np.ndarray:
    """The ZMP (x, y) on the plane z = floor_height of a reaction wrench.

    Args:
      F_W: (3,) net force the floor must exert (N), in World.
      N_WO_W: (3,) its moment about the world origin Wo (N m), in World.
      floor_height: h, height of the floor plane (m).
      min_normal_force: the ZMP is undefined when F_z <= this (N).
      undefined: ``raise`` (DataError) or ``nan`` where the ZMP is undefined.

    Returns:
      (2,) array [x_zmp, y_zmp] (m): x = (h F_x - N_y) / F_z, y = (N_x + h F_y) / F_z.
    """
    _check_undefined(undefined, where)
    F = np.asarray(F_W, dtype=float).reshape(3)
    N = np.asarray(N_WO_W, dtype=float).reshape(3)
    h = float(floor_height)
    if not F[2] > min_normal_force:
        if undefined == "nan":
            return np.full(2, np.nan)
        raise DataError(
            f"{where}: the vertical reaction F_z = {F[2]:.6g} N is not above "
            f"{min_normal_force:.3g} N (free fall or downward acceleration near g), so the ZMP is "
            "undefined; check the accelerations or pass undefined='nan'")
    return np.array([(h * F[0] - N[1]) / F[2], (N[0] + h * F[1]) / F[2]])


def zmp_from_body_terms(m: np.ndarray, p_WCm: np.ndarray, a_WCm: np.ndarray,
                        I_Cm_W: np.ndarray, w_WB: np.ndarray, alpha_WB: np.ndarray,
                        g_W: np.ndarray, *, floor_height: float = 0.0,
                        undefined: str = "raise") -> np.ndarray:
    """Plain numerical core of eq. 2.55-2.56 (full vector form), for n bodies.

    Args:
      m: (n,) masses (kg).
      p_WCm: (n, 3) COM positions in World (m).
      a_WCm: (n, 3) COM accelerations in World (m/s^2).
      I_Cm_W: (n, 3, 3) rotational inertias about each COM, expressed in World (kg m^2).
      w_WB, alpha_WB: (n, 3) angular velocities (rad/s) and accelerations (rad/s^2) in World.
      g_W: (3,) gravity acceleration (m/s^2), e.g. (0, 0, -9.81).
      floor_height: height h of the floor plane (m).
      undefined: ``raise`` or ``nan`` where F_z <= 1e-6 M |g|.

    Returns:
      (2,) ZMP [x, y] on the plane z = h (m).
    """
    m = np.asarray(m, dtype=float)
    g = np.asarray(g_W, dtype=float).reshape(3)
    f = m[:, None] * (np.asarray(a_WCm, dtype=float) - g)            # (n, 3) m_i (a_i - g)
    I = np.asarray(I_Cm_W, dtype=float)
    w = np.asarray(w_WB, dtype=float)
    alpha = np.asarray(alpha_WB, dtype=float)
    Iw = np.einsum("nij,nj->ni", I, w)
    H_dot = np.einsum("nij,nj->ni", I, alpha) + np.cross(w, Iw)      # I alpha + w x I w
    F = f.sum(axis=0)
    N = np.cross(np.asarray(p_WCm, dtype=float), f).sum(axis=0) + H_dot.sum(axis=0)
    weight = float(m.sum()) * float(np.linalg.norm(g))
    return zmp_from_wrench(F, N, floor_height=floor_height,
                           min_normal_force=MIN_NORMAL_FORCE_FRACTION * weight,
                           undefined=undefined, where="multibody_zmp")


def _selected_bodies(plant: MultibodyPlant, model: ModelInstanceIndex | None) -> list:
    if model is None:
        world = int(plant.world_body().index())
        return [plant.get_body(BodyIndex(i)) for i in range(plant.num_bodies()) if i != world]
    if not 0 <= int(model) < plant.num_model_instances():
        raise ModelError(f"multibody_zmp: model instance {int(model)} is not in the plant (it has "
                         f"{plant.num_model_instances()}); pass the index AddHoap3 returned")
    return [plant.get_body(b) for b in plant.GetBodyIndices(model)]


def body_zmp_terms(plant: MultibodyPlant, context, vdot: np.ndarray,
                   model: ModelInstanceIndex | None = None) -> dict[str, np.ndarray]:
    """Per-body quantities of eq. 2.55-2.56 from Drake, for the state in `context`.

    The spatial accelerations A_WB (at each body origin Bo) come from
    ``CalcSpatialAccelerationsFromVdot``; the COM acceleration is the shift
    ``a_WCm = a_WBo + alpha x r + w x (w x r)`` with r = p_BoCm in World; the inertia about the COM
    is the body's spatial inertia shifted to Cm and re-expressed in World.

    Returns:
      dict of arrays ``m`` (n,), ``p_WCm``, ``a_WCm``, ``w_WB``, ``alpha_WB`` (n, 3),
      ``I_Cm_W`` (n, 3, 3), and ``g_W`` (3,).
    """
    bodies = _selected_bodies(plant, model)
    A_WB_all = plant.CalcSpatialAccelerationsFromVdot(context, vdot)
    n = len(bodies)
    m = np.empty(n)
    R_WB = np.empty((n, 3, 3))
    p_WBo = np.empty((n, 3))
    p_BoCm_B = np.empty((n, 3))
    I_Cm_B = np.empty((n, 3, 3))
    w_WB = np.empty((n, 3))
    alpha_WB = np.empty((n, 3))
    a_WBo = np.empty((n, 3))
    for k, body in enumerate(bodies):
        X_WB = plant.EvalBodyPoseInWorld(context, body)
        V_WB = plant.EvalBodySpatialVelocityInWorld(context, body)
        A_WB = A_WB_all[int(body.index())]
        M_BBo_B = body.CalcSpatialInertiaInBodyFrame(context)
        m[k] = M_BBo_B.get_mass()
        p_BoCm_B[k] = M_BBo_B.get_com()
        I_Cm_B[k] = M_BBo_B.Shift(p_BoCm_B[k]).CalcRotationalInertia().CopyToFullMatrix3()
        R_WB[k] = X_WB.rotation().matrix()
        p_WBo[k] = X_WB.translation()
        w_WB[k] = V_WB.rotational()
        alpha_WB[k] = A_WB.rotational()
        a_WBo[k] = A_WB.translational()
    r_W = np.einsum("nij,nj->ni", R_WB, p_BoCm_B)                    # p_BoCm in World
    return {
        "m": m,
        "p_WCm": p_WBo + r_W,
        "a_WCm": a_WBo + np.cross(alpha_WB, r_W) + np.cross(w_WB, np.cross(w_WB, r_W)),
        "w_WB": w_WB,
        "alpha_WB": alpha_WB,
        "I_Cm_W": np.einsum("nij,njk,nlk->nil", R_WB, I_Cm_B, R_WB),
        "g_W": np.asarray(plant.gravity_field().gravity_vector(), dtype=float).copy(),
    }


def _check_vdot(plant: MultibodyPlant, vdot, where: str) -> np.ndarray:
    a = np.asarray(vdot, dtype=float)
    nv = plant.num_velocities()
    if a.shape != (nv,):
        raise DataError(f"{where}: vdot has shape {a.shape}; expected ({nv},), the plant's "
                        "generalized accelerations in plant order")
    if not np.all(np.isfinite(a)):
        k = int(np.flatnonzero(~np.isfinite(a))[0])
        raise DataError(f"{where}: vdot[{k}] = {a[k]}; give finite accelerations (rad/s^2, m/s^2)")
    return a


def multibody_zmp(plant: MultibodyPlant, context, vdot: np.ndarray, *,
                  model: ModelInstanceIndex | None = None, floor_height: float = 0.0,
                  undefined: str = "raise") -> np.ndarray:
    """The multi-body ZMP (thesis eq. 2.55-2.56, with the full rotational terms).

    Args:
      plant: a finalized MultibodyPlant.
      context: the plant's context holding the state (q, v).
      vdot: (nv,) generalized accelerations of the whole plant.
      model: sum over the bodies of this model instance only (e.g. the robot when it shares the
        plant with a chair and a door); None sums over every body but the world.
      floor_height: height of the floor plane the ZMP lies on (m).
      undefined: ``raise`` (DataError) or ``nan`` when F_z <= 1e-6 M g.

    Returns:
      (2,) array [x, y] of the ZMP in World (m).
    """
    if not plant.is_finalized():
        raise ModelError("multibody_zmp: the plant is not finalized; call plant.Finalize() first")
    _check_undefined(undefined, "multibody_zmp")
    if not math.isfinite(float(floor_height)):
        raise DataError(f"multibody_zmp: floor_height = {floor_height}; give a finite height (m)")
    a = _check_vdot(plant, vdot, "multibody_zmp")
    terms = body_zmp_terms(plant, context, a, model)
    return zmp_from_body_terms(terms["m"], terms["p_WCm"], terms["a_WCm"], terms["I_Cm_W"],
                               terms["w_WB"], terms["alpha_WB"], terms["g_W"],
                               floor_height=floor_height, undefined=undefined)


class MultibodyZmp(LeafSystem):
    """The multi-body ZMP of a MultibodyPlant's bodies (thesis eq. 2.55-2.56).

    .. pydrake_system::

        name: MultibodyZmp
        input_ports:
        - state
        - generalized_acceleration
        output_ports:
        - zmp_W

    - ``state``: the plant's full state [q; v], size nq + nv (the plant-wide
      ``get_state_output_port()``); rad, m, rad/s, m/s.
    - ``generalized_acceleration``: vdot, size nv (the plant-wide
      ``get_generalized_acceleration_output_port()``); rad/s^2, m/s^2.
    - ``zmp_W``: the ZMP (x, y) on the floor plane z = floor_height, in World, size 2; m. NaN
      where the ZMP is undefined (F_z <= 1e-6 M g) if ``undefined="nan"`` (the default).

    Double only. The system owns one context of `plant` (default parameters: changes in a
    diagram's plant context are not seen). Direct feedthrough from both inputs. On the one-step
    lag with a discrete plant see docs/chapter2.md#timing-of-the-drake-system.
    """

    def __init__(self, plant: MultibodyPlant, model: ModelInstanceIndex | None = None, *,
                 floor_height: float = 0.0, undefined: str = "nan"):
        super().__init__()
        if not plant.is_finalized():
            raise ModelError("MultibodyZmp: the plant is not finalized; call plant.Finalize() "
                             "before adding the ZMP system")
        _check_undefined(undefined, "MultibodyZmp")
        if not math.isfinite(float(floor_height)):
            raise DataError(f"MultibodyZmp: floor_height = {floor_height}; give a finite height")
        self._plant = plant
        self._model = model
        self._floor_height = float(floor_height)
        self._undefined = undefined
        self._plant_context = plant.CreateDefaultContext()
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("state", nx)
        self._vdot_port = self.DeclareVectorInputPort("generalized_acceleration",
                                                      plant.num_velocities())
        self._zmp_port = self.DeclareVectorOutputPort("zmp_W", 2, self._calc_zmp)

    def get_state_input_port(self):
        """The ``state`` input port ([q; v] of the plant, size nq + nv)."""
        return self._state_port

    def get_generalized_acceleration_input_port(self):
        """The ``generalized_acceleration`` input port (vdot, size nv)."""
        return self._vdot_port

    def get_zmp_output_port(self):
        """The ``zmp_W`` output port ((x, y) in World, m)."""
        return self._zmp_port

    def _calc_zmp(self, context, output: BasicVector) -> None:
        x = self._state_port.Eval(context)
        vdot = self._vdot_port.Eval(context)
        try:
            if not np.all(np.isfinite(x)):
                k = int(np.flatnonzero(~np.isfinite(x))[0])
                raise DataError(f"MultibodyZmp: state[{k}] = {x[k]}; the plant's state must be "
                                "finite (did the simulation diverge?)")
            self._plant.SetPositionsAndVelocities(self._plant_context, x)
            zmp = multibody_zmp(self._plant, self._plant_context, vdot, model=self._model,
                                floor_height=self._floor_height, undefined=self._undefined)
        except DataError as e:
            raise DataError(f"{e} (at t = {context.get_time():.6g} s in {self.get_name()})") from e
        output.SetFromVector(zmp)


def AddMultibodyZmp(builder: DiagramBuilder, plant: MultibodyPlant,
                    model: ModelInstanceIndex | None, name: str = "hoap3.zmp", *,
                    floor_height: float = 0.0, undefined: str = "nan") -> MultibodyZmp:
    """Adds a `MultibodyZmp` over the bodies of `model` and connects it to `plant`.

    Connects the plant-wide ``get_state_output_port()`` to ``state`` and
    ``get_generalized_acceleration_output_port()`` to ``generalized_acceleration`` (plant-wide
    because the robot may share the plant with other models; `model` picks the bodies summed).
    Feeding ``zmp_W`` back into a discrete plant with sampled output ports makes no algebraic
    loop (docs/chapter2.md#timing-of-the-drake-system).

    Returns:
      The added system.
    """
    system = builder.AddSystem(MultibodyZmp(plant, model, floor_height=floor_height,
                                            undefined=undefined))
    system.set_name(name)
    builder.Connect(plant.get_state_output_port(), system.get_state_input_port())
    builder.Connect(plant.get_generalized_acceleration_output_port(),
                    system.get_generalized_acceleration_input_port())
    return system
