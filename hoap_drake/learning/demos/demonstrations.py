"""A folder of sit-to-stand demonstrations: participants, trials, the human chains' dynamics.

``load_demonstrations(folder)`` -> ``DemonstrationSet`` of ``Participant`` s (sidecar
``participant.json``, C3D trials, the fitted 3-link chain, its ZMP (eq. 2.55) and torques
(eq. 2.34)); ``load_participant``, ``read_sidecar``, ``motion_onset``, ``smooth_motion``;
``participant_from_markers`` / ``demonstration_set`` the same from contents already in memory
(``sidecar_info``, ``C3dMarkers``); ``normalise_time`` puts every trial on one time grid.

A trial cut short, with a long marker gap, a body whose size does not match the sidecar's height
(wrong units, another person) or too little motion is dropped; a subfolder with trials but no
sidecar is skipped: each a logged warning and an entry of ``DemonstrationSet.rejected``.

Derivations and findings: docs/chapter3.md#demonstration-folders
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
from pathlib import Path

import numpy as np

from hoap_drake.errors import DataError
from hoap_drake.learning.demos.c3d import (
    DEFAULT_MAX_GAP_S,
    TrialRejected,
    fill_gaps,
    read_c3d_markers,
)
from hoap_drake.learning.demos.chain import chain_torques, chain_zmp
from hoap_drake.learning.demos.humans import (
    fit_chain,
    foot_range,
    human_link_masses,
    sagittal_track,
    segment_lengths,
)
from hoap_drake.learning.demos.markers import MarkerMap

__all__ = [
    "SIDECAR",
    "MARKER_TABLE",
    "DEFAULT_RTPM_RATE_HZ",
    "ParticipantInfo",
    "HumanTrial",
    "Participant",
    "DemonstrationSet",
    "FILTER_CUTOFF_HZ",
    "smooth_motion",
    "read_sidecar",
    "sidecar_info",
    "motion_onset",
    "load_participant",
    "participant_from_markers",
    "load_demonstrations",
    "demonstration_set",
    "normalise_time",
]

_log = logging.getLogger(__name__)

SIDECAR = "participant.json"
MARKER_TABLE = "markers.json"
DEFAULT_RTPM_RATE_HZ = 100.0
#: Ankle-to-shoulder length over body height (Drillis and Contini: 0.818 - 0.039) and the
#: tolerance of the metadata check.
_BODY_RATIO = 0.779
_BODY_TOLERANCE = 0.20
#: Margin kept before the detected onset, s.
_ONSET_MARGIN_S = 0.1
#: Low-pass cut-off of the human angles, Hz (Winter's usual 6 Hz for gross body motion).
FILTER_CUTOFF_HZ = 6.0


def smooth_motion(q, rate: float, cutoff_hz: float = FILTER_CUTOFF_HZ):
    """``(q, qd, qdd)`` of sampled angles ``(F, k)``: zero-lag Butterworth, central differences."""
    from scipy.signal import butter, filtfilt

    q = np.asarray(q, dtype=float)
    if q.shape[0] < 16:
        raise DataError(f"smooth_motion: {q.shape[0]} samples are too few to filter (need 16)")
    b, a = butter(2, cutoff_hz / (0.5 * rate))
    qf = filtfilt(b, a, q, axis=0, padlen=min(q.shape[0] - 1, 3 * max(len(a), len(b)) * 4))
    dt = 1.0 / rate
    qd = np.gradient(qf, dt, axis=0, edge_order=2)
    qdd = np.gradient(qd, dt, axis=0, edge_order=2)
    return qf, qd, qdd


@dataclasses.dataclass(frozen=True)
class ParticipantInfo:
    """A participant's sidecar."""

    number: int
    weight_kg: float
    height_m: float
    frame_rate_hz: float | None = None
    trials: int | None = None
    name: str | None = None


