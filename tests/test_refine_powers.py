"""The power program: exact f2 optimum over powers for fixed geometry, checked by brute force."""

import numpy as np
import pytest
from wpcn_opt.refine import optimal_powers, power_bounds

from wpcn_opt import RadioParams, Scenario, evaluate_hover
from wpcn_opt.cli._common import load_scenario  # noqa: F401  (import check of the CLI helpers)


def _tiny(devices, bits, m=1):
    return Scenario(name="tiny", devices_m=np.array(devices, float), n_hover_points=m, obstacles=(),
                    area_x_m=(0.0, 100.0), area_y_m=(0.0, 100.0), radio=RadioParams(data_bits=bits))


def _plan(sc, q, pc, pt, mode="distinct"):
    from wpcn_opt import Plan
    return Plan(scenario=sc, hover_points=q, charging_power_w=pc, device_power_w=pt, coverage_mode=mode)


def _brute_force_f2(sc, q, n_grid=70):
    """Least f2 over a grid of (Pc, Pt_1, Pt_2) evaluated by the core evaluator (population axis)."""
    pcs = np.linspace(*sc.power.charging_w, n_grid)
    pts = np.linspace(*sc.power.device_w, n_grid)
    a, b, c = np.meshgrid(pcs, pts, pts, indexing="ij")
    p = a.size
    ev = evaluate_hover(sc, np.broadcast_to(q, (p, *q.shape)), a.reshape(p, 1),
                        np.column_stack([b.ravel(), c.ravel()]))
    return float(ev.f2.min()), ev


@pytest.mark.parametrize("bits", [5e8, 1.15e9, 1.5e9, 4e9, 1e8])  # charging-limited, the program, data-limited
def test_power_program_matches_brute_force(bits):
    sc = _tiny([[50.0, 50.0], [58.0, 53.0]], bits)
    q = np.array([[51.0, 50.0, 6.0]])
    plan = _plan(sc, q, [2.0], [0.5, 0.5])
    new, rep = optimal_powers(plan)
    assert rep.status == "optimal" and rep.outcome == "applied"
    assert new.objectives.f1 == plan.objectives.f1 == 2
    brute, _ = _brute_force_f2(sc, q)
    f2 = new.objectives.f2
    assert f2 <= brute + 1e-9                 # nothing on the grid beats it ...
    assert f2 >= brute * (1 - 0.02)           # ... and the grid gets close to it
    assert f2 == pytest.approx(rep.details["lower_bound_f2"], rel=1e-9)  # the certificate


def test_random_powers_never_beat_the_optimum():
    rng = np.random.default_rng(3)
    dev = rng.uniform(40, 60, (6, 2))
    sc = _tiny(dev.tolist(), 1.2e9, m=2)
    q = np.array([[45.0, 45.0, 5.0], [56.0, 55.0, 7.0]])
    plan = _plan(sc, q, [3.0, 3.0], np.ones(6))
    new, rep = optimal_powers(plan)
    p = 20000
    ev = evaluate_hover(sc, np.broadcast_to(q, (p, 2, 3)), rng.uniform(1, 3, (p, 2)), rng.uniform(0.1, 1, (p, 6)))
    assert (ev.f1 == new.objectives.f1).all()
    assert ev.f2.min() >= new.objectives.f2 - 1e-9
    # the time difference vanishes wherever the bounds allow slowing the faster process to T*
    qb = power_bounds(plan)
    balanced = (qb["count"] > 0) & (qb["d_max"] >= qb["t_star"]) & (qb["t_star"] <= qb["b"])
    assert balanced.any()
    assert (new.evaluation.time_difference_s[0, balanced] < 1e-6 * new.objectives.f2).all()


def test_closed_form_per_hover_point():
    """f2_j = max(2a - D, D, 2D - b) at D* = min(max(a, D(ub)), D(lb)), computed by hand for one device."""
    sc = _tiny([[50.0, 50.0]], 1e9)
    q = np.array([[50.0, 50.0, 10.0]])
    plan = _plan(sc, q, [3.0], [1.0])
    r = sc.radio
    d = 10.0
    a, b = r.energy_j * (d + r.tau_m) ** 2 / (r.gamma * 3.0), r.energy_j * (d + r.tau_m) ** 2 / (r.gamma * 1.0)
    g = plan.evaluation.pairs.gain[0]
    t = lambda p: r.data_bits / (r.bandwidth_hz * np.log2(1 + p * g / r.noise_w))  # noqa: E731
    d_star = min(max(a, t(1.0)), t(0.1))
    expect = max(2 * a - d_star, d_star, 2 * d_star - b)
    new, _ = optimal_powers(plan)
    assert new.objectives.f2 == pytest.approx(expect, rel=1e-10)
    assert power_bounds(plan)["bound_f2"] == pytest.approx(expect, rel=1e-12)


