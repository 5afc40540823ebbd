"""The Dask path against a real cluster: a ``dask scheduler`` and two ``dask worker`` processes on loopback,
started and stopped inside the test; the stored rows must equal an in-process run of the same trials."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import pytest

from wpcn_opt.experiments import ResultStore, parse_experiment, run_experiment

distributed = pytest.importorskip("distributed")

EXPERIMENT = {
    "name": "dask-check", "coverage_mode": "paper",
    "scenarios": {"names": ["paper-1"]}, "trials": {"seeds": [3, 4]},
    "hover": {"algorithms": ["nsga2-kv", "kmeans", "rs"], "pop_size": 10, "generations": 3},
    "route": {"algorithms": ["pso-ngdp"], "n_waypoints": 3, "pop_size": 6, "iterations": 3},
}
#: columns that must agree exactly between the two runs (timings, hosts and pids differ by nature)
SAME = ("key", "kind", "scenario", "label", "params", "algorithm", "seed", "input_key", "definition", "status",
        "f1", "f2", "f3", "energy_j", "error")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start(args, log):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", *args], stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.terminate()
    deadline = time.monotonic() + 10
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


def _comparable(rows):
    return {r["key"]: ({c: r[c] for c in SAME}, r["metrics"]) for r in rows}


def _untimed(obj):
    """``obj`` without wall-clock entries (keys naming seconds), at any depth."""
    if isinstance(obj, dict):
        return {k: _untimed(v) for k, v in obj.items() if "seconds" not in k}
    if isinstance(obj, list):
        return [_untimed(v) for v in obj]
    return obj


def test_dask_cluster_matches_local_run(tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = open(tmp_path / "dask.log", "w")
    procs = []
    try:
        procs.append(_start(["distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
                             "--dashboard-address", "127.0.0.1:0"], log))
        for _ in range(2):
            procs.append(_start(["distributed.cli.dask_worker", address, "--nthreads", "1", "--no-nanny",
                                 "--host", "127.0.0.1", "--dashboard-address", "127.0.0.1:0",
                                 "--death-timeout", "60"], log))
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=90)
            assert len(client.nthreads()) == 2

        exp = parse_experiment(EXPERIMENT)
        summary = run_experiment(exp, tmp_path / "dask.sqlite", scheduler=address, connect_timeout_s=60)
        assert summary.ran == summary.total == 8 and summary.failed == 0, summary
        assert summary.backend.startswith("Dask at")
    finally:
        _stop(procs)
        log.close()

    local = run_experiment(exp, tmp_path / "local.sqlite", workers=0)
    assert local.ok == 8
    with ResultStore(tmp_path / "dask.sqlite") as a, ResultStore(tmp_path / "local.sqlite") as b:
        rows_a, rows_b = a.rows(exp.name), b.rows(exp.name)
        assert {r["worker"] for r in rows_a} == {f"dask {address}"}
        assert len({r["pid"] for r in rows_a}) == 2  # both workers ran trials
        assert _comparable(rows_a) == _comparable(rows_b)
        for r in rows_a:  # the stored plans are the same too
            for role in ({"hover": ("cwms", "tems"), "route": ("route",)}[r["kind"]]):
                pa, pb = a.plan_dict(r["key"], role), b.plan_dict(r["key"], role)
                assert _untimed(pa) == _untimed(pb)
