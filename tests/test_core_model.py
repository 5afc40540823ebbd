"""Hand-worked checks of the model (Eq. 1-16) on a tiny scenario, and the physics constants."""

import math

import numpy as np
import pytest

from wpcn_opt import (
    Obstacle,
    Plan,
    RadioParams,
    Scenario,
    UAVParams,
    hover_power_w,
    minimum_power_speed,
    propulsion_power_w,
    route_energy_j,
)

# Two hover points, five devices, one hill far away.  Distances: hover 0 reaches devices 0, 1, 2 (11.2, 11.2,
# 14.1 m), hover 1 reaches devices 1, 2, 3 (17.0, 12.8, 9.4 m); device 4 is out of range of both.  Devices 1
# and 2 are shared, which tells the coverage modes apart.
DEVICES = [[100.0, 100.0], [110.0, 100.0], [115.0, 100.0], [130.0, 100.0], [300.0, 300.0]]
HOVER = [[105.0, 100.0, 10.0], [125.0, 100.0, 8.0]]
PC = [2.0, 3.0]
PT = [0.5, 0.2, 1.0, 0.1, 0.7]


def tiny(**kw):
    return Scenario(name="tiny", devices_m=DEVICES, n_hover_points=2,
                    obstacles=(Obstacle(400.0, 400.0, 10.0, 30.0, 30.0),), **kw)


def by_hand(scenario, mode):
    """Eq. 1-15 written out with the math module, one device at a time."""
    r = RadioParams()
    noise = 10 ** ((-100 - 30) / 10)
    beta0 = 10 ** (-60 / 10)
    covered = {}  # (j, i) -> (d, gain, rate)
    for j, (x, y, z) in enumerate(HOVER):
        for i, (X, Y) in enumerate(DEVICES):
            d = math.sqrt((X - x) ** 2 + (Y - y) ** 2 + z**2)
            if d > 20.0:
                continue
            theta = 180 / math.pi * math.asin(z / d)
            plos = 1 / (1 + 10 * math.exp(-0.6 * (theta - 10)))
            gain = (plos + (1 - plos) * 0.2) * beta0 * d**-2.0
            rate = 1e6 * math.log2(1 + PT[i] * gain / noise)
            if rate >= r.rate_min_bps:
                covered[(j, i)] = (d, gain, rate)
    if mode == "distinct":
        best = {}
        for (j, i), v in covered.items():
            if i not in best or v[1] > covered[(best[i], i)][1]:
                best[i] = j
        served = {(j, i): covered[(j, i)] for i, j in best.items()}
    else:
        served = covered
    f1, f2 = 0, 0.0
    for j in range(2):
        pairs = [(i, v) for (jj, i), v in served.items() if jj == j]
        if not pairs:
            f2 += scenario.penalty_s
            continue
        tc = max(10 * (v[0] + 30) ** 2 / (36 * PC[j]) for _, v in pairs)
        tdc = sum(1e8 / v[2] for _, v in pairs)
        f1 += len(pairs)
        f2 += max(tc, tdc) + abs(tc - tdc)
    return f1, f2, served


@pytest.mark.parametrize("mode", ["distinct", "paper"])
def test_tiny_scenario_matches_hand_computation(mode):
    sc = tiny()
    plan = Plan(scenario=sc, hover_points=HOVER, charging_power_w=PC, device_power_w=PT, coverage_mode=mode)
    f1, f2, served = by_hand(sc, mode)
    # the set-up is what the comment claims
    assert {i for (_, i) in served} == {0, 1, 2, 3}
    assert f1 == (4 if mode == "distinct" else 6)
    assert plan.objectives.f1 == f1
    assert plan.objectives.f2 == pytest.approx(f2, rel=1e-12)
    # f3: closed straight tour q1 -> q2 -> q1
    leg = math.sqrt(20**2 + 0 + 2**2)
    assert plan.objectives.f3 == pytest.approx(2 * leg, rel=1e-14)


def test_tiny_tour_through_waypoints():
    sc = tiny()
    w = [[[110.0, 105.0, 12.0], [120.0, 105.0, 12.0]], [[120.0, 95.0, 9.0], [110.0, 95.0, 9.0]]]
    plan = Plan(scenario=sc, hover_points=HOVER, charging_power_w=PC, device_power_w=PT, waypoints=w)
    pts = [HOVER[0], *w[0], HOVER[1], *w[1], HOVER[0]]
    expect = sum(math.dist(a, b) for a, b in zip(pts[:-1], pts[1:]))
    assert plan.objectives.f3 == pytest.approx(expect, rel=1e-14)
    assert plan.n_waypoints == 2