@dataclasses.dataclass
class HumanTrial:
    """One usable trial: ``t`` ``(K,)`` s from the crop; ``q, qd, qdd`` ``(K, 3)``; ``zmp``
    ``(K,)`` m from the ankle; ``tau`` ``(K, 3)`` N m; ``duration`` s of the cropped motion."""

    path: Path
    rate: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    zmp: np.ndarray
    tau: np.ndarray
    onset_s: float
    gaps: list
    fit_rms_m: float
    foot: tuple[float, float]


@dataclasses.dataclass
class Participant:
    """A participant: sidecar, chain parameters, usable trials and rejected ones."""

    info: ParticipantInfo
    folder: Path
    lengths: np.ndarray
    masses: np.ndarray
    foot: tuple[float, float]
    trials: list[HumanTrial]
    rejected: list[tuple[str, str]]

    @property
    def torque_limits(self) -> np.ndarray:
        """Per joint, the largest |tau| over the participant's trials (thesis 3.4.3)."""
        return np.max([np.abs(tr.tau).max(axis=0) for tr in self.trials], axis=0)


@dataclasses.dataclass
class DemonstrationSet:
    """All participants of a folder; ``skipped`` the subfolders holding trials but no
    ``participant.json`` (path, why), each also logged as a warning."""

    folder: Path
    participants: list[Participant]
    marker_map: MarkerMap
    skipped: list[tuple[str, str]] = dataclasses.field(default_factory=list)

    @property
    def trials(self) -> list[tuple[Participant, HumanTrial]]:
        return [(p, tr) for p in self.participants for tr in p.trials]

    @property
    def rejected(self) -> list[tuple[str, str]]:
        """Everything of the folder not learned from, with why: the skipped participant
        folders, then every participant's rejected trials."""
        return list(self.skipped) + [r for p in self.participants for r in p.rejected]


def _field(data, key, path, kind, required=True):
    if key not in data:
        if required:
            raise DataError(f"{path}: field {key!r} is missing; add it to the sidecar")
        return None
    value = data[key]
    try:
        if kind is int:
            if isinstance(value, bool) or int(value) != value:
                raise ValueError
            return int(value)
        if kind is float:
            out = float(value)
            if not math.isfinite(out):
                raise ValueError
            return out
        if not isinstance(value, str):
            raise ValueError
        return value
    except (TypeError, ValueError):
        raise DataError(
            f"{path}: field {key!r} = {value!r} is not a valid {kind.__name__}"
        ) from None


