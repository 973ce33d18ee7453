"""The one executor: serial, processes and a 2-worker Dask LocalCluster give identical results
(a seeded Differential Evolution through scipy's ``workers=``, a mapped function), tasks that
raise, bad input. The functions sent to workers are importable ones (scipy's, math's): a test
module is not importable in a worker under pytest's importlib mode."""

import math
import time

import numpy as np
import pytest
from scipy.optimize import differential_evolution, rosen

from hoap_drake.control.parallel import DaskMap, make_map, progress_map
from hoap_drake.errors import ConfigError
from hoap_drake.parallel import EXECUTOR_KINDS, make_executor


@pytest.fixture(scope="module")
def executors():
    """One executor of each kind, 2 workers each, started once for the module."""
    started = {kind: make_executor(kind, 2) for kind in EXECUTOR_KINDS}
    yield started
    for executor in started.values():
        executor.close()


def _de(workers):
    return differential_evolution(rosen, [(-2.0, 2.0)] * 3, seed=7, maxiter=25, popsize=6,
                                  updating="deferred", polish=False, workers=workers)


def test_de_is_identical_whichever_executor(executors):
    results = {kind: _de(ex) for kind, ex in executors.items()}
    reference = _de(map)   # scipy's own map-like route, in this process
    for kind, r in results.items():
        assert np.array_equal(r.x, reference.x), kind
        assert r.fun == reference.fun, kind
        assert r.nfev == reference.nfev, kind


def test_map_keeps_order_and_values(executors):
    xs = [float(v) for v in range(40)]
    expected = [math.sqrt(x) for x in xs]
    for kind, ex in executors.items():
        assert ex(math.sqrt, xs) == expected, kind
        assert ex(math.sqrt, []) == [], kind


def test_submit_all_records_errors_and_goes_on(executors):
    tasks = [4.0, -1.0, 9.0, 16.0]
    for kind, ex in executors.items():
        out = dict(ex.submit_all(math.sqrt, tasks))
        assert sorted(out) == [0, 1, 2, 3], kind
        assert [out[0], out[2], out[3]] == [2.0, 3.0, 4.0], kind
        assert isinstance(out[1], ValueError), kind


def test_a_raising_map_raises(executors):
    for kind, ex in executors.items():
        with pytest.raises(ValueError):
            ex(math.sqrt, [1.0, -1.0])


def test_control_dask_map_matches_serial(executors):
    xs = [1.0, 4.0, 9.0, 16.0]
    with DaskMap(2) as mapper:
        assert progress_map(mapper, math.sqrt, xs, desc="t") == [1.0, 2.0, 3.0, 4.0]
        assert list(mapper(math.sqrt, xs[:2])) == [1.0, 2.0]   # the cluster is reused
    assert isinstance(make_map("dask", 2), DaskMap)


def test_bad_input_is_one_line():
    with pytest.raises(ConfigError, match="executor 'threads' is not one of"):
        make_executor("threads")
    with pytest.raises(ConfigError, match="workers"):
        make_executor("processes", 0)
    with pytest.raises(ConfigError, match="needs the dask executor"):
        make_executor("serial", scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ConfigError, match="needs map 'dask'"):
        make_map("process", 2, scheduler="tcp://127.0.0.1:8786")


def test_unreachable_scheduler_fails_fast():
    start = time.perf_counter()
    with pytest.raises(ConfigError, match="no scheduler answered at tcp://127.0.0.1:9") as e:
        make_executor("dask", scheduler="tcp://127.0.0.1:9", connect_timeout=2.0)
    assert "\n" not in str(e.value)
    assert time.perf_counter() - start < 10.0
