"""Obstacle escape (Algorithm 5 of the paper) with the pursuit operator (Eq. 22).

Every waypoint whose z is not at least the search margin above the terrain is relocated by the pursuit operator
``w += r4 * sign(G - P) * min(|G - P|, r5 * v_max)`` (per coordinate, r4, r5 ~ U(0, 1)), pretreated again, and
counted as a failed relocation while it still collides; after every 10 failed relocations its altitude is raised
by ``C4 * (AO / 10)``.  Readings (docs/uttop.md): the paper prints the step as ``r4 * min(|G - P|, r5 v_max)``,
which would move every waypoint towards +x, +y, +z whatever the bests; the step here keeps the direction of
``G - P`` (the waypoint pursues the global best), so the printed formula is its magnitude.  The loop is bounded:
the raises reach ``Zmax - Zmin`` after ``10 * n`` relocations with ``C4 n (n + 1) / 2 >= Zmax - Zmin``, and
``extra_rounds`` more relocations are tried at the ceiling; a waypoint still colliding then (an obstacle taller
than Zmax) is left to the clearance penalty and the final verification.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["escape_obstacles", "max_escape_rounds"]


def max_escape_rounds(z_span_m: float, c4_m: float, extra_rounds: int = 10) -> int:
    """Relocations after which the raises alone have lifted any waypoint from Zmin to Zmax, plus extra."""
    n = max(1, math.ceil((-1 + math.sqrt(1 + 8 * max(z_span_m, 0.0) / c4_m)) / 2))
    while c4_m * n * (n + 1) / 2 < z_span_m:  # guard the float rounding of the closed form
        n += 1
    return 10 * n + int(extra_rounds)


def escape_obstacles(problem, X, pbest, gbest, v_max, rng, *, c4_m: float, extra_rounds: int = 10):
    """Algorithm 5 on the whole population ``X`` (P, M, K, 3), in place.

    ``pbest`` has X's shape (or is X itself for algorithms without personal bests), ``gbest`` is (M, K, 3).
    Each relocation is tried from the waypoint's own position raised by the escape so far (a relocation that
    fails is discarded, so repeated failures do not drift).  Returns the number of relocation rounds run (at most
    ``max_escape_rounds``).
    """
    margin = problem.search_margin_m
    colliding = problem.waypoint_clearance(X) < margin
    if not colliding.any():
        return 0
    p_idx, j_idx, k_idx = np.nonzero(colliding)
    base = X[p_idx, j_idx, k_idx].copy()
    gap = gbest[j_idx, k_idx] - pbest[p_idx, j_idx, k_idx]
    ao = np.zeros(p_idx.size, dtype=np.int64)
    limit = max_escape_rounds(problem.hi[2] - problem.lo[2], c4_m, extra_rounds)
    rounds = 0
    while p_idx.size and rounds < limit:
        ao += 1
        raise_now = ao % 10 == 0
        base[raise_now, 2] = np.minimum(base[raise_now, 2] + c4_m * (ao[raise_now] // 10), problem.hi[2])
        step = rng.random(base.shape) * np.sign(gap) * np.minimum(np.abs(gap), rng.random(base.shape) * v_max)
        pts = problem.slabs.project_points(base + step, j_idx, k_idx, problem.lo, problem.hi)
        rounds += 1
        done = (pts[:, 2] - problem.grid.height(pts[:, 0], pts[:, 1])) >= margin
        if done.any():
            X[p_idx[done], j_idx[done], k_idx[done]] = pts[done]
            still = ~done
            p_idx, j_idx, k_idx = p_idx[still], j_idx[still], k_idx[still]
            base, gap, ao = base[still], gap[still], ao[still]
    if p_idx.size:  # bound reached (an obstacle taller than Zmax): keep the raised position, the penalty and
        X[p_idx, j_idx, k_idx] = base  # the final verification see the rest
    return rounds
