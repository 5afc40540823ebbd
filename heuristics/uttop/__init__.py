"""UTTOP, the route stage: waypoints between fixed hover points minimising f3 (Eq. 16), collision-free.

- :func:`solve_route` (plan -> :class:`RouteResult`), :data:`ALGORITHMS` ("pso-ngdp", "cs", "de", "fa", "ga",
  "pso"; :func:`register_route_algorithm` adds one), :class:`RouteNotFound`;
- the paper's parts: :func:`pretreat` (Algorithm 3), :func:`escape_obstacles` (Algorithm 5), :class:`PSONGDP`;
- tour ordering (beyond the paper): :func:`order_tour`, :func:`tour_length`.
"""

from wpcn_opt.core._tour import ORDER_METHODS, order_tour, tour_length, tsp_tour

from ._algorithm import COMMON_PARAMS, INITS, RouteAlgorithm, SearchOutcome
from ._cs import CS
from ._de import DE
from ._errors import RouteNotFound
from ._escape import escape_obstacles, max_escape_rounds
from ._fa import FA
from ._ga import GA
from ._pretreatment import Slabs, pretreat, slab_index
from ._problem import RouteProblem, normal_start
from ._pso import PSO
from ._pso_ngdp import PSONGDP
from ._repair import finalize_route, route_clearance
from ._scale import SEGMENTS_PER_CHUNK, segment_chunks, segment_waypoints
from ._solve import (
    ALGORITHMS,
    DEFAULT_ALGORITHM,
    MAX_STORED_HISTORY_POINTS,
    WAYPOINTS_PARAM,
    RouteResult,
    make_algorithm,
    register_route_algorithm,
    route_hover_points,
    solve_route,
    stored_history,
    unregister_route_algorithm,
)

__all__ = ["solve_route", "route_hover_points", "RouteResult", "ALGORITHMS", "DEFAULT_ALGORITHM", "WAYPOINTS_PARAM",
           "MAX_STORED_HISTORY_POINTS", "stored_history",
           "make_algorithm", "register_route_algorithm", "unregister_route_algorithm", "RouteNotFound",
           "RouteProblem", "RouteAlgorithm", "COMMON_PARAMS", "INITS", "SearchOutcome", "PSONGDP", "PSO", "DE", "GA",
           "CS", "FA",
           "pretreat", "Slabs", "slab_index", "normal_start", "escape_obstacles", "max_escape_rounds",
           "finalize_route", "route_clearance", "segment_waypoints", "segment_chunks", "SEGMENTS_PER_CHUNK",
           "order_tour", "tsp_tour", "tour_length", "ORDER_METHODS"]
