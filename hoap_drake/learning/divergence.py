"""The normalised Kullback-Leibler divergence of reward profiles, shared by chapter 3 (the KL
imitation, eq. 3.1, the 2013 variant) and chapter 4 (the global imitation index J, eq. 4.8
with the normalisation of 4.3.3)."""

import numpy as np

from hoap_drake.errors import DataError

__all__ = ["normalised_kl"]


def normalised_kl(p, q, *, floor: float = 1e-9) -> np.ndarray:
    """Kullback-Leibler divergence sum p log(p / q) of two reward profiles, each normalised
    to sum 1 along the last axis (thesis 4.3.3: "normalised so its integration sums to 1").

    ``floor`` is added to every sample first, so a zero reward keeps the divergence finite.
    Leading axes broadcast (e.g. one human profile against a population of robot profiles).
    Rewards must be non-negative (DataError otherwise); returns an array of the leading shape.
    """
    p = np.asarray(p, dtype=float) + floor
    q = np.asarray(q, dtype=float) + floor
    if np.any(~np.isfinite(p)) or np.any(~np.isfinite(q)) or np.any(p <= 0) or np.any(q <= 0):
        raise DataError("normalised_kl: reward profiles must be finite and non-negative")
    p = p / p.sum(axis=-1, keepdims=True)
    q = q / q.sum(axis=-1, keepdims=True)
    return (p * np.log(p / q)).sum(axis=-1)
