"""C3D motion-capture files (ezc3d): marker trajectories in, marker trajectories out; gaps.

``read_c3d_markers(path, marker_map)`` -> ``C3dMarkers`` (rate, unit-scaled positions in m,
checked frame rate; ``TrialRejected`` for unusable trials, e.g. a file holding fewer frames
than its header declares: ``declared_frames``); ``write_c3d_markers`` writes
them; ``markers_as_read`` is what the reader returns for such a file, without the file
(float32 storage); ``fill_gaps`` fills short marker gaps (``DEFAULT_MAX_GAP_S``) by cubic
splines.

Derivations and findings: docs/chapter3.md#c3d-files
"""

from __future__ import annotations

import dataclasses
import math
import os
import struct
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from hoap_drake.io import write_atomic
from hoap_drake.errors import DataError
from hoap_drake.learning.demos.markers import MARKERS, REQUIRED, MarkerMap

__all__ = [
    "UNIT_SCALE",
    "DEFAULT_MAX_GAP_S",
    "MIN_FRAME_RATE_HZ",
    "C3dMarkers",
    "TrialRejected",
    "declared_frames",
    "read_c3d_markers",
    "write_c3d_markers",
    "markers_as_read",
    "fill_gaps",
]

#: Units a C3D file may declare, and their size in m.
UNIT_SCALE = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
DEFAULT_MAX_GAP_S = 0.1
#: Below this the 3-link dynamics (second derivatives) cannot be estimated meaningfully.
MIN_FRAME_RATE_HZ = 50.0


class TrialRejected(DataError):
    """A trial cannot be used (e.g. a marker occluded for too long); the message says why."""


@dataclasses.dataclass
class C3dMarkers:
    """Marker trajectories of one file: ``positions[name]`` ``(F, 3)`` in m, NaN where missing."""

    path: Path
    rate: float
    unit: str
    positions: dict[str, np.ndarray]
    subject: str | None
    labels_in_file: tuple[str, ...]

    @property
    def frames(self) -> int:
        return next(iter(self.positions.values())).shape[0]


def _param(params, group: str, name: str):
    try:
        return params[group][name]["value"]
    except (KeyError, TypeError):
        return None


def _labels(params) -> list[str]:
    labels = []
    for key in ("LABELS", "LABELS2", "LABELS3", "LABELS4"):
        value = _param(params, "POINT", key)
        if value is None:
            continue
        labels.extend(str(v).strip() for v in value)
    return labels


def declared_frames(path: str | os.PathLike) -> tuple[int, int]:
    """``(declared, held)``: the frame count the C3D header states (its first and last frame
    numbers) and the number of whole frames the file's bytes hold from the header's data
    block on. ezc3d reads a file cut short as a shorter trial (and rewrites its header to
    match), so the reader compares these itself. ``DataError`` for a file too short or too odd
    to hold a C3D header."""
    path = Path(path)
    size = path.stat().st_size
    with path.open("rb") as f:
        header = f.read(512)
        if len(header) < 512 or header[1] != 0x50:
            raise DataError(f"{path}: not a readable C3D file (no 512-byte header with the 0x50 "
                            "key); re-export it")
        parameter_block = header[0]
        f.seek(max(parameter_block - 1, 0) * 512 + 3)
        processor = f.read(1)
    # Parameter section's processor type: 84 Intel, 85 DEC (little-endian words), 86 MIPS.
    if not processor or processor[0] not in (84, 85, 86):
        raise DataError(f"{path}: not a readable C3D file (its parameter section states no "
                        "processor type, 84-86); re-export it")
    order = ">" if processor[0] == 86 else "<"
    points, analog, first, last = struct.unpack(order + "4H", header[2:10])
    data_block = struct.unpack(order + "H", header[16:18])[0]
    # The scale's sign says integer (> 0) or float (< 0) storage; its sign bit sits in byte 15
    # (Intel), 13 (DEC: words swapped) or 12 (MIPS).
    sign_byte = {84: 15, 85: 13, 86: 12}[processor[0]]
    word = 4 if header[sign_byte] & 0x80 else 2
    declared = last - first + 1
    frame_bytes = (4 * points + analog) * word
    if frame_bytes == 0 or data_block < 1:
        return declared, 0 if declared > 0 else declared
    held = max(size - (data_block - 1) * 512, 0) // frame_bytes
    return declared, int(held)


