"""The human 3-link model from markers (thesis 3.4.1 and appendix B).

``human_link_masses(weight)`` (appendix B, table B.1), ``sagittal_track(positions)`` (the
sagittal plane and the joint sites), ``segment_lengths``, ``fit_chain`` (the per-frame
absolute link angles), ``foot_range`` (the ZMP limits from the foot markers).

Derivations and findings: docs/chapter3.md#human-3-link-chain
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hoap_drake.errors import DataError
from hoap_drake.learning.demos.markers import FOOT_HEEL_RATIO, FOOT_TOE_RATIO, MID_CHEST_FRACTION

__all__ = [
    "HUMAN_MASS_FRACTIONS",
    "human_link_masses",
    "SagittalTrack",
    "sagittal_track",
    "segment_lengths",
    "fit_chain",
    "foot_range",
]

#: Appendix B: link masses as fractions of the body weight.
HUMAN_MASS_FRACTIONS = (0.0754, 0.3486, 0.5760)


def human_link_masses(weight_kg: float) -> np.ndarray:
    """Link masses (kg) of the human 3-link chain from the body weight (appendix B)."""
    w = float(weight_kg)
    if not (np.isfinite(w) and w > 0):
        raise DataError(f"weight: expected a positive body weight in kg, got {weight_kg!r}")
    return w * np.asarray(HUMAN_MASS_FRACTIONS)


@dataclasses.dataclass
class SagittalTrack:
    """Joint centres of one trial in the sagittal plane, ``(F, 2)`` = (forward, up) in m,
    relative to the ankle origin; ``forward`` the lab-frame unit vector used."""

    ankle: np.ndarray
    knee: np.ndarray
    hip: np.ndarray
    shoulder: np.ndarray
    chest: np.ndarray
    mt1: np.ndarray
    forward: np.ndarray
    origin: np.ndarray


def _mid(positions, site):
    return 0.5 * (positions[f"R_{site}"] + positions[f"L_{site}"])


def sagittal_track(positions, where: str = "trial") -> SagittalTrack:
    """Project the (gap-free) markers on the sagittal plane (see the module docstring)."""
    ankle3 = _mid(positions, "ANKLE")
    mt13 = _mid(positions, "MT1")
    shoulder3 = _mid(positions, "SHOULDER")
    if np.median(shoulder3[:, 2] - ankle3[:, 2]) <= 0:
        raise DataError(
            f"{where}: the shoulders are not above the ankles along z; the reader expects the "
            f"lab's vertical axis to be +z (re-export with z up)"
        )
    d = mt13 - ankle3
    fwd = np.array([np.median(d[:, 0]), np.median(d[:, 1]), 0.0])
    norm = np.linalg.norm(fwd)
    if norm < 1e-3:
        raise DataError(
            f"{where}: the first metatarsal markers are not ahead of the ankles; cannot find "
            f"the forward direction (check the marker labels)"
        )
    fwd /= norm
    origin3 = np.median(ankle3, axis=0)

    def proj(p):
        rel = p - origin3
        return np.column_stack([rel @ fwd, rel[:, 2]])

    hip = proj(_mid(positions, "HIP"))
    shoulder = proj(shoulder3)
    return SagittalTrack(
        ankle=proj(ankle3), knee=proj(_mid(positions, "KNEE")), hip=hip, shoulder=shoulder,
        chest=hip + MID_CHEST_FRACTION * (shoulder - hip), mt1=proj(mt13), forward=fwd,
        origin=origin3,
    )


def segment_lengths(track: SagittalTrack) -> np.ndarray:
    """Per-frame ankle-knee, knee-hip, hip-mid chest distances ``(F, 3)`` in m."""
    return np.column_stack([
        np.linalg.norm(track.knee - track.ankle, axis=1),
        np.linalg.norm(track.hip - track.knee, axis=1),
        np.linalg.norm(track.chest - track.hip, axis=1),
    ])


def fit_chain(track: SagittalTrack, lengths, iterations: int = 6) -> tuple[np.ndarray, float]:
    """Absolute link angles ``(F, 3)`` (rad) of the fixed-length chain fitted per frame.

    Returns ``(q, rms)``, ``rms`` the root-mean-square distance (m) between the fitted joints
    and the marker joint centres over all frames.
    """
    l = np.asarray(lengths, dtype=float)
    targets = np.stack([track.knee, track.hip, track.chest], axis=1)  # (F, 3 points, 2)
    base = np.stack([track.ankle[:, :] * 0.0, track.knee, track.hip], axis=1)
    seg = targets - base
    q = np.arctan2(seg[..., 0], seg[..., 1])  # initial guess from segment directions
    lower = np.tril(np.ones((3, 3)))  # point i depends on links j <= i
    for _ in range(iterations):
        u = np.stack([np.sin(q), np.cos(q)], axis=-1) * l[None, :, None]  # (F, 3, 2)
        du = np.stack([np.cos(q), -np.sin(q)], axis=-1) * l[None, :, None]
        pts = np.cumsum(u, axis=1)
        r = (pts - targets).reshape(-1, 6)  # (F, 6)
        J = (lower[None, :, :, None] * du[:, None, :, :])  # (F, point i, link j, 2)
        J = J.transpose(0, 1, 3, 2).reshape(-1, 6, 3)
        JtJ = np.einsum("fki,fkj->fij", J, J)
        Jtr = np.einsum("fki,fk->fi", J, r)
        step = np.linalg.solve(JtJ, -Jtr[..., None])[..., 0]
        q = q + step
        if np.max(np.abs(step)) < 1e-12:
            break
    u = np.stack([np.sin(q), np.cos(q)], axis=-1) * l[None, :, None]
    pts = np.cumsum(u, axis=1)
    rms = float(np.sqrt(np.mean(np.sum((pts - targets) ** 2, axis=-1))))
    return q, rms


def foot_range(track: SagittalTrack) -> tuple[float, float]:
    """Heel and toe tip (m from the ankle, forward positive) from the foot markers."""
    ankle_x = float(np.median(track.ankle[:, 0]))
    mt1_x = float(np.median(track.mt1[:, 0]))
    d = mt1_x - ankle_x
    if d <= 0:
        raise DataError("foot: the first metatarsal marker is not ahead of the ankle")
    return ankle_x - FOOT_HEEL_RATIO * d, mt1_x + FOOT_TOE_RATIO * d
