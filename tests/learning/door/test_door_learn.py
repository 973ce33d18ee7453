"""Sequential imitation / innovation of the door task (door.search, door.learn) on a small
human fixture."""

import dataclasses
import math

import numpy as np
import pytest

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.door.config import DoorLearnConfig
from hoap_drake.learning.door.search import imitate
from hoap_drake.learning.door.learn import learn_from_trajectories
from hoap_drake.learning.door.robot import (
    approach_goal,
    in_D,
    panel_distance,
    pass_angle,
    robot_body,
    robot_door,
)
from hoap_drake.learning.door.plan import BEHAVIOURS
from hoap_drake.learning.door.rewards import HUMAN_DOOR, DoorGeometry, door_angle_from_hand


def _smooth(n):
    u = np.linspace(0, 1, n)
    return 3 * u ** 2 - 2 * u ** 3


def _hand_rest(c):
    th = c[..., 2]
    fx, fy = np.cos(th), np.sin(th)
    return np.stack([c[..., 0] + 0.05 * fx + 0.22 * fy, c[..., 1] + 0.05 * fy - 0.22 * fx,
                     np.full_like(th, 0.80)], -1)


def human_fixture(n_demos=4, seed=0, n=60):
    """Four small human demonstrations (human door, frame D) and their mean paths."""
    rng = np.random.default_rng(seed)
    door = HUMAN_DOOR
    trajs = {b: [] for b in BEHAVIOURS}
    s = _smooth(n)[:, None]
    for _ in range(n_demos):
        c0 = np.array([1.05, 1.40, -math.pi / 2]) + rng.normal(0, [0.05, 0.05, 0.05])
        c1 = np.array([1.05, 0.55, -math.pi / 2]) + rng.normal(0, [0.02, 0.02, 0.02])
        com = c0 + s * (c1 - c0)
        xi = np.concatenate([com, _hand_rest(com)], 1)
        trajs["approach"].append((np.linspace(0, 3, n), xi))
        h0, h1 = xi[-1, 3:], np.array(door.knob_D)
        hand = h0 + s * (h1 - h0) + np.outer(np.sin(np.pi * np.linspace(0, 1, n)), [0, 0.05, 0])
        trajs["grasp"].append((np.linspace(0, 1.5, n),
                               np.concatenate([np.repeat(c1[None], n, 0), hand], 1)))
        alpha = s[:, 0] * (math.radians(70) + rng.normal(0, 0.03))
        c2 = c1 + np.array([0.25, 0.55, 0.0])
        com = c1 + s * (c2 - c1)
        hand = door.knob_at(alpha)
        trajs["pull_back"].append((np.linspace(0, 3, n), np.concatenate([com, hand], 1)))
        h0, h1 = hand[-1], _hand_rest(c2)
        hand = h0 + s * (h1 - h0)
        trajs["release"].append((np.linspace(0, 1.5, n),
                                 np.concatenate([np.repeat(c2[None], n, 0), hand], 1)))
    refs = {b: np.mean([x for _, x in trajs[b]], axis=0) for b in BEHAVIOURS}
    return trajs, refs


CONFIG = DoorLearnConfig(global_generations=8)


@pytest.fixture(scope="module")
def learned():
    trajs, refs = human_fixture()
    return learn_from_trajectories(trajs, refs, CONFIG)


def test_robot_geometry_from_the_model():
    body = robot_body(CONFIG)
    # Straight arm: upper arm 0.111 + forearm 0.171 + wrist 0.03 + gripper centre 0.015 m.
    assert body.arm_length == pytest.approx(0.327, abs=1e-9)
    assert body.reach_max == pytest.approx(0.9 * 0.327)
    # Elbow at its 114 deg flexion limit: law of cosines on 0.111 m and 0.216 m.
    ref = math.sqrt(0.111 ** 2 + 0.216 ** 2 - 2 * 0.111 * 0.216 * math.cos(math.radians(66)))
    assert body.reach_min == pytest.approx(ref, abs=2e-3)
    assert abs(body.p_CS[1] + 0.111) < 1e-3 and 0.40 < body.p_CS[2] < 0.44
    assert 0.27 < body.width < 0.29
    door = robot_door()
    assert door.width == pytest.approx(0.44) and door.knob_D == (0.39, 0.045, 0.48)
    a = pass_angle(body, door, 0.02)
    assert door.width * math.sin(a) - door.thickness == pytest.approx(body.width + 0.02)
    assert 48.0 < math.degrees(a) < 50.0


