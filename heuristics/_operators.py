"""Random operators shared by the hover-stage and route-stage algorithms."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["levy_step", "mantegna_sigma"]


def mantegna_sigma(beta: float) -> float:
    """Scale of the numerator of Mantegna's algorithm for Levy-stable steps of index ``beta``."""
    return (math.gamma(1 + beta) * math.sin(math.pi * beta / 2)
            / (math.gamma((1 + beta) / 2) * beta * 2 ** ((beta - 1) / 2))) ** (1 / beta)


def levy_step(rng: np.random.Generator, shape, beta: float = 1.5, *, scale: float = 1.0) -> np.ndarray:
    """Mantegna's Levy step ``scale * u / |v|^(1/beta)`` of index ``beta``, u ~ N(0, sigma^2), v ~ N(0, 1): a
    symmetric, heavy-tailed step, as the reference codes draw it (Yang and Deb's cuckoo search, Mirjalili's
    dragonfly ``Levy.m``: ``u = randn * sigma``, ``v = randn``)."""
    sigma = mantegna_sigma(beta)
    return scale * rng.normal(0.0, sigma, shape) / np.abs(rng.normal(0.0, 1.0, shape)) ** (1 / beta)
