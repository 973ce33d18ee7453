"""A pluggable ``map`` for the tuning runs, the experiment's simulations and the sweep.

Anything with the signature of the builtin ``map(fn, iterable) -> iterable of results, in
order`` will do:

- ``"serial"``: the builtin ``map`` (one process);
- ``"process"``: ``ProcessMap(workers)``, a ``concurrent.futures.ProcessPoolExecutor`` started
  with the ``spawn`` method (a forked Drake process can inherit locked threads);
- a distributed executor, passed as the callable itself, e.g. with Dask
  ``lambda fn, xs: client.gather(client.map(fn, list(xs)))`` or with Ray
  ``lambda fn, xs: ray.get([ray.remote(fn).remote(x) for x in xs])``. The tasks are plain
  picklable dataclasses and the functions module-level, so they travel as they are.

``progress_map`` adds a tqdm bar (unless quiet).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from typing import Callable, Iterable

from tqdm import tqdm

from hoap_drake.errors import ConfigError

__all__ = ["MAP_KINDS", "ProcessMap", "make_map", "progress_map"]

MAP_KINDS = ("serial", "process")


class ProcessMap:
    """``map`` over a pool of ``workers`` processes (``spawn``), results in input order."""

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or os.cpu_count() or 1)
        if self.workers < 1:
            raise ConfigError(f"workers: expected a positive number of processes, got {workers}")

    def __call__(self, fn: Callable, iterable: Iterable):
        items = list(iterable)
        if not items:
            return
        workers = min(self.workers, len(items))
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers,
                                                    mp_context=context) as pool:
            yield from pool.map(fn, items)


def make_map(kind, workers: int | None = None) -> Callable:
    """``"serial"`` -> builtin ``map``; ``"process"`` -> ``ProcessMap(workers)``; a callable is
    returned as it is (a distributed executor's map)."""
    if callable(kind):
        return kind
    if kind == "serial":
        return map
    if kind == "process":
        if workers is not None and workers <= 1:
            return map
        return ProcessMap(workers)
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