def test_rate_floor_is_kept_and_f1_unchanged(paper1):
    from wpcn_opt.heuristics.upaop import place
    sc = paper1.replace(radio=RadioParams(rate_min_bps=1.2e7, data_bits=3e8))  # R_th binds at low power
    plan = place(sc, "kmeans")
    new, rep = optimal_powers(plan)
    assert new.objectives.f1 == plan.objectives.f1
    assert new.objectives.f2 <= plan.objectives.f2
    p = new.evaluation.pairs
    assert (p.rate_bps[p.served] >= sc.radio.rate_min_bps).all()
    lb = power_bounds(plan)["lb"]
    assert (lb > sc.power.device_w[0]).any()  # the floor did bind somewhere


def test_paper_mode_shared_device_respects_every_budget():
    sc = _tiny([[50.0, 50.0], [53.0, 50.0], [47.0, 50.0]], 8e8, m=2)
    q = np.array([[48.0, 50.0, 6.0], [52.0, 50.0, 6.0]])  # device 0 is covered by both hover points
    plan = _plan(sc, q, [3.0, 3.0], [1.0, 1.0, 1.0], mode="paper")
    assert plan.objectives.f1 == 6
    new, rep = optimal_powers(plan)
    assert rep.outcome == "applied" and new.objectives.f1 == 6
    assert rep.details["lower_bound_f2"] <= new.objectives.f2 + 1e-9 <= plan.objectives.f2 + 1e-9
    rng = np.random.default_rng(0)
    p = 20000
    ev = evaluate_hover(sc, np.broadcast_to(q, (p, 2, 3)), rng.uniform(1, 3, (p, 2)), rng.uniform(0.1, 1, (p, 3)),
                        coverage_mode="paper")
    assert ev.f2.min() >= rep.details["lower_bound_f2"] - 1e-9


def test_resolve_uses_the_cached_program(monkeypatch):
    """A second plan with the same device-hover pairs re-solves the program built for the first (no new cvxpy
    problem); a plan with other pairs builds its own."""
    from wpcn_opt.refine import _powers
    built = []

    class Counted(_powers.PowerProgram):
        def __init__(self, *args):
            built.append(self)
            super().__init__(*args)

    monkeypatch.setattr(_powers, "PowerProgram", Counted)
    monkeypatch.setattr(_powers, "_CACHE", {})
    # 1.15e9 bits: the charging time lies between the data times at the power bounds, so the program runs
    sc = _tiny([[50.0, 50.0], [58.0, 53.0]], 1.15e9)
    plan = _plan(sc, np.array([[51.0, 50.0, 6.0]]), [2.0], [0.5, 0.5])
    first, rep = optimal_powers(plan)
    assert rep.raw_status != "closed form" and rep.details["n_variables"] == 2 and len(built) == 1
    new, rep = optimal_powers(plan.replace(device_power_w=[0.9, 0.2], hover_points=[[50.0, 50.0, 6.0]]))
    assert rep.raw_status != "closed form" and len(built) == 1    # same served pairs: the same program, re-solved
    assert new.objectives.f2 != pytest.approx(first.objectives.f2, rel=1e-6)   # ... for other coefficients
    assert optimal_powers(plan)[0].objectives.f2 == pytest.approx(first.objectives.f2, rel=1e-10)
    other = _tiny([[50.0, 50.0], [58.0, 53.0], [52.0, 44.0]], 7.5e8)
    _, rep = optimal_powers(_plan(other, np.array([[51.0, 50.0, 6.0]]), [2.0], [0.5, 0.5, 0.5]))
    assert rep.details["n_variables"] == 3 and len(built) == 2   # three served devices: a program of its own


def test_optimal_input_is_kept_not_worsened(paper4):
    from wpcn_opt.heuristics.upaop import place
    plan = place(paper4, "kmeans")
    once, _ = optimal_powers(plan)
    twice, rep = optimal_powers(once)
    assert twice.objectives.f2 <= once.objectives.f2


def test_constant_program_beyond_dpp_limit_gives_the_parametric_optimum(monkeypatch):
    """Beyond ``DPP_MAX_PAIRS`` pairs the program is built with constant coefficients (linear-time compile) and
    not cached; it reaches the parametric program's optimum."""
    from wpcn_opt.heuristics.upaop import select, solve_hover
    from wpcn_opt.refine import _powers

    sc = Scenario.large(1000, 20, area_m=500, n_clusters=10, seed=0)
    plan = select(solve_hover(sc, "greedy-disc", seed=0), "cwms")      # 162 devices' powers in the program
    monkeypatch.setattr(_powers, "_CACHE", {})
    parametric, rep = optimal_powers(plan)
    assert rep.details["n_variables"] > 0 and rep.raw_status != "closed form" and len(_powers._CACHE) == 1
    monkeypatch.setattr(_powers, "_CACHE", {})
    monkeypatch.setattr(_powers, "DPP_MAX_PAIRS", 0)
    constant, rep = optimal_powers(plan)
    assert rep.outcome == "applied" and rep.status == "optimal" and _powers._CACHE == {}
    assert constant.objectives.f2 == pytest.approx(parametric.objectives.f2, rel=1e-9)
    assert np.allclose(constant.device_power_w, parametric.device_power_w, rtol=1e-6, atol=0.0)
