"""Synthetic sit-to-stand demonstrations: C3D files with the 21 markers, or the same in memory.

**Synthetic**: the thesis' motion capture (table 3.2) is not public; a kinematic model of a
human rising from a chair, deterministic for a seed. ``write_synthetic_demonstrations(out,
SyntheticConfig(...))`` writes the folder ``load_demonstrations`` reads;
``synthetic_demonstrations(config)`` is the ``DemonstrationSet`` that reading would give, bit
for bit, without files; ``synthetic_trial`` and ``synthetic_participant_body`` make one trial
/ body in memory.

Derivations and findings: docs/chapter3.md#synthetic-stand-up-demonstrations
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path

import numpy as np

from hoap_drake.errors import ConfigError
from hoap_drake.io import write_json_atomic
from hoap_drake.learning.demos.c3d import DEFAULT_MAX_GAP_S, markers_as_read, write_c3d_markers
from hoap_drake.learning.demos.demonstrations import (
    SIDECAR,
    DemonstrationSet,
    demonstration_set,
    participant_from_markers,
    sidecar_info,
)
from hoap_drake.learning.demos.markers import MARKERS, MarkerMap

__all__ = [
    "TABLE_3_2",
    "SyntheticConfig",
    "SyntheticTrial",
    "synthetic_participant_body",
    "synthetic_trial",
    "synthetic_demonstrations",
    "write_synthetic_demonstrations",
]

#: Thesis table 3.2: participant, weight (kg), height (m).
TABLE_3_2 = (
    (1, 68.3, 1.79), (2, 60.9, 1.68), (3, 78.1, 1.82), (4, 75.2, 1.75),
    (5, 83.4, 1.84), (6, 99.0, 1.88), (7, 81.0, 1.85), (8, 67.8, 1.71),
)

_DESCRIPTION = (
    "synthetic sit-to-stand demonstrations (hoap_drake.learning.demos.synthetic_standup): a "
    "kinematic model of a human rising from a chair (flexion momentum, momentum transfer, "
    "extension, stabilisation), not recorded motion"
)


@dataclasses.dataclass(frozen=True)
class SyntheticConfig:
    """What to generate: participants ``(number, weight kg, height m)``, trials each, rate,
    marker noise (m), occlusion probability per trial, seed."""

    participants: tuple = TABLE_3_2
    trials_per_participant: int = 20
    rate_hz: float = 240.0
    marker_noise_m: float = 0.001
    occlusion_probability: float = 0.15
    seed: int = 0

    def __post_init__(self):
        if not self.participants:
            raise ConfigError("SyntheticConfig.participants: give at least one participant")
        for row in self.participants:
            if len(row) != 3 or not (20 <= row[1] <= 300 and 1.0 <= row[2] <= 2.5):
                raise ConfigError(
                    f"SyntheticConfig.participants: {row!r} is not (number, weight kg, height m)"
                )
        numbers = [int(row[0]) for row in self.participants]
        if len(set(numbers)) != len(numbers):
            raise ConfigError(f"SyntheticConfig.participants: numbers {numbers} repeat; each "
                              "participant gets its own folder")
        if int(self.trials_per_participant) < 1:
            raise ConfigError("SyntheticConfig.trials_per_participant: expected at least 1")
        if not self.rate_hz >= 60:
            raise ConfigError(f"SyntheticConfig.rate_hz: expected at least 60 Hz, got {self.rate_hz}")
        if self.marker_noise_m < 0 or not 0 <= self.occlusion_probability <= 1:
            raise ConfigError("SyntheticConfig: noise must be >= 0 and probability in [0, 1]")


@dataclasses.dataclass
class _Body:
    height: float
    ankle_height: float
    shank: float
    thigh: float
    trunk: float
    upper_arm: float
    forearm: float
    foot: float
    heading: float
    lab_offset: np.ndarray
    style: dict


@dataclasses.dataclass
class SyntheticTrial:
    """One generated trial: ``t`` ``(F,)``, true angles ``q`` ``(F, 3)`` and the markers
    (canonical name -> ``(F, 3)`` m in the lab frame, NaN where occluded)."""

    t: np.ndarray
    q: np.ndarray
    markers: dict[str, np.ndarray]
    rise_s: float
    onset_s: float
    occluded: tuple | None


def synthetic_participant_body(height: float, rng: np.random.Generator) -> _Body:
    """A person's proportions and standing-up style (see the module docstring)."""
    def scaled(ratio):
        return ratio * height * (1.0 + 0.02 * rng.standard_normal())

    d = math.radians
    style = {
        "rise": rng.uniform(1.85, 2.15),
        "lean": d(rng.uniform(36.0, 44.0)),
        "q_seat": np.array([d(12.0), d(-84.0), d(8.0)]) + d(2.0) * rng.standard_normal(3),
        "q_stand": np.array([d(4.0), d(-1.0), d(2.0)]) + d(1.0) * rng.standard_normal(3),
        "arm_swing": d(rng.uniform(20.0, 35.0)),
    }
    return _Body(
        height=height, ankle_height=scaled(0.039), shank=scaled(0.246), thigh=scaled(0.245),
        trunk=scaled(0.288), upper_arm=scaled(0.186), forearm=scaled(0.146),
        foot=0.14 * height * (1.0 + 0.02 * rng.standard_normal()),
        heading=rng.uniform(-0.2, 0.2),
        lab_offset=np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 0.0]),
        style=style,
    )


