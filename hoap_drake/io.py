"""Atomic file writes: a temporary file in the same folder, then a rename.

An interrupted run never leaves a half-written result that looks whole.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np


def write_atomic(path: Path, write: Callable[[str], None], *, suffix: str = ".tmp") -> Path:
    """Calls `write(tmp)` to write a temporary file beside `path` (named with `suffix`, for
    writers that go by the extension), then renames it to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    # mkstemp makes the file private (0600); results get the usual permissions of the umask.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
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
