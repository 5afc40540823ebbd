"""The hover-stage algorithm base: the parameter table, seeding, timing, progress, the history and the final
front.  A subclass sets ``name``, declares its own constructor parameters in ``_params`` (``name: Param``,
``wpcn_opt.core._registry``; ``pop_size`` and ``generations`` come from this base), and implements ``_run``.
The constructor validates every parameter, so a bad value is refused before anything runs."""

from __future__ import annotations

import time

import numpy as np
from threadpoolctl import threadpool_limits

from wpcn_opt.core import Scenario, ValidationError, __version__
from wpcn_opt.core._budget import PAPER_GENERATIONS, PAPER_POP_SIZE
from wpcn_opt.core._evaluate import COVERAGE_MODES
from wpcn_opt.core._registry import Parameterised, integer
from wpcn_opt.core._validation import check_bool, check_choice, check_int

from ._encoding import HoverEncoding
from ._front import History, HoverResult, non_dominated

__all__ = ["HoverAlgorithm", "Run"]


class Run:
    """What ``_run`` gets: the encoding, its random generator, the pymoo seed, the history and a progress tick."""

    def __init__(self, encoding, rng, seed, history, bar, generations, pop_size, user_seed=0):
        self.encoding, self.rng, self.seed, self.history = encoding, rng, seed, history
        self.user_seed = user_seed
        self._bar = bar
        self.generations, self.pop_size = generations, pop_size
        self.n_evals = 0
        #: facts the run hands to its result's ``extra`` (the exact seeding's ``coverage_certificate``)
        self.extra: dict = {}

    def evaluate(self, X):
        self.n_evals += len(X)
        return self.encoding.evaluate(X)

    def tick(self, generation, F, CV):
        self.history.record(generation, self.n_evals, F, CV)
        if self._bar is not None:
            self._bar.update(1)


class HoverAlgorithm(Parameterised):
    """Base of every UPAOP algorithm.  ``solve`` does the bookkeeping; ``_run(run) -> (X, F, CV)`` returns the
    candidates of the final front (their non-dominated feasible rows are kept)."""

    name = "?"
    #: False for the search-free placements, whose front does not depend on ``pop_size`` and ``generations``
    uses_budget = True
    #: False for the deterministic placements (US, greedy-disc), whose result does not depend on the seed
    uses_seed = True
    _params = {
        "pop_size": integer(PAPER_POP_SIZE, 4, 100_000),
        "generations": integer(PAPER_GENERATIONS, 1, 1_000_000),
    }

    @classmethod
    def owner(cls) -> str:
        return f"algorithm {cls.name!r}"

    def solve(self, scenario: Scenario, *, seed: int = 0, coverage_mode: str = "distinct",
              progress: bool = False, history_points: int = 1000) -> HoverResult:
        if not isinstance(scenario, Scenario):
            raise ValidationError(f"The 'scenario' parameter must be a Scenario. Got {type(scenario).__name__} "
                                  "instead.")
        seed = check_int(seed, "seed", owner=self.owner(), lo=0, hi=2**63 - 1)
        check_choice(coverage_mode, "coverage_mode", COVERAGE_MODES, owner=self.owner())
        progress = check_bool(progress, "progress", owner=self.owner())
        enc = HoverEncoding(scenario, coverage_mode)
        ss = np.random.SeedSequence(seed)
        rng = np.random.default_rng(ss.spawn(1)[0])
        pymoo_seed = int(ss.generate_state(1)[0] % (2**31 - 1))
        history = History(scenario, max_points=history_points)
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=self._n_ticks(), desc=self.name, unit="gen", leave=False)
        t0 = time.perf_counter()
        run = Run(enc, rng, pymoo_seed, history, bar, self.generations, self.pop_size, user_seed=seed)
        try:
            # one BLAS thread: the matrices here are tiny (population x population), where threads only contend
            with threadpool_limits(1):
                X, F, CV = self._run(run)
        finally:
            if bar is not None:
                bar.close()
        seconds = time.perf_counter() - t0
        return self._result(enc, X, F, CV, seed, seconds, history, run.extra)

    def _n_ticks(self) -> int:
        return self.generations + 1  # the initial population, then one tick per generation

    def _result(self, enc, X, F, CV, seed, seconds, history, extra=None) -> HoverResult:
        X, F, CV = np.atleast_2d(X), np.atleast_2d(F), np.asarray(CV).ravel()
        feasible = np.flatnonzero(CV <= 0)
        if feasible.size == 0:
            from wpcn_opt.core import NoFeasibleHover
            raise NoFeasibleHover(f"{self.name}: no solution satisfies C4 (every candidate has a hover point "
                                  "over a hill higher than the hover ceiling).")
        keep = feasible[non_dominated(F[feasible])]
        prov = {"algorithm": self.name, "seed": seed, "generations": self.generations, "pop_size": self.pop_size,
                "seconds": round(seconds, 6), "version": __version__, "coverage_mode": enc.coverage_mode,
                "stage": "upaop"}
        plans = [enc.to_plan(X[i], dict(prov)) for i in keep]
        # F from the plans themselves, so the front reports exactly what Plan.objectives computes
        Fp = np.array([[-p.objectives.f1, p.objectives.f2] for p in plans])
        return HoverResult(plans=plans, F=Fp, history=history.to_dict(), algorithm=self.name, seed=seed,
                           seconds=seconds, coverage_mode=enc.coverage_mode, pop_size=self.pop_size,
                           generations=self.generations, extra=dict(extra or {}))

    def _run(self, run: Run):  # pragma: no cover - abstract
        raise NotImplementedError
