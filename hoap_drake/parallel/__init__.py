"""One executor for everything that evaluates many candidates or runs many simulations.

`make_executor(kind, workers=None, scheduler=None)` returns an `Executor`: ``"serial"`` (this
process), ``"processes"`` (a spawn-started ``ProcessPoolExecutor``) or ``"dask"`` (a
``dask.distributed.Client`` on a ``LocalCluster`` of one-thread workers, or on a scheduler by
address; one that does not answer is a one-line `ConfigError`). An executor is a map-like
callable that ``scipy.optimize.differential_evolution(workers=...)`` takes as it is (results in
input order), a task runner for sweeps (``submit_all(fn, tasks)``: ``(index, result or
exception)`` as tasks finish) and a context manager. Workers get plain data, never Drake
systems; results do not depend on the executor or the number of workers. `map_rows` splits a
population's rows over the workers, each building what it needs once (`built_once`).
Details: docs/parallel.md
"""

from hoap_drake.parallel.executor import (
    DEFAULT_CONNECT_TIMEOUT_S,
    EXECUTOR_KINDS,
    DaskExecutor,
    Executor,
    ProcessExecutor,
    SerialExecutor,
    add_executor_arguments,
    executor_from_args,
    make_executor,
)
from hoap_drake.parallel.population import built_once, map_rows, spec_key

__all__ = ["DEFAULT_CONNECT_TIMEOUT_S", "EXECUTOR_KINDS", "DaskExecutor", "Executor",
           "ProcessExecutor", "SerialExecutor", "add_executor_arguments", "built_once",
           "executor_from_args", "make_executor", "map_rows", "spec_key"]