def _mj(s, a, b):
    """Minimum-jerk transition from 0 (s <= a) to 1 (s >= b)."""
    u = np.clip((s - a) / (b - a), 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def _angles(t, onset, rise, q_seat, q_stand, lean, timing):
    s = (t - onset) / rise
    peak, seat_off = timing
    q1m = q_seat[0] + math.radians(8.0)
    q1 = (q_seat[0] + (q1m - q_seat[0]) * _mj(s, 0.12, seat_off + 0.1)
          - (q1m - q_stand[0]) * _mj(s, seat_off + 0.1, 1.0))
    q2 = q_seat[1] + (q_stand[1] - q_seat[1]) * _mj(s, seat_off - 0.07, 1.0)
    q3 = (q_seat[2] + (lean - q_seat[2]) * _mj(s, 0.0, peak)
          - (lean - q_stand[2]) * _mj(s, peak, 0.97))
    ts = np.clip(t - (onset + 0.95 * rise), 0.0, None)
    sway = math.radians(1.0) * np.exp(-ts / 0.4) * np.sin(2.0 * math.pi * 1.2 * ts)
    q1 = q1 + 0.6 * sway
    q3 = q3 - sway
    return np.column_stack([q1, q2, q3]), s


def _rot(q, a, b):
    """Vector (forward a, up b) of a body rigid with a link at absolute angle q."""
    return a * np.cos(q) + b * np.sin(q), -a * np.sin(q) + b * np.cos(q)


def synthetic_trial(body: _Body, rng: np.random.Generator, rate: float = 240.0,
                    noise: float = 0.001, occlusion_probability: float = 0.15) -> SyntheticTrial:
    """Generate one trial for ``body`` (see the module docstring)."""
    st = body.style
    d = math.radians
    rise = float(np.clip(st["rise"] + 0.06 * rng.standard_normal(), 1.7, 2.3))
    onset = rng.uniform(0.3, 0.7)
    tail = rng.uniform(0.8, 1.2)
    lean = st["lean"] + d(2.5) * rng.standard_normal()
    q_seat = st["q_seat"] + d(1.0) * rng.standard_normal(3)
    q_stand = st["q_stand"] + d(1.0) * rng.standard_normal(3)
    peak = 0.38 + 0.02 * rng.standard_normal()
    timing = (peak, peak - 0.05)
    n = int(round((onset + rise + tail) * rate)) + 1
    t = np.arange(n) / rate
    q, s = _angles(t, onset, rise, q_seat, q_stand, lean, timing)
    H = body.height
    # Sagittal joint centres (forward, up), ankle joint at (0, ankle height).
    ax, az = np.zeros(n), np.full(n, body.ankle_height)
    kx, kz = ax + body.shank * np.sin(q[:, 0]), az + body.shank * np.cos(q[:, 0])
    hx, hz = kx + body.thigh * np.sin(q[:, 1]), kz + body.thigh * np.cos(q[:, 1])
    sx, sz = hx + body.trunk * np.sin(q[:, 2]), hz + body.trunk * np.cos(q[:, 2])
    swing = d(8.0) + st["arm_swing"] * np.sin(np.pi * np.clip(s / 0.6, 0.0, 1.0)) ** 2
    ex, ez = sx + body.upper_arm * np.sin(swing), sz - body.upper_arm * np.cos(swing)
    wx, wz = ex + body.forearm * np.sin(swing + d(25.0)), ez - body.forearm * np.cos(swing + d(25.0))
    L = body.foot
    sag = {
        "ANKLE": (ax, az, 0.088 * H),
        "MT1": (np.full(n, 0.49 * L), np.full(n, 0.02), 0.070 * H),
        "MT5": (np.full(n, 0.40 * L), np.full(n, 0.02), 0.100 * H),
        "KNEE": (kx, kz, 0.090 * H),
        "HIP": (hx, hz, 0.095 * H),
        "SHOULDER": (sx, sz, 0.130 * H),
        "ELBOW": (ex, ez, 0.150 * H),
        "WRIST": (wx, wz, 0.140 * H),
    }
    asis = _rot(q[:, 2], 0.06 * H, 0.05 * H)
    psis = _rot(q[:, 2], -0.07 * H, 0.06 * H)
    c7 = _rot(q[:, 2], -0.035 * H, 0.03 * H)
    sag["ASIS"] = (hx + asis[0], hz + asis[1], 0.070 * H)
    sag["PSIS"] = (hx + psis[0], hz + psis[1], 0.030 * H)
    fwd = np.array([math.cos(body.heading), math.sin(body.heading), 0.0])
    lat = np.array([-math.sin(body.heading), math.cos(body.heading), 0.0])
    up = np.array([0.0, 0.0, 1.0])

    def place(x, z, y):
        return (body.lab_offset + x[:, None] * fwd + y * lat + z[:, None] * up
                + noise * rng.standard_normal((n, 3)))

    markers = {}
    for site, (x, z, half) in sag.items():
        markers[f"R_{site}"] = place(x, z, -half)
        markers[f"L_{site}"] = place(x, z, +half)
    markers["C7"] = place(sx + c7[0], sz + c7[1], 0.0)
    markers = {name: markers[name] for name in MARKERS}
    occluded = None
    if rng.random() < occlusion_probability:
        name = MARKERS[int(rng.integers(len(MARKERS)))]
        length = int(rng.integers(5, min(20, int(0.08 * rate)) + 1))
        start = int(rng.integers(int(0.2 * n), int(0.8 * n)))
        markers[name][start:start + length] = np.nan
        occluded = (name, start, length)
    return SyntheticTrial(t=t, q=q, markers=markers, rise_s=rise, onset_s=onset, occluded=occluded)


@dataclasses.dataclass
class _Participant:
    number: int
    weight: float
    height: float
    trials: list[SyntheticTrial]

    @property
    def name(self) -> str:
        return f"participant{self.number:02d}"


def _participants(config: SyntheticConfig, order=None):
    """Each participant's generated trials, in ``config`` order or that of the indices
    ``order``, one at a time (each from its own seed: deterministic for ``config.seed``)."""
    root = np.random.default_rng(int(config.seed))
    seeds = root.integers(2**63, size=len(config.participants))
    for i in range(len(seeds)) if order is None else order:
        number, weight, height = config.participants[i]
        rng = np.random.default_rng(int(seeds[i]))
        body = synthetic_participant_body(float(height), rng)
        trials = [synthetic_trial(body, rng, config.rate_hz, config.marker_noise_m,
                                  config.occlusion_probability)
                  for _ in range(int(config.trials_per_participant))]
        yield _Participant(int(number), float(weight), float(height), trials)


def _sidecar(person: _Participant, config: SyntheticConfig) -> dict:
    return {"participant": person.number, "name": person.name, "weight_kg": person.weight,
            "height_m": person.height, "frame_rate_hz": float(config.rate_hz),
            "trials": int(config.trials_per_participant), "synthetic": True}


def _trial_file(k: int) -> str:
    return f"trial{k + 1:02d}.c3d"


def write_synthetic_demonstrations(out: str | os.PathLike,
                                   config: SyntheticConfig = SyntheticConfig(), *,
                                   marker_map: MarkerMap | None = None) -> dict:
    """Write the synthetic set to ``out`` (layout of ``demonstrations``); returns a summary.

    Every participant gets ``participant.json`` (with ``"synthetic": true``) and
    ``trialNN.c3d``; ``out/demonstrations.json`` describes the set. Deterministic for
    ``config.seed``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    marker_map = marker_map or MarkerMap()
    summary = {"synthetic": True, "description": _DESCRIPTION, "seed": int(config.seed),
               "rate_hz": float(config.rate_hz), "participants": []}
    for person in _participants(config):
        folder = out / person.name
        trials = []
        for k, trial in enumerate(person.trials):
            path = write_c3d_markers(folder / _trial_file(k), config.rate_hz,
                                     trial.markers, marker_map, subject=person.name)
            trials.append({"file": path.name, "rise_s": round(trial.rise_s, 4),
                           "frames": int(trial.t.size),
                           "occluded": None if trial.occluded is None else
                           {"marker": trial.occluded[0], "first_frame": trial.occluded[1],
                            "frames": trial.occluded[2]}})
        write_json_atomic(folder / SIDECAR, _sidecar(person, config))
        summary["participants"].append({"participant": person.number, "folder": folder.name,
                                        "weight_kg": person.weight, "height_m": person.height,
                                        "trials": trials})
    write_json_atomic(out / "demonstrations.json", summary)
    return summary


def synthetic_demonstrations(config: SyntheticConfig = SyntheticConfig(), *,
                             marker_map: MarkerMap | None = None,
                             folder: str | os.PathLike | None = None,
                             max_gap_s: float = DEFAULT_MAX_GAP_S) -> DemonstrationSet:
    """``load_demonstrations(out, marker_map, max_gap_s=)`` after
    ``write_synthetic_demonstrations(out, config, marker_map=)`` into an empty ``out``, bit for
    bit, without files: the trials as the C3D files store them (``c3d.markers_as_read``), the
    sidecars as JSON gives them back, participants and trials in the folders' sorted order.
    ``folder`` is the ``out`` the paths name (nothing is written there; default
    ``<synthetic seed N>``)."""
    folder = Path(f"<synthetic seed {int(config.seed)}>" if folder is None else folder)
    marker_map = marker_map or MarkerMap()
    order = sorted(range(len(config.participants)),
                   key=lambda i: folder / f"participant{int(config.participants[i][0]):02d}")
    participants = []
    for person in _participants(config, order):
        where = folder / person.name
        info = sidecar_info(json.loads(json.dumps(_sidecar(person, config))), where / SIDECAR)
        trials = sorted(((where / _trial_file(k), trial) for k, trial in enumerate(person.trials)),
                        key=lambda item: item[0])
        participants.append(participant_from_markers(
            info, where,
            ((path, markers_as_read(path, config.rate_hz, trial.markers, marker_map,
                                    subject=person.name, expected_rate=info.frame_rate_hz))
             for path, trial in trials),
            max_gap_s=max_gap_s))
    return demonstration_set(folder, participants, marker_map)
