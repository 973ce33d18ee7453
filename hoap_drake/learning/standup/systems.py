"""Drake systems of the learning package: the online reward (thesis eq. 3.23-3.29)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from hoap_drake.errors import ConfigError
from hoap_drake.learning.standup.rewards import RewardSpec, reward_profile

__all__ = ["RewardEvaluator", "AddRewardEvaluator", "REWARD_COMPONENTS"]

#: Entries of the ``reward_components`` output, in order.
REWARD_COMPONENTS = ("r_zmp", "r_tau", "r_tau1", "r_tau2", "r_tau3", "w_zmp")


class RewardEvaluator(LeafSystem):
    """Scores a motion online with the reward of eq. 3.26.

    .. pydrake_system::

        name: RewardEvaluator
        input_ports:
        - zmp
        - torque
        output_ports:
        - reward
        - reward_components

    - ``zmp`` (1, m): sagittal ZMP from the ankle (e.g. ``TriplePendulumPlant``'s ``zmp``).
    - ``torque`` (3, N m): the chain's torques (eq. 2.34 reading, as the plant's ``torque``).
    - ``reward`` (1): ``r(t) = (w_zmp r_zmp + w_tau r_tau) / 2`` at the context's time.
    - ``reward_components`` (6): ``r_zmp, r_tau, r_tau1, r_tau2, r_tau3, w_zmp``.

    Both outputs have direct feedthrough from both inputs and depend on time (the cubic ZMP
    weight, eq. 3.27). Stateless; the numbers are ``rewards.reward_profile``'s for that sample.
    Construct with ``RewardEvaluator(spec)``, ``spec`` a ``RewardSpec``.
    """

    def __init__(self, spec: RewardSpec):
        super().__init__()
        if not isinstance(spec, RewardSpec):
            raise ConfigError(f"RewardEvaluator: expected a RewardSpec, got {type(spec).__name__}")
        self._spec = spec
        self._zmp = self.DeclareVectorInputPort("zmp", 1)
        self._torque = self.DeclareVectorInputPort("torque", 3)
        self.DeclareVectorOutputPort("reward", 1, self._calc_reward,
                                     prerequisites_of_calc={self.all_input_ports_ticket(),
                                                            self.time_ticket()})
        self.DeclareVectorOutputPort("reward_components", len(REWARD_COMPONENTS),
                                     self._calc_components,
                                     prerequisites_of_calc={self.all_input_ports_ticket(),
                                                            self.time_ticket()})

    def spec(self) -> RewardSpec:
        return self._spec

    def _profile(self, context):
        t = np.array([context.get_time()])
        zmp = np.asarray(self._zmp.Eval(context), dtype=float).reshape(1)
        tau = np.asarray(self._torque.Eval(context), dtype=float).reshape(1, 3)
        return reward_profile(self._spec, t, zmp, tau)

    def _calc_reward(self, context, output: BasicVector):
        output.SetFromVector([float(self._profile(context).r[0])])

    def _calc_components(self, context, output: BasicVector):
        p = self._profile(context)
        output.SetFromVector([p.r_zmp[0], p.r_tau[0], *p.r_joints[0], p.w_zmp[0]])


def AddRewardEvaluator(builder: DiagramBuilder, spec: RewardSpec,
                       name: str = "reward_evaluator") -> RewardEvaluator:
    """Add a ``RewardEvaluator`` named ``name`` to ``builder`` and return it."""
    system = builder.AddSystem(RewardEvaluator(spec))
    system.set_name(name)
    return system
