"""Skeleton recordings (Kinect v1 style) of door demonstrations: the file format (the public
contract: one trial = ``PNN_TMM.csv`` + ``PNN_TMM.json`` sidecar, the door in the camera frame).

``read_skeleton_trial(csv)`` -> ``SkeletonTrial`` (checked; short tracking gaps filled,
``TrialRejected`` for long ones); ``write_skeleton_trial(folder, trial)``; ``as_read(trial)``
the trial as the reader would return it, without files; ``fill_tracking_gaps``.

Derivations and findings: docs/chapter4.md#skeleton-recording-format
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import re
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from hoap_drake.errors import DataError
from hoap_drake.io import write_json_atomic, write_text_atomic

__all__ = [
    "FORMAT",
    "VERSION",
    "JOINTS",
    "CAMERA_FRAME",
    "DEFAULT_MAX_GAP_S",
    "TRACKED",
    "INFERRED",
    "NOT_TRACKED",
    "TRIAL_NAME",
    "TrialRejected",
    "DoorInCamera",
    "SkeletonTrial",
    "trial_stem",
    "read_skeleton_trial",
    "write_skeleton_trial",
    "as_read",
    "fill_tracking_gaps",
]

FORMAT = "hoap_drake.skeleton"
VERSION = 1
#: The Kinect v1 skeleton (20 joints), in the writer's column order.
JOINTS = (
    "HIP_CENTER", "SPINE", "SHOULDER_CENTER", "HEAD",
    "SHOULDER_LEFT", "ELBOW_LEFT", "WRIST_LEFT", "HAND_LEFT",
    "SHOULDER_RIGHT", "ELBOW_RIGHT", "WRIST_RIGHT", "HAND_RIGHT",
    "HIP_LEFT", "KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT",
    "HIP_RIGHT", "KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT",
)
CAMERA_FRAME = "kinect_skeleton"
DEFAULT_MAX_GAP_S = 0.25
TRACKED, INFERRED, NOT_TRACKED = 2, 1, 0
#: File stem of a trial: P<participant>_T<trial>, two digits each.
TRIAL_NAME = re.compile(r"^P(\d{2})_T(\d{2})$")
#: Largest plausible |position| in metres (a Kinect sees to about 4.5 m); above: not metres.
_MAX_RANGE_M = 20.0
_HANDS = ("right", "left")
#: The CSV's decimals: time to 1 us, positions to 10 um.
_TIME_DECIMALS, _POSITION_DECIMALS = 6, 5


class TrialRejected(DataError):
    """A trial cannot be used (a joint untracked for too long); the message says where."""


@dataclasses.dataclass(frozen=True)
class DoorInCamera:
    """The door as the sidecar gives it, in the camera frame (m); see the module docstring."""

    hinge_bottom: np.ndarray
    hinge_top: np.ndarray
    knob: np.ndarray
    width_m: float
    height_m: float
    knob_inset_m: float
    knob_offset_m: float
    opens_towards_camera: bool

    def to_dict(self) -> dict:
        return {
            "hinge_bottom": [float(v) for v in self.hinge_bottom],
            "hinge_top": [float(v) for v in self.hinge_top],
            "knob": [float(v) for v in self.knob],
            "width_m": float(self.width_m),
            "height_m": float(self.height_m),
            "knob_inset_m": float(self.knob_inset_m),
            "knob_offset_m": float(self.knob_offset_m),
            "opens_towards_camera": bool(self.opens_towards_camera),
        }

    @classmethod
    def from_dict(cls, d, where: str) -> "DoorInCamera":
        if not isinstance(d, dict):
            raise DataError(f"{where}: field 'door' must be an object (see "
                            "hoap_drake.learning.demos.skeleton for its fields)")
        vec = {}
        for key in ("hinge_bottom", "hinge_top", "knob"):
            if key not in d:
                raise DataError(f"{where}: field 'door.{key}' is missing; give [x, y, z] in m "
                                "in the camera frame")
            v = np.asarray(d[key], dtype=float) if _is_numbers(d[key]) else None
            if v is None or v.shape != (3,) or not np.all(np.isfinite(v)):
                raise DataError(f"{where}: field 'door.{key}' = {d[key]!r}; expected [x, y, z] "
                                "(finite, m)")
            vec[key] = v
        num = {}
        for key in ("width_m", "height_m", "knob_inset_m", "knob_offset_m"):
            if key not in d:
                raise DataError(f"{where}: field 'door.{key}' is missing (m)")
            val = d[key]
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise DataError(f"{where}: field 'door.{key}' = {val!r}; expected a number (m)")
            num[key] = float(val)
        for key in ("width_m", "height_m"):
            if num[key] <= 0:
                raise DataError(f"{where}: field 'door.{key}' = {num[key]}; must be > 0 (m)")
        if not 0 <= num["knob_inset_m"] < num["width_m"]:
            raise DataError(f"{where}: field 'door.knob_inset_m' = {num['knob_inset_m']}; must "
                            "lie in [0, width_m)")
        if "opens_towards_camera" not in d or not isinstance(d["opens_towards_camera"], bool):
            raise DataError(f"{where}: field 'door.opens_towards_camera' must be true or false")
        if np.linalg.norm(vec["hinge_top"] - vec["hinge_bottom"]) < 0.1:
            raise DataError(f"{where}: 'door.hinge_top' is within 0.1 m of 'door.hinge_bottom'; "
                            "give two points well apart on the hinge axis")
        return cls(vec["hinge_bottom"], vec["hinge_top"], vec["knob"], num["width_m"],
                   num["height_m"], num["knob_inset_m"], num["knob_offset_m"],
                   d["opens_towards_camera"])


def _is_numbers(v) -> bool:
    return isinstance(v, (list, tuple)) and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)


@dataclasses.dataclass
class SkeletonTrial:
    """One trial: times ``t`` ``(N,)`` s; ``positions`` ``(N, 20, 3)`` m in the camera frame in
    ``JOINTS`` order (gaps filled when read; NaN where ``state == 0`` when built by a writer);
    ``state`` ``(N, 20)`` as recorded (0/1/2); ``filled`` ``(N, 20)`` where a gap was filled;
    the sidecar's fields; ``ground_truth`` (None if absent); ``source`` the CSV path (None for
    a trial not read from disk)."""

    participant: int
    trial: int
    t: np.ndarray
    positions: np.ndarray
    state: np.ndarray
    height_m: float
    weight_kg: float
    hand: str
    door: DoorInCamera
    filled: np.ndarray | None = None
    ground_truth: dict | None = None
    source: Path | None = None

    @property
    def name(self) -> str:
        return trial_stem(self.participant, self.trial)

    @property
    def inferred(self) -> np.ndarray:
        """``(N, 20)`` True where the tracker inferred the joint."""
        return self.state == INFERRED

    def joint(self, name: str) -> np.ndarray:
        """``(N, 3)`` track of joint ``name``."""
        if name not in JOINTS:
            raise DataError(f"{self.name}: no joint {name!r}; the joints are {', '.join(JOINTS)}")
        return self.positions[:, JOINTS.index(name)]


def trial_stem(participant: int, trial: int) -> str:
    """``P03_T07`` for participant 3, trial 7."""
    if not (1 <= int(participant) <= 99 and 1 <= int(trial) <= 99):
        raise DataError(f"participant {participant}, trial {trial}: both must be in 1..99 "
                        "(two digits in the file name)")
    return f"P{int(participant):02d}_T{int(trial):02d}"


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` runs where ``mask`` is true."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(padded)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def fill_tracking_gaps(t: np.ndarray, positions: np.ndarray, state: np.ndarray, *,
                       max_gap_s: float = DEFAULT_MAX_GAP_S, where: str = "trial",
                       joints=JOINTS) -> tuple[np.ndarray, np.ndarray]:
    """Fill runs of ``state == 0`` (see the module docstring); returns ``(positions, filled)``.

    Raises ``TrialRejected`` naming ``where``, the joint and the time span for a run longer than
    ``max_gap_s``, or a joint with fewer than 4 tracked samples.
    """
    if not (math.isfinite(max_gap_s) and max_gap_s >= 0):
        raise DataError(f"max_gap_s = {max_gap_s!r}: expected a non-negative number of seconds")
    t = np.asarray(t, dtype=float)
    out = np.array(positions, dtype=float)
    filled = np.zeros(state.shape, dtype=bool)
    step = float(np.median(np.diff(t)))
    for j, name in enumerate(joints):
        missing = state[:, j] == NOT_TRACKED
        if not missing.any():
            continue
        runs = _runs(missing)
        for a, b in runs:
            span = t[b - 1] - t[a] + step
            if span > max_gap_s + 1e-9:
                raise TrialRejected(
                    f"{where}: joint {name} is not tracked for {span:.3f} s (t = {t[a]:.3f} to "
                    f"{t[b - 1]:.3f} s, {b - a} frames), longer than max_gap_s = {max_gap_s:g} s; "
                    "the trial is rejected (record it again, or raise max_gap_s)")
        ok = np.flatnonzero(~missing)
        if ok.size < 4:
            raise TrialRejected(f"{where}: joint {name} is tracked in only {ok.size} frames; "
                                "the trial is rejected")
        spline = CubicSpline(t[ok], out[ok, j], axis=0)
        for a, b in runs:
            if a == 0:
                out[a:b, j] = out[b, j]
            elif b == t.size:
                out[a:b, j] = out[a - 1, j]
            else:
                out[a:b, j] = spline(t[a:b])
            filled[a:b, j] = True
    return out, filled


def _field(meta: dict, key: str, where: str):
    if key not in meta:
        raise DataError(f"{where}: field {key!r} is missing; see "
                        "hoap_drake.learning.demos.skeleton for the sidecar's fields")
    return meta[key]


def _number(meta, key, where, lo, hi, unit):
    v = _field(meta, key, where)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= hi):
        raise DataError(f"{where}: field {key!r} = {v!r}; expected a number in [{lo}, {hi}] {unit}")
    return float(v)


def _read_sidecar(json_path: Path, participant: int, trial: int) -> dict:
    where = str(json_path)
    if not json_path.is_file():
        raise DataError(f"{json_path}: sidecar missing; every PNN_TMM.csv needs its PNN_TMM.json "
                        "beside it (see hoap_drake.learning.demos.skeleton for its fields)")
    try:
        meta = json.loads(json_path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DataError(f"{json_path}: not valid JSON ({e}); fix or rewrite the sidecar") from None
    if not isinstance(meta, dict):
        raise DataError(f"{json_path}: the sidecar must be a JSON object")
    if _field(meta, "format", where) != FORMAT:
        raise DataError(f"{where}: field 'format' = {meta['format']!r}; expected {FORMAT!r}")
    if _field(meta, "version", where) != VERSION:
        raise DataError(f"{where}: field 'version' = {meta['version']!r}; this reader reads "
                        f"version {VERSION}")
    for key, expect in (("participant", participant), ("trial", trial)):
        if _field(meta, key, where) != expect:
            raise DataError(f"{where}: field {key!r} = {meta[key]!r} disagrees with the file "
                            f"name ({expect}); rename the files or fix the sidecar")
    units = _field(meta, "units", where)
    if not isinstance(units, dict) or units.get("length") != "m" or units.get("time") != "s":
        raise DataError(f"{where}: field 'units' = {units!r}; expected {{'length': 'm', "
                        "'time': 's'}} (convert the recording to metres and seconds)")
    if _field(meta, "camera_frame", where) != CAMERA_FRAME:
        raise DataError(f"{where}: field 'camera_frame' = {meta['camera_frame']!r}; expected "
                        f"{CAMERA_FRAME!r} (Kinect skeleton space)")
    if _field(meta, "hand", where) not in _HANDS:
        raise DataError(f"{where}: field 'hand' = {meta['hand']!r}; expected 'right' or 'left'")
    frames = _field(meta, "frames", where)
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 2:
        raise DataError(f"{where}: field 'frames' = {frames!r}; expected the CSV's row count")
    gt = meta.get("ground_truth")
    if gt is not None and not isinstance(gt, dict):
        raise DataError(f"{where}: field 'ground_truth' must be an object when present")
    return meta


def _parse_header(header: list[str], csv_path: Path) -> dict[str, dict[str, int]]:
    if not header or header[0] != "time_s":
        first = header[0] if header else ""
        raise DataError(f"{csv_path}: first column is {first!r}; expected 'time_s' (time in "
                        "seconds; convert other units before writing)")
    columns: dict[str, dict[str, int]] = {}
    bad = []
    for i, col in enumerate(header[1:], start=1):
        m = re.match(r"^(.+)_(x|y|z|state)$", col)
        if not m:
            bad.append(col)
            continue
        joint, comp = m.groups()
        if comp in columns.setdefault(joint, {}):
            raise DataError(f"{csv_path}: column {col!r} appears twice; remove the duplicate")
        columns[joint][comp] = i
    if bad:
        raise DataError(f"{csv_path}: column(s) {', '.join(map(repr, bad))} are not of the form "
                        "<JOINT>_x, <JOINT>_y, <JOINT>_z or <JOINT>_state")
    unknown = sorted(set(columns) - set(JOINTS))
    if unknown:
        raise DataError(f"{csv_path}: unknown joint name(s) {', '.join(unknown)}; the Kinect v1 "
                        f"joints are {', '.join(JOINTS)} (rename the columns)")
    missing = [j for j in JOINTS if j not in columns]
    if missing:
        raise DataError(f"{csv_path}: missing joint(s) {', '.join(missing)}; all 20 Kinect v1 "
                        "joints are required (columns <JOINT>_x, _y, _z, _state)")
    for j in JOINTS:
        lack = [c for c in ("x", "y", "z", "state") if c not in columns[j]]
        if lack:
            raise DataError(f"{csv_path}: joint {j} lacks column(s) "
                            f"{', '.join(f'{j}_{c}' for c in lack)}")
    return columns


def read_skeleton_trial(csv_path, *, max_gap_s: float = DEFAULT_MAX_GAP_S) -> SkeletonTrial:
    """Read one trial (CSV + sidecar), check it and fill short tracking gaps.

    See the module docstring for the format and the checks; raises ``DataError`` (or
    ``TrialRejected`` for a long tracking loss).
    """
    csv_path = Path(csv_path)
    m = TRIAL_NAME.match(csv_path.stem)
    if csv_path.suffix != ".csv" or not m:
        raise DataError(f"{csv_path}: a trial file is named PNN_TMM.csv (e.g. P01_T03.csv)")
    participant, trial = int(m.group(1)), int(m.group(2))
    if not csv_path.is_file():
        raise DataError(f"{csv_path}: file not found")
    meta = _read_sidecar(csv_path.with_suffix(".json"), participant, trial)
    jwhere = str(csv_path.with_suffix(".json"))
    height = _number(meta, "height_m", jwhere, 0.5, 2.6, "m")
    weight = _number(meta, "weight_kg", jwhere, 10.0, 400.0, "kg")
    door = DoorInCamera.from_dict(_field(meta, "door", jwhere), jwhere)

    try:
        text = csv_path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise DataError(f"{csv_path}: not UTF-8 text (byte {e.start} is "
                        f"0x{e.object[e.start]:02x}); a trial is a CSV file") from None
    lines = text.splitlines()
    if not lines:
        raise DataError(f"{csv_path}: empty file; expected a header and one row per frame")
    header = [h.strip() for h in lines[0].split(",")]
    columns = _parse_header(header, csv_path)
    try:
        data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as e:
        raise DataError(f"{csv_path}: a row is not numbers ({e}); every field must be a number "
                        "(nan for untracked positions)") from None
    if data.shape[1] != len(header):
        raise DataError(f"{csv_path}: rows have {data.shape[1]} fields but the header has "
                        f"{len(header)}")
    n = data.shape[0]
    if n != meta["frames"]:
        raise DataError(f"{jwhere}: field 'frames' = {meta['frames']} but {csv_path.name} has "
                        f"{n} rows; the sidecar belongs to another recording, rewrite it")
    t = data[:, 0]
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise DataError(f"{csv_path}: column 'time_s' is not finite at row {k + 1}")
    bad_t = np.flatnonzero(np.diff(t) <= 0)
    if bad_t.size:
        k = int(bad_t[0]) + 1
        raise DataError(f"{csv_path}: column 'time_s' is not strictly increasing at row {k + 1} "
                        f"(t = {t[k]:.6f} s after {t[k - 1]:.6f} s); sort or fix the time stamps")
    positions = np.empty((n, len(JOINTS), 3))
    state = np.empty((n, len(JOINTS)), dtype=np.int8)
    for j, name in enumerate(JOINTS):
        c = columns[name]
        s = data[:, c["state"]]
        if not np.all(np.isin(s, (0, 1, 2))):
            k = int(np.flatnonzero(~np.isin(s, (0, 1, 2)))[0])
            raise DataError(f"{csv_path}: column {name}_state = {s[k]:g} at t = {t[k]:.3f} s "
                            f"(row {k + 2}); expected 0 (not tracked), 1 (inferred) or 2 "
                            "(tracked)")
        state[:, j] = s.astype(np.int8)
        xyz = data[:, [c["x"], c["y"], c["z"]]]
        seen = s != NOT_TRACKED
        bad = seen & ~np.all(np.isfinite(xyz), axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise DataError(f"{csv_path}: joint {name} has state {int(s[k])} but a non-finite "
                            f"position at t = {t[k]:.3f} s; set its state to 0 or fix it")
        big = seen & np.any(np.abs(np.nan_to_num(xyz)) > _MAX_RANGE_M, axis=1)
        if big.any():
            k = int(np.flatnonzero(big)[0])
            raise DataError(f"{csv_path}: joint {name} is {np.max(np.abs(xyz[k])):.1f} from the "
                            f"camera at t = {t[k]:.3f} s; positions must be in metres (is the "
                            "file in mm?)")
        xyz = np.where(seen[:, None], xyz, np.nan)
        positions[:, j] = xyz
    filled_pos, filled = fill_tracking_gaps(t, positions, state, max_gap_s=max_gap_s,
                                            where=f"trial {csv_path.stem} ({csv_path})")
    return SkeletonTrial(participant=participant, trial=trial, t=t, positions=filled_pos,
                         state=state, height_m=height, weight_kg=weight, hand=meta["hand"],
                         door=door, filled=filled, ground_truth=meta.get("ground_truth"),
                         source=csv_path)


def write_skeleton_trial(folder, trial: SkeletonTrial) -> tuple[Path, Path]:
    """Write ``trial`` as ``folder/PNN_TMM.csv`` and ``.json`` (atomically); positions of
    state-0 samples are written as ``nan``. Returns ``(csv_path, json_path)``."""
    folder = Path(folder)
    stem = trial_stem(trial.participant, trial.trial)
    t = np.asarray(trial.t, dtype=float)
    pos = np.asarray(trial.positions, dtype=float)
    state = np.asarray(trial.state)
    n = t.size
    if pos.shape != (n, len(JOINTS), 3) or state.shape != (n, len(JOINTS)):
        raise DataError(f"{stem}: positions {pos.shape} / state {state.shape}; expected "
                        f"({n}, {len(JOINTS)}, 3) / ({n}, {len(JOINTS)})")
    if trial.hand not in _HANDS:
        raise DataError(f"{stem}: hand = {trial.hand!r}; expected 'right' or 'left'")
    pos = np.where((state == NOT_TRACKED)[..., None], np.nan, pos)
    table = np.empty((n, 1 + 4 * len(JOINTS)))
    table[:, 0] = t
    table[:, 1:] = np.concatenate([pos, state[..., None].astype(float)], axis=2).reshape(n, -1)
    header = ["time_s"] + [f"{j}_{c}" for j in JOINTS for c in ("x", "y", "z", "state")]
    xyz = f"%.{_POSITION_DECIMALS}f"
    fmt = [f"%.{_TIME_DECIMALS}f"] + [xyz, xyz, xyz, "%d"] * len(JOINTS)
    buf = io.StringIO()
    np.savetxt(buf, table, fmt=fmt, delimiter=",", header=",".join(header), comments="")
    csv_path = write_text_atomic(folder / f"{stem}.csv", buf.getvalue())
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "participant": int(trial.participant),
        "trial": int(trial.trial),
        "height_m": float(trial.height_m),
        "weight_kg": float(trial.weight_kg),
        "hand": trial.hand,
        "units": {"length": "m", "time": "s"},
        "camera_frame": CAMERA_FRAME,
        "frames": int(n),
        "door": trial.door.to_dict(),
    }
    if trial.ground_truth is not None:
        meta["ground_truth"] = trial.ground_truth
    json_path = write_json_atomic(folder / f"{stem}.json", meta)
    return csv_path, json_path


def _at_precision(values, decimals: int) -> np.ndarray:
    """``values`` as the CSV holds them: as printed with ``%.{decimals}f`` and parsed back, bit
    for bit (scaled and rounded; the rare near-ties are printed and parsed)."""
    a = np.asarray(values, dtype=float)
    scale = 10.0 ** decimals
    y = a * scale
    out = np.rint(y) / scale
    risky = np.isfinite(y) & (np.abs(y - np.floor(y) - 0.5) < 1e-6)
    if risky.any():
        out[risky] = [float(f"{v:.{decimals}f}") for v in a[risky]]
    return out


def as_read(trial: SkeletonTrial, *, max_gap_s: float = DEFAULT_MAX_GAP_S) -> SkeletonTrial:
    """``trial`` as ``read_skeleton_trial`` returns it after ``write_skeleton_trial``, without
    the files: times and positions at the CSV's precision, positions of state-0 samples NaN,
    short tracking gaps filled (``TrialRejected`` for a long one), the sidecar's fields as JSON
    gives them back; ``source`` None. For a trial made in memory (e.g. the synthetic set)."""
    t = _at_precision(trial.t, _TIME_DECIMALS)
    state = np.asarray(trial.state).astype(np.int8)
    pos = np.where((state == NOT_TRACKED)[..., None], np.nan, np.asarray(trial.positions, float))
    pos = _at_precision(pos, _POSITION_DECIMALS)
    where = f"trial {trial.name}"
    positions, filled = fill_tracking_gaps(t, pos, state, max_gap_s=max_gap_s, where=where)
    gt = None if trial.ground_truth is None else json.loads(json.dumps(trial.ground_truth))
    return SkeletonTrial(participant=int(trial.participant), trial=int(trial.trial), t=t,
                         positions=positions, state=state, height_m=float(trial.height_m),
                         weight_kg=float(trial.weight_kg), hand=trial.hand,
                         door=DoorInCamera.from_dict(trial.door.to_dict(), where),
                         filled=filled, ground_truth=gt, source=None)
