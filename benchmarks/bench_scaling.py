"""Scaling of each stage and of refine with N (devices), M (hover points) and K (waypoints per segment).

Fixed budgets: hover stage NSGA-II-KV, population 20, 20 generations; route stage PSO-NGDP, population 20,
20 iterations, on the hover stage's CWMS plan; refine (power program + waypoint NLP, hover points fixed) and
verify on the route plan.  Scenario: paper-4's hills and area with N devices drawn on free ground (seed 0) and M
hover points; distinct coverage; seed 0.  One factor varies at a time around N = 1000, M = 20, K = 10:
N in 500..8000, M in 5..40, K in 5..30 (K changes only the route stage and refine).

Each (point, stage) runs in a fresh Python process with one BLAS/OpenMP thread, after its imports and inputs
are loaded: ``seconds`` is the stage's wall time (first call, so one-off set-up such as cvxpy's problem
compilation is included), ``peak_mib`` the rise of the process's peak resident memory (``ru_maxrss``) during
the stage.  Results: benchmarks/results/scaling.{json,md,png}.

Run:  flock /tmp/bench.lock python benchmarks/bench_scaling.py      (--quick: fewer points)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

OUT = Path(__file__).parent / "results"
BASE = {"N": 1000, "M": 20, "K": 10}
SWEEPS = {"N": [500, 1000, 2000, 4000, 8000], "M": [5, 10, 20, 30, 40], "K": [5, 10, 20, 30]}
QUICK = {"N": [500, 2000, 8000], "M": [5, 20, 40], "K": [5, 30]}
BUDGET = {"hover": {"algorithm": "nsga2-kv", "pop_size": 20, "generations": 20},
          "route": {"algorithm": "pso-ngdp", "pop_size": 20, "iterations": 20}}
STAGES = ("hover", "route", "refine")


# ---------------------------------------------------------------------------------------------- one stage
def _scenario(N, M):
    import numpy as np

    from wpcn_opt import Scenario, draw_devices
    base = Scenario.paper(4, seed=0)
    devices = draw_devices(base.terrain, base.area_x_m, base.area_y_m, N, np.random.default_rng(0))
    return base.replace(devices_m=devices, n_hover_points=M, name=f"paper-4 N={N} M={M}")


def _rss_mib() -> float:
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_stage(stage: str, N: int, M: int, K: int, src: str | None, dst: str) -> dict:
    """Run one stage in this process; write its output plan to ``dst``; return its time and memory."""
    import heuristics.upaop as upaop
    import heuristics.uttop as uttop
    import refine as rf
    from wpcn_opt import Plan

    if stage == "hover":
        sc = _scenario(N, M)
        sc.device_grid  # noqa: B018 - built lazily; part of loading, not of the stage
        before = _rss_mib()
        t = time.perf_counter()
        res = upaop.solve_hover(sc, BUDGET["hover"]["algorithm"], pop_size=BUDGET["hover"]["pop_size"],
                                generations=BUDGET["hover"]["generations"], seed=0, coverage_mode="distinct")
        plan = upaop.select(res, "cwms")
        seconds = time.perf_counter() - t
    else:
        plan_in = Plan.load(src)
        plan_in.objectives  # noqa: B018
        before = _rss_mib()
        t = time.perf_counter()
        if stage == "route":
            plan = uttop.solve_route(plan_in, K=K, algorithm=BUDGET["route"]["algorithm"],
                                     pop_size=BUDGET["route"]["pop_size"], iterations=BUDGET["route"]["iterations"],
                                     seed=0, order="as-is").plan
        else:
            plan, _ = rf.refine(plan_in)
            rf.verify(plan)
        seconds = time.perf_counter() - t
    peak = _rss_mib() - before
    plan.save(dst)
    o = plan.objectives
    return {"seconds": seconds, "peak_mib": max(0.0, peak), "f1": o.f1, "f2": o.f2, "f3": o.f3}


def _subprocess(stage, N, M, K, src, dst) -> dict:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cmd = [sys.executable, __file__, "--stage", stage, "--N", str(N), "--M", str(M), "--K", str(K), "--dst", dst]
    if src:
        cmd += ["--src", src]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}"}
    return json.loads(out.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------------------------------------- the sweep
def _slope(xs, ys):
    """Least-squares slope of log y against log x: the exponent a of y ~ x^a."""
    import numpy as np
    pts = [(x, y) for x, y in zip(xs, ys) if y is not None and y > 0]
    if len(pts) < 2:
        return None
    lx, ly = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(lx, ly, 1)[0])


def sweep(quick: bool) -> dict:
    grid = QUICK if quick else SWEEPS
    results = {"N": [], "M": [], "K": []}
    cache: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        def plan_path(stage, N, M, K):
            return str(Path(tmp) / f"{stage}-{N}-{M}-{K if stage != 'hover' else 0}.json")

        def measured(stage, N, M, K):
            key = (stage, N, M, K if stage != "hover" else 0)
            if key not in cache:
                src = None if stage == "hover" else plan_path(STAGES[STAGES.index(stage) - 1], N, M, K)
                if src and not Path(src).exists():
                    cache[key] = {"error": "input stage failed"}
                else:
                    cache[key] = _subprocess(stage, N, M, K, src, plan_path(stage, N, M, K))
                print(f"  {stage:6s} N={N:5d} M={M:3d} K={K:3d}: {cache[key]}", flush=True)
            return cache[key]

        for factor, values in grid.items():
            for v in values:
                p = {**BASE, factor: v}
                row = {"value": v, **p}
                for stage in STAGES:
                    if factor == "K" and stage == "hover":
                        continue
                    row[stage] = measured(stage, p["N"], p["M"], p["K"])
                results[factor].append(row)
    growth = {}
    for factor, rows in results.items():
        for stage in STAGES:
            xs = [r["value"] for r in rows if stage in r]
            if not xs:
                continue
            growth[f"{stage} vs {factor}"] = {
                "time_exponent": _slope(xs, [r[stage].get("seconds") for r in rows if stage in r]),
                "memory_exponent": _slope(xs, [r[stage].get("peak_mib") for r in rows if stage in r])}
    return {"results": results, "growth": growth}


def _plot(data, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5))
    names = {"N": "N (devices)", "M": "M (hover points)", "K": "K (waypoints per segment)"}
    for col, factor in enumerate(("N", "M", "K")):
        rows = data["results"][factor]
        for stage, marker in zip(STAGES, "osd"):
            pts = [(r["value"], r[stage]) for r in rows if stage in r and "seconds" in r[stage]]
            if not pts:
                continue
            xs = [p[0] for p in pts]
            axes[0, col].loglog(xs, [p[1]["seconds"] for p in pts], marker=marker, label=stage)
            axes[1, col].semilogx(xs, [p[1]["peak_mib"] for p in pts], marker=marker, label=stage)
        axes[0, col].set_title(f"time vs {names[factor]}", fontsize=9)
        axes[1, col].set_xlabel(names[factor], fontsize=9)
        axes[0, col].set_ylabel("seconds", fontsize=9)
        axes[1, col].set_ylabel("peak memory rise, MiB", fontsize=9)
        for ax in axes[:, col]:
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
    fig.suptitle("wpcn-opt scaling at fixed budgets (hover: NSGA-II-KV 20x20, route: PSO-NGDP 20x20, refine)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _markdown(data, meta) -> str:
    lines = ["# Scaling of the stages with N, M and K", "",
             f"{meta['when']} on {meta['machine']} (Python {meta['python']}); one BLAS/OpenMP thread per process.",
             "Budgets: hover NSGA-II-KV pop 20 x 20 generations; route PSO-NGDP pop 20 x 20 iterations; refine "
             "(powers + waypoints) + verify.  Base point N=1000, M=20, K=10 on paper-4's terrain, seed 0.", ""]
    for factor in ("N", "M", "K"):
        lines += [f"## {factor}", "", "| " + factor + " | stage | seconds | peak MiB | f1 | f2 (s) | f3 (m) |",
                  "|---:|---|---:|---:|---:|---:|---:|"]
        for r in data["results"][factor]:
            for stage in STAGES:
                if stage not in r:
                    continue
                m = r[stage]
                if "error" in m:
                    lines.append(f"| {r['value']} | {stage} | error: {m['error']} | | | | |")
                else:
                    lines.append(f"| {r['value']} | {stage} | {m['seconds']:.3f} | {m['peak_mib']:.1f} | "
                                 f"{m['f1']:g} | {m['f2']:.1f} | {m['f3']:.1f} |")
        lines.append("")
    lines += ["## Growth exponents (least-squares slope of log y on log x)", "",
              "| stage vs factor | time exponent | memory exponent |", "|---|---:|---:|"]
    for k, g in data["growth"].items():
        t = "-" if g["time_exponent"] is None else f"{g['time_exponent']:.2f}"
        m = "-" if g["memory_exponent"] is None else f"{g['memory_exponent']:.2f}"
        lines.append(f"| {k} | {t} | {m} |")
    lines.append("")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--stage", choices=STAGES)
    ap.add_argument("--N", type=int)
    ap.add_argument("--M", type=int)
    ap.add_argument("--K", type=int)
    ap.add_argument("--src")
    ap.add_argument("--dst")
    args = ap.parse_args(argv)
    if args.stage:  # worker mode: one stage, result as one JSON line
        print(json.dumps(run_stage(args.stage, args.N, args.M, args.K, args.src, args.dst)))
        return 0
    from wpcn_opt._jsonio import write_json_atomic, write_text_atomic
    t0 = time.perf_counter()
    data = sweep(args.quick)
    meta = {"when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "python": platform.python_version(),
            "machine": f"{platform.machine()}, {os.cpu_count()} cores", "budget": BUDGET, "base": BASE,
            "total_seconds": time.perf_counter() - t0, "quick": args.quick}
    OUT.mkdir(exist_ok=True)
    write_json_atomic(OUT / "scaling.json", {"meta": meta, **data})
    write_text_atomic(OUT / "scaling.md", _markdown(data, meta))
    _plot(data, OUT / "scaling.png")
    print(f"wrote {OUT / 'scaling.json'}, scaling.md, scaling.png in {meta['total_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
