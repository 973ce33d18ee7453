"""The RewardEvaluator LeafSystem."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hoap_drake.errors import ConfigError
from hoap_drake.learning.standup.rewards import hoap3_reward_spec, reward_profile
from hoap_drake.learning.standup.systems import (
    REWARD_COMPONENTS,
    AddRewardEvaluator,
    RewardEvaluator,
)


@pytest.mark.parametrize("time", [0.0, 1.2, 5.0])
def test_reward_evaluator_matches_the_reward_functions(time):
    spec = hoap3_reward_spec(horizon=3.0)
    builder = DiagramBuilder()
    ev = AddRewardEvaluator(builder, spec)
    zmp = builder.AddSystem(ConstantVectorSource([0.02]))
    tau = builder.AddSystem(ConstantVectorSource([2.0, -7.5, 0.5]))
    builder.Connect(zmp.get_output_port(), ev.get_input_port(0))
    builder.Connect(tau.get_output_port(), ev.get_input_port(1))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    context.SetTime(time)
    sub = ev.GetMyContextFromRoot(context)
    r = ev.GetOutputPort("reward").Eval(sub)
    comp = ev.GetOutputPort("reward_components").Eval(sub)
    ref = reward_profile(spec, np.array([time]), np.array([0.02]), np.array([[2.0, -7.5, 0.5]]))
    assert r[0] == pytest.approx(ref.r[0])
    np.testing.assert_allclose(comp, [ref.r_zmp[0], ref.r_tau[0], *ref.r_joints[0], ref.w_zmp[0]])
    assert len(REWARD_COMPONENTS) == comp.size and ev.get_name() == "reward_evaluator"


def test_reward_evaluator_scores_a_pendulum_in_a_diagram():
    # Online scoring: plant zmp + a constant torque, as any diagram would wire it.
    from pydrake.systems.analysis import Simulator

    from hoap_drake.robot.reduced_systems import AddTriplePendulum

    spec = hoap3_reward_spec()
    builder = DiagramBuilder()
    plant = AddTriplePendulum(builder)
    tau = builder.AddSystem(ConstantVectorSource([0.0, 0.0, 0.0]))
    ev = AddRewardEvaluator(builder, spec)
    builder.Connect(tau.get_output_port(), plant.get_input_port(0))
    builder.Connect(plant.GetOutputPort("zmp"), ev.get_input_port(0))
    builder.Connect(tau.get_output_port(), ev.get_input_port(1))
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.05)
    r = ev.GetOutputPort("reward").Eval(ev.GetMyContextFromRoot(sim.get_context()))
    assert 0.0 <= r[0] <= 1.0


def test_reward_evaluator_needs_a_spec():
    with pytest.raises(ConfigError, match="RewardSpec"):
        RewardEvaluator({"zmp": (0, 1)})
