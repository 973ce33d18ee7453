"""Reward functions of stability and effort (thesis 3.4.3, eq. 3.23-3.29).

``polynomial_reward`` / ``gaussian_reward`` of one input (``RewardRange``), ``zmp_weight``,
``RewardSpec`` and ``reward_profile(spec, t, zmp, tau)`` (eq. 3.26: ``r = (w_zmp r_zmp +
w_tau r_tau) / 2``), ``hoap3_reward_spec``; ``READINGS``: the thesis' printed eq. 3.24 and
its symmetric reading.

Derivations and findings: docs/chapter3.md#rewards
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from hoap_drake.errors import ConfigError, DataError

__all__ = [
    "READINGS",
    "REWARD_KINDS",
    "WEIGHTINGS",
    "HOAP3_ZMP_RANGE",
    "HOAP3_TORQUE_LIMIT",
    "RewardRange",
    "RewardSpec",
    "RewardProfile",
    "polynomial_coefficients",
    "polynomial_reward",
    "gaussian_reward",
    "zmp_weight",
    "reward_profile",
    "hoap3_reward_spec",
]

READINGS = ("symmetric", "printed")
REWARD_KINDS = ("polynomial", "gaussian")
WEIGHTINGS = ("cubic", "equal")

#: HOAP-3's sagittal support, m from the ankle axis: heel 40 mm behind, toe 68 mm ahead
#: (the thesis' ZMP_min = 0, ZMP_max = 108 mm measured from the heel).
HOAP3_ZMP_RANGE = (-0.040, 0.068)
#: The 3-link model's torque range for HOAP-3: +-4.5 N m motors, so +-9 N m (thesis 3.4.3).
HOAP3_TORQUE_LIMIT = 9.0


@dataclasses.dataclass(frozen=True)
class RewardRange:
    """Limits and median of one reward input; ``median`` defaults to the middle."""

    lower: float
    upper: float
    median: float | None = None

    def __post_init__(self):
        lo, hi = float(self.lower), float(self.upper)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ConfigError(
                f"RewardRange: expected finite limits with lower < upper, got "
                f"[{self.lower}, {self.upper}]"
            )
        med = 0.5 * (lo + hi) if self.median is None else float(self.median)
        if not lo < med < hi:
            raise ConfigError(
                f"RewardRange: median {med} must lie strictly inside [{lo}, {hi}]"
            )
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "median", med)


def polynomial_coefficients(rng: RewardRange, reading: str = "symmetric") -> np.ndarray:
    """Coefficients (highest power first) of the quartic in ``u = (x - min) / (max - min)``.

    ``reading``: ``"symmetric"`` (default; 0.8 half-way between the median and each limit) or
    ``"printed"`` (0.8 at 1/2 and 3/4 of the way from the minimum to the median, the
    thesis-map reading of eq. 3.24). See the module docstring.
    """
    if reading not in READINGS:
        raise ConfigError(f"reading: expected one of {READINGS}, got {reading!r}")
    um = (rng.median - rng.lower) / (rng.upper - rng.lower)
    if reading == "symmetric":
        pts = [0.0, 0.5 * um, um, 0.5 * (um + 1.0), 1.0]
    else:
        pts = [0.0, 0.5 * um, 0.75 * um, um, 1.0]
    vals = [0.0, 0.8, 1.0, 0.8, 0.0] if reading == "symmetric" else [0.0, 0.8, 0.8, 1.0, 0.0]
    vander = np.vander(np.asarray(pts), 5)
    return np.linalg.solve(vander, np.asarray(vals))


def polynomial_reward(x, rng: RewardRange, reading: str = "symmetric") -> np.ndarray:
    """The quartic reward of eq. 3.23, zero outside ``[min, max]`` (vectorised)."""
    coeffs = polynomial_coefficients(rng, reading)
    x = np.asarray(x, dtype=float)
    u = (x - rng.lower) / (rng.upper - rng.lower)
    value = np.polyval(coeffs, u)
    return np.where((u >= 0.0) & (u <= 1.0), value, 0.0)


def gaussian_reward(x, rng: RewardRange) -> np.ndarray:
    """The gaussian-like reward of eq. 3.25, ``exp(-36 (x - med)^2 / (2 (max - min)^2))``."""
    x = np.asarray(x, dtype=float)
    return np.exp(-36.0 * (x - rng.median) ** 2 / (2.0 * (rng.upper - rng.lower) ** 2))


def zmp_weight(t, horizon: float) -> np.ndarray:
    """``w_zmp(t) = a t^3 + b t^2 + c`` of eq. 3.27-3.28 with phi0 = 0, phi1 = 1, T = horizon.

    ``a = -2 / T^3``, ``b = 3 / T^2``, ``c = 0``; held at 1 after ``T`` and 0 before 0.
    """
    T = float(horizon)
    if not (math.isfinite(T) and T > 0):
        raise ConfigError(f"horizon: expected a positive time in s, got {horizon!r}")
    s = np.clip(np.asarray(t, dtype=float) / T, 0.0, 1.0)
    return 3.0 * s**2 - 2.0 * s**3


@dataclasses.dataclass(frozen=True)
class RewardSpec:
    """Everything eq. 3.23-3.29 need to score one chain's motion.

    Attributes:
        zmp: ZMP range (m from the ankle) and median.
        torque: per-joint ranges (N m), three ``RewardRange``s (median 0 for the thesis).
        kind: ``"polynomial"`` (eq. 3.23-3.24) or ``"gaussian"`` (eq. 3.25).
        weights: ``"cubic"`` (eq. 3.27-3.29) or ``"equal"`` (w_zmp = w_tau = 1).
        horizon: ``T`` of the cubic weight (s); the motion's ``t_max``.
        reading: polynomial reading (``"symmetric"`` or ``"printed"``).
    """

    zmp: RewardRange
    torque: tuple[RewardRange, RewardRange, RewardRange]
    kind: str = "polynomial"
    weights: str = "cubic"
    horizon: float = 3.0
    reading: str = "symmetric"

    def __post_init__(self):
        if self.kind not in REWARD_KINDS:
            raise ConfigError(f"RewardSpec.kind: expected one of {REWARD_KINDS}, got {self.kind!r}")
        if self.weights not in WEIGHTINGS:
            raise ConfigError(
                f"RewardSpec.weights: expected one of {WEIGHTINGS}, got {self.weights!r}"
            )
        if self.reading not in READINGS:
            raise ConfigError(
                f"RewardSpec.reading: expected one of {READINGS}, got {self.reading!r}"
            )
        if not isinstance(self.zmp, RewardRange) or len(self.torque) != 3 or not all(
                isinstance(r, RewardRange) for r in self.torque):
            raise ConfigError("RewardSpec: zmp must be a RewardRange and torque three RewardRanges")
        object.__setattr__(self, "torque", tuple(self.torque))
        zmp_weight(0.0, self.horizon)  # validates the horizon

    def with_(self, **changes) -> "RewardSpec":
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def score(self, x, rng: RewardRange) -> np.ndarray:
        if self.kind == "polynomial":
            return polynomial_reward(x, rng, self.reading)
        return gaussian_reward(x, rng)


@dataclasses.dataclass
class RewardProfile:
    """Reward over time (arrays of the input's leading shape): total ``r`` (eq. 3.26) and parts."""

    r: np.ndarray
    r_zmp: np.ndarray
    r_tau: np.ndarray
    r_joints: np.ndarray
    w_zmp: np.ndarray
    w_tau: np.ndarray

    @property
    def mean(self) -> np.ndarray:
        """Mean reward over the time axis (the last one)."""
        return self.r.mean(axis=-1)


def reward_profile(spec: RewardSpec, t, zmp, tau) -> RewardProfile:
    """Score a motion: ``t`` ``(K,)`` s, ``zmp`` ``(..., K)`` m from the ankle, ``tau``
    ``(..., K, 3)`` N m. Returns a ``RewardProfile`` with ``r`` of shape ``(..., K)``.
    """
    t = np.asarray(t, dtype=float)
    zmp = np.asarray(zmp, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if t.ndim != 1 or zmp.shape[-1:] != t.shape or tau.shape[-2:] != t.shape + (3,) or \
            tau.shape[:-1] != zmp.shape:
        raise DataError(
            f"reward_profile: expected t (K,), zmp (..., K), tau (..., K, 3); got t {t.shape}, "
            f"zmp {zmp.shape}, tau {tau.shape}"
        )
    r_zmp = spec.score(zmp, spec.zmp)
    r_joints = np.stack([spec.score(tau[..., j], spec.torque[j]) for j in range(3)], axis=-1)
    r_tau = r_joints.mean(axis=-1)
    if spec.weights == "cubic":
        w_zmp = np.broadcast_to(zmp_weight(t, spec.horizon), r_zmp.shape)
    else:
        w_zmp = np.ones_like(r_zmp)
    w_tau = np.ones_like(r_tau)
    r = 0.5 * (w_zmp * r_zmp + w_tau * r_tau)
    return RewardProfile(r=r, r_zmp=r_zmp, r_tau=r_tau, r_joints=r_joints, w_zmp=np.array(w_zmp),
                         w_tau=w_tau)


def hoap3_reward_spec(kind: str = "polynomial", weights: str = "cubic", horizon: float = 3.0,
                      reading: str = "symmetric",
                      zmp_range: Sequence[float] = HOAP3_ZMP_RANGE,
                      torque_limit: float = HOAP3_TORQUE_LIMIT) -> RewardSpec:
    """The robot's reward: the sole (0-108 mm from the heel) and +-9 N m on every joint."""
    tl = float(torque_limit)
    return RewardSpec(
        zmp=RewardRange(float(zmp_range[0]), float(zmp_range[1])),
        torque=tuple(RewardRange(-tl, tl, 0.0) for _ in range(3)),
        kind=kind, weights=weights, horizon=horizon, reading=reading,
    )
