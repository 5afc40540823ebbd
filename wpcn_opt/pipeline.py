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
from .core._errors import NoSafePlanError, ValidationError
from .core._evaluate import COVERAGE_MODES
from .core._mission import format_mission, mission_summary
from .core._params import BATTERY_RESERVE, BATTERY_WH, J_PER_WH
from .core._physics import check_speed, cruise_speed_mps
from .core._plan import Plan
from .core._scenario import Scenario
from .core._text import elapsed_progress, format_table
from .core._tour import ORDER_METHODS, TSP_EXACT_MAX
from .core._validation import check_bool, check_choice, check_int, check_real

#: splits tried for a mission with a home: the split uses straight legs, so a routed sortie whose detours take
#: it over the battery budget is split again with the budget shrunk by its excess
MAX_SPLIT_ROUNDS = 4

__all__ = ["PipelineConfig", "PipelineResult", "run_pipeline", "format_summary", "SCALE_PATHS",
           "LARGE_MIN_DEVICES", "LARGE_MIN_HOVER_POINTS", "pipeline_path"]

#: which algorithms the pipeline runs: ``auto`` (by size), ``paper`` (the paper's stages) or ``large`` (the
#: city-size stages of docs/scale.md)
SCALE_PATHS = ("auto", "paper", "large")
#: ``auto`` takes the large path from this many devices: at 10,000 devices the paper's hover search spends
#: minutes evolving one power per device and the coverage certificate's integer programs stop scaling
#: (benchmarks/results/scale.md)
LARGE_MIN_DEVICES = 10_000
#: ... or above this many hover points, where the exact tour ordering gives way to LKH-3 (``TSP_EXACT_MAX``)
LARGE_MIN_HOVER_POINTS = 61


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

    ``speed``: the cruise speed, ``"min-power"`` (the paper's 10.21 m/s), ``"max-range"`` (least energy per
    metre, about 18.3 m/s) or m/s; None keeps the scenario's (``uav.speed_mps``).  ``battery_wh`` and
    ``battery_reserve`` replace the scenario's battery (``uav``); for a scenario with a home the hover points are
    split into sorties that each fit it (``core._sorties``).
    ``scale`` picks the algorithms (docs/scale.md): ``paper`` the stages above, ``large`` the city-size ones
    (greedy-disc placement, LP-dual coverage bound, LKH-3 ordering, per-segment waypoints, the power program,
    FCL verification; hover and route budgets unused), ``auto`` (the default) the large path from
    ``LARGE_MIN_DEVICES`` devices or ``LARGE_MIN_HOVER_POINTS`` hover points, the paper path below.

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
    speed: str | float | None = None
    battery_wh: float | None = None
    battery_reserve: float | None = None
    scale: str = "auto"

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
        if self.speed is not None:
            check_speed(self.speed, "speed", owner=o)
        if self.battery_wh is not None:
            BATTERY_WH.check(self.battery_wh, "battery_wh", o, noun="field")
        if self.battery_reserve is not None:
            BATTERY_RESERVE.check(self.battery_reserve, "battery_reserve", o, noun="field")
        check_choice(self.scale, "scale", SCALE_PATHS, owner=o)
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

    def apply_uav(self, scenario: Scenario) -> Scenario:
        """``scenario`` with this config's cruise speed and battery in its ``uav`` (unchanged where None)."""
        uav = scenario.uav
        changes = {}
        if self.speed is not None:
            changes["speed_mps"] = cruise_speed_mps(self.speed, uav)
        if self.battery_wh is not None:
            changes["battery_wh"] = float(self.battery_wh)
        if self.battery_reserve is not None:
            changes["battery_reserve"] = float(self.battery_reserve)
        return scenario.replace(uav=dataclasses.replace(uav, **changes)) if changes else scenario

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
            "mission": mission_summary(self.plan),
        }


def pipeline_path(scenario: Scenario, config: PipelineConfig) -> str:
    """``paper`` or ``large``: the path ``config.scale`` takes for ``scenario`` (``auto``: by size)."""
    if config.scale != "auto":
        return config.scale
    large = scenario.n_devices >= LARGE_MIN_DEVICES or scenario.n_hover_points >= LARGE_MIN_HOVER_POINTS
    return "large" if large else "paper"


