"""The large path's per-segment work and experiment sweeps on a Dask LocalCluster of two workers: the results
equal a run in this process bit for bit (docs/scale.md)."""

from __future__ import annotations

import numpy as np
import pytest

from wpcn_opt import Scenario
from wpcn_opt.cli import main
from wpcn_opt.core._errors import ValidationError
from wpcn_opt.experiments import ResultStore, dask_session, parse_experiment, run_experiment
from wpcn_opt.pipeline import PipelineConfig, run_pipeline

distributed = pytest.importorskip("distributed")

#: small enough for seconds, large enough that the tour has several chunks of segments
SCENARIO = dict(n_devices=2000, n_hover_points=140, area_m=1500.0, n_clusters=30, seed=5)


@pytest.fixture(scope="module")
def session():
    with dask_session(workers=2) as s:
        assert len(s.client.nthreads()) == 2
        yield s


def test_pipeline_segments_on_dask_equal_the_local_run(session):
    sc = Scenario.large(**SCENARIO)
    config = PipelineConfig(refine=False, time_limit_s=None)
    local = run_pipeline(sc, config)
    remote = run_pipeline(sc, config, mapper=session.map)
    assert local.extras["path"] == "large" and sc.n_hover_points > 64    # more than one chunk went out
    for name in ("hover_points", "waypoints", "charging_power_w", "device_power_w"):
        assert np.array_equal(getattr(local.plan, name), getattr(remote.plan, name)), name
    assert local.plan.objectives == remote.plan.objectives and remote.verified


def test_session_map_keeps_the_order(session):
    assert session.map(abs, [-3, 1, -2]) == [3, 1, 2]


def test_dask_session_refuses_bad_arguments():
    with pytest.raises(ValidationError, match="workers"):
        dask_session(workers=0)
    with pytest.raises(ValidationError, match="either"):
        dask_session()


def test_experiment_sweep_on_a_local_cluster_equals_in_process(tmp_path):
    exp = parse_experiment({"name": "dask-local", "scenarios": {"names": ["paper-1"]}, "trials": {"seeds": [1, 2]},
                            "hover": {"algorithms": ["kmeans", "rs"]}})
    summary = run_experiment(exp, tmp_path / "dask.sqlite", dask_workers=2)
    assert summary.ok == summary.total == 4 and summary.backend.startswith("Dask at a LocalCluster")
    run_experiment(exp, tmp_path / "local.sqlite", workers=0)
    keys = ("key", "status", "f1", "f2", "f3", "metrics")
    with ResultStore(tmp_path / "dask.sqlite") as a, ResultStore(tmp_path / "local.sqlite") as b:
        rows = [{r["key"]: {k: r[k] for k in keys} for r in s.rows(exp.name)} for s in (a, b)]
    assert rows[0] == rows[1]


def test_plan_cli_refuses_a_bad_worker_count(tmp_path, capsys):
    assert main(["plan", "paper-1", "--workers", "0", "-o", str(tmp_path / "p.json")]) == 2
    assert "--workers" in capsys.readouterr().err


def test_plan_cli_on_a_local_cluster_writes_the_local_plan(tmp_path):
    import json

    sc = Scenario.large(1500, 70, area_m=1200.0, n_clusters=20, seed=6)
    (tmp_path / "big.json").write_text(json.dumps(sc.to_dict()))
    base = ["plan", str(tmp_path / "big.json"), "-K", "3", "--no-refine", "-q"]
    assert main([*base, "--workers", "2", "-o", str(tmp_path / "dask.json")]) == 0
    assert main([*base, "-o", str(tmp_path / "local.json")]) == 0
    a, b = (json.loads((tmp_path / f).read_text()) for f in ("dask.json", "local.json"))
    assert a["provenance"]["pipeline"]["path"] == "large" and "M = 70 >= 61" in a["provenance"]["pipeline"]["reason"]
    assert a["waypoints"] == b["waypoints"] and a["hover_points"] == b["hover_points"]
