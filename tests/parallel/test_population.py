"""Populations evaluated on an executor's workers (hoap_drake.parallel.population): the stand-up
learning's DE and the identification give the same answer bit for bit on a 2-worker Dask
LocalCluster, on 2 processes and serially; each worker builds its evaluator once."""

import numpy as np
import pytest

from hoap_drake.learning.demos.chain import chain_zmp
from hoap_drake.learning.standup.identification import identify_chain
from hoap_drake.learning.standup.problems import RobotStandup, StandupEvaluator
from hoap_drake.learning.standup.standup import hypothesis_test, solve_imitation, \
    solve_innovation
from hoap_drake.parallel import make_executor
from hoap_drake.parallel.population import _BUILT, built_once, map_rows, spec_key
from hoap_drake.robot.reduced import HOAP3_TRIPLE_PENDULUM


@pytest.fixture(scope="module")
def dask2():
    with make_executor("dask", 2) as ex:
        yield ex


@pytest.fixture(scope="module")
def template_T():
    from hoap_drake.bench.standup import _template

    return _template().T_poly


def _robust():
    # The robust setup's shape: the reward on one model, the constraints on two.
    return RobotStandup(constraint_models=(HOAP3_TRIPLE_PENDULUM,))


def test_rows_are_independent_of_the_batch():
    # What makes the answer independent of the chunking: a row's simulation is the same
    # whatever population it is in.
    ev = StandupEvaluator(_robust())
    lo, hi = ev.robot.via_box()
    X = lo + np.random.default_rng(3).random((2, 3)) * (hi - lo)
    whole = ev._evaluate(X)
    for k, v in whole.items():
        rows = np.concatenate([ev._evaluate(X[i:i + 1])[k] for i in range(len(X))])
        np.testing.assert_array_equal(v, rows, err_msg=k)


def test_standup_de_is_identical_on_dask_processes_and_serial(dask2, template_T):
    def learn(executor):
        ev = StandupEvaluator(_robust(), executor=executor)
        im = solve_imitation(ev, template_T, budget=(6, 2), seed=5)
        if executor is not None and executor.kind == "processes":
            return (im,)   # the innovation's program once is enough (on Dask)
        return im, solve_innovation(ev, im, budget=(6, 2), seed=5)

    serial = learn(None)
    with make_executor("processes", 2) as procs:
        for executor in (dask2, procs):
            other = learn(executor)
            for a, b in zip(serial, other):
                np.testing.assert_array_equal(a.q_via, b.q_via)
                assert a.cost == b.cost and a.de_evaluations == b.de_evaluations
                np.testing.assert_array_equal(a.motion["r"], b.motion["r"])


def test_hypothesis_runs_are_identical_on_dask_and_serial(dask2):
    from hoap_drake.bench.standup import _template

    template = _template()
    kw = dict(runs=3, budget=(6, 2), seed=4, spread_deg=6.0)
    a = hypothesis_test(template, RobotStandup(), **kw)
    b = hypothesis_test(template, RobotStandup(), executor=dask2, **kw)
    assert a.runs == b.runs == 3 and a.failures == b.failures
    for pa, pb in zip(a.postures, b.postures):
        for u, v in zip(pa, pb):
            np.testing.assert_array_equal(u, v)
    np.testing.assert_array_equal(a.T_robot, b.T_robot)
    assert a.robot_e == b.robot_e


def test_identification_is_identical_on_dask_and_serial(dask2):
    t = np.linspace(0.0, 2.0, 201)
    s = 0.5 - 0.5 * np.cos(np.pi * t / 2.0)
    q = np.column_stack([0.3 * s, 1.4 - 1.4 * s, 0.6 - 0.5 * s])
    true = HOAP3_TRIPLE_PENDULUM
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    zmp = chain_zmp(np.asarray(true.lengths)[None, None], np.asarray(true.masses)[None, None],
                    q[None], qd[None], qdd[None])[0]
    a = identify_chain(t, q, zmp, seed=2, population_size=8, max_generations=6)
    b = identify_chain(t, q, zmp, seed=2, population_size=8, max_generations=6, executor=dask2)
    assert a.params == b.params and a.zmp_mae_m == b.zmp_mae_m
    assert a.de_evaluations == b.de_evaluations


def _count_builds(spec):
    _BUILT_COUNT.append(spec)
    return {"spec": spec}


_BUILT_COUNT = []


def _ask(built, rows):
    return rows * built["spec"]


def test_a_spec_is_built_once_per_process_and_reused():
    _BUILT.clear()
    _BUILT_COUNT.clear()
    X = np.arange(6.0).reshape(3, 2)
    for _ in range(3):
        np.testing.assert_array_equal(map_rows(None, _count_builds, 2.0, _ask, X), 2.0 * X)
    assert _BUILT_COUNT == [2.0]
    built_once(_count_builds, 3.0)
    assert _BUILT_COUNT == [2.0, 3.0]
    assert spec_key((1, np.zeros(2))) == spec_key((1, np.zeros(2))) != spec_key((1, np.ones(2)))


def test_workers_build_once_across_tasks(dask2):
    # Each worker reports how many evaluators it has built after several populations.
    ev = StandupEvaluator(RobotStandup(), executor=dask2)
    lo, hi = ev.robot.via_box()
    rng = np.random.default_rng(0)
    for _ in range(3):
        ev.evaluate(lo + rng.random((4, 3)) * (hi - lo))
    key = spec_key((ev.robot, ev.spec))
    counts = dask2.client.run(_builds_of, key)
    assert len(counts) == 2 and all(c == 1 for c in counts.values()), counts


def _builds_of(key):
    from hoap_drake.parallel.population import BUILDS

    return sum(n for (name, k), n in BUILDS.items() if k == key)
