"""The sortie view of a plan: what the UAV flies from home to home, checked against the plan by hand."""

import numpy as np
import pytest

from wpcn_opt import Scenario
from wpcn_opt.core import hover_power_w, propulsion_power_w

from .test_route_fixtures import level_route


@pytest.fixture(scope="module")
def plan():
    return level_route(Scenario.paper(1, seed=0), "us", 2, 28.0)


def test_closed_tour_is_one_sortie_from_the_ground_below_hover_point_1(plan):
    (s,) = plan.sorties
    q = plan.hover_points
    ground = float(plan.scenario.terrain.height(q[:1, 0], q[:1, 1])[0])
    assert s.home_m.tolist() == pytest.approx([q[0, 0], q[0, 1], ground])
    assert s.path_m[0].tolist() == s.path_m[-1].tolist() == q[0].tolist()
    assert s.climb_m == s.descent_m == pytest.approx(q[0, 2] - ground)
    # the tour itself is the paper's f3; the climb and the descent come on top
    assert s.flight_length_m == pytest.approx(plan.objectives.f3 + 2 * (q[0, 2] - ground), rel=1e-12)
    assert [st.hover_index for st in s.stops] == list(range(len(q)))
    for st in s.stops:
        assert s.path_m[st.path_index].tolist() == q[st.hover_index].tolist()
    assert sum(len(st.devices) for st in s.stops) == plan.objectives.f1


def test_sortie_energy_is_the_propulsion_model_by_hand(plan):
    (s,) = plan.sorties
    uav = plan.scenario.uav
    ev = plan.evaluation
    hover_s = float(ev.hover_time_s.sum())
    assert s.hover_time_s == pytest.approx(hover_s)
    e = s.energy_j(uav)
    v = uav.speed_mps
    assert e["flight_j"] == pytest.approx(float(propulsion_power_w(v, uav)) * s.flight_length_m / v, rel=1e-12)
    assert e["hover_j"] == pytest.approx(hover_power_w(uav) * hover_s, rel=1e-12)
    assert s.mission_time_s == pytest.approx(s.flight_length_m / v + hover_s)
    assert np.isclose(e["total_j"], e["flight_j"] + e["hover_j"])
