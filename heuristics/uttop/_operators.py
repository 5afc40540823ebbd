"""Small vectorized operators shared by the route algorithms."""

from __future__ import annotations

import numpy as np

__all__ = ["distinct_partners", "pair_up"]


def distinct_partners(rng, n: int, count: int) -> np.ndarray:
    """(n, count) indices, row i drawn without replacement from ``{0..n-1} - {i}`` (DE's r1, r2, ...)."""
    keys = rng.random((n, n))
    keys[np.arange(n), np.arange(n)] = np.inf
    return np.argsort(keys, axis=1)[:, :count]


def pair_up(rng, n: int) -> np.ndarray:
    """(n,) partner of each individual under a random pairing (an odd one out is its own partner)."""
    perm = rng.permutation(n)
    partner = np.arange(n)
    half = n // 2
    partner[perm[:half]] = perm[half:2 * half]
    partner[perm[half:2 * half]] = perm[:half]
    return partner
