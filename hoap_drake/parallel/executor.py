"""The executors behind `make_executor` (see the package docstring)."""

from __future__ import annotations

import concurrent.futures
import logging
import multiprocessing
import os
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterable, Iterator

from hoap_drake.errors import ConfigError

__all__ = ["DEFAULT_CONNECT_TIMEOUT_S", "EXECUTOR_KINDS", "DaskExecutor", "Executor",
           "ProcessExecutor", "SerialExecutor", "add_executor_arguments", "executor_from_args",
           "make_executor"]

#: The executor kinds, as config and CLI spell them.
EXECUTOR_KINDS = ("serial", "processes", "dask")

#: How long a scheduler address may take to answer, s.
DEFAULT_CONNECT_TIMEOUT_S = 5.0


class Executor:
    """The interface: ``executor(fn, iterable) -> list`` (in order), ``submit_all(fn, tasks)``
    (``(index, result or exception)`` as they finish), ``close()``, a context manager.
    ``kind`` and ``workers`` (how many tasks run at once) describe it."""

    kind = "serial"
    workers = 1

    def __call__(self, fn: Callable, iterable: Iterable) -> list:
        raise NotImplementedError

    def submit_all(self, fn: Callable, tasks: Iterable) -> Iterator[tuple[int, Any]]:
        raise NotImplementedError

    def close(self) -> None:
        """Releases the pool or cluster (idempotent)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(kind={self.kind!r}, workers={self.workers})"


class SerialExecutor(Executor):
    """Every task in this process, in order."""

    def __call__(self, fn, iterable):
        return [fn(x) for x in iterable]

    def submit_all(self, fn, tasks):
        for i, task in enumerate(tasks):
            try:
                result = fn(task)
            except Exception as e:  # recorded, and the sweep goes on
                result = e
            yield i, result


class ProcessExecutor(Executor):
    """A ``ProcessPoolExecutor`` of ``workers`` processes (``spawn``), kept until `close`."""

    kind = "processes"

    def __init__(self, workers: int):
        self.workers = workers
        self._context = multiprocessing.get_context("spawn")
        self._pool = None

    def _get_pool(self):
        if self._pool is None:
            self._pool = concurrent.futures.ProcessPoolExecutor(max_workers=self.workers,
                                                                mp_context=self._context)
        return self._pool

    def __call__(self, fn, iterable):
        items = list(iterable)
        if not items:
            return []
        return list(self._get_pool().map(fn, items))

    def submit_all(self, fn, tasks):
        items = list(tasks)
        pending = list(range(len(items)))
        for attempt in range(2):
            pool = self._get_pool()
            futures = {pool.submit(fn, items[i]): i for i in pending}
            broken = []
            for future in concurrent.futures.as_completed(futures):
                i = futures[future]
                error = future.exception()
                if isinstance(error, BrokenProcessPool) and attempt == 0:
                    broken.append(i)  # a worker died: once more on a fresh pool
                    continue
                yield i, (future.result() if error is None else error)
            if not broken:
                return
            self._shutdown()
            pending = sorted(broken)

    def _shutdown(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def close(self):
        self._shutdown()


class DaskExecutor(Executor):
    """A ``dask.distributed.Client`` on a new ``LocalCluster`` (``workers`` processes, one
    thread each) or on the scheduler at ``scheduler``."""

    kind = "dask"

    def __init__(self, workers: int | None, scheduler: str | None,
                 connect_timeout: float = DEFAULT_CONNECT_TIMEOUT_S):
        try:
            import dask
            from dask.distributed import Client, LocalCluster
        except ImportError as e:  # pragma: no cover - a dependency of the package
            raise ConfigError(f"executor dask: dask.distributed is not installed ({e}); "
                              "pip install 'dask[distributed]'") from e
        self.cluster = None
        self.scheduler = scheduler or dask.config.get("scheduler-address", None)
        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout=f"{connect_timeout}s",
                                     set_as_default=False)
            except (OSError, TimeoutError) as e:
                raise ConfigError(f"executor dask: no scheduler answered at {self.scheduler} "
                                  f"within {connect_timeout:g} s (start one with `dask "
                                  f"scheduler`, or leave --scheduler out for a local cluster)"
                                  ) from e
            self.workers = max(1, sum(w.get("nthreads", 1) for w in
                                      self.client.scheduler_info()["workers"].values()))
        else:
            self.workers = workers
            # The scheduler runs in this process: its INFO lines (start, workers, close) are
            # noise in a sweep's output; restored by close().
            self._logger = logging.getLogger("distributed")
            self._old_level = self._logger.level
            self._logger.setLevel(logging.ERROR)
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, dashboard_address=":0",
                                        silence_logs=logging.CRITICAL)  # task errors are ours to report
            self.client = Client(self.cluster, set_as_default=False)

    def __call__(self, fn, iterable):
        items = list(iterable)
        if not items:
            return []
        futures = self.client.map(fn, items, pure=False)
        try:
            return self.client.gather(futures)
        finally:
            for f in futures:
                f.release()

    def submit_all(self, fn, tasks):
        from dask.distributed import as_completed

        items = list(tasks)
        if not items:
            return
        futures = self.client.map(fn, items, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for future in as_completed(futures, loop=self.client.loop):
            i = index[future.key]
            if future.status == "error":
                result = future.exception()
            else:
                result = future.result()
            future.release()
            yield i, result

    def close(self):
        if getattr(self, "client", None) is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None
            self._logger.setLevel(self._old_level)


def make_executor(kind: str, workers: int | None = None, scheduler: str | None = None, *,
                  connect_timeout: float = DEFAULT_CONNECT_TIMEOUT_S) -> Executor:
    """An executor of `kind` (`EXECUTOR_KINDS`): `workers` processes (default: the CPU
    count; 1 for serial), `scheduler` an existing Dask cluster's address (dask only)."""
    if kind not in EXECUTOR_KINDS:
        raise ConfigError(f"executor {kind!r} is not one of {', '.join(EXECUTOR_KINDS)}")
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"workers: expected a positive number of processes, got "
                              f"{workers!r}")
    if scheduler is not None and kind != "dask":
        raise ConfigError(f"a scheduler address ({scheduler}) needs the dask executor, "
                          f"not {kind}")
    if scheduler is not None and not str(scheduler).strip():
        raise ConfigError("scheduler: expected an address such as tcp://HOST:8786")
    if kind == "serial":
        return SerialExecutor()
    n = workers or os.cpu_count() or 1
    if kind == "processes":
        return ProcessExecutor(n)
    return DaskExecutor(n, scheduler, connect_timeout)


def add_executor_arguments(parser, what: str = "the work") -> None:
    """``--executor``, ``--workers``, ``--scheduler`` on an argparse parser (one spelling for
    every command that evaluates many candidates or runs many simulations)."""
    parser.add_argument("--executor", choices=EXECUTOR_KINDS,
                        help=f"where to run {what} (default: serial; dask with --scheduler)")
    parser.add_argument("--workers", type=int,
                        help="processes (processes, dask's LocalCluster; default: the CPUs)")
    parser.add_argument("--scheduler", metavar="ADDR",
                        help="an existing Dask cluster's scheduler, e.g. tcp://HOST:8786")


def executor_from_args(args) -> Executor:
    """The executor `add_executor_arguments`' options name (a context manager)."""
    scheduler = getattr(args, "scheduler", None)
    kind = getattr(args, "executor", None) or ("dask" if scheduler else "serial")
    return make_executor(kind, getattr(args, "workers", None), scheduler)
