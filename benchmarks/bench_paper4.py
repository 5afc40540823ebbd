"""Paper scenario 4 end to end, coverage bound included, on the paper path: this checkout against a base revision,
same machine, same load, interleaved.

Library: ``run_pipeline(Scenario.paper(4, seed=0), PipelineConfig())`` (nsga2-kv+seed with the exact-seeding
certificate, whose bound is the summary's, PSO-NGDP, refine, verify), timed as ``benchmarks/bench_scale.py`` times
its paper-4 row: a fresh Python process per run, one BLAS thread, the wall time of the call alone.  CLI:
``wpcn-opt plan paper-4 -o FILE`` (``python -m wpcn_opt``) with the plain environment, the wall time of the whole
process, interpreter start and imports included (what a user times).  Each repeat runs the base and this checkout
back to back, in alternating order (a load that rises or falls during the benchmark favours neither), so both see
the same load; the load average is recorded beside every run.  Both plans are fingerprinted
(SHA-256 of hover points, powers and waypoints): the speed-ups may not change a bit of the result.

The base is built from ``git archive REV`` into a scratch folder (``pip install --no-deps --target``) and put first
on ``PYTHONPATH``; ``wpcn_opt.__file__`` of each run is recorded, so the table says which code ran.

Results: benchmarks/results/paper4.{json,md}.

Run:  python benchmarks/bench_paper4.py [--base 7aaf748] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

OUT = Path(__file__).parent / "results"
ROOT = Path(__file__).resolve().parents[1]
#: the issue's target for paper scenario 4 end to end, coverage bound included (docs/scale.md)
TARGET_SECONDS = 5.0
DEFAULT_BASE = "7aaf748"
DEFAULT_REPEATS = 3

_CHILD = r"""
import hashlib, json, os, sys, time
t0 = time.perf_counter()
from threadpoolctl import threadpool_limits
import numpy as np
import wpcn_opt
from wpcn_opt import Scenario
from wpcn_opt.pipeline import PipelineConfig, run_pipeline
imports = time.perf_counter() - t0
sc = Scenario.paper(4, seed=0)
c = time.process_time()
t = time.perf_counter()
with threadpool_limits(1):
    r = run_pipeline(sc, PipelineConfig())
total = time.perf_counter() - t
cpu = time.process_time() - c
h = hashlib.sha256()
for a in (r.plan.hover_points, r.plan.charging_power_w, r.plan.device_power_w, r.plan.waypoints):
    h.update(np.ascontiguousarray(a, dtype=float).tobytes())
o = r.plan.objectives
print(json.dumps({"code": os.path.dirname(wpcn_opt.__file__), "import_seconds": imports, "total_seconds": total,
                  "cpu_seconds": cpu, "stage_seconds": r.stage_seconds, "f1": o.f1, "f2_s": o.f2, "f3_m": o.f3,
                  "bound": r.coverage_bound, "verified": r.verified, "plan_sha256": h.hexdigest()}))
