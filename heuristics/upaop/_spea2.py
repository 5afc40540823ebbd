"""SPEA-II (Zitzler, Laumanns, Thiele 2001), the paper's baseline, on pymoo's implementation: strength-based
fitness with k-th nearest-neighbour density, archive truncation, SBX and polynomial mutation (pymoo defaults);
random initialisation; same repair and constraint-domination as NSGA-II (``_nsga2.py``)."""

from __future__ import annotations

from pymoo.algorithms.moo.spea2 import SPEA2 as _PymooSPEA2

from ._base import HoverAlgorithm, Run
from ._init import random_population
from ._pymoo import HoverRepair, run_pymoo

__all__ = ["SPEA2"]


class SPEA2(HoverAlgorithm):
    """SPEA-II with an archive of ``pop_size`` solutions."""

    name = "spea2"

    def _run(self, run: Run):
        X0 = random_population(run.encoding, self.pop_size, run.rng)
        algo = _PymooSPEA2(pop_size=self.pop_size, sampling=X0, repair=HoverRepair(run.encoding),
                           eliminate_duplicates=False)
        return run_pymoo(run, algo)
