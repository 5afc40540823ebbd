"""MODA, the multi-objective dragonfly algorithm (Mirjalili, Neural Comput. Appl. 27, 2016), vectorized over the
swarm.  Equation numbers are the paper's; where the paper leaves a value open, the authors' MODA code decides.

Each dragonfly i has a position X_i and a step dX_i.  Its neighbours are the other dragonflies within the
radius r of it in every coordinate (``neighbourhood="per-dimension"``, the authors' code; ``"euclidean"``: within
the length of the radius vector, |X_i - X_j| <= |r|, a reading offered for sensitivity runs only).  Per
generation t of T (the paper's pseudo-code of DA and MODA):

- schedules (MODA code): r = (ub - lb) (1/4 + 2 t / T); w = 0.9 - 0.7 t / T; my_c = max(0, 0.1 - 0.2 t / T);
  s = a = c = e = my_c and f = 2 rand while t < 3 T / 4, then s = a = c = e = my_c / t (my_c is 0 there);
- food X+ and enemy X- from the archive's hypercube grid (``GridArchive``: sparse and crowded segments);
- S_i = -sum_j (X_i - X_j) (Eq. 3.1), A_i = mean_j dX_j (Eq. 3.2), C_i = mean_j X_j - X_i (Eq. 3.3) over the
  neighbours j; F_i = X+ - X_i (Eq. 3.4); E_i = X- + X_i (Eq. 3.5);
- a dragonfly with at least one neighbour: dX = s S + a A + c C + f F + e E + w dX (Eq. 3.6), clipped to
  dX_max = (ub - lb) / 10, and X = X + dX (Eq. 3.7); one without: a Levy flight X = X + Levy(d) X (Eq. 3.8),
  Levy = 0.01 r1 sigma / |r2|^(1/beta) (Eq. 3.9), sigma of Eq. 3.10, beta = 1.5; dX = 0.  The paper's text calls
  r1, r2 random numbers in [0, 1], which makes every flight positive and drifts hover points to the area's far
  edges; the authors' ``Levy.m`` draws them normal (``randn``), Mantegna's symmetric step, which is followed;
- positions are clipped to the bounds.

The authors' code differs from the paper's pseudo-code, which is followed here: it applies Eq. 3.6 only when the
food is within r (else dX = w dX + r1 A + r2 C + r3 S), uses F and E only within r, computes S, A, C only with
two neighbours or more, and has S with the opposite sign.  Choices (docs/upaop.md): dX_max per variable (the
code uses the first variable's range for all, its test problems having equal ranges); a neighbour is any j != i
(the code excludes a j equal to i in any one coordinate, meant to exclude i itself); the initial steps are
uniform in [lb, ub] as in the code.  Constraints: positions are repaired (``HoverEncoding.repair``: clipped to
the bounds, hover points lifted over the hills, C4) before evaluation; only feasible solutions enter the archive.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

from wpcn_opt.core._registry import choice

from .._operators import levy_step
from ._archive import ArchiveAlgorithm, GridArchive
from ._base import Run
from ._init import random_population

__all__ = ["MODA", "LEVY_SCALE", "LEVY_BETA", "NEIGHBOURHOODS", "DEFAULT_NEIGHBOURHOOD"]

#: the 0.01 of Eq. 3.9
LEVY_SCALE = 0.01
#: beta of Eq. 3.9-3.10 (the paper: a constant, 1.5)
LEVY_BETA = 1.5
#: who is a neighbour of dragonfly i: "per-dimension" (within r in every coordinate, the authors' code) or
#: "euclidean" (|X_i - X_j| <= |r|, the Euclidean length of the per-coordinate radius vector)
NEIGHBOURHOODS = ("per-dimension", "euclidean")
#: the authors' test; "euclidean" exists for the sensitivity run experiments/moda_neighbourhood.py
DEFAULT_NEIGHBOURHOOD = "per-dimension"


class MODA(ArchiveAlgorithm):
    """Multi-objective dragonfly algorithm with a hypercube-grid archive of ``archive_size`` solutions."""

    name = "moda"
    archive_class = GridArchive
    _params = {"neighbourhood": choice(DEFAULT_NEIGHBOURHOOD, *NEIGHBOURHOODS)}

    def _start(self, run: Run):
        enc = run.encoding
        self._dmax = (enc.xu - enc.xl) / 10.0
        X = random_population(enc, self.pop_size, run.rng)
        self._dX = run.rng.uniform(enc.xl, enc.xu, size=X.shape)  # the code's initial steps, inside [lb, ub]
        return X

    def _weights(self, t, rng):
        """(w, s, a, c, f, e) of generation ``t`` (the MODA code's schedules)."""
        T = self.generations
        w = 0.9 - t * (0.9 - 0.2) / T
        my_c = max(0.0, 0.1 - t * 0.1 / (T / 2))
        sace = my_c if t < 3 * T / 4 else my_c / t
        return w, sace, sace, sace, 2.0 * rng.random(), sace

    def _neighbours(self, X, r) -> np.ndarray:
        """Boolean matrix: j is a neighbour of i (never i itself) for the radius vector ``r``."""
        if self.neighbourhood == "euclidean":
            nb = cdist(X, X) <= np.linalg.norm(r)  # |X_i - X_j| <= |r|
        else:
            rs = np.where(r > 0, r, 1.0)  # a fixed variable (lower bound = upper bound) never separates
            nb = cdist(X / rs, X / rs, "chebyshev") <= 1.0  # |X_i - X_j| <= r in every coordinate
        np.fill_diagonal(nb, False)
        return nb

    def _move(self, run: Run, t, archive, X, CV):
        enc, rng = run.encoding, run.rng
        span, dmax, dX = enc.xu - enc.xl, self._dmax, self._dX
        r = span * (0.25 + 2.0 * t / self.generations)
        w, s, a, c, f, e = self._weights(t, rng)
        food = self._food(archive, X, CV)  # no feasible solution yet: the least-violating dragonfly
        enemy = archive.enemy() if len(archive) else food
        nb = self._neighbours(X, r)
        cnt = nb.sum(1)
        nbf = nb.astype(float)
        has = (cnt > 0)[:, None]
        denom = np.maximum(cnt, 1)[:, None]
        S = -(cnt[:, None] * X - nbf @ X)                                # Eq. 3.1
        A = (nbf @ dX) / denom                                           # Eq. 3.2
        C = (nbf @ X) / denom - X                                        # Eq. 3.3
        Fd = food - X                                                    # Eq. 3.4
        En = enemy + X                                                   # Eq. 3.5
        step = s * S + a * A + c * C + f * Fd + e * En + w * dX          # Eq. 3.6
        step = np.clip(step, -dmax, dmax)
        self._dX = np.where(has, step, 0.0)
        flight = levy_step(rng, X.shape, LEVY_BETA, scale=LEVY_SCALE)  # Eq. 3.9-3.10, symmetric
        X = np.where(has, X + self._dX, X + flight * X)                  # Eq. 3.7 / Eq. 3.8
        return enc.repair(X)
