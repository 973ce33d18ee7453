"""The ZMP reference and the support polygons of a footstep plan, sampled every T (thesis 2.3).

- ``zmp_reference``: (t, zmp) with the ZMP at the stance sole's centre, moved by a smoothstep
  in each double support.
- ``phase_support_polygon``, ``polygon_halfplanes``, ``support_halfplanes``: the stance sole
  (single support) or the hull of both soles (double support) as half-planes (K, M, 3), the
  support format of ``walking.mpc``.

Both take a ``FootstepPlan`` or a ``FootstepSequence``.

Derivations and findings: docs/chapter2.md#zmp-target
"""

import math

import numpy as np
from scipy.spatial import ConvexHull

from hoap_drake.errors import DataError
from hoap_drake.robot import urdf
from hoap_drake.walking.footsteps import FootstepPlan, Phase, _phase_indices, sample_times


def _smoothstep(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return tau * tau * (3 - 2 * tau)


def zmp_reference(plan: FootstepPlan, T: float) -> tuple[np.ndarray, np.ndarray]:
    """The ZMP reference sampled every T: (t (K,), zmp (K x 2)), m.

    Held at the midpoint of the initial sole centres, moved in each double support (cubic
    smoothstep) to the stance sole's centre, constant there in single support, and finally moved
    to the midpoint of the final sole centres and held.
    """
    phases = plan.phases()
    t = sample_times(plan, T)
    idx = _phase_indices(phases, t)
    zmp = np.empty((t.size, 2))
    for k, ph in enumerate(phases):
        m = idx == k
        if not np.any(m):
            continue
        a, b = np.array(ph.zmp_from), np.array(ph.zmp_to)
        dur = ph.t1 - ph.t0
        tau = (t[m] - ph.t0) / dur if dur > 0 else np.ones(np.count_nonzero(m))
        zmp[m] = a + _smoothstep(tau)[:, None] * (b - a)
    return t, zmp


def phase_support_polygon(phase: Phase) -> np.ndarray:
    """The support polygon of a phase (V x 2, counter-clockwise): the stance sole in single
    support, the convex hull of both soles in double support."""
    pts = np.vstack([f.corners() for f in phase.support])
    if len(phase.support) == 1:
        return pts
    return pts[ConvexHull(pts).vertices]


def polygon_halfplanes(polygon: np.ndarray, M: int = 8, margin: float = 0.0) -> np.ndarray:
    """Rows (a_x, a_y, b), a unit, with a . p <= b inside a CCW convex polygon shrunk by
    ``margin``; padded to M rows with (0, 0, 1)."""
    v = np.asarray(polygon, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    length = np.linalg.norm(e, axis=1)
    keep = length > 1e-12
    n = np.c_[e[keep, 1], -e[keep, 0]] / length[keep, None]
    if len(n) > M:
        raise DataError(f"support polygon has {len(n)} edges but M = {M}; raise M")
    rows = np.tile([0.0, 0.0, 1.0], (M, 1))
    rows[:len(n), :2] = n
    rows[:len(n), 2] = np.sum(n * v[keep], axis=1) - margin
    return rows


def support_halfplanes(plan: FootstepPlan, T: float, M: int = 8,
                       margin: float = 0.0) -> np.ndarray:
    """Support polygons at the zmp_reference samples as half-planes, (K, M, 3).

    Row (a_x, a_y, b) means a_x x + a_y y <= b, with (a_x, a_y) a unit outward normal; the
    polygon (stance sole in single support, hull of both soles in double support) is shrunk by
    ``margin`` m; unused rows are (0, 0, 1). A double-support hull of two soles has at most 8
    edges, so M = 8 always suffices.
    """
    if int(M) != M or M < 4:
        raise DataError(f"support_halfplanes: M = {M!r} must be an integer >= 4")
    if not (math.isfinite(margin) and 0.0 <= margin < urdf.SOLE_WIDTH / 2):
        raise DataError(f"support_halfplanes: margin = {margin!r} m must be in "
                        f"[0, {urdf.SOLE_WIDTH / 2}) (half the sole width)")
    phases = plan.phases()
    t = sample_times(plan, T)
    idx = _phase_indices(phases, t)
    rows = np.stack([polygon_halfplanes(phase_support_polygon(p), int(M), margin) for p in phases])
    return rows[idx]