def test_unreachable_knob_and_narrow_door_raise():
    body = robot_body(CONFIG)
    high = DoorGeometry(width=0.44, knob_D=(0.39, 0.045, 1.0), thickness=0.03)
    with pytest.raises(DataError, match="reach"):
        approach_goal([0.5, 0.3, -math.pi / 2], body, high, CONFIG.W)
    with pytest.raises(DataError, match="narrower"):
        pass_angle(body, DoorGeometry(width=0.25, knob_D=(0.2, 0.04, 0.48)), 0.02)
    trajs, refs = human_fixture(n_demos=2)
    with pytest.raises(DataError, match="reach"):
        learn_from_trajectories(trajs, refs, CONFIG, door=high)


def test_config_is_yaml_loadable_and_validated():
    from pydrake.common.yaml import yaml_load_typed

    cfg = yaml_load_typed(schema=DoorLearnConfig, data="seed: 3\nrobot_start: [0.5, 0.7, -1.5]\n")
    assert cfg.seed == 3 and cfg.robot_start == [0.5, 0.7, -1.5]
    cfg.validate()
    with pytest.raises(ConfigError, match="robot_start"):
        dataclasses.replace(CONFIG, robot_start=[0.5, 0.6]).validate()
    with pytest.raises(ConfigError, match="reach_fraction"):
        dataclasses.replace(CONFIG, reach_fraction=1.5).validate()


def test_innovation_keeps_every_episode_and_improves_the_total(learned):
    r = learned
    assert r.imitation_means.shape == r.innovation_means.shape == (len(r.episodes),)
    assert np.all(r.innovation_means >= r.imitation_means - 1e-9)  # eq. 4.10
    assert r.innovation_means.sum() > r.imitation_means.sum() + 0.05
    assert r.J_prime > 0 and 0 <= r.J < 0.2


def test_known_optimum_is_recovered():
    from hoap_drake.learning.door import learn as dl

    trajs, refs = human_fixture()
    captured = {}
    real = dl.imitate

    def spy(task, H, *, seed, progress=False, checkpoint=None):
        captured["task"] = task
        return real(task, H, seed=seed, progress=progress, checkpoint=checkpoint)

    dl.imitate = spy
    try:
        learn_from_trajectories(trajs, refs, dataclasses.replace(CONFIG, global_generations=0))
    finally:
        dl.imitate = real
    task = captured["task"]
    # A known feasible motion (the imitation of a flat 0.5 profile); its own profile is the
    # target, so the optimum J = 0 is known and reachable.
    first = imitate(task, np.full((len(task.episodes), CONFIG.samples_per_episode), 0.5), seed=1)
    H = first.profile
    again = imitate(task, H, seed=7)
    assert again.index < 2e-3  # normalised KL, optimum 0
    assert first.index > 10 * again.index
    err = np.abs(again.episode_means - H.mean(axis=1))
    # Greedy episode by episode: most episodes land on the target, the one before a fixed
    # episode (the grasp's or release's last, decided by its predecessor) less exactly.
    assert np.quantile(err, 0.9) < 0.01 and np.max(err) < 0.1


