"""Pretreatment method (Algorithm 3 of the paper): keep each segment's waypoints in order along it.

For segment ``q_j -> q_{j+1}``: ``n* = ceil(K / 2)`` subspaces between ``n* + 1`` virtual *vertical* planes whose
normal is the segment's horizontal direction, through ``q_j``, ``q_{j+1}`` and ``n* - 1`` equally spaced points
between them.  The K waypoints are divided uniformly over the subspaces (waypoint k, 0-based, lives in subspace
``floor(k * n* / K)``: two per subspace for even K), and a waypoint outside its subspace is projected onto the
nearest bounding plane (its along-segment coordinate is clipped, the other two kept).

Readings (docs/uttop.md): the planes are vertical, as the paper says, so the normal is the horizontal direction of
``q_j -> q_{j+1}``; a segment whose hover points share x and y (no horizontal extent) has no ordering to keep and
its waypoints are left where they are.  After the projection the area/altitude box is applied; in the rare corner
where the box pushes a waypoint back out of its slab, its horizontal position is set to the point of the segment
at its clipped coordinate, which lies in both.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Slabs", "pretreat", "slab_index"]

_EPS = 1e-9


def slab_index(K: int) -> np.ndarray:
    """(K,) subspace of each waypoint, 0-based: waypoints divided uniformly over ``ceil(K/2)`` subspaces."""
    n_star = math.ceil(K / 2)
    return (np.arange(K) * n_star) // K


class Slabs:
    """Slab geometry of every segment of the closed tour through ``hover_points`` (M, 3), or of the legs
    ``hover_points[l] -> ends[l]`` when ``ends`` (L, 3) is given."""

    def __init__(self, hover_points, K: int, ends=None):
        q = np.asarray(hover_points, dtype=float)
        a = q[:, :2]
        b = (np.roll(q, -1, axis=0) if ends is None else np.asarray(ends, dtype=float))[:, :2]
        d = b - a
        length = np.sqrt((d * d).sum(-1))
        self.active = length > _EPS                                   # (M,)
        u = np.where(self.active[:, None], d / np.where(self.active, length, 1.0)[:, None], 0.0)
        n_star = math.ceil(K / 2)
        s = slab_index(K)
        self.K = K
        self.n_star = n_star
        self.origin = a                                                # (M, 2)
        self.direction = u                                             # (M, 2)
        self.length = length                                           # (M,)
        self.t_lo = (s[None, :] / n_star) * length[:, None]            # (M, K) along-segment bounds, m
        self.t_hi = ((s[None, :] + 1) / n_star) * length[:, None]

    def along(self, X) -> np.ndarray:
        """Along-segment coordinate t (m) of every waypoint of ``X`` (..., M, K, 3)."""
        u = self.direction
        return ((X[..., 0] - self.origin[:, None, 0]) * u[:, None, 0]
                + (X[..., 1] - self.origin[:, None, 1]) * u[:, None, 1])

    def inside(self, X, tol: float = 1e-6) -> np.ndarray:
        """Boolean ``X.shape[:-1]``: waypoint lies between its two planes (inactive segments: always)."""
        t = self.along(X)
        ok = (t >= self.t_lo - tol) & (t <= self.t_hi + tol)
        return ok | ~self.active[:, None]

    def project(self, X, lo, hi):
        """Algorithm 3 and the box ``[lo, hi]`` (3,), in place on ``X`` (..., M, K, 3); returns ``X``."""
        t = self.along(X)
        tc = np.clip(t, self.t_lo, self.t_hi)
        tc -= t
        X[..., 0] += tc * self.direction[:, None, 0]
        X[..., 1] += tc * self.direction[:, None, 1]
        boxed = ((X < lo) | (X > hi)).any(-1)
        if boxed.any():
            np.clip(X, lo, hi, out=X)
            idx = np.nonzero(boxed)
            j, k = idx[-2], idx[-1]
            pts = X[idx]
            t2 = ((pts[:, :2] - self.origin[j]) * self.direction[j]).sum(-1)
            out = ((t2 < self.t_lo[j, k] - 1e-7) | (t2 > self.t_hi[j, k] + 1e-7)) & self.active[j]
            if out.any():  # box corner: fall back to the segment point at the clipped coordinate
                jj, kk = j[out], k[out]
                tt = np.clip(t2[out], self.t_lo[jj, kk], self.t_hi[jj, kk])
                pts[out, :2] = self.origin[jj] + tt[:, None] * self.direction[jj]
                X[idx] = pts
        return X

    def project_points(self, pts, j, k, lo, hi):
        """The same projection for loose waypoints ``pts`` (n, 3) of segments ``j`` and indices ``k`` (n,)."""
        u = self.direction[j]
        t = ((pts[:, :2] - self.origin[j]) * u).sum(-1)
        tlo, thi = self.t_lo[j, k], self.t_hi[j, k]
        tc = np.clip(t, tlo, thi)
        pts[:, :2] += (tc - t)[:, None] * u
        np.clip(pts, lo, hi, out=pts)
        t2 = ((pts[:, :2] - self.origin[j]) * u).sum(-1)
        out = ((t2 < tlo - 1e-7) | (t2 > thi + 1e-7)) & self.active[j]
        if out.any():
            tt = np.clip(t2[out], tlo[out], thi[out])
            pts[out, :2] = self.origin[j[out]] + tt[:, None] * u[out]
        return pts


def pretreat(hover_points, waypoints, lo=None, hi=None) -> np.ndarray:
    """Algorithm 3 on a copy of ``waypoints`` (..., M, K, 3) for the closed tour through ``hover_points``;
    ``lo``/``hi`` (3,) optionally bound x, y, z (default: unbounded)."""
    w = np.array(waypoints, dtype=float)
    lo = np.full(3, -np.inf) if lo is None else np.asarray(lo, dtype=float)
    hi = np.full(3, np.inf) if hi is None else np.asarray(hi, dtype=float)
    return Slabs(hover_points, w.shape[-2]).project(w, lo, hi)