def read_c3d_markers(path: str | os.PathLike, marker_map: MarkerMap | None = None, *,
                     required: Sequence[str] = REQUIRED,
                     expected_rate: float | None = None) -> C3dMarkers:
    """Read the 21-marker set from a C3D file (see the module docstring). Raises ``DataError``."""
    import ezc3d

    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: C3D file not found")
    declared, held = declared_frames(path)
    if held < declared:
        raise TrialRejected(
            f"{path}: the C3D header declares {declared} frames but the file holds only {held} "
            f"({path.stat().st_size} bytes); the file was cut short (copy it again); the trial "
            f"is rejected")
    try:
        c3d = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises plain RuntimeError / IOError for bad files
        raise DataError(f"{path}: not a readable C3D file ({exc}); re-export it") from None
    params = c3d["parameters"]
    rate_value = _param(params, "POINT", "RATE")
    rate = float(np.asarray(rate_value).reshape(-1)[0]) if rate_value is not None and \
        np.size(rate_value) else float(c3d["header"]["points"]["frame_rate"])
    unit_value = _param(params, "POINT", "UNITS")
    unit = str(unit_value[0]).strip().lower() if unit_value is not None and len(unit_value) else ""
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, n, F)
    residuals = None
    meta = c3d["data"].get("meta_points") if hasattr(c3d["data"], "get") else None
    if meta is not None and "residuals" in meta:
        res = np.asarray(meta["residuals"], dtype=float)
        if points.ndim == 3 and res.ndim == 3 and res.shape[1:] == points.shape[1:]:
            residuals = res[0]
    subj = _param(params, "SUBJECTS", "NAMES")
    subject = str(subj[0]).strip() if subj is not None and len(subj) else None
    return _markers(path, rate, unit, _labels(params), points, residuals, subject,
                    marker_map or MarkerMap(), required, expected_rate)


def _markers(path: Path, rate: float, unit: str, labels: list[str], points: np.ndarray,
             residuals: np.ndarray | None, subject: str | None, marker_map: MarkerMap,
             required: Sequence[str], expected_rate: float | None) -> C3dMarkers:
    """The checks and the unit scaling of ``read_c3d_markers`` on a file's contents: ``points``
    ``(4, n, F)`` as stored, ``residuals`` ``(n, F)`` or None."""
    if not (math.isfinite(rate) and rate > 0):
        raise DataError(f"{path}: POINT:RATE is {rate}; the file must state a positive frame rate")
    if rate < MIN_FRAME_RATE_HZ:
        raise DataError(
            f"{path}: frame rate {rate:g} Hz is below {MIN_FRAME_RATE_HZ:g} Hz, too slow to "
            f"estimate accelerations; record at 100-240 Hz"
        )
    if expected_rate is not None and abs(rate - float(expected_rate)) > 1e-6 * max(1.0, rate):
        raise DataError(
            f"{path}: frame rate {rate:g} Hz differs from the participant's stated "
            f"{float(expected_rate):g} Hz; fix the file or the participant's sidecar"
        )
    if unit not in UNIT_SCALE:
        raise DataError(
            f"{path}: POINT:UNITS is {unit or 'missing'!r}; expected one of "
            f"{', '.join(UNIT_SCALE)} (set it when exporting the C3D)"
        )
    if points.ndim != 3 or points.shape[1] != len(labels):
        raise DataError(
            f"{path}: {points.shape[1] if points.ndim == 3 else 0} point tracks but "
            f"{len(labels)} labels; the file is inconsistent, re-export it"
        )
    if points.shape[2] < 2:
        raise DataError(f"{path}: only {points.shape[2]} frame(s); a trial needs a motion")
    index = {label: i for i, label in enumerate(labels)}
    missing = [name for name in required if marker_map.label(name) not in index]
    if missing:
        names = ", ".join(f"{n} (label {marker_map.label(n)!r})" for n in missing)
        raise DataError(
            f"{path}: missing required marker(s) {names}; the file has "
            f"{', '.join(labels) or 'no labels'}; map the labels with a markers.json table"
        )
    scale = UNIT_SCALE[unit]
    positions = {}
    for name in MARKERS:
        label = marker_map.label(name)
        if label not in index:
            continue
        i = index[label]
        xyz = points[:3, i, :].T * scale
        if residuals is not None:
            xyz[residuals[i] < 0] = np.nan
        positions[name] = xyz
    return C3dMarkers(path=path, rate=rate, unit=unit, positions=positions, subject=subject,
                      labels_in_file=tuple(labels))


