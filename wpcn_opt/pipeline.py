"""The whole planner as one library call (docs/architecture.md):

    Scenario --UPAOP--> front --select--> hover plan --order tour--> --UTTOP--> Plan --refine--> --verify-->

``run_pipeline(scenario, PipelineConfig(...))`` returns a :class:`PipelineResult` with the final plan, the
heuristic plan before refinement, each stage's result and timing.  This module (with the CLI) is the only part
of ``wpcn_opt`` that imports ``heuristics`` and ``refine``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

from .core._budget import PAPER_GENERATIONS, PAPER_ITERATIONS, PAPER_POP_SIZE, PAPER_WAYPOINTS_PER_SEGMENT
from .core._errors import ValidationError
from .core._evaluate import COVERAGE_MODES
from .core._plan import Plan
from .core._scenario import Scenario
from .core._text import elapsed_progress, format_table
from .core._tour import ORDER_METHODS
from .core._validation import check_bool, check_choice, check_int, check_real

__all__ = ["PipelineConfig", "PipelineResult", "run_pipeline", "format_summary"]


@dataclass(frozen=True, kw_only=True)
class PipelineConfig:
    """Algorithms and budgets of every stage.  Budgets default to the paper's (``wpcn_opt.core._budget``:
    population 50, 300 generations or iterations, K = 10) with the toolkit's additions switched on (TSP
    ordering, refine, verify).  The CLI's ``plan`` command takes its defaults from these fields.

    The hover stage defaults to ``nsga2-kv+seed``: NSGA-II-KV whose initial population also holds greedy
    max-coverage placements and, first of them, the exact maximum-coverage placement of ``certify_coverage``
    (``seeding="exact"``); its f1 equals the proven upper bound on all six paper scenarios, where greedy seeding
    alone reached 96.4-98.4% and the faithful ``nsga2-kv`` about 75% (benchmarks/results/baselines.md).  The
    certificate it computes is the bound the summary reports (one solve).  Pass ``hover_algorithm="nsga2-kv"``
    to reproduce the paper.

    ``route_algorithm=None`` skips the route stage (straight-line tour, K = 0); ``refine=False`` skips refine.

    Every field is validated on construction, before any stage runs: names against the stages' registries
    (``heuristics.upaop.ALGORITHMS``, ``heuristics.uttop.ALGORITHMS``, ``STRATEGIES``, ``ORDER_METHODS``,
    ``COVERAGE_MODES``), budgets against the chosen algorithm's parameter table, so
    ``PipelineConfig(route_pop_size=2)`` raises ``ValidationError`` naming the field and its range.

    ``time_limit_s`` bounds the wall time of each solver call of the tour ordering (HiGHS) and of refine (each
    IPOPT solve); ``None`` leaves only iteration counts binding, so the same seed gives the same numbers on a
    slow or loaded machine (the coverage bound keeps its own limit).
    """

    hover_algorithm: str = "nsga2-kv+seed"
    hover_pop_size: int = PAPER_POP_SIZE
    hover_generations: int = PAPER_GENERATIONS
    selection: str = "cwms"
    order: str = "tsp"
    route_algorithm: str | None = "pso-ngdp"
    n_waypoints: int = PAPER_WAYPOINTS_PER_SEGMENT
    route_pop_size: int = PAPER_POP_SIZE
    route_iterations: int = PAPER_ITERATIONS
    refine: bool = True
    refine_hover: bool = False
    verify: bool = True
    coverage_bound: bool = True
    coverage_mode: str = "distinct"
    seed: int = 0
    time_limit_s: float | None = 30.0

    def __post_init__(self):
        from wpcn_opt.heuristics.upaop import ALGORITHMS as HOVER_ALGORITHMS
        from wpcn_opt.heuristics.upaop import STRATEGIES
        from wpcn_opt.heuristics.uttop import ALGORITHMS as ROUTE_ALGORITHMS
        from wpcn_opt.heuristics.uttop import WAYPOINTS_PARAM

        o = "PipelineConfig"
        check_int(self.seed, "seed", owner=o, lo=0)
        if self.time_limit_s is not None:
            check_real(self.time_limit_s, "time_limit_s", owner=o, lo=0.0, lo_open=True, hi=3600.0)
        check_choice(self.selection, "selection", STRATEGIES, owner=o)
        check_choice(self.order, "order", ORDER_METHODS, owner=o)
        check_choice(self.coverage_mode, "coverage_mode", COVERAGE_MODES, owner=o)
        for name in ("refine", "refine_hover", "verify", "coverage_bound"):
            check_bool(getattr(self, name), name, owner=o)
        HOVER_ALGORITHMS.check(self.hover_algorithm, "hover_algorithm", owner=o)
        _check_budget(HOVER_ALGORITHMS[self.hover_algorithm], f"hover algorithm {self.hover_algorithm!r}",
                      hover_pop_size="pop_size", hover_generations="generations", config=self)
        if self.route_algorithm is None:
            route = ROUTE_ALGORITHMS.base  # no search runs; the budget is still held to the searches' ranges
        else:
            ROUTE_ALGORITHMS.check(self.route_algorithm, "route_algorithm", owner=o)
            route = ROUTE_ALGORITHMS[self.route_algorithm]
        what = "no route search" if self.route_algorithm is None else f"route algorithm {self.route_algorithm!r}"
        _check_budget(route, what, route_pop_size="pop_size", route_iterations="iterations", config=self)
        # 0 flies straight lines without a route search; otherwise the K of solve_route
        check_int(self.n_waypoints, "n_waypoints", owner=o, lo=0, hi=WAYPOINTS_PARAM.hi)

    def replace(self, **changes) -> PipelineConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> PipelineConfig:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValidationError(f"Unknown pipeline option(s) {unknown}; accepted: {sorted(names)}.")
        return cls(**data)


def _check_budget(cls, what: str, *, config: PipelineConfig, **fields) -> None:
    """Each config field (``field=parameter``) against the parameter table of the stage algorithm ``cls``,
    then the algorithm's own cross-parameter checks: the config is refused here, not after a stage ran."""
    table = cls.param_table()
    values = {param: table[param].check(getattr(config, name), name, owner=f"PipelineConfig ({what})", noun="field")
              for name, param in fields.items()}
    cls.check_params(**values)


