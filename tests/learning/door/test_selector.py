"""The behaviour selector (thesis eq. 4.11-4.12), its Drake system and the fig. 4.7 / 4.8 plots."""

import json

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.door import figures
from hoap_drake.learning.door import selector as sel
from hoap_drake.learning.door.plan import BEHAVIOURS

KNOB = np.array([0.84, 0.06, 0.98])   # the human door: 0.90 m panel, knob 0.06 m in and proud


def _mj(n):
    s = np.linspace(0.0, 1.0, n)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _hand_rest(com):
    """Right hand hanging beside the body: 0.2 m to the body's right, 0.8 m high."""
    th = com[:, 2]
    right = np.column_stack([np.sin(th), -np.cos(th)])
    return np.column_stack([com[:, :2] + 0.2 * right, np.full(len(com), 0.8)])


def _door_trial(rng, rate=30.0):
    """Test-own synthetic human door opening in frame D, per behaviour (n, 6) arrays."""
    n = lambda T: max(int(T * rate), 4)
    noise = lambda x: x + rng.normal(0.0, 0.01, x.shape)
    # b1 approach: from ~2 m away to in front of the knob, facing the door (-pi/2)
    c0 = np.array([0.8, 2.6, -np.pi / 2]) + rng.normal(0, [0.15, 0.15, 0.25])
    c1 = np.array([KNOB[0] + 0.2, 0.45, -np.pi / 2]) + rng.normal(0, [0.03, 0.03, 0.05])
    k = n(rng.uniform(2.5, 3.5))
    com = c0 + _mj(k)[:, None] * (c1 - c0)
    approach = np.column_stack([com, _hand_rest(com)])
    # b2 grasp: the COM stands, the hand rises to the knob
    k = n(rng.uniform(1.0, 1.5))
    com = np.repeat(c1[None], k, axis=0)
    h0 = approach[-1, 3:]
    hand = h0 + _mj(k)[:, None] * (KNOB - h0)
    grasp = np.column_stack([com, hand])
    # b3 pull back: the door turns to alpha_max, the hand follows the knob, the COM walks back
    alpha_max = rng.uniform(np.radians(45), np.radians(75))
    k = n(rng.uniform(2.0, 3.0))
    alpha = _mj(k) * alpha_max
    r, phi0 = np.hypot(KNOB[0], KNOB[1]), np.arctan2(KNOB[1], KNOB[0])
    hand = np.column_stack([r * np.cos(phi0 + alpha), r * np.sin(phi0 + alpha),
                            np.full(k, KNOB[2])])
    com = np.column_stack([hand[:, 0] + (c1[0] - KNOB[0]), hand[:, 1] + (c1[1] - KNOB[1]),
                           c1[2] + 0.4 * alpha])
    pull = np.column_stack([com, hand])
    # b4 release: the COM stands, the hand goes down to rest
    k = n(rng.uniform(0.8, 1.2))
    com = np.repeat(pull[-1:, :3], k, axis=0)
    h0, h1 = pull[-1, 3:], _hand_rest(pull[-1:, :3])[0]
    hand = h0 + _mj(k)[:, None] * (h1 - h0)
    release = np.column_stack([com, hand])
    return {b: noise(x) for b, x in zip(BEHAVIOURS, (approach, grasp, pull, release))}


def _demos(seed, n_trials):
    rng = np.random.default_rng(seed)
    out = {b: [] for b in BEHAVIOURS}
    for _ in range(n_trials):
        for b, x in _door_trial(rng).items():
            out[b].append(x)
    return out


@pytest.fixture(scope="module")
def train():
    return _demos(0, 60)


@pytest.fixture(scope="module")
def held_out():
    return _demos(1, 30)


@pytest.fixture(scope="module")
def selector(train):
    return sel.SelectorMatrix.fit(train)


def _agreement(s, demos):
    X = np.concatenate([x for b in BEHAVIOURS for x in demos[b]])
    y = np.concatenate([np.full(len(x), j) for j, b in enumerate(BEHAVIOURS) for x in demos[b]])
    return float(np.mean(s.select(X) == y)), X


def _confusion(pred, y):
    C = np.zeros((4, 4), int)
    np.add.at(C, (y, pred), 1)
    return C


