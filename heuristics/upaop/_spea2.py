"""SPEA-II (Zitzler, Laumanns, Thiele 2001), the paper's baseline, on pymoo's implementation: strength-based
fitness with k-th nearest-neighbour density, archive truncation, SBX and polynomial mutation (pymoo defaults);
random initialisation; same repair and constraint-domination as NSGA-II (``_nsga2.py``)."""

from __future__ import annotations

from pymoo.algorithms.moo.spea2 import SPEA2 as _PymooSPEA2
from pymoo.algorithms.moo.spea2 import SPEA2Survival, spea_binary_tournament
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.mutation.pm import PM
from pymoo.operators.selection.tournament import TournamentSelection

from ._base import HoverAlgorithm, Run
from ._init import random_population
from ._pymoo import HoverRepair, run_pymoo

__all__ = ["SPEA2"]


class SPEA2(HoverAlgorithm):
    """SPEA-II with an archive of ``pop_size`` solutions."""

    name = "spea2"

    def _run(self, run: Run):
        X0 = random_population(run.encoding, self.pop_size, run.rng)
        # fresh operators: pymoo's default SPEA2Survival is one shared object whose normalisation state would
        # carry over from one run to the next (and break same-seed reproducibility)
        algo = _PymooSPEA2(pop_size=self.pop_size, sampling=X0, selection=TournamentSelection(spea_binary_tournament),
                           crossover=SBX(), mutation=PM(), survival=SPEA2Survival(normalize=True),
                           repair=HoverRepair(run.encoding), eliminate_duplicates=False)
        return run_pymoo(run, algo)