@dataclass(frozen=True)
class PipelineResult:
    plan: Plan                       #: the final plan (refined when refine ran)
    heuristic_plan: Plan             #: the plan after the heuristic stages, before refine
    config: PipelineConfig
    stage_seconds: dict              #: seconds per stage
    hover_result: object = None
    route_result: object = None
    refine_report: object = None
    verify_result: object = None
    coverage_bound: int | None = None
    extras: dict = field(default_factory=dict)

    @property
    def verified(self) -> bool | None:
        return None if self.verify_result is None else bool(self.verify_result.ok)

    def summary_table(self) -> str:
        """``summary()`` as the table ``wpcn-opt plan`` prints."""
        return format_summary(self.summary())

    def summary(self) -> dict:
        """The numbers of the end-of-run table: coverage (and % of the bound), f2, f3, energy, stage times."""
        o = self.plan.objectives
        e = self.plan.energy()
        h = self.heuristic_plan.objectives
        return {
            "scenario": self.plan.scenario.name, "coverage_mode": self.plan.coverage_mode,
            "covered_devices": o.f1, "coverage_bound": self.coverage_bound,
            "coverage_of_bound": (o.f1 / self.coverage_bound) if self.coverage_bound else None,
            "f2_s": o.f2, "f3_m": o.f3, "flight_energy_j": e["flight_j"], "hover_energy_j": e["hover_j"],
            "heuristic": {"f1": h.f1, "f2_s": h.f2, "f3_m": h.f3},
            "stage_seconds": dict(self.stage_seconds), "verified": self.verified,
            "min_clearance_m": None if self.verify_result is None else self.verify_result.min_clearance_m,
        }