def test_empty_hover_point_costs_the_penalty_only():
    sc = tiny(penalty_s=777.0)
    far = [[105.0, 100.0, 10.0], [450.0, 50.0, 10.0]]
    p = Plan(scenario=sc, hover_points=far, charging_power_w=PC, device_power_w=PT)
    ev = p.evaluation
    assert ev.served_count[0, 1] == 0 and ev.n_empty[0] == 1
    assert ev.hover_time_s[0, 1] == 0 and ev.time_difference_s[0, 1] == 0
    assert p.objectives.f2 == pytest.approx(ev.hover_time_s[0, 0] + ev.time_difference_s[0, 0] + 777.0)


def test_rate_floor_excludes_a_device():
    # with R_th just above the slowest in-range pair's rate, exactly that pair is no longer covered
    sc = tiny()
    base = Plan(scenario=sc, hover_points=HOVER, charging_power_w=PC, device_power_w=PT, coverage_mode="paper")
    rates = np.sort(base.evaluation.pairs.rate_bps)
    assert rates[0] < rates[1]
    strict = tiny(radio=RadioParams(rate_min_bps=float(rates[0] + rates[1]) / 2))
    p = Plan(scenario=strict, hover_points=HOVER, charging_power_w=PC, device_power_w=PT, coverage_mode="paper")
    assert p.objectives.f1 == base.objectives.f1 - 1
    assert p.constraint_report()["C11"]["count"] == 1
    assert base.constraint_report()["C11"]["count"] == 0


def test_propulsion_constants_and_minimum_power_speed():
    u = UAVParams()
    assert minimum_power_speed(u) == pytest.approx(10.21, abs=0.01)
    assert float(propulsion_power_w(u.speed_mps, u)) == pytest.approx(126.0, abs=0.05)
    assert hover_power_w(u) == pytest.approx(79.86 + 88.63)
    # the corrected induced term: at V = v0 it is Pi * sqrt(sqrt(1 + 1/4) - 1/2)
    v0 = u.induced_velocity_mps
    expect = (79.86 * (1 + 3 * v0**2 / 120**2) + 88.63 * math.sqrt(math.sqrt(1.25) - 0.5)
              + 0.5 * 0.6 * 1.225 * 0.05 * 0.503 * v0**3)
    assert float(propulsion_power_w(v0, u)) == pytest.approx(expect, rel=1e-12)


def test_route_energy():
    u = UAVParams()
    e = route_energy_j(1000.0, 50.0, u)
    assert e["flight_j"] == pytest.approx(float(propulsion_power_w(u.speed_mps, u)) * 1000.0 / u.speed_mps)
    assert e["hover_j"] == pytest.approx(168.49 * 50.0)
    assert e["potential_j"] == 0.0
    assert e["total_j"] == pytest.approx(e["flight_j"] + e["hover_j"])


def test_terrain_gradient_matches_finite_differences(paper1):
    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, 500, 50), rng.uniform(0, 500, 50)
    gx, gy = paper1.terrain.gradient(x, y)
    h = 1e-5
    fx = (paper1.terrain.height(x + h, y) - paper1.terrain.height(x - h, y)) / (2 * h)
    fy = (paper1.terrain.height(x, y + h) - paper1.terrain.height(x, y - h)) / (2 * h)
    np.testing.assert_allclose(gx, fx, atol=1e-7)
    np.testing.assert_allclose(gy, fy, atol=1e-7)
    assert np.all(np.hypot(gx, gy) <= paper1.terrain.max_slope() + 1e-12)


def test_terrain_is_gaussian_not_the_printed_typo():
    t = Scenario(name="one", devices_m=[[0, 0]], n_hover_points=1,
                 obstacles=(Obstacle(0.0, 0.0, 10.0, 10.0, 20.0),)).terrain
    assert float(t.height(0, 0)) == pytest.approx(10.0)
    assert float(t.height(10, 20)) == pytest.approx(10 * math.exp(-2))  # the typo would give 10 * exp(0)
    assert float(t.height(0, 1000)) < 1e-100
