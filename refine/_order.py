"""The tour-order part of ``refine`` (optional): fly the hover points in a shorter order.

f1 and f2 do not depend on the visiting order (each hover point's times depend on its own position and powers),
so a shorter closed tour is a free improvement of f3.  The order is searched on the straight-line 3D distances
(a lower bound of each flown segment): exact Held-Karp dynamic programming for ``M <= EXACT_MAX_M``, otherwise
2-opt and or-opt moves from the current order and from every nearest-neighbour tour, best kept.  The reordered
tour keeps the waypoints of every segment it shares with the input (reversed where flown backwards), starts the
new segments from lifted straight waypoints, and is solved by the waypoint NLP; it is applied only when verified
and shorter than the input.
"""

from __future__ import annotations

import time

import numpy as np

from wpcn_opt import Plan

from ._report import PartReport
from ._routes import lifted_waypoints
from ._waypoints import LENGTH_TOL_M, optimal_waypoints

__all__ = ["shortest_order", "optimal_order", "EXACT_MAX_M"]

#: f2 is a sum over hover points: reordering them changes it by rounding only
F2_RTOL = 1e-12

#: largest number of hover points ordered exactly (Held-Karp, O(2^M M^2))
EXACT_MAX_M = 12


def _length(dist, order):
    return float(dist[order, np.roll(order, -1)].sum())


def _held_karp(dist):
    m = len(dist)
    full = 1 << (m - 1)                      # subsets of nodes 1..m-1; node 0 is the start
    cost = np.full((full, m), np.inf)
    parent = np.zeros((full, m), int)
    for j in range(1, m):
        cost[1 << (j - 1), j] = dist[0, j]
    for s in range(1, full):
        for j in range(1, m):
            bit = 1 << (j - 1)
            if not s & bit or not np.isfinite(cost[s, j]):
                continue
            for k in range(1, m):
                kb = 1 << (k - 1)
                if s & kb:
                    continue
                c = cost[s, j] + dist[j, k]
                if c < cost[s | kb, k]:
                    cost[s | kb, k], parent[s | kb, k] = c, j
    last = int(np.argmin(cost[full - 1, 1:] + dist[1:, 0])) + 1
    order, s = [last], full - 1
    while True:
        j = order[-1]
        pj = parent[s, j]
        s ^= 1 << (j - 1)
        if s == 0:
            break
        order.append(pj)
    return np.array([0] + order[::-1])


def _improve(dist, order):
    order = list(order)
    m = len(order)
    improved = True
    while improved:
        improved = False
        for i in range(m - 1):                       # 2-opt: reverse order[i+1 .. j]
            for j in range(i + 2, m if i > 0 else m - 1):
                a, b, c, d = order[i], order[i + 1], order[j], order[(j + 1) % m]
                if dist[a, c] + dist[b, d] < dist[a, b] + dist[c, d] - 1e-9:
                    order[i + 1: j + 1] = order[i + 1: j + 1][::-1]
                    improved = True
        for seg in (1, 2, 3):                        # or-opt: move a run of 1-3 nodes elsewhere
            i = 0
            while i < m and m > seg + 2:
                run = [order[(i + t) % m] for t in range(seg)]
                prev, nxt = order[(i - 1) % m], order[(i + seg) % m]
                gain = dist[prev, run[0]] + dist[run[-1], nxt] - dist[prev, nxt]
                rest = [x for x in order if x not in run]
                best, best_cand = 1e-9, None
                for p in range(len(rest)):
                    a, b = rest[p], rest[(p + 1) % len(rest)]
                    for r in (run, run[::-1]):
                        delta = gain - (dist[a, r[0]] + dist[r[-1], b] - dist[a, b])
                        if delta > best:
                            best, best_cand = delta, rest[: p + 1] + r + rest[p + 1:]
                if best_cand is not None:
                    order, improved = best_cand, True
                i += 1
    return np.array(order)


def shortest_order(points) -> np.ndarray:
    """A short (exact for ``M <= EXACT_MAX_M``) closed-tour order of ``points (M, 3)``, starting at index 0."""
    p = np.asarray(points, float)
    m = len(p)
    if m <= 3:
        return np.arange(m)
    dist = np.sqrt(((p[:, None] - p[None]) ** 2).sum(-1))
    if m <= EXACT_MAX_M:
        return _held_karp(dist)
    starts = [np.arange(m)]
    for s in range(m):
        seen, cur = [s], s
        while len(seen) < m:
            d = dist[cur].copy()
            d[seen] = np.inf
            cur = int(np.argmin(d))
            seen.append(cur)
        starts.append(np.array(seen))
    best = min((_improve(dist, o) for o in starts), key=lambda o: _length(dist, o))
    k = int(np.flatnonzero(best == 0)[0])
    return np.roll(best, -k)


def optimal_order(plan: Plan, *, margin_m: float, **nlp) -> tuple[Plan, PartReport]:
    """The plan flown in a shorter hover order (waypoints re-solved), or the input with the reason."""
    t0 = time.perf_counter()
    before = plan.objectives
    rep = PartReport(part="order", solver="Held-Karp / 2-opt+or-opt, then CasADi/IPOPT", objective="f3",
                     before=before.f3, after=before.f3)
    q = plan.hover_points
    m = len(q)
    order = shortest_order(q)
    dist = np.sqrt(((q[:, None] - q[None]) ** 2).sum(-1))
    straight_before = _length(dist, np.arange(m))
    straight_after = _length(dist, order)
    rep.details.update(straight_before_m=straight_before, straight_after_m=straight_after,
                       exact=bool(m <= EXACT_MAX_M), order=order.tolist())
    kind = "exact order" if m <= EXACT_MAX_M else "2-opt/or-opt order"
    rep.status, rep.raw_status = "optimal", kind
    if straight_after >= straight_before - LENGTH_TOL_M or straight_after >= before.f3:
        rep.outcome, rep.reason = "kept", "no shorter order"
        rep.seconds = time.perf_counter() - t0
        return plan, rep
    k = max(plan.n_waypoints, 1)
    w = lifted_waypoints(plan.scenario, q[order], k, margin_m=margin_m)
    old = {}
    if plan.n_waypoints:
        for j in range(m):
            old[(j, (j + 1) % m)] = plan.waypoints[j]
            old[((j + 1) % m, j)] = plan.waypoints[j][::-1]
    for j in range(m):
        key = (int(order[j]), int(order[(j + 1) % m]))
        if key in old:
            w[j] = old[key]
    cand = plan.replace(hover_points=q[order], charging_power_w=plan.charging_power_w[order], waypoints=w,
                        provenance={**plan.provenance, "order": "refine.optimal_order"})
    cand, wrep = optimal_waypoints(cand, margin_m=margin_m, input_ok=False, **nlp)
    rep.iterations = wrep.iterations
    rep.status, rep.raw_status = wrep.status, f"{kind}; IPOPT {wrep.raw_status}"
    rep.details.update(waypoints_status=wrep.status, waypoints_reason=wrep.reason)
    a = cand.objectives
    rep.seconds = time.perf_counter() - t0
    if wrep.outcome != "applied" or a.f3 > before.f3 - LENGTH_TOL_M or a.f1 < before.f1 \
            or a.f2 > before.f2 * (1 + F2_RTOL):
        rep.outcome = "kept"
        rep.reason = f"re-solved route not verified or not shorter ({wrep.status}, f3 {a.f3:.6g} m)"
        return plan, rep
    rep.outcome, rep.after, rep.reason = "applied", a.f3, ""
    return cand, rep
