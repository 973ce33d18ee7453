"""An independent COM reference: Drake's ``pydrake.planning.ZmpPlanner``.

`drake_zmp_planner_com` runs Drake's planner (Tedrake et al., Humanoids 2015: the closed-form
continuous-time LQR of the LIPM, COM acceleration as input) on the first-order hold of the ZMP
samples and reads the COM at the sample times, as a ``PreviewResult`` comparable with
`preview.preview_com`. It optimises a different cost from Kajita's jerk-input servo, so the
COMs agree closely but not exactly (the tests state the tolerance); use ``R = 1e-5``, not the
default 0.1, at HOAP-3's COM height.

Derivations and findings: docs/chapter2.md#drake-zmp-planner-reference
"""

from __future__ import annotations

import numpy as np
from pydrake.planning import ZmpPlanner
from pydrake.trajectories import PiecewisePolynomial

from hoap_drake.errors import DataError, ModelError
from hoap_drake.walking.preview import PreviewResult, _check_state, _positive

__all__ = ["drake_zmp_planner_com"]


def _weight_matrix(name: str, value, example: str, *, strict: bool) -> np.ndarray:
    try:
        w = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        w = np.full(1, np.nan)
    if w.ndim == 0:
        w = float(w) * np.eye(2)
    bad = w.shape != (2, 2) or not np.all(np.isfinite(w)) or not np.allclose(w, w.T)
    if not bad:
        lo = float(np.linalg.eigvalsh(w).min())
        bad = lo <= 0 if strict else lo < 0
    if bad:
        kind = "positive definite" if strict else "positive semi-definite"
        raise ModelError(
            f"{name}: expected a positive scalar or a symmetric {kind} 2x2 matrix, got "
            f"{value!r}; pass e.g. {example}"
        )
    return w


def drake_zmp_planner_com(t, zmp_ref, zc: float, *, Qy=1.0, R=1e-5, x0=None,
                          g: float = 9.81) -> PreviewResult:
    """COM trajectory from Drake's ``ZmpPlanner`` for the ZMP samples ``zmp_ref`` (K, 2).

    ``t`` (K,) are strictly increasing sample times (s); the desired ZMP is their first-order
    hold (and the planner holds the last value after ``t[-1]``). ``Qy`` (ZMP error weight) and
    ``R`` (acceleration weight) are scalars (times the identity) or 2x2 matrices. ``x0`` is the
    initial COM state (3, 2) as in ``preview_com`` (rows position, velocity, acceleration); the
    planner's state has no acceleration, so its third row is not used (the planner chooses the
    initial acceleration). By default the COM starts at rest over ``zmp_ref[0]``. Returns a
    ``PreviewResult`` at the sample times. Raises ``DataError`` for bad samples, ``ModelError``
    for bad parameters.
    """
    zc = _positive("zc (COM height)", zc, "m", "0.30")
    g = _positive("g (gravity)", g, "m/s^2", "9.81")
    Qy = _weight_matrix("Qy", Qy, "1.0", strict=True)
    R = _weight_matrix("R", R, "1e-5", strict=True)
    try:
        tt = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"t: expected a numeric array of sample times (K,), got "
                        f"{type(t).__name__}; pass e.g. numpy.arange(K) * 0.005") from None
    if tt.ndim != 1 or tt.shape[0] < 2:
        raise DataError(f"t: expected sample times of shape (K,) with K >= 2, got shape "
                        f"{tt.shape}; pass e.g. numpy.arange(K) * 0.005")
    if not np.all(np.isfinite(tt)):
        k = int(np.argwhere(~np.isfinite(tt))[0][0])
        raise DataError(f"t: non-finite sample time at sample {k}; pass finite times")
    steps = np.diff(tt)
    if np.any(steps <= 0):
        k = int(np.argwhere(steps <= 0)[0][0]) + 1
        raise DataError(f"t: sample times must increase strictly, but sample {k} (t = "
                        f"{tt[k]:.3f} s) does not follow t = {tt[k - 1]:.3f} s; sort the samples")
    try:
        ref = np.asarray(zmp_ref, dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"zmp_ref: expected a numeric array of shape ({tt.shape[0]}, 2), got "
                        f"{type(zmp_ref).__name__}; pass a float array") from None
    if ref.shape != (tt.shape[0], 2):
        raise DataError(f"zmp_ref: expected shape ({tt.shape[0]}, 2) to match t, got "
                        f"{ref.shape}; pass one row (x, y in m) per sample time")
    if not np.all(np.isfinite(ref)):
        k = int(np.argwhere(~np.isfinite(ref))[0][0])
        raise DataError(f"zmp_ref: non-finite value (NaN or inf) at sample {k} (t = "
                        f"{tt[k]:.3f} s); clean or interpolate the reference before calling")
    if x0 is None:
        state0 = np.concatenate((ref[0], np.zeros(2)))
    else:
        x = _check_state("x0 (initial COM state)", x0)
        state0 = np.concatenate((x[0], x[1]))

    zmp_pp = PiecewisePolynomial.FirstOrderHold(tt, ref.T)
    planner = ZmpPlanner()
    planner.Plan(zmp_pp, state0, zc, g, Qy, R)
    com_tr = planner.get_nominal_com()
    comd_tr = planner.get_nominal_comd()
    comdd_tr = planner.get_nominal_comdd()
    com = np.asarray(com_tr.vector_values(tt)).T
    com_vel = np.asarray(comd_tr.vector_values(tt)).T
    com_acc = np.asarray(comdd_tr.vector_values(tt)).T
    jerk = np.gradient(com_acc, tt, axis=0)
    return PreviewResult(com=com, com_vel=com_vel, com_acc=com_acc,
                         zmp=com - (zc / g) * com_acc, jerk=jerk)