def run_pipeline(scenario: Scenario, config: PipelineConfig | None = None, *, progress: bool = False,
                 mapper=None, **overrides) -> PipelineResult:
    """Plan a mission end to end.  ``overrides`` replace fields of ``config`` (or of the defaults).

    ``mapper(function, items) -> list`` runs the large path's independent per-segment work (default: in this
    process, in order; ``wpcn_opt.experiments.dask_session(...).map`` runs it on a Dask cluster with the same
    result)."""
    from wpcn_opt.heuristics.upaop import certify_coverage, select, solve_hover

    if not isinstance(scenario, Scenario):
        raise ValidationError("run_pipeline needs a Scenario (use Scenario.paper(k) or Scenario.from_dict).")
    config = (config or PipelineConfig()).replace(**overrides) if overrides else (config or PipelineConfig())
    scenario = config.apply_uav(scenario)
    path = pipeline_path(scenario, config)
    if path == "large":
        return _run_large(scenario, config, progress=progress, mapper=mapper)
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

    def route_stage(plan):
        return _route_and_refine(plan, config, seconds, progress)

    (plan, heuristic_plan, route, report), extras = _fit_battery(plan, config, seconds, route_stage)
    verdict = _verify(plan, config, seconds, progress)
    return PipelineResult(plan=plan, heuristic_plan=heuristic_plan, config=config, stage_seconds=seconds,
                          hover_result=hover, route_result=route, refine_report=report, verify_result=verdict,
                          coverage_bound=bound, extras={"path": "paper", **extras})


def _fit_battery(hover_plan, config, seconds, route_stage):
    """``(route_stage(plan), extras)``: the routed mission of ``hover_plan``.  With a home its hover points are first
    split into sorties that fit the battery (``plan_sorties``, timed as ``order``); a routed sortie whose detours
    take it over the usable energy is split again with the budget shrunk by its excess (``MAX_SPLIT_ROUNDS``).
    ``route_stage(plan) -> (plan, heuristic plan, route result, refine report)``."""
    scenario = hover_plan.scenario
    if not scenario.has_home:
        return route_stage(hover_plan), {}
    from .core._sorties import plan_sorties

    usable_j = scenario.uav.usable_energy_j
    budget_j = usable_j
    for split_round in range(1, MAX_SPLIT_ROUNDS + 1):
        t = time.perf_counter()
        plan = plan_sorties(hover_plan, budget_j=budget_j, time_limit_s=config.time_limit_s)
        seconds["order"] = seconds.get("order", 0.0) + time.perf_counter() - t
        out = route_stage(plan)
        need = max(s.energy_j(scenario.uav)["total_j"] for s in out[0].sorties)
        if need <= usable_j:
            return out, {"split_rounds": split_round, "split_budget_wh": budget_j / J_PER_WH}
        budget_j *= usable_j / need
    raise NoSafePlanError(f"No split into sorties fits the battery after {MAX_SPLIT_ROUNDS} rounds: the routed "
                          f"sorties' detours keep one of them above the usable {usable_j / J_PER_WH:.1f} Wh.")


def _refine(plan, config, seconds, progress, *, waypoints, hover, label):
    """The refine stage when ``config.refine``, timed into ``seconds``: ``(plan, refine report or None)``."""
    report = None
    if config.refine:
        from wpcn_opt.refine import refine
        t = time.perf_counter()
        with elapsed_progress(label, progress):
            plan, report = refine(plan, powers=True, waypoints=waypoints, hover=hover,
                                  max_seconds=config.time_limit_s)
        seconds["refine"] = seconds.get("refine", 0.0) + time.perf_counter() - t
    return plan, report


def _verify(plan, config, seconds, progress):
    """The final verification when ``config.verify``, timed into ``seconds``: the verdict or None."""
    verdict = None
    if config.verify:
        from wpcn_opt.refine import verify
        t = time.perf_counter()
        with elapsed_progress("verify", progress):
            verdict = verify(plan)
        seconds["verify"] = time.perf_counter() - t
    return verdict


def _local_map(function, items) -> list:
    return [function(item) for item in items]


def _run_large(scenario: Scenario, config: PipelineConfig, *, progress: bool, mapper) -> PipelineResult:
    """The city-size path (docs/scale.md): every stage linear or near-linear in N and M."""
    from wpcn_opt.heuristics.upaop import coverage_dual_bound, select, solve_hover

    mapper = mapper or _local_map
    seconds: dict = {}
    t = time.perf_counter()
    with elapsed_progress("hover: greedy-disc placement", progress):
        hover = solve_hover(scenario, "greedy-disc", seed=config.seed, coverage_mode=config.coverage_mode)
        plan = select(hover, config.selection)
    seconds["hover"] = time.perf_counter() - t

    bound = dual = None
    if config.coverage_bound and config.coverage_mode == "distinct":
        t = time.perf_counter()
        with elapsed_progress("coverage bound: LP dual on the density grid", progress):
            dual = coverage_dual_bound(scenario)
        bound = dual.bound
        seconds["coverage_bound"] = time.perf_counter() - t

    def route_stage(plan):
        return _large_route_and_refine(plan, config, seconds, progress, mapper)

    (plan, heuristic_plan, _, report), extras = _fit_battery(plan, config, seconds, route_stage)
    verdict = _verify(plan, config, seconds, progress)
    why = "scale='large'" if config.scale == "large" else (
        f"scale='auto': N = {scenario.n_devices} >= {LARGE_MIN_DEVICES} or M = {scenario.n_hover_points} >= "
        f"{LARGE_MIN_HOVER_POINTS}")
    path = {"path": "large", "reason": why, "hover": "greedy-disc", "bound": None if dual is None else dual.to_dict(),
            "order": "lkh-3" if scenario.n_hover_points > TSP_EXACT_MAX and config.order == "tsp" else config.order,
            "route": "per-segment: straight, climb-cruise-descend or detour", "refine": "powers (waypoints NLP off)"}
    plan = plan.replace(provenance={**plan.provenance, "pipeline": path})
    return PipelineResult(plan=plan, heuristic_plan=heuristic_plan, config=config, stage_seconds=seconds,
                          hover_result=hover, route_result=None, refine_report=report, verify_result=verdict,
                          coverage_bound=bound, extras={**path, **extras})


