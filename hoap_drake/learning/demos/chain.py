"""ZMP and torques of 3-link chains, batched over parameter sets and trajectories.

The same equations as ``hoap_drake.robot.reduced`` (thesis eq. 2.20-2.34 and the point-mass
form of eq. 2.55), written so that a whole population of parameter sets (identification) or of
trajectories (the DE fitness) is evaluated in one pass of numpy:

- ``chain_zmp(lengths, masses, q, qd, qdd)`` and ``chain_torques(...)`` broadcast the
  parameters ``(..., 3)`` against the samples ``(..., 3)``: e.g. lengths ``(S, 1, 3)`` against
  ``q`` of shape ``(N, 3)`` give ``(S, N)`` ZMPs.

Conventions as in ``reduced``: absolute link angles from the vertical (x = l sin q), point masses
at the link tips, ZMP in m from the ankle, torques ``tau = H qdd + C qd + G`` conjugate to the
absolute angles (the thesis' reading of eq. 2.34, with its 9 N m limit), gravity 9.81 m/s^2.
``tests/learning/test_chain.py`` checks both against ``reduced``.
"""

from __future__ import annotations

import numpy as np

from hoap_drake.robot.reduced import GRAVITY

__all__ = ["chain_zmp", "chain_torques", "chain_points"]


def _tails(masses):
    m1, m2, m3 = masses[..., 0], masses[..., 1], masses[..., 2]
    return m1 + m2 + m3, m2 + m3, m3


def chain_points(lengths, q):
    """Knee, hip and link-3 tip positions ``(x, z)``, each ``(..., 3)``, m (eq. 2.20-2.29)."""
    lengths = np.asarray(lengths, dtype=float)
    q = np.asarray(q, dtype=float)
    x = np.cumsum(lengths * np.sin(q), axis=-1)
    z = np.cumsum(lengths * np.cos(q), axis=-1)
    return x, z


def chain_zmp(lengths, masses, q, qd, qdd, gravity: float = GRAVITY):
    """Sagittal ZMP (m, from the ankle) of point masses at the link tips, broadcast.

    ``x_zmp = sum m_i (x_i (zdd_i + g) - z_i xdd_i) / sum m_i (zdd_i + g)``.
    """
    lengths = np.asarray(lengths, dtype=float)
    masses = np.asarray(masses, dtype=float)
    s, c = np.sin(q), np.cos(q)
    x = np.cumsum(lengths * s, axis=-1)
    z = np.cumsum(lengths * c, axis=-1)
    w2 = qd * qd
    xdd = np.cumsum(lengths * (c * qdd - s * w2), axis=-1)
    zdd = np.cumsum(lengths * (-s * qdd - c * w2), axis=-1)
    vertical = masses * (zdd + gravity)
    return (x * vertical - masses * z * xdd).sum(axis=-1) / vertical.sum(axis=-1)


def chain_torques(lengths, masses, q, qd, qdd, gravity: float = GRAVITY):
    """``tau = H(q) qdd + C(q, qd) qd + G(q)`` (eq. 2.34), broadcast; ``(..., 3)`` in N m.

    ``H_ij = K_ij cos(q_i - q_j)``, ``(C qd)_i = sum_j K_ij sin(q_i - q_j) qd_j^2``,
    ``G_i = -g l_i M_i sin q_i`` with ``K_ij = M_max(i,j) l_i l_j`` and ``M_i = sum_{k>=i} m_k``.
    """
    lengths = np.asarray(lengths, dtype=float)
    masses = np.asarray(masses, dtype=float)
    l1, l2, l3 = lengths[..., 0], lengths[..., 1], lengths[..., 2]
    M1, M2, M3 = _tails(masses)
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    w = qd * qd
    a1, a2, a3 = qdd[..., 0], qdd[..., 1], qdd[..., 2]
    k11, k22, k33 = M1 * l1 * l1, M2 * l2 * l2, M3 * l3 * l3
    k12, k13, k23 = M2 * l1 * l2, M3 * l1 * l3, M3 * l2 * l3
    d12, d13, d23 = q1 - q2, q1 - q3, q2 - q3
    c12, c13, c23 = np.cos(d12), np.cos(d13), np.cos(d23)
    s12, s13, s23 = np.sin(d12), np.sin(d13), np.sin(d23)
    g = gravity
    t1 = (k11 * a1 + k12 * c12 * a2 + k13 * c13 * a3
          + k12 * s12 * w[..., 1] + k13 * s13 * w[..., 2] - g * l1 * M1 * np.sin(q1))
    t2 = (k12 * c12 * a1 + k22 * a2 + k23 * c23 * a3
          - k12 * s12 * w[..., 0] + k23 * s23 * w[..., 2] - g * l2 * M2 * np.sin(q2))
    t3 = (k13 * c13 * a1 + k23 * c23 * a2 + k33 * a3
          - k13 * s13 * w[..., 0] - k23 * s23 * w[..., 1] - g * l3 * M3 * np.sin(q3))
    return np.stack([t1, t2, t3], axis=-1)
