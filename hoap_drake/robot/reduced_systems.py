"""The reduced models as Drake systems (thesis 2.2-2.3), scalar-convertible for ``Linearize``.

- ``TriplePendulumPlant`` (input ``torque``, outputs ``state`` and ``zmp``; eq. 2.34, 5.7-5.14),
  ``DoublePendulumPlant`` (eq. 2.18-2.19), ``LipmPlant`` (input ``zmp``, output ``state``;
  eq. 2.62-2.65), their templates ``*_`` and ``AddTriplePendulum``, ``AddDoublePendulum``,
  ``AddLipm``.
- Scalar types float, AutoDiffXd and Expression, so ``Linearize`` gives eq. 5.15-5.16.

The dynamics are those of ``robot.reduced`` (n-link chains) and ``robot.lipm``.

Derivations and findings: docs/chapter2.md#reduced-models
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import DiagramBuilder, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from hoap_drake.robot.lipm import _check_height
from hoap_drake.robot.reduced import (GRAVITY, HOAP3_TRIPLE_PENDULUM, DoublePendulumParams,
                                      TriplePendulumParams, _chain_forward_dynamics, _chain_zmp,
                                      _check_gravity, _check_params)

__all__ = [
    "TriplePendulumPlant",
    "TriplePendulumPlant_",
    "DoublePendulumPlant",
    "DoublePendulumPlant_",
    "LipmPlant",
    "LipmPlant_",
    "AddTriplePendulum",
    "AddDoublePendulum",
    "AddLipm",
]


def _to_array(vector) -> np.ndarray:
    """A Drake vector (float or object) as a 1-D numpy array."""
    return np.asarray(vector).reshape(-1)


def _define_chain_plant(template_name: str, n: int, params_type, default_params):
    """Build the scalar-convertible plant template of an n-link pendulum."""

    @TemplateSystem.define(template_name)
    def _template(T):
        class Impl(LeafSystem_[T]):
            def _construct(self, params=default_params, converter=None):
                LeafSystem_[T].__init__(self, converter)
                lengths, masses, gravity = _check_params(params, params_type)
                self._params = params
                self._lengths = lengths
                self._masses = masses
                self._gravity = gravity
                # State x = (q1, q1dot, ..., qn, qndot), thesis eq. 5.7-5.12.
                self.DeclareContinuousState(2 * n)
                self.DeclareVectorInputPort("torque", n)
                self.DeclareVectorOutputPort(
                    "state", 2 * n, self._calc_state,
                    prerequisites_of_calc={self.all_state_ticket()},
                )
                self.DeclareVectorOutputPort(
                    "zmp", 1, self._calc_zmp,
                    prerequisites_of_calc={self.all_state_ticket(), self.all_input_ports_ticket()},
                )

            def _construct_copy(self, other, converter=None):
                Impl._construct(self, other._params, converter=converter)

            def params(self):
                """The pendulum parameters this plant was built with."""
                return self._params

            def _split_state(self, context):
                x = _to_array(context.get_continuous_state_vector().CopyToVector())
                return x[0::2], x[1::2]

            def _accelerations(self, context, q, qd):
                tau = _to_array(self.get_input_port(0).Eval(context))
                return _chain_forward_dynamics(
                    self._lengths, self._masses, self._gravity, q, qd, tau
                )

            def DoCalcTimeDerivatives(self, context, derivatives):
                q, qd = self._split_state(context)
                qdd = self._accelerations(context, q, qd)
                xdot = np.empty(2 * n, dtype=qdd.dtype)
                xdot[0::2] = qd
                xdot[1::2] = qdd
                derivatives.get_mutable_vector().SetFromVector(xdot)

            def _calc_state(self, context, output):
                output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

            def _calc_zmp(self, context, output):
                q, qd = self._split_state(context)
                qdd = self._accelerations(context, q, qd)
                zmp = _chain_zmp(self._lengths, self._masses, self._gravity, q, qd, qdd)
                output.SetFromVector(np.array([zmp], dtype=np.asarray(zmp).dtype))

        return Impl

    return _template


TriplePendulumPlant_ = _define_chain_plant(
    "TriplePendulumPlant_", 3, TriplePendulumParams, HOAP3_TRIPLE_PENDULUM
)
TriplePendulumPlant_.__doc__ = """Triple inverted pendulum of thesis 2.2.3 as a Drake system.

    .. pydrake_system::

        name: TriplePendulumPlant
        input_ports:
        - torque
        output_ports:
        - state
        - zmp

    - ``torque`` (3, N m): ``tau`` of eq. 2.34 / 5.4, the generalised forces conjugate to the
      absolute link angles (see ``triple_pendulum_inverse_dynamics``; convert motor torques
      with ``joint_torques_to_generalized_forces``).
    - ``state`` (6; rad, rad/s): ``x = (q1, q1dot, q2, q2dot, q3, q3dot)``, eq. 5.7-5.12,
      absolute angles from the vertical. No direct feedthrough.
    - ``zmp`` (1, m): sagittal ZMP relative to the ankle, eq. 2.55. It needs ``qdd``, hence
      the input: this port has direct feedthrough from ``torque`` (declared, so Drake detects
      an algebraic loop if a controller feeds this port straight back into ``torque``).

    Continuous state of size 6 with ``xdot = (qd, H^-1 (tau - C qd - G))`` (eq. 5.13-5.14).
    Scalar types float, AutoDiffXd and Expression, so ``Linearize`` gives eq. 5.15-5.16.
    Construct with ``TriplePendulumPlant(params=HOAP3_TRIPLE_PENDULUM)``.
    """
TriplePendulumPlant = TriplePendulumPlant_[None]

DoublePendulumPlant_ = _define_chain_plant(
    "DoublePendulumPlant_", 2, DoublePendulumParams,
    DoublePendulumParams(lengths=(0.43, 0.26), masses=(1.0, 3.9)),
)
DoublePendulumPlant_.__doc__ = """Double inverted pendulum of thesis 2.2.2 as a Drake system.

    .. pydrake_system::

        name: DoublePendulumPlant
        input_ports:
        - torque
        output_ports:
        - state
        - zmp

    - ``torque`` (2, N m): ``(tau1, tau2)`` of eq. 2.18-2.19 (conjugate to the absolute
      angles, as in the thesis; ``double_pendulum_joint_torques`` gives motor torques).
    - ``state`` (4; rad, rad/s): ``(q1, q1dot, q2, q2dot)``, absolute angles. No feedthrough.
    - ``zmp`` (1, m): sagittal ZMP from the ankle (eq. 2.55); direct feedthrough from
      ``torque``.

    Construct with ``DoublePendulumPlant(params)``, ``params`` a ``DoublePendulumParams``
    (the default is only a placeholder of HOAP-3's size: the thesis gives no values).
    """
DoublePendulumPlant = DoublePendulumPlant_[None]


@TemplateSystem.define("LipmPlant_")
def LipmPlant_(T):
    """3D linear inverted pendulum (thesis 2.3.2) driven by its ZMP.

    .. pydrake_system::

        name: LipmPlant
        input_ports:
        - zmp
        output_ports:
        - state

    - ``zmp`` (2, m): ZMP ``(px, py)`` on the floor.
    - ``state`` (4; m, m/s): ``(x, y, xd, yd)``, COM on the plane ``z = zc``. No feedthrough.

    Dynamics ``(xdd, ydd) = (g / zc) ((x, y) - (px, py))`` (eq. 2.62-2.65: the flat-plane
    LIPM, ``k_x = k_y = 0``, with the ankle torque expressed through the ZMP, ``tau_p = -m g
    px`` in eq. 2.60). Construct with ``LipmPlant(zc, gravity=9.81)``.
    """

    class Impl(LeafSystem_[T]):
        def _construct(self, zc=0.32, gravity=GRAVITY, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._zc = _check_height(zc, "LipmPlant.zc")
            self._gravity = _check_gravity("LipmPlant", gravity)
            self.DeclareContinuousState(2, 2, 0)
            self.DeclareVectorInputPort("zmp", 2)
            self.DeclareVectorOutputPort(
                "state", 4, self._calc_state, prerequisites_of_calc={self.all_state_ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._zc, other._gravity, converter=converter)

        def zc(self) -> float:
            """COM height in m."""
            return self._zc

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = _to_array(context.get_continuous_state_vector().CopyToVector())
            p = _to_array(self.get_input_port(0).Eval(context))
            acc = (self._gravity / self._zc) * (x[0:2] - p)
            xdot = np.empty(4, dtype=acc.dtype)
            xdot[0:2] = x[2:4]
            xdot[2:4] = acc
            derivatives.get_mutable_vector().SetFromVector(xdot)

        def _calc_state(self, context, output):
            output.SetFromVector(context.get_continuous_state_vector().CopyToVector())

    return Impl


LipmPlant = LipmPlant_[None]


def AddTriplePendulum(builder: DiagramBuilder, params: TriplePendulumParams = HOAP3_TRIPLE_PENDULUM,
                      name: str = "triple_pendulum"):
    """Add a ``TriplePendulumPlant`` named ``name`` to ``builder`` and return it."""
    system = builder.AddSystem(TriplePendulumPlant(params))
    system.set_name(name)
    return system


def AddDoublePendulum(builder: DiagramBuilder, params: DoublePendulumParams,
                      name: str = "double_pendulum"):
    """Add a ``DoublePendulumPlant`` named ``name`` to ``builder`` and return it."""
    system = builder.AddSystem(DoublePendulumPlant(params))
    system.set_name(name)
    return system


def AddLipm(builder: DiagramBuilder, zc: float, gravity: float = GRAVITY, name: str = "lipm"):
    """Add a ``LipmPlant`` (COM height ``zc`` in m) named ``name`` to ``builder``; return it."""
    system = builder.AddSystem(LipmPlant(zc, gravity))
    system.set_name(name)
    return system