def read_sidecar(path: str | os.PathLike) -> ParticipantInfo:
    """Read and check a ``participant.json`` (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: participant sidecar not found; write {SIDECAR} with "
                        f"participant, weight_kg and height_m")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}, line {exc.lineno}: not valid JSON ({exc.msg})") from None
    return sidecar_info(data, path)


def sidecar_info(data, path: str | os.PathLike) -> ParticipantInfo:
    """The checked ``ParticipantInfo`` of a sidecar's parsed JSON ``data`` (``path`` names the
    sidecar in the errors)."""
    path = Path(path)
    if not isinstance(data, dict):
        raise DataError(f"{path}: expected a JSON object")
    info = ParticipantInfo(
        number=_field(data, "participant", path, int),
        weight_kg=_field(data, "weight_kg", path, float),
        height_m=_field(data, "height_m", path, float),
        frame_rate_hz=_field(data, "frame_rate_hz", path, float, required=False),
        trials=_field(data, "trials", path, int, required=False),
        name=_field(data, "name", path, str, required=False),
    )
    if info.number < 1:
        raise DataError(f"{path}: field 'participant' must be a positive integer")
    if not 20.0 <= info.weight_kg <= 300.0:
        raise DataError(f"{path}: field 'weight_kg' = {info.weight_kg} is not a body weight in kg")
    if not 1.0 <= info.height_m <= 2.5:
        raise DataError(
            f"{path}: field 'height_m' = {info.height_m} is not a body height in m (1.0-2.5)"
        )
    if info.frame_rate_hz is not None and info.frame_rate_hz <= 0:
        raise DataError(f"{path}: field 'frame_rate_hz' must be positive")
    return info


def motion_onset(t, q, fraction: float = 0.1) -> int:
    """Index where the stand-up starts: the first sample whose trunk or thigh angular speed
    exceeds ``fraction`` of its peak (from the smoothed angles)."""
    t = np.asarray(t, dtype=float)
    _, qd, _ = smooth_motion(q, 1.0 / float(np.mean(np.diff(t))))
    speed = np.abs(qd[:, 1:]).max(axis=1)
    above = np.flatnonzero(speed > fraction * speed.max())
    return int(above[0]) if above.size else 0


def _trial_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() == ".c3d")


def load_participant(folder: str | os.PathLike, marker_map: MarkerMap | None = None, *,
                     max_gap_s: float = DEFAULT_MAX_GAP_S) -> Participant:
    """Read a participant's folder: sidecar, every C3D trial, the fitted chain's dynamics."""
    folder = Path(folder)
    marker_map = marker_map or MarkerMap()
    info = read_sidecar(folder / SIDECAR)
    files = _trial_files(folder)
    if not files:
        raise DataError(f"{folder}: no .c3d trial files next to {SIDECAR}")
    if info.trials is not None and info.trials != len(files):
        raise DataError(
            f"{folder / SIDECAR}: field 'trials' says {info.trials} but the folder has "
            f"{len(files)} C3D files; fix the sidecar or add the missing trials"
        )
    rejected: list[tuple[str, str]] = []

    def readable():
        for path in files:
            try:
                yield path, read_c3d_markers(path, marker_map, expected_rate=info.frame_rate_hz)
            except TrialRejected as exc:  # e.g. cut short: this trial only
                rejected.append((str(path), str(exc)))
                _log.warning("%s", exc)

    return participant_from_markers(info, folder, readable(), max_gap_s=max_gap_s,
                                    rejected=rejected)


def _body_length(track) -> float:
    """Ankle-knee + knee-hip + hip-shoulder (m), medians over the frames of one trial."""
    shank, thigh, _ = np.median(segment_lengths(track), axis=0)
    return float(shank + thigh + np.median(np.linalg.norm(track.shoulder - track.hip, axis=1)))


def participant_from_markers(info: ParticipantInfo, folder: str | os.PathLike, trials, *,
                             max_gap_s: float = DEFAULT_MAX_GAP_S,
                             rejected: list | None = None) -> Participant:
    """``load_participant`` after the reading: ``info`` (the sidecar), ``trials`` an iterable
    of ``(path, C3dMarkers)`` in file order (e.g. ``c3d.markers_as_read``); ``rejected``
    (path, why) pairs of trials already dropped (extended in place, e.g. while ``trials`` is
    read).

    Per trial: gaps filled (a long one drops the trial) and the body's size checked against
    the sidecar's height (a trial in the wrong units, or of someone else, is dropped); each
    drop is a warning and a ``rejected`` entry. ``DataError`` when nothing is left."""
    folder = Path(folder)
    raw = []
    rejected = [] if rejected is None else rejected
    expected = _BODY_RATIO * info.height_m
    for path, markers in trials:
        if info.name is not None and markers.subject is not None and markers.subject != info.name:
            raise DataError(
                f"{path}: SUBJECTS:NAMES is {markers.subject!r} but {folder / SIDECAR} names the "
                f"participant {info.name!r}; the file may belong to another participant"
            )
        try:
            filled, gaps = fill_gaps(markers.positions, markers.rate, max_gap_s=max_gap_s,
                                     where=str(path))
        except TrialRejected as exc:
            rejected.append((str(path), str(exc)))
            _log.warning("%s", exc)
            continue
        track = sagittal_track(filled, str(path))
        raw.append((path, markers.rate, track, gaps, markers.unit, _body_length(track)))
    # A trial whose body does not match the sidecar's height is dropped (wrong units, another
    # person); when none matches, the sidecar is the likelier culprit (below).
    sized = [r for r in raw if abs(r[-1] / expected - 1.0) <= _BODY_TOLERANCE]
    if sized:
        for path, _, _, _, unit, body in raw:
            if abs(body / expected - 1.0) <= _BODY_TOLERANCE:
                continue
            reason = (f"{path}: the markers' ankle-knee-hip-shoulder length is {body:.4g} m (a "
                      f"body about {body / _BODY_RATIO:.3g} m tall, POINT:UNITS {unit!r}) but "
                      f"{SIDECAR} gives height_m = {info.height_m} m, as the other trials "
                      f"match; the file's units or its participant are wrong; the trial is "
                      f"rejected")
            rejected.append((str(path), reason))
            _log.warning("%s", reason)
        raw = [r[:4] for r in sized]
    else:
        raw = [r[:4] for r in raw]
    if not raw:
        raise DataError(
            f"{folder}: every trial was rejected ({rejected[0][1]}); nothing left to learn from"
        )
    rates = {r for _, r, _, _ in raw}
    if len(rates) > 1:
        raise DataError(
            f"{folder}: the trials have different frame rates ({', '.join(f'{r:g}' for r in sorted(rates))} Hz); "
            f"state one frame_rate_hz in {SIDECAR} and re-export"
        )
    lengths = np.median(np.concatenate([segment_lengths(tr) for _, _, tr, _ in raw]), axis=0)
    hip_shoulder = np.median(np.concatenate(
        [np.linalg.norm(tr.shoulder - tr.hip, axis=1) for _, _, tr, _ in raw]))
    body = lengths[0] + lengths[1] + hip_shoulder
    if abs(body / expected - 1.0) > _BODY_TOLERANCE:
        raise DataError(
            f"{folder / SIDECAR}: height_m = {info.height_m} m, but the markers' ankle-knee-hip-"
            f"shoulder length is {body:.3f} m (about {body / _BODY_RATIO:.2f} m tall); check the "
            f"height or the files' POINT:UNITS"
        )
    masses = human_link_masses(info.weight_kg)
    trials = []
    for path, rate, track, gaps in raw:
        f = track.knee.shape[0]
        t_all = np.arange(f) / rate
        q_all, rms = fit_chain(track, lengths)
        start = max(0, motion_onset(t_all, q_all) - int(round(_ONSET_MARGIN_S * rate)))
        t = t_all[start:] - t_all[start]
        if t.size < 16:
            reason = (f"{path}: motion starts {t_all[start]:.2f} s into a {t_all[-1]:.2f} s "
                      f"trial; too little left; the trial is rejected")
            rejected.append((str(path), reason))
            _log.warning("%s", reason)
            continue
        q, qd, qdd = smooth_motion(q_all[start:], rate)
        trials.append(HumanTrial(
            path=path, rate=rate, t=t, q=q, qd=qd, qdd=qdd,
            zmp=chain_zmp(lengths, masses, q, qd, qdd),
            tau=chain_torques(lengths, masses, q, qd, qdd),
            onset_s=float(t_all[start]), gaps=gaps, fit_rms_m=rms, foot=foot_range(track),
        ))
    if not trials:
        raise DataError(f"{folder}: no usable trial ({rejected[-1][1]})")
    foot = tuple(float(v) for v in np.mean([tr.foot for tr in trials], axis=0))
    return Participant(info=info, folder=folder, lengths=lengths, masses=masses, foot=foot,
                       trials=trials, rejected=rejected)


def load_demonstrations(folder: str | os.PathLike, marker_map: MarkerMap | None = None, *,
                        max_gap_s: float = DEFAULT_MAX_GAP_S) -> DemonstrationSet:
    """Read every participant folder (a subfolder holding ``participant.json``) of ``folder``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: demonstrations folder not found")
    if marker_map is None and (folder / MARKER_TABLE).is_file():
        marker_map = MarkerMap.from_json(folder / MARKER_TABLE)
    marker_map = marker_map or MarkerMap()
    subfolders, skipped = [], []
    for p in sorted(p for p in folder.iterdir() if p.is_dir()):
        if (p / SIDECAR).is_file():
            subfolders.append(p)
        elif _trial_files(p):
            why = (f"{p}: holds {len(_trial_files(p))} C3D trial(s) but no {SIDECAR} (the "
                   f"sidecar is written last: an interrupted writer leaves such a folder); "
                   f"skipped: write its {SIDECAR} or generate the set again")
            skipped.append((str(p), why))
            _log.warning("%s", why)
    if not subfolders:
        raise DataError(
            f"{folder}: no participant folders (subfolders with {SIDECAR}); generate a synthetic "
            f"set with `hoap-drake standup demos --out DIR`"
        )
    participants = [load_participant(p, marker_map, max_gap_s=max_gap_s) for p in subfolders]
    return demonstration_set(folder, participants, marker_map, skipped=skipped)


