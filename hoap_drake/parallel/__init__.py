"""One executor for everything that evaluates many candidates or runs many simulations.

`make_executor(kind, workers=None, scheduler=None)` returns an `Executor`:

- ``"serial"``: in this process, one task after another;
- ``"processes"``: a standard-library ``concurrent.futures.ProcessPoolExecutor`` of ``workers``
  processes, started with ``spawn`` (a forked Drake process can inherit locked threads);
- ``"dask"``: a ``dask.distributed.Client``, on a ``LocalCluster`` of ``workers`` processes with
  one thread each, or on an existing cluster by its scheduler address (``tcp://HOST:8786``;
  also Dask's own ``DASK_SCHEDULER_ADDRESS`` setting when no address is given). An address that
  does not answer within ``connect_timeout`` seconds is a one-line `ConfigError`.

An executor is

- a map-like callable, ``executor(fn, iterable) -> list`` of the results in input order, which
  ``scipy.optimize.differential_evolution(workers=executor)`` takes as it is;
- a task runner for sweeps, ``executor.submit_all(fn, tasks)``: an iterator of
  ``(index, result or exception)`` as tasks finish (a task that raises gives its exception and
  the others go on; with ``processes`` the tasks of a worker that died are retried once on a new
  pool, and Dask's scheduler reschedules them itself);
- a context manager that closes its pool or cluster.

Workers never receive Drake systems (they do not pickle): a task is plain data (an array, a
scenario name with its overrides) and a module-level function, which builds what it needs in the
worker. Results do not depend on the executor or the number of workers: each task is a pure
function of its data, and the results come back in input order.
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
