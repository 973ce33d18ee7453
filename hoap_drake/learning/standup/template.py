"""The human reward template: rewards of every demonstration and their RTPMs (thesis 3.4.3,
3.5.2, algorithm 1 steps 1-4 of algorithm 2).

``human_template(demos)`` time-normalises the trials (``demonstrations.normalise_time``),
scores each with its participant's reward (``demonstrations.human_reward_spec``) twice, as the
thesis does for fig. 3.11: the polynomial reward with the cubic ZMP weight (3.11a, the one the
imitation uses) and the gaussian-like reward with ``w_zmp = w_tau = 1`` (3.11b); and builds the
RTPM of each over all trials, plus the polynomial RTPM of each participant group (3.5.4).
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from hoap_drake.errors import DataError
from hoap_drake.learning.demos.demonstrations import (
    DEFAULT_RTPM_RATE_HZ,
    DemonstrationSet,
    NormalisedTrial,
    Participant,
    normalise_time,
)
from hoap_drake.learning.standup.rewards import (
    RewardProfile,
    RewardRange,
    RewardSpec,
    reward_profile,
)
from hoap_drake.learning.standup.rtpm import DEFAULT_BINS, rtpm_error, transition_matrix

__all__ = ["THESIS_GROUPS", "HumanTemplate", "human_template", "group_comparison",
           "human_reward_spec"]

#: Thesis 3.5.4: group 1 (taller, heavier) and group 2.
THESIS_GROUPS = ((3, 5, 6, 7), (1, 2, 4, 8))


@dataclasses.dataclass
class HumanTemplate:
    """Everything the robot learns from.

    ``duration`` the normalised duration (s), ``t`` its grid; per trial (same order):
    ``trials``, ``poly`` (polynomial + cubic weights) and ``gauss`` (gaussian + equal weights)
    profiles; ``T_poly`` / ``T_gauss`` the RTPMs over all trials; ``n_bins``.
    """

    duration: float
    t: np.ndarray
    trials: list[NormalisedTrial]
    poly: list[RewardProfile]
    gauss: list[RewardProfile]
    T_poly: np.ndarray
    T_gauss: np.ndarray
    n_bins: int
    reading: str

    @property
    def participants(self) -> list[int]:
        return sorted({tr.participant for tr in self.trials})

    def rewards(self, kind: str = "poly", participants: Sequence[int] | None = None) -> np.ndarray:
        """``(M, K)`` reward profiles of the chosen trials."""
        profiles = self.poly if kind == "poly" else self.gauss
        rows = [p.r for p, tr in zip(profiles, self.trials)
                if participants is None or tr.participant in participants]
        return np.asarray(rows)

    def mean_reward_profile(self, kind: str = "poly") -> np.ndarray:
        return self.rewards(kind).mean(axis=0)


def human_template(demos: DemonstrationSet, *, n_bins: int = DEFAULT_BINS,
                   rate_hz: float = DEFAULT_RTPM_RATE_HZ, method: str = "hold",
                   reading: str = "symmetric") -> HumanTemplate:
    """Score every demonstration and build the RTPMs (see the module docstring)."""
    duration, trials = normalise_time(demos, method=method, rate_hz=rate_hz)
    by_number = {p.info.number: p for p in demos.participants}
    poly_specs = {n: human_reward_spec(p, duration, "polynomial", "cubic", reading)
                  for n, p in by_number.items()}
    gauss_specs = {n: human_reward_spec(p, duration, "gaussian", "equal", reading)
                   for n, p in by_number.items()}
    poly = [reward_profile(poly_specs[tr.participant], tr.t, tr.zmp, tr.tau) for tr in trials]
    gauss = [reward_profile(gauss_specs[tr.participant], tr.t, tr.zmp, tr.tau) for tr in trials]
    return HumanTemplate(
        duration=duration, t=trials[0].t, trials=trials, poly=poly, gauss=gauss,
        T_poly=transition_matrix([p.r for p in poly], n_bins),
        T_gauss=transition_matrix([p.r for p in gauss], n_bins),
        n_bins=int(n_bins), reading=reading,
    )


def group_comparison(template: HumanTemplate, groups=THESIS_GROUPS):
    """RTPMs of two participant groups and ``(e, P_e)`` between them (thesis 3.5.4).

    Returns ``(T_group1, T_group2, e, P_e)``; raises ``DataError`` when a group has no trial
    (e.g. a set without those participant numbers).
    """
    mats = []
    for g in groups:
        rows = template.rewards("poly", g)
        if rows.size == 0:
            raise DataError(
                f"participant group {list(g)}: no trials in this set (participants "
                f"{template.participants}); the group test needs them"
            )
        mats.append(transition_matrix(list(rows), template.n_bins))
    e, pe = rtpm_error(mats[0], mats[1])
    return mats[0], mats[1], e, pe


def human_reward_spec(participant: Participant, horizon: float, kind: str = "polynomial",
                      weights: str = "cubic", reading: str = "symmetric") -> RewardSpec:
    """A participant's reward: ZMP limits the foot from the markers (median its middle), torque
    limits +-the largest |tau| of the participant's trials per joint (median 0), thesis 3.4.3."""
    limits = participant.torque_limits
    return RewardSpec(
        zmp=RewardRange(participant.foot[0], participant.foot[1]),
        torque=tuple(RewardRange(-float(m), float(m), 0.0) for m in limits),
        kind=kind, weights=weights, horizon=horizon, reading=reading,
    )
