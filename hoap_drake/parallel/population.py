"""A population's rows evaluated through an executor, with what each worker builds kept there.

``map_rows(executor, build, spec, fn, X)`` splits the rows of ``X`` (S, n) into one contiguous
chunk per worker, sends each as the plain-data task ``(key, build, spec, fn, chunk)`` and
concatenates the answers in row order (arrays, or dicts of arrays, on the first axis). In the
worker, ``fn(built_once(build, spec), chunk)`` runs, where ``built_once`` builds ``build(spec)``
the first time a process sees that spec and reuses it for every later task (the spec's key is
the SHA-256 of its pickle). ``spec`` must be plain picklable data (dataclasses, arrays), never
a Drake system; ``build`` and ``fn`` are module-level functions. With a serial executor (or
``None``, or one row) nothing is split: ``fn`` runs here on the whole population.

A population's answer does not depend on the executor or the number of workers as long as
``fn`` treats rows independently (each row's answer the same whatever batch it is in); the
callers test that theirs do. Details: docs/parallel.md
"""

from __future__ import annotations

import collections
import hashlib
import pickle
from typing import Any, Callable

import numpy as np

__all__ = ["built_once", "map_rows", "spec_key"]

#: What this process has built, by (build function, spec key). Each worker has its own.
_BUILT: dict[tuple[str, str], Any] = {}
#: Keep at most this many built objects per process (the oldest go first).
_CAPACITY = 8
#: How many times this process has built each (build function, spec key).
BUILDS: collections.Counter = collections.Counter()


def spec_key(spec: Any) -> str:
    """The SHA-256 of ``spec``'s pickle: equal specs, one key."""
    return hashlib.sha256(pickle.dumps(spec, protocol=4)).hexdigest()


def built_once(build: Callable[[Any], Any], spec: Any, key: str | None = None) -> Any:
    """``build(spec)``, built the first time this process asks for that spec, then reused."""
    name = f"{build.__module__}.{build.__qualname__}"
    k = (name, key or spec_key(spec))
    if k not in _BUILT:
        while len(_BUILT) >= _CAPACITY:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[k] = build(spec)
        BUILDS[k] += 1
    return _BUILT[k]


def _run_chunk(task):
    key, build, spec, fn, rows = task
    return fn(built_once(build, spec, key), rows)


def _concatenate(parts):
    if isinstance(parts[0], dict):
        return {k: np.concatenate([p[k] for p in parts], axis=0) for k in parts[0]}
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate([p[i] for p in parts], axis=0) for i in range(len(parts[0])))
    return np.concatenate(parts, axis=0)


def map_rows(executor, build: Callable[[Any], Any], spec: Any,
             fn: Callable[[Any, np.ndarray], Any], X, *, key: str | None = None):
    """``fn(build(spec), X)`` computed over row chunks of ``X`` on ``executor``'s workers (see
    the module docstring); ``key`` is ``spec_key(spec)`` when the caller has it already."""
    X = np.asarray(X, dtype=float)
    workers = 1 if executor is None else int(executor.workers)
    if executor is None or executor.kind == "serial" or workers <= 1 or X.shape[0] <= 1:
        return fn(built_once(build, spec, key), X)
    key = key or spec_key(spec)
    chunks = np.array_split(X, min(workers, X.shape[0]), axis=0)
    return _concatenate(executor(_run_chunk, [(key, build, spec, fn, c) for c in chunks]))