"""


def _env(site: str | None, one_thread: bool) -> dict:
    env = dict(os.environ)
    if one_thread:
        env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    if site is not None:
        env["PYTHONPATH"] = site + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _library_run(site: str | None) -> dict:
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, env=_env(site, True),
                         check=True)
    return {**json.loads(out.stdout.strip().splitlines()[-1]), "load_1min": load}


def _cli_run(site: str | None, tmp: Path) -> dict:
    load = os.getloadavg()[0]
    plan = tmp / "plan.json"
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "wpcn_opt", "plan", "paper-4", "-o", str(plan)], capture_output=True,
                   text=True, env=_env(site, False), check=True, cwd=tmp)
    wall = time.perf_counter() - t
    data = json.loads(plan.read_text())
    return {"wall_seconds": wall, "load_1min": load, "f1": data.get("objectives", {}).get("f1")}


def _build_base(rev: str, tmp: Path) -> str:
    src, site = tmp / "src", tmp / "site"
    src.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target",
                    str(site), str(src)], check=True, capture_output=True)
    return str(site)


def _summary(runs: list[dict], key: str) -> dict:
    vals = [r[key] for r in runs]
    return {"median": statistics.median(vals), "min": min(vals), "max": max(vals)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", default=DEFAULT_BASE, help="git revision of the 'before' code")
    p.add_argument("--repeats", type=int, default=DEFAULT_REPEATS)
    args = p.parse_args(argv)
    res = {"date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": platform.machine(),
           "cores": os.cpu_count(), "python": platform.python_version(), "base": args.base,
           "head": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                                  text=True).stdout.strip(), "library": {"before": [], "after": []},
           "cli": {"before": [], "after": []}}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        site = _build_base(args.base, tmp)
        for rep in range(args.repeats):
            pair = (("before", site), ("after", None))
            for which, s in (pair if rep % 2 == 0 else pair[::-1]):  # alternate, so a rising load favours neither
                res["library"][which].append(_library_run(s))
                res["cli"][which].append(_cli_run(s, tmp))
                lib, cli = res["library"][which][-1], res["cli"][which][-1]
                print(which, json.dumps(lib["stage_seconds"]), f"{lib['total_seconds']:.2f} s, "
                      f"CLI {cli['wall_seconds']:.2f} s", file=sys.stderr)
    for which in ("before", "after"):
        res[f"{which}_summary"] = {"total_seconds": _summary(res["library"][which], "total_seconds"),
                                   "cpu_seconds": _summary(res["library"][which], "cpu_seconds"),
                                   "cli_wall_seconds": _summary(res["cli"][which], "wall_seconds"),
                                   "load_1min": _summary(res["library"][which] + res["cli"][which], "load_1min")}
    shas = {r["plan_sha256"] for w in ("before", "after") for r in res["library"][w]}
    res["bit_identical"] = len(shas) == 1
    OUT.mkdir(exist_ok=True)
    (OUT / "paper4.json").write_text(json.dumps(res, indent=1) + "\n")
    (OUT / "paper4.md").write_text(_markdown(res))
    print(_markdown(res))
    return 0


def _markdown(res: dict) -> str:
    stages = ("hover", "coverage_bound", "route", "refine", "verify")
    out = ["# Paper scenario 4 end to end, coverage bound included (paper path)", "",
           f"{res['date_utc']} on {res['machine']} ({res['cores']} cores, Python {res['python']}), beside other "
           f"work (load average in each row); before = `{res['base']}`, after = `{res['head']}`, interleaved "
           f"(before, after, after, before, ...), each in a fresh process.", "",
           "Library: `run_pipeline(Scenario.paper(4, seed=0), PipelineConfig())`, one BLAS thread, the call's wall "
           "time (s) and its process CPU time; CLI: `wpcn-opt plan paper-4 -o FILE`, the whole process's wall time "
           "(interpreter start and imports included).", "",
           "| code | run | load | " + " | ".join(stages) + " | total s | CPU s | imports s | CLI wall s | f1 | bound "
           "| plan SHA-256 |",
           "|---|---:|---:|" + "---:|" * len(stages) + "---:|---:|---:|---:|---:|---:|---|"]
    for which in ("before", "after"):
        for i, (r, c) in enumerate(zip(res["library"][which], res["cli"][which])):
            st = " | ".join(f"{r['stage_seconds'].get(s, 0.0):.2f}" for s in stages)
            out.append(f"| {which} | {i + 1} | {r['load_1min']:.1f} | {st} | {r['total_seconds']:.2f} | "
                       f"{r['cpu_seconds']:.2f} | {r['import_seconds']:.2f} | {c['wall_seconds']:.2f} | {r['f1']:g} | "
                       f"{r['bound']} | `{r['plan_sha256'][:12]}` |")
    b, a = res["before_summary"], res["after_summary"]
    out += ["", "| | before median | after median | after / before | before least | after least | after / before |",
            "|---|---:|---:|---:|---:|---:|---:|"]
    for key, label in (("total_seconds", "library wall s"), ("cpu_seconds", "library CPU s"),
                       ("cli_wall_seconds", "CLI wall s")):
        out.append(f"| {label} | {b[key]['median']:.2f} | {a[key]['median']:.2f} | "
                   f"{a[key]['median'] / b[key]['median']:.2f} | {b[key]['min']:.2f} | {a[key]['min']:.2f} | "
                   f"{a[key]['min'] / b[key]['min']:.2f} |")
    met = a["total_seconds"]["median"] < TARGET_SECONDS
    out += ["", f"- plans bit-identical across every run, before and after: {res['bit_identical']}",
            f"- after, library median {a['total_seconds']['median']:.2f} s (target < {TARGET_SECONDS:g}): "
            f"{'met' if met else 'NOT met'} at a load average of {a['load_1min']['median']:.1f} on "
            f"{res['cores']} cores", ""]
    return "\n".join(out)


if __name__ == "__main__":
    sys.exit(main())