def run_pipeline(scenario: Scenario, config: PipelineConfig | None = None, *, progress: bool = False,
                 **overrides) -> PipelineResult:
    """Plan a mission end to end.  ``overrides`` replace fields of ``config`` (or of the defaults)."""
    from wpcn_opt.heuristics.upaop import certify_coverage, select, solve_hover
    from wpcn_opt.heuristics.uttop import solve_route

    if not isinstance(scenario, Scenario):
        raise ValidationError("run_pipeline needs a Scenario (use Scenario.paper(k) or Scenario.from_dict).")
    config = (config or PipelineConfig()).replace(**overrides) if overrides else (config or PipelineConfig())
    seconds: dict = {}

    t = time.perf_counter()
    hover = solve_hover(scenario, config.hover_algorithm, pop_size=config.hover_pop_size,
                        generations=config.hover_generations, seed=config.seed,
                        coverage_mode=config.coverage_mode, progress=progress)
    plan = select(hover, config.selection)
    seconds["hover"] = time.perf_counter() - t

    bound = None
    if config.coverage_bound and config.coverage_mode == "distinct":
        certificate = hover.extra.get("coverage_certificate")  # the exact seeding solved the programs already
        if certificate is not None:
            bound = int(certificate["upper_bound"])
        else:
            t = time.perf_counter()
            with elapsed_progress("coverage bound: integer programs", progress):
                bound = int(certify_coverage(scenario).upper_bound)
            seconds["coverage_bound"] = time.perf_counter() - t

    route = None
    t = time.perf_counter()
    if config.route_algorithm is not None and config.n_waypoints > 0:
        route = solve_route(plan, K=config.n_waypoints, algorithm=config.route_algorithm,
                            pop_size=config.route_pop_size, iterations=config.route_iterations, seed=config.seed,
                            order=config.order, progress=progress, report_as_is=False,
                            time_limit_s=config.time_limit_s)
        plan = route.plan
    elif config.order == "tsp":
        from .core._tour import order_tour
        perm = order_tour(plan.hover_points, method="tsp", time_limit_s=config.time_limit_s)
        plan = plan.replace(hover_points=plan.hover_points[perm], charging_power_w=plan.charging_power_w[perm])
    seconds["route"] = time.perf_counter() - t
    heuristic_plan = plan

    report = None
    if config.refine:
        from wpcn_opt.refine import refine
        t = time.perf_counter()
        # waypoints=True also for a straight (K = 0) tour: refine repairs one that crosses a hill
        with elapsed_progress("refine: power program, waypoint NLP, verification", progress):
            plan, report = refine(plan, powers=True, waypoints=True, hover=config.refine_hover,
                                  max_seconds=config.time_limit_s)
        seconds["refine"] = time.perf_counter() - t

    verdict = None
    if config.verify:
        from wpcn_opt.refine import verify
        t = time.perf_counter()
        with elapsed_progress("verify", progress):
            verdict = verify(plan)
        seconds["verify"] = time.perf_counter() - t

    return PipelineResult(plan=plan, heuristic_plan=heuristic_plan, config=config, stage_seconds=seconds,
                          hover_result=hover, route_result=route, refine_report=report, verify_result=verdict,
                          coverage_bound=bound)


def format_summary(s: dict) -> str:
    """The end-of-run table of ``PipelineResult.summary()`` (what ``wpcn-opt plan`` prints)."""
    cov = f"{s['covered_devices']:g}"
    if s.get("coverage_bound"):
        cov += f" ({100 * s['coverage_of_bound']:.1f}% of bound {s['coverage_bound']})"
    h = s["heuristic"]
    rows = [["covered devices (f1)", f"{h['f1']:g}", cov],
            ["time objective f2 (s)", f"{h['f2_s']:.2f}", f"{s['f2_s']:.2f}"],
            ["route length f3 (m)", f"{h['f3_m']:.2f}", f"{s['f3_m']:.2f}"],
            ["flight energy (J)", "", f"{s['flight_energy_j']:.0f}"],
            ["hover energy (J)", "", f"{s['hover_energy_j']:.0f}"]]
    lines = [f"{s['scenario']} ({s['coverage_mode']} coverage)",
             format_table(["", "heuristic", "final"], rows), ""]
    lines.append("stage seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in s["stage_seconds"].items()))
    if s["verified"] is not None:
        lines.append(f"verification: {'collision-free' if s['verified'] else 'COLLIDES'}"
                     f" (least clearance {s['min_clearance_m']:.2f} m)")
    return "\n".join(lines)
