"""Waypoint layouts of the closed tour that several stages start from or fall back on.

- :func:`straight_waypoints`: the K waypoints of segment j evenly on the straight line q_j -> q_{j+1}, at
  fractions k / (K + 1) (the route stage's noise-free start, refine's warm starts);
- :func:`cruise_altitude_m` and :func:`climb_cruise_descend`: the route that is collision-free by construction
  wherever it fits under the ceiling - climb vertically above q_j, fly level above the highest ground under the
  segment, descend vertically onto q_{j+1} (refine's staircase route, the route stage's last repair).
"""

from __future__ import annotations

import numpy as np

from ._evaluate import segment_clearance_m

__all__ = ["straight_waypoints", "cruise_altitude_m", "climb_cruise_descend"]


def straight_waypoints(hover_points, n_waypoints: int, ends=None) -> np.ndarray:
    """(M, K, 3): waypoint k (1-based) of segment j at fraction k / (K + 1) along q_j -> q_{j+1}, the last
    segment flying back to q_1; with ``ends`` (L, 3), along the legs ``hover_points[l] -> ends[l]``."""
    q = np.asarray(hover_points, dtype=float)
    b = np.roll(q, -1, axis=0) if ends is None else np.asarray(ends, dtype=float)
    k = int(n_waypoints)
    frac = np.arange(1, k + 1) / (k + 1)
    return q[:, None, :] + frac[None, :, None] * (b - q)[:, None, :]


def cruise_altitude_m(terrain, starts, ends, *, above_m: float, spacing_m: float) -> np.ndarray:
    """(n,) level-flight altitude of the climb-cruise-descend route from each of ``starts`` (n, 3) to ``ends``:
    the highest ground under the horizontal line between them (sampled at most ``spacing_m`` apart, both ends
    included) plus ``above_m``, and never below either end point.  Uncapped: the caller checks it against the
    ceiling."""
    a = np.array(starts, dtype=float, ndmin=2)
    b = np.array(ends, dtype=float, ndmin=2)
    flat_a, flat_b = a.copy(), b.copy()
    flat_a[:, 2] = flat_b[:, 2] = 0.0
    top = -segment_clearance_m(terrain, flat_a, flat_b, spacing_m)    # clearance of a line at z = 0 is -Ob
    return np.maximum(top + above_m, np.maximum(a[:, 2], b[:, 2]))


def climb_cruise_descend(starts, ends, altitude_m, fractions) -> np.ndarray:
    """(n, K, 3) waypoints of the climb-cruise-descend route of each segment ``starts[i] -> ends[i]``: all at
    ``altitude_m[i]``, horizontally at ``fractions`` ((K,) or (n, K)) of the way; a fraction 0 (first) puts the
    waypoint straight above the start (the vertical climb), 1 (last) straight above the end (the descent)."""
    a = np.array(starts, dtype=float, ndmin=2)
    b = np.array(ends, dtype=float, ndmin=2)
    z = np.broadcast_to(np.asarray(altitude_m, dtype=float), (a.shape[0],))
    f = np.asarray(fractions, dtype=float)
    f = np.broadcast_to(f, (a.shape[0], f.shape[-1]))
    w = np.empty((a.shape[0], f.shape[1], 3))
    w[:, :, :2] = a[:, None, :2] + f[:, :, None] * (b[:, None, :2] - a[:, None, :2])
    w[:, :, 2] = z[:, None]
    return w
