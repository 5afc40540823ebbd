"""City-size scenarios (beyond the paper): clustered devices on a paper-style Gaussian-hill terrain scaled to
the area (docs/scale.md).

``large_terrain(area_m, rng)`` draws ``LARGE_HILLS`` hills the way the paper's table looks (heights in
``PAPER_HILL_HEIGHT_M``, spreads in ``PAPER_HILL_SPREAD_M`` on the paper's 500 m square), with positions and
spreads scaled by ``area_m / 500``: the same fraction of the area is hill, the same hill heights against the
same altitude band.  ``large_devices`` puts ``n_devices`` in ``n_clusters`` Gaussian clusters of varying size
(log-normal weights, ``CLUSTER_SIZE_SIGMA``) and spread (uniform in ``CLUSTER_SPREAD_M``), centred on free
ground; a device off the area or on a hill is redrawn from its own cluster, so the positions depend on the
seed alone.
"""

from __future__ import annotations

import numpy as np

from ._errors import ValidationError
from ._limits import MAX_AREA_EXTENT_M, MAX_DEVICES, MAX_HOVER_POINTS
from ._terrain import GaussianHills, Obstacle
from ._validation import check_int, check_real

__all__ = ["large_terrain", "large_devices", "clustered_points", "LARGE_HILLS", "PAPER_AREA_M", "PAPER_HILL_HEIGHT_M",
           "PAPER_HILL_SPREAD_M", "CLUSTER_SIZE_SIGMA", "CLUSTER_SPREAD_M", "MIN_LARGE_AREA_M",
           "check_large_args", "LARGE_DEFAULTS"]

#: side of the paper's square area, m (its published obstacle table)
PAPER_AREA_M = 500.0
#: hills of a large terrain: the paper's count (9 in each of its six scenarios)
LARGE_HILLS = 9
#: range of the hill heights in the paper's table, m (10.27 .. 24.9 over its six scenarios)
PAPER_HILL_HEIGHT_M = (10.0, 25.0)
#: range of the hill spreads in the paper's table on its 500 m square, m (40.26 .. 59.99)
PAPER_HILL_SPREAD_M = (40.0, 60.0)
#: sigma of the log-normal cluster weights (not from the paper): cluster sizes vary over about a factor 10
CLUSTER_SIZE_SIGMA = 1.0
#: range of the clusters' Gaussian spread (standard deviation per axis), m (not from the paper): from a
#: building-sized cluster well inside one 20 m coverage disc to a district several discs wide
CLUSTER_SPREAD_M = (3.0, 60.0)
#: smallest side of a large scenario's area, m: the paper's own square
MIN_LARGE_AREA_M = PAPER_AREA_M
#: the defaults of ``Scenario.large`` and ``wpcn-opt scenario large``: a 5 km city square, 100,000 devices
LARGE_DEFAULTS = {"n_devices": 100_000, "n_hover_points": 500, "area_m": 5000.0, "n_clusters": 1000}
#: redraw rounds before a cluster whose centre region is all hill is refused
_MAX_ROUNDS = 10_000


def check_large_args(n_devices, n_hover_points, area_m, n_clusters, seed) -> tuple[int, int, float, int, int]:
    """The validated arguments of ``Scenario.large`` (each named as its parameter; the CLI names its flags)."""
    o = "Scenario.large"
    n = check_int(n_devices, "n_devices", owner=o, lo=1, hi=MAX_DEVICES)
    m = check_int(n_hover_points, "n_hover_points", owner=o, lo=1, hi=MAX_HOVER_POINTS)
    area = check_real(area_m, "area_m", owner=o, lo=MIN_LARGE_AREA_M, hi=MAX_AREA_EXTENT_M)
    k = check_int(n_clusters, "n_clusters", owner=o, lo=1, hi=n)
    s = check_int(seed, "seed", owner=o, lo=0)
    return n, m, area, k, s


def large_terrain(area_m: float, rng: np.random.Generator) -> tuple[Obstacle, ...]:
    """``LARGE_HILLS`` Gaussian hills of paper-style height and spread, scaled to a square of side ``area_m``."""
    scale = area_m / PAPER_AREA_M
    k = LARGE_HILLS
    xy = rng.uniform(0.0, area_m, (k, 2))
    h = rng.uniform(*PAPER_HILL_HEIGHT_M, k)
    spread = rng.uniform(*PAPER_HILL_SPREAD_M, (k, 2)) * scale
    return tuple(Obstacle(x=float(xy[i, 0]), y=float(xy[i, 1]), height=float(h[i]), spread_x=float(spread[i, 0]),
                          spread_y=float(spread[i, 1])) for i in range(k))


def large_devices(terrain: GaussianHills, area_m: float, n_devices: int, n_clusters: int, rng: np.random.Generator,
                  *, free_ground_threshold_m: float) -> np.ndarray:
    """(n_devices, 2) positions in ``n_clusters`` clusters on free ground of ``[0, area_m]^2`` (every cluster holds
    at least one device)."""
    from ._scenario import draw_devices

    centres = draw_devices(terrain, (0.0, area_m), (0.0, area_m), n_clusters, rng,
                           free_ground_threshold_m=free_ground_threshold_m)

    def free(p):
        ok = ((p >= 0.0) & (p <= area_m)).all(1)
        ok[ok] = terrain.height(p[ok, 0], p[ok, 1]) < free_ground_threshold_m
        return ok

    return clustered_points(centres, n_devices, rng, free, what="devices of the large scenario")


def clustered_points(centres_m: np.ndarray, n_points: int, rng: np.random.Generator, accept, *,
                     what: str = "devices") -> np.ndarray:
    """(n_points, 2) positions in Gaussian clusters around ``centres_m`` (C, 2): sizes 1 + multinomial by
    log-normal weights (``CLUSTER_SIZE_SIGMA``), spreads uniform in ``CLUSTER_SPREAD_M``.  ``accept(p)`` (k, 2) ->
    (k,) bool says where a device may stand; one that may not is redrawn from its own cluster, so the result
    depends on ``rng``'s state alone.  Used by ``Scenario.large`` and by a site's clustered random devices."""
    centres = np.asarray(centres_m, dtype=float)
    n_clusters = len(centres)
    weights = rng.lognormal(0.0, CLUSTER_SIZE_SIGMA, n_clusters)
    sizes = 1 + rng.multinomial(n_points - n_clusters, weights / weights.sum())
    spread = rng.uniform(*CLUSTER_SPREAD_M, n_clusters)
    owner = np.repeat(np.arange(n_clusters), sizes)
    out = np.empty((n_points, 2))
    todo = np.arange(n_points)
    for _ in range(_MAX_ROUNDS):
        if todo.size == 0:
            return out
        c = owner[todo]
        p = centres[c] + rng.standard_normal((todo.size, 2)) * spread[c, None]
        ok = accept(p)
        out[todo[ok]] = p[ok]
        todo = todo[~ok]
    raise ValidationError(f"{todo.size} {what} found no free ground near their cluster.")
