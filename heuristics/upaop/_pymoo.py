"""Running a pymoo algorithm on the hover problem: the vectorized ``Problem``, the repair, and the ask-and-tell
loop that records the history."""

from __future__ import annotations

from pymoo.core.problem import Problem
from pymoo.core.repair import Repair

from ._base import Run

__all__ = ["HoverProblem", "HoverRepair", "run_pymoo"]


class HoverProblem(Problem):
    """(-f1, f2) and one inequality constraint G = CV <= 0 (the C4 shortfall left after repair) over whole
    populations, through ``HoverEncoding.evaluate`` (the core evaluator)."""

    def __init__(self, run: Run):
        enc = run.encoding
        super().__init__(n_var=enc.n_var, n_obj=2, n_ieq_constr=1, xl=enc.xl, xu=enc.xu)
        self.run = run

    def _evaluate(self, X, out, *args, **kwargs):
        F, CV = self.run.evaluate(X)
        out["F"] = F
        out["G"] = CV[:, None]


class HoverRepair(Repair):
    """Clip to the box and lift hover points above the terrain (``HoverEncoding.repair``)."""

    def __init__(self, encoding):
        super().__init__()
        self.encoding = encoding

    def _do(self, problem, X, **kwargs):
        return self.encoding.repair(X)


def run_pymoo(run: Run, algorithm):
    """Ask-and-tell loop of a configured pymoo algorithm (its ``sampling`` already set to ``X0``): the initial
    population then ``run.generations`` generations of offspring (pymoo counts the initial population as its
    generation 1, so it runs ``n_gen = generations + 1``); returns the final population's ``(X, F, CV)``."""
    problem = HoverProblem(run)
    algorithm.setup(problem, termination=("n_gen", run.generations + 1), seed=run.seed, verbose=False)
    gen = -1
    while algorithm.has_next():
        algorithm.next()
        gen += 1
        pop = algorithm.pop
        run.tick(gen, pop.get("F"), pop.get("CV").ravel())
    pop = algorithm.pop
    return pop.get("X"), pop.get("F"), pop.get("CV").ravel()
