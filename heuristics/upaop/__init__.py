"""UPAOP, the hover stage: hover points and powers minimising (-f1, f2).

``solve_hover(scenario, algorithm)`` runs one of ``ALGORITHMS`` (NSGA-II-KV and every comparison algorithm of
the paper, plus ``nsga2-kv+seed``; ``register_hover_algorithm`` adds one) and returns a ``HoverResult`` front;
``select(front, "cwms"|"tems")`` picks a plan; ``certify_coverage(scenario)`` gives the best feasible distinct
coverage and a proven upper bound (integer programs over the exact candidate set), ``coverage_upper_bound`` the
relaxed grid bound.
"""

from ._archive import Archive
from ._base import HoverAlgorithm
from ._baselines import GreedyDiscPlacement, KMeansPlacement, RandomPlacement, UniformPlacement
from ._cover import (
    DEFAULT_CERTIFY_TIME_LIMIT_S,
    CandidateGrid,
    CoverageBound,
    CoverageCertificate,
    candidate_grid,
    certify_coverage,
    coverage_upper_bound,
    disc_candidates,
    greedy_cover,
)
from ._encoding import HoverEncoding
from ._front import (
    FRONT_FORMAT,
    FRONT_VERSION,
    HV_REF_F2_PER_HOVER_S,
    History,
    HoverResult,
    front_hypervolume,
    hypervolume,
    non_dominated,
)
from ._init import greedy_population, kmeans_population, random_population
from ._moda import MODA
from ._mssa import MSSA
from ._nsga2 import NSGA2, NSGA2KV, NSGA2KVSeed
from ._placements import (
    PLACEMENTS,
    grid_layout,
    kmeans_centres,
    place,
    place_greedy_disc,
    place_kmeans,
    place_random,
    place_uniform,
)
from ._scale import SCALE_GRID_STEP_M, DualBound, coverage_dual_bound, greedy_disc_cover
from ._select import DEFAULT_TEMS_COVERAGE_FRACTION, STRATEGIES, select
from ._solve import (
    ALGORITHMS,
    DEFAULT_ALGORITHM,
    PLACEMENT_ALGORITHMS,
    SEARCH_ALGORITHMS,
    make_algorithm,
    register_hover_algorithm,
    solve_hover,
    unregister_hover_algorithm,
)
from ._spea2 import SPEA2

__all__ = ["PLACEMENTS", "grid_layout", "kmeans_centres", "place", "place_kmeans", "place_random",
           "place_uniform", "place_greedy_disc", "GreedyDiscPlacement", "coverage_dual_bound", "DualBound",
           "greedy_disc_cover", "SCALE_GRID_STEP_M",
           "solve_hover", "make_algorithm", "ALGORITHMS", "DEFAULT_ALGORITHM", "SEARCH_ALGORITHMS",
           "PLACEMENT_ALGORITHMS", "register_hover_algorithm", "unregister_hover_algorithm",
           "HoverAlgorithm", "NSGA2", "NSGA2KV", "NSGA2KVSeed", "SPEA2", "MODA", "MSSA", "KMeansPlacement",
           "UniformPlacement", "RandomPlacement", "HoverEncoding", "HoverResult", "History", "Archive",
           "non_dominated", "hypervolume", "front_hypervolume", "HV_REF_F2_PER_HOVER_S", "FRONT_FORMAT",
           "FRONT_VERSION",
           "select", "STRATEGIES", "DEFAULT_TEMS_COVERAGE_FRACTION",
           "coverage_upper_bound", "CoverageBound", "certify_coverage", "CoverageCertificate", "disc_candidates",
           "DEFAULT_CERTIFY_TIME_LIMIT_S", "candidate_grid", "CandidateGrid", "greedy_cover",
           "random_population", "kmeans_population", "greedy_population"]
