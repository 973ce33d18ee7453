"""Atomic file writes: a temporary file in the same folder, then a rename; and output folders.

An interrupted run never leaves a half-written result that looks whole: `check_output_dir`
refuses an output folder that cannot be written before any work starts, and `staged_dir`
gathers a run's outputs in a fresh folder beside the target, moved into place as a whole at the
end (an earlier run's folder is replaced only then).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from hoap_drake.errors import ConfigError


def write_atomic(path: Path, write: Callable[[str], None], *, suffix: str = ".tmp") -> Path:
    """Calls `write(tmp)` to write a temporary file beside `path` (named with `suffix`, for
    writers that go by the extension), then renames it to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    # mkstemp makes the file private (0600); results get the usual permissions of the umask.
    os.chmod(tmp, 0o666 & ~_umask())
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_text_atomic(path: Path, text: str) -> Path:
    """Writes `text` (UTF-8) to `path` atomically."""
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
    return write_atomic(path, write)


def write_bytes_atomic(path: Path, data: bytes) -> Path:
    """Writes `data` to `path` atomically."""
    def write(tmp):
        with open(tmp, "wb") as f:
            f.write(data)
    return write_atomic(path, write)


def write_json_atomic(path: Path, data: Any) -> Path:
    """Writes `data` as indented JSON; NaN and infinities become null (strict JSON)."""
    return write_text_atomic(path, json.dumps(_finite(data), indent=2, sort_keys=False) + "\n")


def write_npz_atomic(path: Path, **arrays: np.ndarray) -> Path:
    """Writes a compressed .npz atomically."""
    def write(tmp):
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    return write_atomic(path, write)


def save_figure_atomic(fig, path: Path) -> Path:
    """Saves a matplotlib figure (format from the suffix) atomically."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110, bbox_inches="tight"))


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def check_output_dir(path, flag: str = "--out", *, replace: bool = False) -> Path:
    """`path` if it is a folder that can be written, or can be created as one; else ConfigError
    naming `flag` and why (a file, a file among its parents, not writable). Creates nothing.

    With `replace` (the target of `staged_dir`), an existing folder must be empty or an earlier
    output (holding a ``summary.json``), and not the current folder or one above it, since it
    is replaced as a whole.
    """
    path = Path(path).expanduser()
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{flag} {path}: exists and is not a folder")
    existing = path
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{flag} {path}: {existing} is a file, not a folder")
    # os.access ignores root's override of the permissions, so try a file.
    try:
        fd, probe = tempfile.mkstemp(dir=existing, prefix=".hoap-drake-probe.")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise ConfigError(f"{flag} {path}: cannot write in {existing} "
                          f"({e.strerror or type(e).__name__}); give a writable folder") from e
    if replace and path.is_dir():
        resolved, cwd = path.resolve(), Path.cwd().resolve()
        if resolved == cwd or resolved in cwd.parents:
            raise ConfigError(f"{flag} {path}: is the current folder or holds it; the outputs "
                              "replace the folder as a whole: give a folder of its own")
        if any(path.iterdir()) and not (path / "summary.json").is_file():
            raise ConfigError(f"{flag} {path}: holds files that are not an earlier run's "
                              "outputs (no summary.json), and the outputs replace the folder as "
                              "a whole: give a new or empty folder")
    return path


@contextlib.contextmanager
def staged_dir(target, flag: str = "--out"):
    """Yields a fresh folder beside `target` to write outputs into; on leaving without an
    exception it replaces `target` (an earlier run's folder) by it as a whole, on an exception
    (or an interruption) it is removed and `target` is left as it was."""
    target = check_output_dir(target, flag, replace=True)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".partial"))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    replace_dir(tmp, target)


def replace_dir(new: Path, target: Path) -> Path:
    """Moves the folder `new` to `target` (same file system), replacing a folder there."""
    new, target = Path(new), Path(target)
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.",
                                    suffix=".old"))
        os.rmdir(old)
        os.rename(target, old)
    try:
        os.rename(new, target)
    except BaseException:
        if old is not None and not target.exists():
            os.rename(old, target)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return target


def run_summary(name: str, seed: int, *, wall_time_s: float, failure: str | None,
                metrics: dict, sim_time_s: float | None = None, plots=(), out_dir=None,
                **extra) -> dict:
    """The `summary.json` of a run (DESIGN.md): scenario, seed, times, realtime factor (when
    something was simulated), success, failure, metrics, and the plots relative to `out_dir`."""
    summary = {"scenario": name, **extra, "seed": seed}
    if sim_time_s is not None:
        summary["sim_time_s"] = sim_time_s
    summary["wall_time_s"] = wall_time_s
    if sim_time_s is not None:
        summary["realtime_factor"] = sim_time_s / wall_time_s if wall_time_s > 0 else float("inf")
    summary.update(success=failure is None, failure=failure, metrics=metrics)
    if plots:
        summary["plots"] = [str(Path(p).relative_to(out_dir)) for p in plots]
    return summary


def _finite(x):
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    return x
