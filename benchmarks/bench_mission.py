"""Mission benchmark: paper scenario 4 (devices seed 0) flown from a home with a 90 Wh battery and 20% reserve.

The whole pipeline at the paper's budgets (``PipelineConfig`` defaults) splits the mission into sorties (the
optimal split of the TSP tour, docs/model.md "Sorties").  Reported:

- the split plan's total mission time (flight + hover over every sortie) against a lower bound for its hover
  points: ``T_LB = T_hover + (L_TSP + S_min * 2 h) / V``, with ``L_TSP`` the shortest closed straight tour through
  the take-off point and the hover points (any set of sorties from home, joined, is a closed walk through all of
  them, so it is at least that long, and a routed leg is never shorter than its straight line), ``h`` the
  take-off height (each sortie climbs and descends it) and ``S_min = ceil(E_LB / E_usable)`` the fewest sorties
  the energy allows, ``E_LB = P(0) T_hover + P(V) / V (L_TSP + 2 h)``; target: within 5% of it;
- the flight energy of the same routed sorties at the maximum-range speed against the minimum-power speed
  (P(V) L / V at each speed over the same flown length L; the model predicts about 28% less).

Home: the free-ground point (terrain below 1 m) nearest the area's centre on a 10 m grid.
Results: benchmarks/results/mission.md (and mission.json).
Run (timings): flock /tmp/bench.lock python benchmarks/bench_mission.py [--seed 0]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from pathlib import Path

import numpy as np

from wpcn_opt.core import Scenario, route_energy_j
from wpcn_opt.core._jsonio import write_json_atomic, write_text_atomic
from wpcn_opt.core._params import J_PER_WH
from wpcn_opt.core._physics import maximum_range_speed, minimum_power_speed
from wpcn_opt.core._scenario import DEFAULT_FREE_GROUND_THRESHOLD_M
from wpcn_opt.core._tour import tour_length, tsp_tour
from wpcn_opt.pipeline import PipelineConfig, run_pipeline

OUT = Path(__file__).parent / "results"
SCENARIO, BATTERY_WH, RESERVE = 4, 90.0, 0.2
#: the mission time may exceed the lower bound by at most this fraction
TARGET = 0.05


def central_home(sc: Scenario, step_m: float = 10.0) -> tuple[float, float]:
    """The free-ground grid point nearest the area's centre."""
    xs = np.arange(sc.area_x_m[0], sc.area_x_m[1] + step_m / 2, step_m)
    ys = np.arange(sc.area_y_m[0], sc.area_y_m[1] + step_m / 2, step_m)
    gx, gy = np.meshgrid(xs, ys)
    d = np.hypot(gx - np.mean(sc.area_x_m), gy - np.mean(sc.area_y_m))
    d[sc.terrain.height(gx, gy) >= DEFAULT_FREE_GROUND_THRESHOLD_M] = np.inf
    i = int(np.argmin(d))
    return float(gx.ravel()[i]), float(gy.ravel()[i])


def lower_bound(plan) -> dict:
    """The mission-time lower bound of the module docstring for the hover points of ``plan``."""
    sc, uav = plan.scenario, plan.scenario.uav
    v = uav.speed_mps
    pts = np.vstack([sc.takeoff_point_m[None], plan.hover_points])
    order, exact = tsp_tour(pts, time_limit_s=None)
    tsp_m = tour_length(pts, order)
    hover_s = float(plan.evaluation.hover_time_s.sum())
    vertical_m = 2.0 * sc.takeoff_height_m
    e_lb = route_energy_j(tsp_m + vertical_m, hover_s, uav)["total_j"]
    s_min = math.ceil(e_lb / uav.usable_energy_j)
    return {"tsp_m": tsp_m, "tsp_exact": bool(exact), "hover_s": hover_s, "sorties_min": s_min,
            "energy_lb_wh": e_lb / J_PER_WH, "time_s": hover_s + (tsp_m + s_min * vertical_m) / v}