def demonstration_set(folder: str | os.PathLike, participants: list[Participant],
                      marker_map: MarkerMap, *, skipped=()) -> DemonstrationSet:
    """``load_demonstrations``'s last step: the participants (in folder order) checked for
    duplicate numbers; ``skipped`` the (folder, why) pairs left out."""
    folder = Path(folder)
    numbers = [p.info.number for p in participants]
    if len(set(numbers)) != len(numbers):
        dup = sorted({n for n in numbers if numbers.count(n) > 1})
        raise DataError(f"{folder}: participant number(s) {dup} appear in more than one sidecar")
    return DemonstrationSet(folder=folder, participants=participants, marker_map=marker_map,
                            skipped=list(skipped))


@dataclasses.dataclass
class NormalisedTrial:
    """A trial on the common time grid: ``t`` ``(K,)``, ``zmp`` ``(K,)``, ``tau`` ``(K, 3)``,
    ``q`` ``(K, 3)``."""

    participant: int
    t: np.ndarray
    q: np.ndarray
    zmp: np.ndarray
    tau: np.ndarray


def normalise_time(demos: DemonstrationSet, *, method: str = "hold",
                   rate_hz: float = DEFAULT_RTPM_RATE_HZ,
                   duration: float | None = None) -> tuple[float, list[NormalisedTrial]]:
    """Every trial on one grid of ``rate_hz`` over the slowest trial's duration (3.4.3).

    Returns ``(T, trials)``. ``duration`` overrides ``T`` (e.g. a fixed horizon); trials
    longer than it are cut. See the module docstring for ``method``.
    """
    if method not in ("hold", "scale"):
        raise DataError(f"method: expected 'hold' or 'scale', got {method!r}")
    pairs = demos.trials
    T = max(float(tr.t[-1]) for _, tr in pairs) if duration is None else float(duration)
    grid = np.arange(int(math.floor(T * rate_hz + 1e-9)) + 1) / rate_hz
    out = []
    for p, tr in pairs:
        if method == "scale":
            s = tr.t[-1] / T
            ts = grid * s
            q = np.column_stack([np.interp(ts, tr.t, tr.q[:, j]) for j in range(3)])
            qd = np.column_stack([np.interp(ts, tr.t, tr.qd[:, j]) for j in range(3)]) * s
            qdd = np.column_stack([np.interp(ts, tr.t, tr.qdd[:, j]) for j in range(3)]) * s * s
        else:
            inside = grid <= tr.t[-1]
            q = np.empty((grid.size, 3))
            qd = np.zeros((grid.size, 3))
            qdd = np.zeros((grid.size, 3))
            for j in range(3):
                q[:, j] = np.interp(grid, tr.t, tr.q[:, j])
                qd[inside, j] = np.interp(grid[inside], tr.t, tr.qd[:, j])
                qdd[inside, j] = np.interp(grid[inside], tr.t, tr.qdd[:, j])
        out.append(NormalisedTrial(
            participant=p.info.number, t=grid, q=q,
            zmp=chain_zmp(p.lengths, p.masses, q, qd, qdd),
            tau=chain_torques(p.lengths, p.masses, q, qd, qdd),
        ))
    return T, out