def test_held_out_agreement_and_probabilities(selector, train, held_out):
    from sklearn.neighbors import KNeighborsClassifier

    agree, X = _agreement(selector, held_out)
    # measured 0.859 (per-sample counting, z = 10): the behaviours share their boundary states
    assert agree >= 0.83
    p = selector.probabilities(X)
    assert p.shape == (len(X), 4) and np.all(p > 0)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    # reference: a 25-NN classifier on the same states does about as well (measured 0.886)
    Xt = np.concatenate([x for b in BEHAVIOURS for x in train[b]])
    yt = np.concatenate([np.full(len(x), j) for j, b in enumerate(BEHAVIOURS)
                         for x in train[b]])
    y = np.concatenate([np.full(len(x), j) for j, b in enumerate(BEHAVIOURS)
                        for x in held_out[b]])
    knn = float(np.mean(KNeighborsClassifier(25).fit(Xt, yt).predict(X) == y))
    assert knn - 0.06 <= agree <= knn + 0.02


def test_balanced_counting_favours_the_short_behaviours(selector, train, held_out):
    bal = sel.SelectorMatrix.fit(train, counting="balanced")
    X = np.concatenate([x for b in BEHAVIOURS for x in held_out[b]])
    y = np.concatenate([np.full(len(x), j) for j, b in enumerate(BEHAVIOURS)
                        for x in held_out[b]])
    recall = lambda s: np.diag(_confusion(s.select(X), y)) / np.bincount(y, minlength=4)
    r_bal, r_lit = recall(bal), recall(selector)
    # grasp (1) and release (3) recalled more, approach (0) less (measured 0.99/0.97 vs 0.44/0.67)
    assert r_bal[1] > r_lit[1] + 0.3 and r_bal[3] > r_lit[3] + 0.2 and r_bal[0] < r_lit[0]
    assert _agreement(bal, held_out)[0] < _agreement(selector, held_out)[0]


def test_probabilities_are_the_normalised_product_of_eq_4_11(selector, held_out):
    x = held_out["pull_back"][3][5]
    z = selector.n_substates
    a = [min(max(int((x[i] - selector.lower[i]) / (selector.upper[i] - selector.lower[i]) * z),
                 0), z - 1) for i in range(6)]
    prod = np.ones(4)
    for i in range(6):
        prod = prod * selector.matrix[i, a[i]]
    np.testing.assert_allclose(selector.probabilities(x), prod / prod.sum(), rtol=1e-12)
    assert selector.select(x[None])[0] == int(np.argmax(prod))


def test_matrix_cells_are_the_smoothed_counts():
    # tiny hand-counted set: one state value per behaviour, all other states constant-ish
    base = np.array([0.0, 0.0, -1.5, 0.0, 0.0, 0.5])
    demos = {}
    for j, b in enumerate(BEHAVIOURS):
        x = np.tile(base, (j + 1, 1)).astype(float)
        x[:, 0] = j / 3.0              # behaviour j sits at x_com = j / 3: sub-state 0, 3, 6, 9
        x[:, 1:] += 0.1 * j            # the other states vary too
        demos[b] = [x]
    s = sel.SelectorMatrix.fit(demos, n_substates=10, smoothing=1.0, counting="per_sample")
    assert s.counts[0, 3, 1] == 2 and s.counts[0, 3].sum() == 2     # behaviour 1 has 2 samples
    np.testing.assert_allclose(s.matrix[0, 3], np.array([1, 3, 1, 1]) / 6.0)
    np.testing.assert_allclose(s.matrix[0, 5], 0.25)                  # empty: uniform
    b = sel.SelectorMatrix.fit(demos, n_substates=10, smoothing=1.0, counting="balanced")
    # P(a=3 | b): b1 (2 samples): 3/12; others (N_b samples): 1/(N_b + 10)
    pa = np.array([1 / 11, 3 / 12, 1 / 13, 1 / 14])
    np.testing.assert_allclose(b.matrix[0, 3], pa / pa.sum())
    np.testing.assert_allclose(s.matrix.sum(axis=2), 1.0)


def test_states_outside_the_range_use_the_end_substates(selector):
    inside = selector.lower + 1e-6
    outside = selector.lower - 5.0
    np.testing.assert_array_equal(selector.substates(outside), np.zeros(6, int))
    np.testing.assert_allclose(selector.probabilities(outside), selector.probabilities(inside))
    np.testing.assert_array_equal(selector.substates(selector.upper + 3.0),
                                  np.full(6, selector.n_substates - 1))


