"""Preparation: work a task does before its diagram exists, cached on disk by its inputs.

`PrepareContext` is what the runner hands a task's ``prepare``: `cached(kind, inputs, compute)`
returns ``compute()``'s result, stored under ``CACHE_DIR/kind/HASH.pickle`` where HASH is the
SHA-256 of the inputs (any YAML-able description: configs, seeds, data-file contents via
`hash_files`) and of the package's own source (so a code change never reuses a stale result);
`simulate(scenario)` runs another scenario to its end (e.g. the recorded stand-up replayed to
identify the 3-link model) without the task importing the runner. The cache folder is
``$HOAP_DRAKE_CACHE``, else ``$XDG_CACHE_HOME/hoap_drake`` (``~/.cache/hoap_drake``); a context
made with ``cache_dir=None`` computes everything afresh.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
import os
import pickle
from pathlib import Path
from typing import Any, Callable

from hoap_drake.io import write_bytes_atomic

log = logging.getLogger(__name__)

PACKAGE_DIR = Path(__file__).resolve().parents[1]


def default_cache_dir() -> Path:
    """``$HOAP_DRAKE_CACHE``, else ``$XDG_CACHE_HOME/hoap_drake``, else ``~/.cache/hoap_drake``."""
    if os.environ.get("HOAP_DRAKE_CACHE"):
        return Path(os.environ["HOAP_DRAKE_CACHE"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "hoap_drake"


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """SHA-256 of the package's Python sources (paths and contents)."""
    h = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        h.update(str(path.relative_to(PACKAGE_DIR)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def hash_files(folder) -> str | None:
    """SHA-256 of every file under `folder` (relative paths and contents), None for None."""
    if folder is None:
        return None
    folder = Path(folder)
    h = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(str(path.relative_to(folder)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def inputs_hash(inputs: Any) -> str:
    """SHA-256 of the inputs' JSON text (keys sorted; other objects by their repr) and the
    package's sources."""
    text = json.dumps(inputs, sort_keys=True, default=repr)
    return hashlib.sha256((text + source_hash()).encode()).hexdigest()


@dataclasses.dataclass
class PrepareContext:
    """What a task's ``prepare`` may use (module docstring).

    Attributes:
      simulate: runs a scenario to its end; returns (handles, logs, failure or None).
      load_scenario: loads and validates a scenario by shipped name or path (for tasks that
        reference another scenario, `references`).
      cache_dir: the cache folder, or None for no caching.
      quiet: no progress output.
    """

    simulate: Callable
    load_scenario: Callable | None = None
    cache_dir: Path | None = dataclasses.field(default_factory=default_cache_dir)
    quiet: bool = True

    def cached(self, kind: str, inputs: Any, compute: Callable[[], Any]) -> Any:
        """``compute()``, or its stored result for the same `kind` and `inputs`; either is
        announced on the ``hoap_drake.progress`` logger (the CLI's phase lines)."""
        progress = logging.getLogger("hoap_drake.progress")
        if self.cache_dir is None:
            progress.info("%s: computing (no cache)", kind.replace("_", " "))
            return compute()
        key = inputs_hash(inputs)
        path = Path(self.cache_dir) / kind / f"{key}.pickle"
        if path.is_file():
            try:
                with path.open("rb") as f:
                    value = pickle.load(f)
                log.info("%s: reused %s", kind, path)
                progress.info("%s: from the cache", kind.replace("_", " "))
                return value
            except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as e:
                log.warning("%s: ignoring the unreadable cache file %s (%s)", kind, path, e)
        progress.info("%s: computing (not in the cache yet; kept for the next run)",
                      kind.replace("_", " "))
        value = compute()
        try:
            write_bytes_atomic(path, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError as e:
            log.warning("%s: could not write the cache file %s (%s); going on without it",
                        kind, path, e)
        return value
