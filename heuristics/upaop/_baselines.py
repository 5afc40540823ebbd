"""The search-free placements K-means, US and RS (``_placements.py``, docs/model.md) as hover-stage algorithms with a
one-plan front, so that every algorithm of the paper sits behind ``solve_hover``.  ``pop_size`` and
``generations`` are validated and recorded but not used.  The plan is returned as placed, even where it violates
C4 (RS never checks the terrain; K-means and US lift a point over a hill only up to the hover ceiling)."""

from __future__ import annotations

import numpy as np

from ._base import HoverAlgorithm, Run
from ._placements import PLACEMENTS

__all__ = ["Placement", "KMeansPlacement", "UniformPlacement", "RandomPlacement", "GreedyDiscPlacement"]


class Placement(HoverAlgorithm):
    method = "?"
    uses_budget = False

    def _n_ticks(self) -> int:
        return 1

    def _run(self, run: Run):
        enc = run.encoding
        # the placement gets the caller's seed, so solve_hover(sc, "kmeans", seed=s) == place(sc, "kmeans", seed=s)
        plan = PLACEMENTS[self.method](enc.scenario, seed=run.user_seed, coverage_mode=enc.coverage_mode)
        X = enc.encode_plan(plan)[None]
        F, _ = run.evaluate(X)
        # returned as placed, like the paper's baselines: RS has no obstacle check, and K-means / US lift a point
        # over a hill only up to the hover ceiling, so C4 can fail there; Plan.constraint_report shows it
        CV = np.zeros(1)
        run.tick(0, F, CV)
        return X, F, CV


class KMeansPlacement(Placement):
    """K-means baseline: k-means++ centres at z = Zmin (lifted over hills), maximum powers."""

    name = method = "kmeans"


class UniformPlacement(Placement):
    """US baseline: a regular grid of cell centres at z = Zmin (lifted over hills), maximum powers."""

    name = method = "us"
    uses_seed = False


class RandomPlacement(Placement):
    """RS baseline: x, y uniform over the area, z uniform in [Zmin, d_max], no obstacle check, maximum powers."""

    name = method = "rs"


class GreedyDiscPlacement(Placement):
    """City-size placement (beyond the paper, docs/scale.md): greedy maximum coverage on a density grid of the
    devices, lifted over hills, maximum powers; linear in the devices and the grid cells."""

    name = method = "greedy-disc"
    uses_seed = False
