"""Both feet's trajectories along a footstep plan, sampled every T (thesis 2.3.4).

``foot_trajectories`` returns a ``FootTrajectory`` per side: sole-frame position, yaw, contact
flag and their analytic rates. A swing follows a quintic time scaling between its footsteps and
lifts by ``swing_height`` at mid-swing, landing flat. Takes a ``FootstepPlan`` or a
``FootstepSequence``.

Derivations and findings: docs/chapter2.md#swing-trajectories
"""

from dataclasses import dataclass

import numpy as np

from hoap_drake.walking.footsteps import (SIDES, FootstepPlan, _phase_indices, _quintic,
                                          sample_times, wrap_angle)


@dataclass
class FootTrajectory:
    """One foot's sampled motion: sole-frame origin p (K x 3, World, m), yaw (K,), in_contact
    (K,) bool, and their analytic rates v (K x 3, m/s) and yaw_rate (K,), rad/s."""

    p: np.ndarray
    yaw: np.ndarray
    in_contact: np.ndarray
    v: np.ndarray
    yaw_rate: np.ndarray


def foot_trajectories(plan: FootstepPlan, T: float) -> dict[str, FootTrajectory]:
    """Both feet's trajectories at the zmp_reference samples, by side.

    A foot in contact stays on its footstep. In single support the swing foot's horizontal
    position and yaw follow a quintic time scaling (zero velocity and acceleration at lift-off
    and touch-down) along the straight line between its footsteps, and its height is
    h * 64 tau^3 (1 - tau)^3, which reaches ``swing_height`` h at mid-swing and has zero vertical
    velocity and acceleration at both ends, so that the foot lands flat. Yaw is continuous
    (unwrapped) along the plan.
    """
    phases = plan.phases()
    t = sample_times(plan, T)
    idx = _phase_indices(phases, t)
    K = t.size
    h = plan.gait.swing_height
    out = {side: FootTrajectory(np.zeros((K, 3)), np.zeros(K), np.ones(K, dtype=bool),
                                np.zeros((K, 3)), np.zeros(K)) for side in SIDES}
    current = {f.side: (f.xy, f.yaw) for f in plan.steps[:2]}
    for k, ph in enumerate(phases):
        m = idx == k
        if ph.kind == "single":
            frm_xy, frm_yaw = current[ph.swing]
            to_xy = ph.swing_to.xy
            to_yaw = frm_yaw + float(wrap_angle(ph.swing_to.yaw - frm_yaw))
        for side in SIDES:
            tr = out[side]
            if ph.kind == "single" and side == ph.swing:
                if np.any(m):
                    dur = ph.t1 - ph.t0
                    tau = np.clip((t[m] - ph.t0) / dur, 0.0, 1.0)
                    s = _quintic(tau)
                    ds = 30 * tau ** 2 * (1 - tau) ** 2 / dur
                    tr.p[m, :2] = frm_xy + s[:, None] * (to_xy - frm_xy)
                    tr.v[m, :2] = ds[:, None] * (to_xy - frm_xy)
                    tr.p[m, 2] = h * 64 * tau ** 3 * (1 - tau) ** 3
                    tr.v[m, 2] = h * 64 * 3 * tau ** 2 * (1 - tau) ** 2 * (1 - 2 * tau) / dur
                    tr.yaw[m] = frm_yaw + s * (to_yaw - frm_yaw)
                    tr.yaw_rate[m] = ds * (to_yaw - frm_yaw)
                    tr.in_contact[m] = False
            elif np.any(m):
                xy, yaw = current[side]
                tr.p[m, :2] = xy
                tr.yaw[m] = yaw
        if ph.kind == "single":
            current[ph.swing] = (to_xy, to_yaw)
    return out
