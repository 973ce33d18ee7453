"""A pluggable ``map`` for the tuning runs, the experiment's simulations and the sweep, through
the project's one executor (`hoap_drake.parallel`).

Anything with the signature of the builtin ``map(fn, iterable) -> iterable of results, in
order`` will do:

- ``"serial"``: the builtin ``map`` (one process);
- ``"process"``: ``ProcessMap(workers)``, a ``processes`` executor (a standard-library
  ``ProcessPoolExecutor`` started with ``spawn``: a forked Drake process can inherit locked
  threads) for the length of each call;
- ``"dask"``: ``DaskMap(workers, scheduler)``, a ``dask`` executor (a ``LocalCluster`` of
  ``workers`` single-threaded processes, or the cluster at ``scheduler``; Dask's own
  ``DASK_SCHEDULER_ADDRESS`` is read when none is given), started at the first call and kept
  for the next ones until `DaskMap.close` or until the map is garbage-collected;
- any other map-like callable, passed as it is. The tasks are plain picklable dataclasses and
  the functions module-level, so they travel as they are.

Results come back in input order whichever map, and do not depend on it. ``progress_map`` adds
a tqdm bar (unless quiet), advancing as the results arrive.
"""

from __future__ import annotations

import weakref
from typing import Callable, Iterable

from tqdm import tqdm

from hoap_drake.errors import ConfigError
from hoap_drake.parallel import Executor, make_executor

__all__ = ["MAP_KINDS", "DaskMap", "ProcessMap", "make_map", "progress_map"]

MAP_KINDS = ("serial", "process", "dask")


def _in_order(executor: Executor, fn: Callable, items: list):
    """``executor.submit_all`` results yielded in input order as soon as each is available;
    a task's exception is raised when its turn comes (as ``map`` would)."""
    done = {}
    next_index = 0
    for i, result in executor.submit_all(fn, items):
        done[i] = result
        while next_index in done:
            r = done.pop(next_index)
            next_index += 1
            if isinstance(r, BaseException):
                raise r
            yield r


class ProcessMap:
    """``map`` over a pool of ``workers`` processes (``spawn``), results in input order; the
    pool lives for one call."""

    def __init__(self, workers: int | None = None):
        if workers is not None and workers < 1:
            raise ConfigError(f"workers: expected a positive number of processes, got {workers}")
        self.workers = workers

    def __call__(self, fn: Callable, iterable: Iterable):
        items = list(iterable)
        if not items:
            return
        workers = min(self.workers, len(items)) if self.workers else None
        with make_executor("processes", workers) as executor:
            yield from _in_order(executor, fn, items)


class DaskMap:
    """``map`` on a Dask cluster (a ``LocalCluster`` of ``workers`` processes, or the one at
    ``scheduler``), results in input order; the cluster starts at the first call and stays up
    for the next ones until `close` (also called when the map is garbage-collected)."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None):
        if workers is not None and workers < 1:
            raise ConfigError(f"workers: expected a positive number of processes, got {workers}")
        self.workers = workers
        self.scheduler = scheduler
        self._executor = None
        self._finalizer = None

    def _get_executor(self) -> Executor:
        if self._executor is None:
            self._executor = make_executor("dask", self.workers, self.scheduler)
            self._finalizer = weakref.finalize(self, self._executor.close)
        return self._executor

    def __call__(self, fn: Callable, iterable: Iterable):
        items = list(iterable)
        if not items:
            return
        yield from _in_order(self._get_executor(), fn, items)

    def close(self) -> None:
        if self._finalizer is not None:
            self._finalizer()
        self._executor = None
        self._finalizer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_map(kind, workers: int | None = None, scheduler: str | None = None) -> Callable:
    """``"serial"`` -> builtin ``map``; ``"process"`` -> ``ProcessMap(workers)`` (``map`` for
    one worker); ``"dask"`` -> ``DaskMap(workers, scheduler)``; a callable is returned as it is
    (another distributed executor's map)."""
    if callable(kind):
        return kind
    if scheduler is not None and kind != "dask":
        raise ConfigError(f"a scheduler address ({scheduler}) needs map 'dask', not {kind!r}")
    if kind == "serial":
        return map
    if kind == "process":
        if workers is not None and workers <= 1:
            return map
        return ProcessMap(workers)
    if kind == "dask":
        return DaskMap(workers, scheduler)
    raise ConfigError(f"map {kind!r} is not one of {', '.join(MAP_KINDS)} (or pass a callable)")


def progress_map(mapper: Callable, fn: Callable, items: list, *, desc: str,
                 quiet: bool = True) -> list:
    """``list(mapper(fn, items))`` with a tqdm bar unless ``quiet``."""
    results = []
    with tqdm(total=len(items), desc=desc, disable=quiet, leave=False) as bar:
        for r in mapper(fn, items):
            results.append(r)
            bar.update(1)
    return results