def test_plans_satisfy_the_robot_constraints(learned):
    cfg, body, door = CONFIG, robot_body(CONFIG), robot_door()
    for plan in (learned.imitation, learned.innovation):
        assert plan.door_angle >= learned.alpha_pass - 1e-9
        for name in ("approach", "pull_back"):
            com = plan[name].com()
            steps = np.diff(com, axis=0)
            assert np.all(np.linalg.norm(steps[:, :2], axis=1) <= cfg.max_step_length + 1e-9)
            assert np.all(np.abs(steps[:, 2]) <= cfg.max_step_yaw + 1e-9)
        # The splines (what the simulation follows), densely sampled.
        for name in BEHAVIOURS:
            bp = plan[name]
            xi = bp.sample(np.linspace(0, bp.duration, 400))
            if name in ("pull_back", "release"):
                alpha = (door_angle_from_hand(xi[:, 3:5], door) if name == "pull_back"
                         else np.full(len(xi), plan.door_angle))
            else:
                alpha = np.zeros(len(xi))
            clear = panel_distance(xi[:, :2], alpha, door) - door.thickness / 2
            assert np.min(clear) >= body.body_radius - 2e-3, name
            assert np.min(xi[:, 1]) >= body.body_radius - 2e-3, name
            if name in ("grasp", "pull_back", "release"):
                d = np.linalg.norm(xi[:, 3:] - in_D(xi[:, :3], body.p_CS), axis=1)
                top = body.reach_max if name == "pull_back" else body.arm_length
                assert np.all(d <= top + 3e-3) and np.all(d >= body.reach_min - 3e-3), name
            if name == "pull_back":
                radial = np.hypot(xi[:, 3], xi[:, 4]) - door.knob_radius
                assert np.max(np.abs(radial)) < 3e-3  # the hand stays on the knob's circle
                assert np.max(np.abs(xi[:, 5] - door.knob_D[2])) < 1e-9
        np.testing.assert_allclose(plan["grasp"].xi[-1, 3:], door.knob_D, atol=1e-12)
        rest = in_D(plan["release"].xi[-1, :3], body.p_CH)
        np.testing.assert_allclose(plan["release"].xi[-1, 3:], rest, atol=1e-12)
        np.testing.assert_allclose(plan["approach"].xi[0, :3], cfg.robot_start, atol=1e-12)


def test_score_states_reproduces_the_searched_rewards(learned):
    """DoorTask.score_states (what the door scenario scores the simulated motion with) gives,
    on a rollout's episode states, the rewards the search scores: here for three decision
    vectors drawn in the search's bounds, episode by episode, and the innovation's profile."""
    task = learned.task
    rng = np.random.default_rng(0)
    lo = np.concatenate([task.bounds(k)[0] for k in range(len(task.episodes))])
    hi = np.concatenate([task.bounds(k)[1] for k in range(len(task.episodes))])
    X = lo + (hi - lo) * rng.uniform(size=(3, lo.size))
    out = task.rollout(X)
    xi, a = task.start_state()
    xi, a = np.repeat(xi[None], 3, axis=0), np.full(3, a)
    for k, ep in enumerate(task.episodes):
        samples, alpha_s, xi_next, a_next = task.run_episode(
            k, xi, a, X[:, task.offsets[k]:task.offsets[k + 1]])
        for s in range(3):
            r = task.score_states(ep.behaviour, samples[s], alpha_s[s], door_angle=float(a[s]))
            np.testing.assert_allclose(r, out["r"][s, k], rtol=0, atol=1e-12)
        xi, a = xi_next, a_next
    assert learned.innovation_profile.shape == out["r"][0].shape
    with pytest.raises(DataError, match="no behaviour 'dance'"):
        task.score_states("dance", np.zeros((1, 6)), np.zeros(1))


def test_an_infeasible_episode_is_retried_with_a_doubled_budget(monkeypatch):
    """_solve: InfeasibleProgramError -> again with twice the population and generations (and
    another seed), RETRIES times; then the error stands."""
    from hoap_drake.learning.door import search as dl
    from hoap_drake.optim.de import InfeasibleProgramError

    calls = []

    def fake(prog, opts):
        calls.append((opts.population_size, opts.max_generations, opts.seed))
        if len(calls) <= dl.RETRIES:
            raise InfeasibleProgramError("no feasible candidate")
        return "solved"

    monkeypatch.setattr(dl, "solve_de", fake)
    assert dl._solve(None, None, pop=16, gens=25, x0=None, description="t", seed=3) == "solved"
    assert [c[:2] for c in calls] == [(16 << k, 25 << k) for k in range(dl.RETRIES + 1)]
    assert len({c[2] for c in calls}) == len(calls)
    calls.clear()
    monkeypatch.setattr(dl, "solve_de", lambda prog, opts: (_ for _ in ()).throw(
        InfeasibleProgramError("still infeasible")))
    with pytest.raises(InfeasibleProgramError, match="still infeasible"):
        dl._solve(None, None, pop=16, gens=25, x0=None, description="t", seed=3)
