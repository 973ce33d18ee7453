"""The behaviour selector's temporal model: a hidden-Markov forward filter over the behaviours
(left to right, the selector's probabilities as emissions) and its Drake system.

Independent reference: the posterior of the last behaviour by enumerating every behaviour
sequence (4^n of them) with its prior (the chain) and its likelihood (the emissions).
"""

import itertools

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from hoap_drake.errors import ConfigError, DataError
from hoap_drake.learning.door import selector as sel
from hoap_drake.learning.door.plan import BEHAVIOURS

DURATIONS = [9.0, 3.5, 11.5, 4.0]


def test_left_to_right_chain():
    dt = 0.01
    A = sel.left_to_right_transitions(DURATIONS, dt)
    np.testing.assert_allclose(A.sum(axis=1), 1.0)
    assert np.all(np.triu(A, 2) == 0) and np.all(np.tril(A, -1) == 0)   # only stay or next
    assert A[3, 3] == 1.0                                                 # release absorbs
    # A geometric sojourn of mean d: dt / P(leave).
    np.testing.assert_allclose(dt / (1.0 - np.diag(A)[:3]), DURATIONS[:3])
    # A behaviour shorter than a step leaves at once.
    assert sel.left_to_right_transitions([0.001, 1, 1, 1], dt)[0, 1] == 1.0


def test_forward_filter_is_the_exact_posterior():
    rng = np.random.default_rng(3)
    dt, n = 0.5, 6
    A = sel.left_to_right_transitions([1.0, 2.0, 1.5, 1.0], dt)
    E = rng.dirichlet(np.ones(4), size=n)
    B = sel.forward_filter(E, A)
    post = np.zeros(4)
    for path in itertools.product(range(4), repeat=n):
        prev, w = 0, 1.0           # the chain starts certainly in approach before sample 1
        for k, b in enumerate(path):
            w *= A[prev, b] * max(E[k, b], sel.EMISSION_FLOOR)
            prev = b
        post[path[-1]] += w
    np.testing.assert_allclose(B[-1], post / post.sum(), rtol=1e-12)
    np.testing.assert_allclose(B.sum(axis=1), 1.0)


def _flickering_emissions(rng, dt=0.01, burst=20, settled=100):
    """The selector's output along the four behaviours (9, 3.5, 11.5, 4 s): right on most
    samples, but a third of the pull-back's samples and a fifth of the release's called the
    behaviour before, in bursts of `burst` samples no earlier than `settled` samples into the
    behaviour, as confidently as the right ones (the door run's selector goes back to grasp for
    0.6 s after 0.9 s of pull-back, and to pull_back for 1.8 s after 0.55 s of release)."""
    counts = [int(d / dt) for d in DURATIONS]
    truth = np.repeat(np.arange(4), counts)
    E = np.full((len(truth), 4), 0.05)
    E[np.arange(len(truth)), truth] = 0.85
    for b, share in ((2, 1 / 3), (3, 1 / 5)):
        idx = np.flatnonzero(truth == b)[settled:-burst]
        slots = idx[::2 * burst]                       # bursts apart from each other
        for s in rng.choice(slots, size=int(share * len(idx) / burst), replace=False):
            E[s:s + burst] = 0.05
            E[s:s + burst, b - 1] = 0.85
    return E, truth


def _runs(labels):
    out = [int(labels[0])]
    for b in labels[1:]:
        if b != out[-1]:
            out.append(int(b))
    return out


def test_the_filter_removes_the_flicker():
    E, truth = _flickering_emissions(np.random.default_rng(0))
    raw = E.argmax(axis=1)
    filtered = sel.forward_filter(E, sel.left_to_right_transitions(DURATIONS, 0.01)).argmax(1)
    assert _runs(raw) != [0, 1, 2, 3]            # the selector alone goes back to grasp
    assert _runs(filtered) == [0, 1, 2, 3]       # the filter follows the task's order
    assert np.mean(filtered == truth) > np.mean(raw == truth) + 0.1
    assert np.mean(filtered == truth) > 0.97


