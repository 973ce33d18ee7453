"""One executor for everything that evaluates many candidates or runs many simulations.

`make_executor(kind, workers=None, scheduler=None)` returns an `Executor`: ``"serial"`` (this
process), ``"processes"`` (a spawn-started ``ProcessPoolExecutor``) or ``"dask"`` (a
``dask.distributed.Client`` on a ``LocalCluster`` of one-thread workers, or on a scheduler by
address; one that does not answer is a one-line `ConfigError`). An executor is a map-like
callable that ``scipy.optimize.differential_evolution(workers=...)`` takes as it is (results in
input order), a task runner for sweeps (``submit_all(fn, tasks)``: ``(index, result or
exception)`` as tasks finish) and a context manager. Workers get plain data, never Drake
systems; results do not depend on the executor or the number of workers.
Details: docs/parallel.md
"""

from hoap_drake.parallel.executor import (
    DEFAULT_CONNECT_TIMEOUT_S,
    EXECUTOR_KINDS,
    DaskExecutor,
    Executor,
    ProcessExecutor,
    SerialExecutor,
    make_executor,
)

__all__ = ["DEFAULT_CONNECT_TIMEOUT_S", "EXECUTOR_KINDS", "DaskExecutor", "Executor",
           "ProcessExecutor", "SerialExecutor", "make_executor"]