def _point_data(positions: Mapping[str, np.ndarray], marker_map: MarkerMap, unit: str):
    """``(labels, data (4, n, F))``: what ``write_c3d_markers`` hands ezc3d, in ``unit``."""
    if unit not in UNIT_SCALE:
        raise DataError(f"unit: expected one of {', '.join(UNIT_SCALE)}, got {unit!r}")
    names = list(positions)
    frames = {np.asarray(positions[n]).shape for n in names}
    if len(frames) != 1 or len(next(iter(frames))) != 2 or next(iter(frames))[1] != 3:
        raise DataError(f"positions: expected arrays of one shape (F, 3), got {sorted(frames)}")
    f = next(iter(frames))[0]
    data = np.ones((4, len(names), f))
    for i, n in enumerate(names):
        data[:3, i, :] = np.asarray(positions[n], dtype=float).T / UNIT_SCALE[unit]
    return [marker_map.label(n) for n in names], data


def write_c3d_markers(path: str | os.PathLike, rate: float, positions: Mapping[str, np.ndarray],
                      marker_map: MarkerMap | None = None, *, subject: str | None = None,
                      unit: str = "mm") -> Path:
    """Write marker trajectories (canonical name -> ``(F, 3)`` in m, NaN = occluded) to C3D."""
    import ezc3d

    labels, data = _point_data(positions, marker_map or MarkerMap(), unit)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(rate)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    c3d["data"]["points"] = data
    c3d.add_parameter("POINT", "UNITS", unit)
    if subject is not None:
        c3d.add_parameter("SUBJECTS", "NAMES", [subject])
    return write_atomic(Path(path), c3d.write, suffix=".c3d")


def markers_as_read(path: str | os.PathLike, rate: float, positions: Mapping[str, np.ndarray],
                    marker_map: MarkerMap | None = None, *, subject: str | None = None,
                    unit: str = "mm", required: Sequence[str] = REQUIRED,
                    expected_rate: float | None = None) -> C3dMarkers:
    """What ``read_c3d_markers(path, marker_map, ...)`` returns after ``write_c3d_markers(path,
    rate, positions, marker_map, subject=, unit=)``, bit for bit, without writing ``path``.

    The file stores the rate and the coordinates (in ``unit``) as float32; NaN and infinities
    are kept (residuals 0); labels and the subject come back stripped, an empty subject as none.
    The same checks and errors as the reader (``path`` names the trial in them).
    """
    marker_map = marker_map or MarkerMap()
    labels, data = _point_data(positions, marker_map, unit)
    with np.errstate(over="ignore"):  # beyond float32's range: +-inf, as in the file
        points = data.astype(np.float32).astype(float)
    stored_rate = float(np.float32(rate))
    subject = None if subject is None or subject == "" else str(subject).strip()
    return _markers(Path(path), stored_rate, unit, [str(v).strip() for v in labels], points,
                    None, subject, marker_map, required, expected_rate)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` index runs where ``mask`` is true."""
    padded = np.concatenate([[False], mask, [False]])
    diff = np.diff(padded.astype(int))
    return list(zip(np.flatnonzero(diff == 1), np.flatnonzero(diff == -1)))


def fill_gaps(positions: Mapping[str, np.ndarray], rate: float, *,
              max_gap_s: float = DEFAULT_MAX_GAP_S, where: str = "trial"):
    """Fill short gaps (see the module docstring); returns ``(filled dict, gaps list)``.

    ``gaps`` lists ``(marker, first_frame, frames)``. Raises ``TrialRejected`` for a gap longer
    than ``max_gap_s`` or a marker with fewer than 4 valid samples.
    """
    max_frames = int(math.floor(max_gap_s * rate + 1e-9))
    filled = {}
    gaps = []
    for name, xyz in positions.items():
        xyz = np.array(xyz, dtype=float)
        missing = ~np.all(np.isfinite(xyz), axis=1)
        if not missing.any():
            filled[name] = xyz
            continue
        runs = _runs(missing)
        for start, end in runs:
            n = end - start
            if n > max_frames:
                raise TrialRejected(
                    f"{where}: marker {name} is missing for {n} frames ({n / rate:.3f} s) from "
                    f"t = {start / rate:.3f} s, longer than the {max_gap_s:g} s that can be "
                    f"filled; the trial is rejected"
                )
            gaps.append((name, int(start), int(n)))
        valid = np.flatnonzero(~missing)
        if valid.size < 4:
            raise TrialRejected(f"{where}: marker {name} has fewer than 4 valid samples")
        spline = CubicSpline(valid, xyz[valid], axis=0)
        for start, end in runs:
            if start == 0:
                xyz[start:end] = xyz[end]
            elif end == xyz.shape[0]:
                xyz[start:end] = xyz[start - 1]
            else:
                xyz[start:end] = spline(np.arange(start, end))
        filled[name] = xyz
    return filled, gaps