def test_the_filter_is_a_posterior_not_a_ratchet():
    """Evidence for the earlier behaviour that outweighs all the evidence since the switch
    brings the belief back: a burst as long as the time already spent in pull_back."""
    A = sel.left_to_right_transitions(DURATIONS, 0.01)
    E = np.full((300, 4), 0.05)
    E[:100, 1] = 0.85        # grasp
    E[100:150, 2] = 0.85     # pull_back, 0.5 s
    E[150:300, 1] = 0.85     # grasp again, 1.5 s
    assert _runs(sel.forward_filter(E, A, initial=np.eye(4)[1]).argmax(1)) == [1, 2, 1]


def test_an_emission_of_zero_vetoes_nothing():
    A = sel.left_to_right_transitions(DURATIONS, 0.01)
    b = sel.forward_step([0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0], A)
    assert np.all(np.isfinite(b)) and b.sum() == pytest.approx(1.0)
    assert b.argmax() in (2, 3)                  # grasp cannot come back after pull_back


def test_bad_input_is_named():
    with pytest.raises(ConfigError, match="durations"):
        sel.left_to_right_transitions([1.0, 2.0], 0.01)
    with pytest.raises(ConfigError, match="durations"):
        sel.left_to_right_transitions([1.0, 0.0, 1.0, 1.0], 0.01)
    with pytest.raises(ConfigError, match="dt"):
        sel.left_to_right_transitions(DURATIONS, 0.0)
    A = sel.left_to_right_transitions(DURATIONS, 0.01)
    with pytest.raises(DataError, match="emission"):
        sel.forward_step(np.eye(4)[0], [0.5, np.nan, 0.5, 0.0], A)
    with pytest.raises(DataError, match="emissions of shape"):
        sel.forward_filter(np.ones((3, 5)), A)
    with pytest.raises(DataError, match="initial belief"):
        sel.forward_filter(np.ones((3, 4)) / 4, A, initial=[0.5, 0.6, 0.0, 0.0])


def test_behaviour_filter_in_a_diagram():
    """The system's belief after k updates equals `forward_filter` of k samples of its input."""
    period = 0.01
    e = np.array([0.1, 0.6, 0.2, 0.1])
    builder = DiagramBuilder()
    src = builder.AddSystem(ConstantVectorSource(e))
    f = builder.AddSystem(sel.BehaviourFilter(DURATIONS, period))
    builder.Connect(src.get_output_port(), f.GetInputPort("probabilities"))
    diagram = builder.Build()
    assert f.GetInputPort("probabilities").size() == 4
    assert f.GetOutputPort("belief").size() == 4 and f.GetOutputPort("behaviour").size() == 1
    sim = Simulator(diagram)
    ctx = f.GetMyContextFromRoot(sim.get_context())
    np.testing.assert_array_equal(f.GetOutputPort("belief").Eval(ctx), np.eye(4)[0])
    k = 40
    sim.AdvanceTo(k * period + period / 2)
    expected = sel.forward_filter(np.tile(e, (k, 1)), f.transitions())[-1]
    np.testing.assert_allclose(f.GetOutputPort("belief").Eval(ctx), expected, rtol=1e-12)
    assert f.GetOutputPort("behaviour").Eval(ctx)[0] == float(np.argmax(expected))


def test_add_behaviour_filter_connects_the_selector():
    rng = np.random.default_rng(1)
    n, z = len(sel.STATE_NAMES), 4
    m = rng.uniform(0.1, 1.0, (n, z, len(BEHAVIOURS)))
    selector = sel.SelectorMatrix(np.zeros(n), np.ones(n), m / m.sum(axis=2, keepdims=True))
    builder = DiagramBuilder()
    s = sel.AddBehaviourSelector(builder, selector)
    f = sel.AddBehaviourFilter(builder, s, DURATIONS, 0.01)
    x = rng.uniform(0, 1, n)
    src = builder.AddSystem(ConstantVectorSource(x))
    builder.Connect(src.get_output_port(), s.GetInputPort("state"))
    diagram = builder.Build()
    assert f.get_name() == "door.behaviour_filter"
    sim = Simulator(diagram)
    sim.AdvanceTo(0.105)
    ctx = f.GetMyContextFromRoot(sim.get_context())
    expected = sel.forward_filter(np.tile(selector.probabilities(x), (10, 1)), f.transitions())
    np.testing.assert_allclose(f.GetOutputPort("belief").Eval(ctx), expected[-1], rtol=1e-12)
