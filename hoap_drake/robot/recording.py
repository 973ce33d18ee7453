"""The real HOAP-3 stand-up recording (thesis 3.4.1, table 3.1, fig. 3.4) and its derivatives.

The recording lives outside the repository (see ``/work/shared/data/hoap3-standup/README.md``):
``SHARED_STANDUP_DIR`` points at ``<repo>/../shared/data/hoap3-standup`` unless the
environment variable ``HOAP_DRAKE_STANDUP_DIR`` names another folder.

Files read
----------
- ``levantate_sinRs.csv``: ``;``-separated integers, 25 columns; column 1 is the sample period
  (ms), columns 2-25 encoder counts (209 counts per degree).
- ``ZMP_left_leg``, ``ZMP_right_leg``: three whitespace-separated numbers per line; column 2
  is the sagittal ZMP of that foot, mm from the ankle axis.

Values beyond a full turn of counts (75,240) or 1 m of ZMP are refused as corrupt.

Derivations and findings: docs/chapter2.md#stand-up-recording
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import make_smoothing_spline

from hoap_drake.errors import DataError

__all__ = [
    "SHARED_STANDUP_DIR",
    "STANDUP_ENV_VAR",
    "COUNTS_PER_DEGREE",
    "Hoap3StandupRecording",
    "shared_standup_dir",
    "load_hoap3_standup",
    "encoder_counts_to_sagittal_angles",
    "smooth_derivatives",
]

#: Environment variable that overrides the recording's folder.
STANDUP_ENV_VAR = "HOAP_DRAKE_STANDUP_DIR"
#: Encoder resolution of HOAP-3's joints.
COUNTS_PER_DEGREE = 209

_JOINTS_FILE = "levantate_sinRs.csv"
_ZMP_LEFT_FILE = "ZMP_left_leg"
_ZMP_RIGHT_FILE = "ZMP_right_leg"
_JOINTS_COLUMNS = 25
_ZMP_COLUMNS = 3
#: Plausibility limits: an encoder count (or the period in ms) within one full turn, a foot's
#: ZMP within 1 m of its ankle.
_MAX_COUNTS = 360 * COUNTS_PER_DEGREE
_MAX_ZMP_MM = 1000.0

_REPO_ROOT = Path(__file__).resolve().parents[2]


def shared_standup_dir() -> Path:
    """Folder of the stand-up recording: ``$HOAP_DRAKE_STANDUP_DIR`` if set, else
    ``<repo>/../shared/data/hoap3-standup`` (read at each call)."""
    override = os.environ.get(STANDUP_ENV_VAR)
    if override:
        return Path(override).expanduser()
    return (_REPO_ROOT.parent / "shared" / "data" / "hoap3-standup").resolve()


#: The folder as found at import time (see ``shared_standup_dir`` for the rule).
SHARED_STANDUP_DIR = shared_standup_dir()


@dataclass(frozen=True, eq=False)
class Hoap3StandupRecording:
    """One stand-up of the real HOAP-3, sampled every ``period`` seconds.

    Attributes:
        t: (N,) sample times in s, starting at 0.
        q: (N, 3) absolute sagittal link angles from the vertical (ankle-knee, knee-hip,
            hip-chest links), rad, in the convention of thesis eq. 2.20-2.29.
        zmp_measured: (N,) sagittal ZMP in m from the ankle axis, the mean of both feet.
        period: sample period in s.
        counts: (N, 24) raw encoder counts (file columns 2-25).
        zmp_left: (N,) left foot's sagittal ZMP in m.
        zmp_right: (N,) right foot's sagittal ZMP in m.
        folder: where the files were read.
    """

    t: np.ndarray
    q: np.ndarray
    zmp_measured: np.ndarray
    period: float
    counts: np.ndarray
    zmp_left: np.ndarray
    zmp_right: np.ndarray
    folder: Path


def encoder_counts_to_sagittal_angles(c5, c6, c7) -> np.ndarray:
    """Absolute 3-link angles (rad) from encoder columns 5, 6, 7 (1-based) of the recording.

    ``q1 = -c7 k``, ``q2 = (-c6 - c7) k``, ``q3 = (c5 - c6 - c7) k`` with ``k = pi / 180 /
    209`` (the recording's own conversion). Returns ``(N, 3)``.
    """
    c5, c6, c7 = (np.asarray(c, dtype=float) for c in (c5, c6, c7))
    if not (c5.shape == c6.shape == c7.shape) or c5.ndim != 1:
        raise DataError(
            f"encoder columns: expected three 1-D arrays of one length, got shapes "
            f"{c5.shape}, {c6.shape}, {c7.shape}"
        )
    k = math.pi / 180.0 / COUNTS_PER_DEGREE
    return np.stack([-c7 * k, (-c6 - c7) * k, (c5 - c6 - c7) * k], axis=1)


def _read_rows(path: Path, columns: int, separator: str | None, kind: type, what: str,
               limit: float, unit: str):
    """The rows of a recording file, each `columns` values of `kind`, |value| <= `limit`."""
    if not path.is_file():
        raise DataError(
            f"{path}: file not found ({what}); put the HOAP-3 stand-up recording there or set "
            f"{STANDUP_ENV_VAR} to its folder"
        )
    rows = []
    with path.open("r", encoding="utf-8", errors="replace") as handle:
        for number, line in enumerate(handle, start=1):
            text = line.strip()
            if not text:
                continue
            fields = text.split(separator) if separator else text.split()
            if len(fields) != columns:
                raise DataError(
                    f"{path}, line {number}: expected {columns} "
                    f"{'integer' if kind is int else 'numeric'} fields, got {len(fields)}; "
                    f"the file is truncated or not the stand-up recording"
                )
            try:
                values = [kind(f) for f in fields]
            except ValueError:
                bad = next(f for f in fields if not _parses(kind, f))
                raise DataError(
                    f"{path}, line {number}: field {bad!r} is not "
                    f"{'an integer' if kind is int else 'a number'}; fix or re-export the file"
                ) from None
            if kind is float and not all(math.isfinite(v) for v in values):
                raise DataError(
                    f"{path}, line {number}: non-finite value (NaN or inf); fix or re-export "
                    f"the file"
                )
            big = next((f for f, v in zip(fields, values) if abs(v) > limit), None)
            if big is not None:
                raise DataError(
                    f"{path}, line {number}: field {big!r} is beyond +-{limit:g} ({unit}); "
                    f"the file is corrupt or not the stand-up recording"
                )
            rows.append(values)
    if not rows:
        raise DataError(f"{path}: the file is empty; expected one sample per line ({what})")
    return np.asarray(rows, dtype=float if kind is float else np.int64)


def _parses(kind, text) -> bool:
    try:
        kind(text)
    except ValueError:
        return False
    return True


def load_hoap3_standup(folder: str | os.PathLike | None = None) -> Hoap3StandupRecording:
    """Load the real stand-up recording from ``folder`` (default: ``shared_standup_dir()``).

    Raises ``DataError`` naming the file (and line) if a file is missing or malformed, if the
    files disagree in length, or if the sample period is not constant and positive.
    """
    root = Path(folder).expanduser() if folder is not None else shared_standup_dir()
    if not root.is_dir():
        raise DataError(
            f"{root}: folder of the HOAP-3 stand-up recording not found; pass its path or set "
            f"{STANDUP_ENV_VAR}"
        )
    joints = _read_rows(root / _JOINTS_FILE, _JOINTS_COLUMNS, ";", int, "joint encoder counts",
                        _MAX_COUNTS, "a full turn of encoder counts, or ms")
    left = _read_rows(root / _ZMP_LEFT_FILE, _ZMP_COLUMNS, None, float, "left foot ZMP",
                      _MAX_ZMP_MM, "mm")
    right = _read_rows(root / _ZMP_RIGHT_FILE, _ZMP_COLUMNS, None, float, "right foot ZMP",
                       _MAX_ZMP_MM, "mm")
    n = joints.shape[0]
    for name, rows in ((_ZMP_LEFT_FILE, left), (_ZMP_RIGHT_FILE, right)):
        if rows.shape[0] != n:
            raise DataError(
                f"{root / name}: {rows.shape[0]} samples, but {_JOINTS_FILE} has {n}; the files "
                f"must come from one recording, sample for sample"
            )
    period_ms = joints[:, 0]
    if period_ms[0] <= 0:
        raise DataError(
            f"{root / _JOINTS_FILE}, line 1: sample period {period_ms[0]} ms must be positive"
        )
    changed = np.flatnonzero(period_ms != period_ms[0])
    if changed.size:
        raise DataError(
            f"{root / _JOINTS_FILE}, line {changed[0] + 1}: sample period "
            f"{period_ms[changed[0]]} ms differs from {period_ms[0]} ms on line 1; the loader "
            f"expects a constant period"
        )
    period = float(period_ms[0]) / 1000.0
    t = np.arange(n) * period
    q = encoder_counts_to_sagittal_angles(joints[:, 4], joints[:, 5], joints[:, 6])
    zmp_left = left[:, 1] / 1000.0
    zmp_right = right[:, 1] / 1000.0
    return Hoap3StandupRecording(
        t=t,
        q=q,
        zmp_measured=0.5 * (zmp_left + zmp_right),
        period=period,
        counts=joints[:, 1:].copy(),
        zmp_left=zmp_left,
        zmp_right=zmp_right,
        folder=root,
    )


def smooth_derivatives(t, q, *, cutoff_hz: float = 5.0):
    """Smoothed ``(q, qd, qdd)`` of sampled joint angles by a cubic smoothing spline.

    Each column of ``q`` (``(N,)`` or ``(N, k)``, rad) gets its own
    ``scipy.interpolate.make_smoothing_spline`` with ``lam = 1 / (h (2 pi f_c)^4)`` (half
    amplitude at ``f_c = cutoff_hz``, default 5 Hz; h the mean sample spacing). ``qdd`` is pulled
    to zero at the first and last samples (natural end conditions, fading over about 0.3 s at
    5 Hz). Why and how the cutoff was chosen: docs/chapter2.md#smoothed-derivatives.

    Returns arrays of the shape of ``q``: the smoothed angles, rad/s and rad/s^2.
    """
    t = np.asarray(t, dtype=float)
    values = np.asarray(q, dtype=float)
    if t.ndim != 1 or t.size < 5:
        raise DataError(
            f"t: expected a 1-D array of at least 5 sample times, got shape {t.shape}"
        )
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise DataError("t: sample times must be finite and strictly increasing; sort the samples")
    single = values.ndim == 1
    cols = values[:, None] if single else values
    if cols.ndim != 2 or cols.shape[0] != t.size:
        raise DataError(
            f"q: expected shape ({t.size},) or ({t.size}, k) to match t, got {values.shape}"
        )
    if not np.all(np.isfinite(cols)):
        row = int(np.argwhere(~np.isfinite(cols))[0][0])
        raise DataError(f"q: non-finite value (NaN or inf) in row {row}; interpolate it first")
    try:
        fc = float(cutoff_hz)
    except (TypeError, ValueError):
        fc = float("nan")
    if not math.isfinite(fc) or fc <= 0:
        raise DataError(f"cutoff_hz: expected a positive frequency in Hz, got {cutoff_hz!r}")
    h = float(np.mean(np.diff(t)))
    lam = 1.0 / (h * (2.0 * math.pi * fc) ** 4)
    out = np.empty((3,) + cols.shape)
    for j in range(cols.shape[1]):
        spline = make_smoothing_spline(t, cols[:, j], lam=lam)
        out[0, :, j] = spline(t)
        out[1, :, j] = spline.derivative(1)(t)
        out[2, :, j] = spline.derivative(2)(t)
    if single:
        return out[0, :, 0], out[1, :, 0], out[2, :, 0]
    return out[0], out[1], out[2]