def flight_wh(length_m: float, speed_mps: float, uav) -> float:
    return route_energy_j(length_m, 0.0, uav, speed_mps=speed_mps)["flight_j"] / J_PER_WH


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0, help="seed of the devices and of every stage")
    args = p.parse_args()
    base = Scenario.paper(SCENARIO, seed=args.seed)
    home = central_home(base)
    sc = base.replace(home_xy_m=home)
    config = PipelineConfig(seed=args.seed, battery_wh=BATTERY_WH, battery_reserve=RESERVE)
    t0 = time.perf_counter()
    res = run_pipeline(sc, config)
    seconds = time.perf_counter() - t0
    plan = res.plan
    uav = plan.scenario.uav
    mission = res.summary()["mission"]
    lb = lower_bound(plan)
    length_m = sum(s.flight_length_m for s in plan.sorties)
    v_min, v_max = minimum_power_speed(uav), maximum_range_speed(uav)
    e_min, e_max = flight_wh(length_m, v_min, uav), flight_wh(length_m, v_max, uav)
    out = {"scenario": f"paper-{SCENARIO}", "seed": args.seed, "home_xy_m": list(home),
           "battery_wh": BATTERY_WH, "reserve": RESERVE, "config": config.to_dict(), "pipeline_s": seconds,
           "verified": res.verified, "f1": plan.objectives.f1, "mission": mission, "lower_bound": lb,
           "ratio": mission["mission_time_s"] / lb["time_s"], "target": TARGET,
           "speeds": {"min_power_mps": v_min, "max_range_mps": v_max, "flight_length_m": length_m,
                      "flight_wh_min_power": e_min, "flight_wh_max_range": e_max, "saving": 1 - e_max / e_min},
           "python": platform.python_version(), "cpus": os.cpu_count()}
    OUT.mkdir(exist_ok=True)
    write_json_atomic(OUT / "mission.json", out)
    rows = [f"| {r['index'] + 1} | {len(r['hover_points'])} | {r['flight_length_m']:.0f} | "
            f"{r['flight_time_s'] / 60:.2f} | {r['hover_time_s'] / 60:.2f} | {r['energy_wh']:.1f} |"
            for r in mission["sorties"]]
    lines = [f"# Mission: paper-{SCENARIO} (devices seed {args.seed}), {BATTERY_WH:g} Wh battery, "
             f"{100 * RESERVE:g}% reserve", "",
             f"Paper budgets (PipelineConfig defaults), seed {args.seed}, home {home} (free ground nearest the "
             f"centre), cruise {uav.speed_mps:.2f} m/s (the paper's minimum-power speed); Python "
             f"{out['python']}, {out['cpus']} CPUs visible; pipeline {seconds:.0f} s, verified {res.verified}, "
             f"f1 = {plan.objectives.f1:g}.", "",
             f"{len(mission['sorties'])} sorties ({mission['battery_swaps']} battery swaps), each within "
             f"{mission['budget_wh']:.1f} Wh:", "",
             "| sortie | hover points | flight m | flight min | hover min | energy Wh |", "|---|---|---|---|---|---|",
             *rows, "",
             "## Mission time against the lower bound", "",
             "| mission min | lower bound min | ratio | target | hover min | TSP m (exact) | fewest sorties |",
             "|---|---|---|---|---|---|---|",
             f"| {mission['mission_time_s'] / 60:.2f} | {lb['time_s'] / 60:.2f} | {out['ratio']:.4f} | "
             f"<= {1 + TARGET:g} | {lb['hover_s'] / 60:.2f} | {lb['tsp_m']:.0f} ({lb['tsp_exact']}) | "
             f"{lb['sorties_min']} |", "",
             "Lower bound: hover time + (shortest closed straight tour through the take-off point and the hover "
             "points + the climb and descent of the fewest sorties the energy allows) / cruise speed "
             "(benchmarks/bench_mission.py).", "",
             "## Cruise speed on the same route", "",
             "| speed | m/s | flight Wh over the flown length |", "|---|---|---|",
             f"| min-power | {v_min:.2f} | {e_min:.2f} |", f"| max-range | {v_max:.2f} | {e_max:.2f} |", "",
             f"Flown length {length_m:.0f} m; the maximum-range speed needs {100 * out['speeds']['saving']:.1f}% "
             "less flight energy (the model: P(V)/V is 28% lower at 18.3 m/s than at 10.21 m/s)."]
    write_text_atomic(OUT / "mission.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