def _large_route_and_refine(plan, config, seconds, progress, mapper):
    """The large path's order (the closed tour; sorties come ordered), per-segment route and power program:
    (plan, heuristic plan, None, report)."""
    from functools import partial

    import numpy as np

    from wpcn_opt.heuristics.uttop import segment_chunks

    from .core._tour import order_tour

    scenario = plan.scenario
    perm = None
    if not scenario.has_home:
        t = time.perf_counter()
        with elapsed_progress("order: tour", progress):
            perm = order_tour(plan.hover_points, config.order, time_limit_s=config.time_limit_s)
            plan = plan.replace(hover_points=plan.hover_points[perm], charging_power_w=plan.charging_power_w[perm])
        seconds["order"] = seconds.get("order", 0.0) + time.perf_counter() - t

    t = time.perf_counter()
    k = config.n_waypoints if config.route_algorithm is not None else 0
    if k > 0:
        with elapsed_progress("route: per-segment waypoints", progress):
            work = partial(_segment_work, scenario, plan.hover_points, k, plan.legs)
            parts = mapper(work, segment_chunks(plan.n_legs))
            w = np.concatenate([p[0] for p in parts])
        route_prov = {"algorithm": "per-segment", "K": k, "order": config.order,
                      "min_clearance_m": float(min(float(p[1].min()) for p in parts))}
        if perm is not None:
            route_prov["permutation"] = perm.tolist()
        plan = plan.replace(waypoints=w, provenance={**plan.provenance, "route": route_prov})
    seconds["route"] = seconds.get("route", 0.0) + time.perf_counter() - t
    heuristic_plan = plan
    plan, report = _refine(plan, config, seconds, progress, waypoints=False, hover=False,
                           label="refine: power program")
    return plan, heuristic_plan, None, report


def _route_and_refine(plan, config, seconds, progress):
    """The route stage (or the tour order alone) and refine: (plan, heuristic plan, route result, report)."""
    from wpcn_opt.heuristics.uttop import solve_route

    route = None
    t = time.perf_counter()
    if config.route_algorithm is not None and config.n_waypoints > 0:
        route = solve_route(plan, K=config.n_waypoints, algorithm=config.route_algorithm,
                            pop_size=config.route_pop_size, iterations=config.route_iterations, seed=config.seed,
                            order=config.order, progress=progress, report_as_is=False,
                            time_limit_s=config.time_limit_s)
        plan = route.plan
    elif config.order == "tsp":
        from .core._tour import order_mission
        perm = order_mission(plan.hover_points, method="tsp", time_limit_s=config.time_limit_s, **plan.legs)
        plan = plan.replace(hover_points=plan.hover_points[perm], charging_power_w=plan.charging_power_w[perm])
    seconds["route"] = seconds.get("route", 0.0) + time.perf_counter() - t
    heuristic_plan = plan

    # waypoints=True also for a straight (K = 0) tour: refine repairs one that crosses a hill
    plan, report = _refine(plan, config, seconds, progress, waypoints=True, hover=config.refine_hover,
                           label="refine: power program, waypoint NLP, verification")
    return plan, heuristic_plan, route, report


def _segment_work(scenario, hover_points, k, legs, chunk):
    """One chunk ``(start, stop)`` of legs' waypoints (a top-level function, so a Dask worker can run it);
    ``legs``: ``Plan.legs``."""
    from wpcn_opt.heuristics.uttop import segment_waypoints
    return segment_waypoints(scenario, hover_points, k, *chunk, **legs)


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
    if s.get("mission"):
        lines += [format_mission(s["mission"]), ""]
    lines.append("stage seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in s["stage_seconds"].items()))
    if s["verified"] is not None:
        lines.append(f"verification: {'collision-free' if s['verified'] else 'COLLIDES'}"
                     f" (least clearance {s['min_clearance_m']:.2f} m)")
    return "\n".join(lines)