def test_robot_selector_scales_positions_about_the_hinge_and_not_the_angle(selector, held_out):
    rho = sel.ROBOT_SCALE_FACTOR
    assert rho == pytest.approx(0.90 / 0.44)
    robot = selector.for_robot(rho)
    X = np.concatenate(held_out["grasp"])
    scale = np.array([1 / rho, 1 / rho, 1.0, 1 / rho, 1 / rho, 1 / rho])
    np.testing.assert_allclose(robot.probabilities(X * scale), selector.probabilities(X),
                               rtol=1e-9)
    np.testing.assert_allclose(robot.lower[2], selector.lower[2])
    np.testing.assert_allclose(robot.upper[[0, 1, 3, 4, 5]] - robot.lower[[0, 1, 3, 4, 5]],
                               (selector.upper - selector.lower)[[0, 1, 3, 4, 5]] / rho)
    # the robot's knob (models/door.sdf: (0.39, 0.045, 0.48)) while grasping scores as grasp
    knob_robot = np.array([0.39 + 0.2 / rho, 0.45 / rho, -np.pi / 2, 0.39, 0.045, 0.48])
    assert BEHAVIOURS[int(robot.select(knob_robot[None])[0])] in ("grasp", "pull_back")
    assert robot.rho == pytest.approx(rho)


def test_round_trip_through_json(selector, held_out):
    back = sel.SelectorMatrix.from_dict(json.loads(json.dumps(selector.to_dict())))
    X = np.concatenate(held_out["approach"])
    np.testing.assert_array_equal(back.probabilities(X), selector.probabilities(X))
    with pytest.raises(DataError, match="kind"):
        sel.SelectorMatrix.from_dict({"kind": "other"})


def test_bad_input_is_named(train):
    missing = dict(train)
    missing.pop("release")
    with pytest.raises(DataError, match="'release' has no trials"):
        sel.SelectorMatrix.fit(missing)
    with pytest.raises(DataError, match="unknown behaviour"):
        sel.SelectorMatrix.fit({**train, "open": train["grasp"]})
    bad = dict(train)
    bad["grasp"] = [train["grasp"][0][:, :5]]
    with pytest.raises(DataError, match="behaviour 'grasp', trial 0"):
        sel.SelectorMatrix.fit(bad)
    with pytest.raises(ConfigError, match="smoothing"):
        sel.SelectorMatrix.fit(train, smoothing=0.0)
    with pytest.raises(ConfigError, match="counting"):
        sel.SelectorMatrix.fit(train, counting="frequency")
    flat = {b: [np.zeros((5, 6))] for b in BEHAVIOURS}
    with pytest.raises(DataError, match="'x_com' is constant"):
        sel.SelectorMatrix.fit(flat)


def test_accepts_gmr_style_trials(train):
    triples = {b: [(np.arange(len(x)) / 30.0, x, np.zeros_like(x)) for x in train[b]]
               for b in BEHAVIOURS}
    a = sel.SelectorMatrix.fit(triples)
    b = sel.SelectorMatrix.fit(train)
    np.testing.assert_array_equal(a.matrix, b.matrix)


# ---------------------------------------------------------------- Drake
def test_behaviour_selector_in_a_diagram(selector, held_out):
    x = held_out["pull_back"][0][10]
    builder = DiagramBuilder()
    s = sel.AddBehaviourSelector(builder, selector)
    src = builder.AddSystem(ConstantVectorSource(x))
    builder.Connect(src.get_output_port(), s.GetInputPort("state"))
    diagram = builder.Build()
    ctx = s.GetMyContextFromRoot(diagram.CreateDefaultContext())
    assert s.get_name() == "door.behaviour_selector"
    assert s.GetInputPort("state").size() == 6
    assert s.GetOutputPort("behaviour").size() == 1 and s.GetOutputPort("probabilities").size() == 4
    p = s.GetOutputPort("probabilities").Eval(ctx)
    np.testing.assert_allclose(p, selector.probabilities(x))
    assert s.GetOutputPort("behaviour").Eval(ctx)[0] == float(selector.select(x[None])[0])
    with pytest.raises(ConfigError, match="SelectorMatrix"):
        sel.BehaviourSelector(object())


# ---------------------------------------------------------------- figures
def test_plots_are_written(tmp_path, selector, train):
    from PIL import Image

    p1 = figures.plot_selector_matrix(selector, tmp_path / "fig4_8.png")
    p2 = figures.plot_behaviour_states(train, tmp_path / "fig4_7.png")
    for p in (p1, p2):
        with Image.open(p) as im:
            assert im.format == "PNG" and im.size[0] > 300 and im.size[1] > 300
    assert sorted(f.name for f in tmp_path.iterdir()) == ["fig4_7.png", "fig4_8.png"]
