"""Door rewards (thesis eq. 4.13-4.22) and the readings documented in docs/chapter4.md."""

import math

import numpy as np
import pytest
from scipy.stats import entropy

from hoap_drake.errors import DataError
from hoap_drake.learning.door.rewards import (
    HUMAN_DOOR,
    BehaviourTask,
    DoorGeometry,
    RewardSettings,
    alpha_reward,
    antiknob_reward,
    behaviour_reward,
    closeness_reward,
    door_angle_from_hand,
    door_angle_printed,
    generalised_kl,
    imitation_reward,
    phase_profile,
)
from hoap_drake.learning.divergence import normalised_kl

ROBOT_DOOR = DoorGeometry(width=0.44, knob_D=(0.39, 0.045, 0.48), thickness=0.03, height=1.02)


def _hinge_rotation(p, alpha):
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]])


@pytest.mark.parametrize("door", [ROBOT_DOOR, HUMAN_DOOR])
def test_alpha_from_a_hand_on_the_knob_is_the_hinge_angle(door):
    # Independent reference: rotate the closed knob about the hinge axis by alpha.
    alphas = np.radians(np.linspace(0.0, 90.0, 91))
    hands = np.array([_hinge_rotation(door.knob_D, a) for a in alphas])
    np.testing.assert_allclose(door.knob_at(alphas), hands, atol=1e-12)
    np.testing.assert_allclose(door_angle_from_hand(hands, door), alphas, atol=1e-9)


def test_printed_formula_misses_the_knob_offset():
    # Eq. 4.21-4.22 as printed (l = door width, no rotation) are off by about the knob's
    # polar angle: atan(0.045 / 0.39) = 6.6 deg on the robot's door.
    a = math.radians(30.0)
    hand = _hinge_rotation(ROBOT_DOOR.knob_D, a)
    err = abs(float(door_angle_printed(hand, ROBOT_DOOR.width)) - a)
    assert err > math.radians(4.0)
    assert abs(ROBOT_DOOR.knob_phase - math.atan2(0.045, 0.39)) < 1e-12


def test_imitation_reward_is_one_on_the_path_and_half_at_eps():
    s = RewardSettings(eps=0.0025)
    path = np.zeros((50, 6))
    path[:, 0] = np.linspace(0.0, 1.0, 50)
    on = path[17]
    assert float(imitation_reward(on, path, (0, 1, 2), s)) == pytest.approx(1.0)
    off = on.copy()
    off[1] += 0.05  # d = 0.05^2 = eps
    assert float(imitation_reward(off, path, (0, 1, 2), s)) == pytest.approx(0.5)
    # Robot units: positions scale by rho, angles do not.
    rho = 0.90 / 0.44
    sr = s.with_scale(rho)
    off_r = on.copy()
    off_r[1] += 0.05 / rho
    assert float(imitation_reward(off_r, path, (0, 1, 2), sr)) == pytest.approx(0.5)
    turn = on.copy()
    turn[2] += math.sqrt(0.0025 / s.W[2])
    assert float(imitation_reward(turn, path, (0, 1, 2), sr)) == pytest.approx(0.5)


def test_task_terms():
    assert float(closeness_reward(0.1, 0.1)) == pytest.approx(0.5)
    assert float(closeness_reward(0.0, 0.1)) == 1.0
    d = np.linspace(0.0, 0.6, 61)
    anti = antiknob_reward(d, 0.15, 0.03)
    assert anti[0] < 0.01 and anti[-1] > 0.99 and np.all(np.diff(anti) > 0)
    assert float(antiknob_reward(0.15, 0.15, 0.03)) == pytest.approx(0.5)
    np.testing.assert_allclose(alpha_reward([-0.1, math.pi / 4, 2.0], math.pi / 2), [0, 0.5, 1])


def _path(a, b, n=40):
    u = np.linspace(0, 1, n)[:, None]
    return a + u * (b - a)


def test_behaviour_rewards_lie_in_unit_interval_and_peak_at_the_goal():
    s = RewardSettings()
    start = np.array([1.0, 1.3, -math.pi / 2, 0.8, 1.3, 0.8])
    goal = np.array([1.0, 0.5, -math.pi / 2, 0.8, 0.5, 0.8])
    task = BehaviourTask("approach", _path(start, goal), HUMAN_DOOR, com_goal=(1.0, 0.5))
    r = behaviour_reward(task, _path(start, goal), s)
    assert np.all((r > 0) & (r <= 1))
    # On the path throughout: r = (1 + r_door) / 2, from about 1/2 far away to 1 at the goal.
    assert r[-1] == pytest.approx(1.0) and 0.5 < r[0] < 0.52 and np.all(np.diff(r) > 0)
    # grasp: hand at the knob on the path scores 1; far from the path less.
    knob = np.array(HUMAN_DOOR.knob_D)
    g0 = np.concatenate([goal[:3], [0.8, 0.5, 0.8]])
    g1 = np.concatenate([goal[:3], knob])
    grasp = BehaviourTask("grasp", _path(g0, g1), HUMAN_DOOR)
    assert float(behaviour_reward(grasp, g1, s)) == pytest.approx(1.0)
    # pull_back: the task term is alpha / alpha_max from the hand (eq. 4.19-4.22).
    hand = HUMAN_DOOR.knob_at(math.pi / 4)
    xi = np.concatenate([goal[:3], hand])
    pull = BehaviourTask("pull_back", np.vstack([xi, xi + 1e-3]), HUMAN_DOOR)
    assert float(behaviour_reward(pull, xi, s)) == pytest.approx(0.5 * (1 + 0.5))
    # release: the hand on the knob where the door stands scores the lowest antiknob term.
    rel = BehaviourTask("release", np.vstack([xi, xi + 1e-3]), HUMAN_DOOR,
                        door_angle=math.pi / 4)
    assert float(behaviour_reward(rel, xi, s)) < 0.51


def test_kl_divergences():
    rng = np.random.default_rng(3)
    p, q = rng.uniform(0.1, 1.0, 20), rng.uniform(0.1, 1.0, 20)
    assert float(normalised_kl(p, q, floor=0.0)) == pytest.approx(entropy(p, q))
    assert float(normalised_kl(p, 3 * p)) == pytest.approx(0.0, abs=1e-12)  # shape only
    assert float(generalised_kl(p, p)) == pytest.approx(0.0, abs=1e-15)
    assert float(generalised_kl(p, 3 * p)) > 0.1  # the level counts
    assert float(generalised_kl(p, q)) > 0
    with pytest.raises(DataError):
        normalised_kl([1.0, -2.0], [1.0, 1.0])


def test_phase_profile_samples_the_episode_grid():
    r = np.linspace(0.0, 1.0, 101)  # reward = phase
    P = phase_profile(r, 4, 5)
    e, m = np.meshgrid(np.arange(4), np.arange(5), indexing="ij")
    np.testing.assert_allclose(P, (e + (m + 1) / 5) / 4, atol=1e-12)


def test_bad_inputs():
    with pytest.raises(DataError, match="knob"):
        DoorGeometry(width=0.44, knob_D=(0.6, 0.04, 0.5))
    with pytest.raises(DataError, match="com_goal"):
        BehaviourTask("approach", np.zeros((3, 6)), HUMAN_DOOR)
    with pytest.raises(DataError, match="expected one of"):
        BehaviourTask("walk", np.zeros((3, 6)), HUMAN_DOOR)
    with pytest.raises(DataError, match="shape"):
        BehaviourTask("grasp", np.zeros((3, 5)), HUMAN_DOOR)
