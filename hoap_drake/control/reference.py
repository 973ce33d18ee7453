"""The stand-up reference of the chapter-5 experiment (thesis fig. 5.3-5.4).

A 6 s cubic spline (``StandupReference``, a Drake ``PiecewisePolynomial``) in three regions of
2 s, with knots from the real HOAP-3 stand-up (the smoothed recording at 0, 1/3, 2/3 and 3/3 of
its 2.97 s, placed at 0, 2, 4 and 6 s) and zero velocity at both ends. Absolute angles in rad
from the vertical (thesis eq. 2.20-2.29).

Derivations and findings: docs/chapter5.md#stand-up-reference
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.errors import DataError, ModelError

__all__ = ["StandupReference", "standup_reference", "reference_from_knots"]


@dataclasses.dataclass(frozen=True, eq=False)
class StandupReference:
    """A joint-space reference ``q_ref(t)`` (n angles, rad) as a Drake ``PiecewisePolynomial``.

    Attributes:
      trajectory: the spline (``value(t)`` is ``(n, 1)``).
      knot_times: (K,) s.
      knots: (K, n) rad.
      source: where the knots came from (one sentence).
    """

    trajectory: PiecewisePolynomial
    knot_times: np.ndarray
    knots: np.ndarray
    source: str

    @property
    def duration(self) -> float:
        return float(self.trajectory.end_time() - self.trajectory.start_time())

    @property
    def n(self) -> int:
        return self.trajectory.rows()

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at times ``t`` (s), each ``(len(t), n)``; clamped to the ends."""
        t = np.clip(np.asarray(t, dtype=float).reshape(-1), self.trajectory.start_time(),
                    self.trajectory.end_time())
        traj = self.trajectory
        q = traj.vector_values(t).T
        qd = traj.derivative(1).vector_values(t).T
        qdd = traj.derivative(2).vector_values(t).T
        return q, qd, qdd

    def state(self, t: float) -> np.ndarray:
        """``x = (q1, q1dot, ..., qn, qndot)`` at ``t`` (the plant's state layout)."""
        q, qd, _ = self.sample([t])
        x = np.empty(2 * self.n)
        x[0::2] = q[0]
        x[1::2] = qd[0]
        return x


def reference_from_knots(knot_times, knots, source: str = "knots") -> StandupReference:
    """A C2 cubic through ``knots`` ((K, n) rad) at ``knot_times`` ((K,) s), at rest at both
    ends. ``ModelError`` if the times are not increasing or the shapes disagree."""
    t = np.asarray(knot_times, dtype=float)
    y = np.asarray(knots, dtype=float)
    if t.ndim != 1 or t.size < 2 or y.ndim != 2 or y.shape[0] != t.size:
        raise ModelError(f"reference knots: expected K >= 2 times and a (K, n) array, got "
                         f"times {t.shape} and knots {y.shape}")
    if not np.all(np.isfinite(t)) or not np.all(np.isfinite(y)):
        raise ModelError("reference knots: non-finite value (NaN or inf)")
    if np.any(np.diff(t) <= 0):
        raise ModelError(f"reference knots: times must increase strictly, got {t.tolist()}")
    zero = np.zeros((y.shape[1], 1))
    traj = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(t, y.T, zero, zero)
    return StandupReference(traj, t.copy(), y.copy(), source)


def standup_reference(duration: float = 6.0, n_segments: int = 3) -> StandupReference:
    """The stand-up reference from the real HOAP-3 recording (see the module docstring).

    ``n_segments + 1`` knots at equal fractions of the recording, spread over ``duration`` s.
    Raises ``DataError`` if the recording is missing.
    """
    from hoap_drake.robot.recording import load_hoap3_standup, smooth_derivatives

    if not duration > 0:
        raise ModelError(f"reference duration {duration}: must be positive, s")
    if int(n_segments) != n_segments or n_segments < 1:
        raise ModelError(f"reference n_segments {n_segments}: expected a positive integer")
    rec = load_hoap3_standup()
    q_smooth, _, _ = smooth_derivatives(rec.t, rec.q)
    fractions = np.linspace(0.0, 1.0, int(n_segments) + 1)
    idx = np.round(fractions * (rec.t.size - 1)).astype(int)
    if rec.t[-1] <= 0:
        raise DataError(f"{rec.folder}: the stand-up recording has no duration")
    knots = q_smooth[idx]
    times = fractions * duration
    return reference_from_knots(
        times, knots,
        source=(f"HOAP-3 stand-up recording ({rec.t[-1]:.2f} s), {n_segments + 1} knots at equal "
                f"fractions, stretched to {duration:g} s"))
