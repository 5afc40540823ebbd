"""A city-size field planned from the command line, as a user runs it, each command timed with its peak memory.

    wpcn-opt scenario large --devices N --hover-points M --area L --clusters C --seed S -o big.json
    wpcn-opt plan big.json -o plan.json --report summary.json
    wpcn-opt evaluate plan.json -o evaluation.json      (the plan re-evaluated from its file)
    wpcn-opt bound big.json --method lp-dual -o bound.json
    wpcn-opt verify plan.json --json                    (FCL, exit 0 only when collision-free)
    wpcn-opt plan paper-4 -o paper4.json                (the paper's scenario 4, same session)

Each command runs in its own process (interpreter start included); its wall time and peak resident memory come
from ``os.wait4``.  The checks: the evaluation of the written plan gives the planner's f1, f1 <= the bound that
the separate ``bound`` command proves, and the verification passes.  The defaults are the issue's largest size
with a seed and cluster layout other than the scaling benchmark's (seed 0, 1000 clusters).

Results: benchmarks/results/large_cli.{md,json} (``--name``: another file name, so that several layouts' results
stand side by side).
Run (timings): flock /tmp/bench.lock python benchmarks/bench_large_cli.py [--devices 100000 ...] [--name NAME]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wpcn_opt.core._jsonio import write_json_atomic, write_text_atomic

OUT = Path(__file__).parent / "results"


def timed(argv: list[str], cwd: Path) -> dict:
    """Run ``wpcn-opt argv`` in ``cwd``: exit code, wall seconds, peak RSS in MB (``os.wait4`` of that process
    alone), standard output and error."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "wpcn_opt", *argv], cwd=cwd, stdout=out, stderr=err,
                                text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return {"argv": argv, "rc": proc.returncode, "seconds": wall, "peak_mb": usage.ru_maxrss / 1024,
                "stdout": out.read(), "stderr": err.read()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--devices", type=int, default=100_000)
    ap.add_argument("--hover-points", type=int, default=500)
    ap.add_argument("--area", type=float, default=5000.0)
    ap.add_argument("--clusters", type=int, default=700)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--name", default="large_cli",
                    help="results file name in benchmarks/results, without .md or .json (default: %(default)s)")
    ap.add_argument("--keep", default=None, help="keep the files in this folder (default: a temporary one)")
    args = ap.parse_args(argv)
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="wpcn-large-cli-"))
    work.mkdir(parents=True, exist_ok=True)
    gen = ["scenario", "large", "--devices", str(args.devices), "--hover-points", str(args.hover_points),
           "--area", f"{args.area:g}", "--clusters", str(args.clusters), "--seed", str(args.seed), "-o", "big.json"]
    runs = {"scenario": timed(gen, work)}
    runs["plan"] = timed(["plan", "big.json", "-q", "-o", "plan.json", "--report", "summary.json"], work)
    runs["evaluate"] = timed(["evaluate", "plan.json", "-q", "-o", "evaluation.json"], work)
    runs["bound"] = timed(["bound", "big.json", "--method", "lp-dual", "-q", "-o", "bound.json"], work)
    runs["verify"] = timed(["verify", "plan.json", "--json", "-q"], work)
    runs["paper-4"] = timed(["plan", "paper-4", "-q", "-o", "paper4.json", "--report", "paper4-summary.json"], work)
    failed = [k for k, r in runs.items() if r["rc"] != 0]
    if failed:
        for k in failed:
            print(f"{k}: exit {runs[k]['rc']}: {runs[k]['stderr'].strip()[-500:]}", file=sys.stderr)
        return 1
    summary = json.loads((work / "summary.json").read_text())
    evaluation = json.loads((work / "evaluation.json").read_text())
    bound = json.loads((work / "bound.json").read_text())
    verdict = json.loads(runs["verify"]["stdout"])
    p4 = json.loads((work / "paper4-summary.json").read_text())
    f1_plan, f1_eval = summary["covered_devices"], evaluation["objectives"]["f1"]
    checks = {"evaluation f1 = planner f1": f1_eval == f1_plan, "f1 <= bound (separate command)":
              f1_eval <= bound["bound"], "bound command = planner's bound": bound["bound"] == summary["coverage_bound"],
              "verified collision-free": verdict["ok"] is True}
    result = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": platform.machine(),
              "cores": os.cpu_count(), "load_before": os.getloadavg(), "python": platform.python_version(),
              "instance": {k: getattr(args, k) for k in ("devices", "hover_points", "area", "clusters", "seed")},
              "runs": {k: {x: r[x] for x in ("argv", "rc", "seconds", "peak_mb")} for k, r in runs.items()},
              "f1": f1_eval, "bound": bound["bound"], "f1_over_bound": f1_eval / bound["bound"],
              "stage_seconds": summary["stage_seconds"], "verify": verdict, "checks": checks,
              "paper4": {"seconds": runs["paper-4"]["seconds"], "stage_seconds": p4["stage_seconds"],
                         "f1": p4["covered_devices"], "bound": p4["coverage_bound"]}}
    OUT.mkdir(exist_ok=True)
    write_json_atomic(OUT / f"{args.name}.json", result)
    write_text_atomic(OUT / f"{args.name}.md", render(result))
    if not args.keep:
        shutil.rmtree(work, ignore_errors=True)
    print(render(result))
    return 0 if all(checks.values()) else 1


def render(r: dict) -> str:
    i = r["instance"]
    lines = ["# A city-size field from the command line\n",
             f"{r['date']} on {r['machine']} ({r['cores']} cores, Python {r['python']}), load average before "
             f"{r['load_before'][0]:.1f}; each command in its own process (interpreter start included).\n",
             f"Instance: `wpcn-opt scenario large --devices {i['devices']} --hover-points {i['hover_points']} "
             f"--area {i['area']:g} --clusters {i['clusters']} --seed {i['seed']}`.\n",
             "| command | wall s | peak MB | exit |", "|---|---:|---:|---:|"]
    for run in r["runs"].values():
        lines.append(f"| `wpcn-opt {' '.join(run['argv'])}` | {run['seconds']:.1f} | {run['peak_mb']:.0f} | "
                     f"{run['rc']} |")
    st = ", ".join(f"{k} {v:.1f}" for k, v in r["stage_seconds"].items())
    lines += ["", f"Plan stages (s): {st}.", "",
              f"f1 = {r['f1']:g} of the proven bound {r['bound']} = **{r['f1_over_bound']:.3f}**.", "",
              "| check | holds |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in r["checks"].items()]
    p = r["paper4"]
    lines += ["", f"Paper scenario 4 (`wpcn-opt plan paper-4`): {p['seconds']:.1f} s wall, stages "
              + ", ".join(f"{k} {v:.2f}" for k, v in p["stage_seconds"].items())
              + f"; f1 {p['f1']:g} of bound {p['bound']}.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
