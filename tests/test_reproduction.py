"""The reproduction page (experiments/reproduction.py): its numbers against a recomputation straight from a tiny
store (experiments/ci.toml, and the same with every route algorithm started normal), and the published data."""

from __future__ import annotations

import csv
import json
import math
import sqlite3
import zlib
from pathlib import Path

import numpy as np
import pytest

from experiments import reproduction as rp
from wpcn_opt import Plan
from wpcn_opt.experiments import parse_experiment, run_experiment

REPO = Path(__file__).resolve().parents[1]
CI = REPO / "experiments" / "ci.toml"


def _toml(path: Path) -> dict:
    import tomllib
    return tomllib.loads(path.read_text())


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    d = tmp_path_factory.mktemp("repro")
    store, nstore = d / "ci.sqlite", d / "ci-normal.sqlite"
    ci = _toml(CI)
    normal = {**ci, "name": "ci-init-normal", "route": {**ci["route"], "init": "normal"}}
    normal.pop("refine")
    run_experiment(parse_experiment(ci), store, workers=0)
    # the all-normal run in a second store that starts as a copy of the first (its hover trials reused)
    src, dst = sqlite3.connect(store), sqlite3.connect(nstore)
    src.backup(dst)
    src.close()
    dst.close()
    run_experiment(parse_experiment(normal), nstore, workers=0)
    md, out_csv = d / "reproduction.md", d / "reproduction.csv"
    assert rp.main([str(store), "-o", str(md), "--csv", str(out_csv), "--experiment", "ci",
                    "--normal-experiment", "ci-init-normal", "--normal-store", str(nstore)]) == 0
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    return {"store": store, "nstore": nstore, "md": md.read_text(), "rows": rows, "seeds": ci["trials"]["count"]}


def _trials(store: Path, experiment: str, kind: str) -> list[dict]:
    """The experiment's finished trials read with plain SQL, independent of ResultStore."""
    con = sqlite3.connect(store)
    q = ("SELECT t.key, t.scenario, t.algorithm, t.seed, t.f3, t.seconds, t.metrics FROM trials t "
         "JOIN members m ON m.key = t.key WHERE m.experiment = ? AND t.kind = ? AND t.status = 'ok'")
    out = [dict(zip(("key", "scenario", "algorithm", "seed", "f3", "seconds", "metrics"), r))
           for r in con.execute(q, (experiment, kind))]
    for r in out:
        r["metrics"] = json.loads(r["metrics"])
        r["plans"] = {role: json.loads(zlib.decompress(data)) for role, data in con.execute(
            "SELECT role, data FROM plans WHERE key = ?", (r["key"],))}
    con.close()
    return out


def _stats(values) -> dict:
    x = np.asarray(values, dtype=float)
    return {"mean": x.mean(), "reported": x.mean(), "std": x.std(ddof=1), "max": x.max(), "min": x.min()}


def _published(table: str) -> dict:
    lines = [ln for ln in (REPO / "experiments" / "published" / f"{table}.csv").read_text().splitlines()
             if not ln.startswith("#")]
    return {(r["metric"], r["statistic"], r["algorithm"], r["scenario"]): float(r["value"])
            for r in csv.DictReader(lines)}


def test_page_numbers_are_the_stores(page):
    hover = _trials(page["store"], "ci", "hover")
    own = _trials(page["store"], "ci", "route")
    normal = _trials(page["nstore"], "ci-init-normal", "route")
    assert hover and own and normal
    expected = {}
    for table, strategy in (("hover_select", "cwms"), ("hover_cwms", "cwms"), ("hover_tems", "tems")):
        for (metric, st, alg, sc), pub in _published(table).items():
            rs = [r for r in hover if r["algorithm"] == alg and r["scenario"] == sc]
            if not rs:
                continue
            paper = [r["metrics"][strategy][metric] for r in rs]
            distinct = [getattr(Plan.from_dict(r["plans"][strategy]).replace(coverage_mode="distinct").objectives,
                                metric) for r in rs]
            expected[(table, sc, alg, metric, st, "paper")] = (_stats(paper)[st], pub)
            expected[(table, sc, alg, metric, st, "distinct")] = (_stats(distinct)[st], pub)
    for (_, st, alg, sc), pub in _published("hover_seconds").items():
        rs = [r["seconds"] for r in hover if r["algorithm"] == alg and r["scenario"] == sc]
        if rs:
            expected[("hover_seconds", sc, alg, "seconds", st, "")] = (np.mean(rs), pub)
    for table, field in (("route_f3", "f3"), ("route_stability", "f3"), ("route_seconds", "seconds")):
        for (metric, st, alg, sc), pub in _published(table).items():
            for init, trials in (("own", own), ("normal", normal)):
                rs = [r[field] for r in trials if r["algorithm"] == alg and r["scenario"] == sc]
                if rs:
                    expected[(table, sc, alg, metric, st, init)] = (_stats(rs)[st], pub)
    got = {(r["table"], r["scenario"], r["algorithm"], r["metric"], r["statistic"], r["variant"]): r
           for r in page["rows"]}
    assert len(expected) > 100
    for key, (ours, pub) in expected.items():
        r = got[key]
        assert float(r["ours"]) == pytest.approx(ours, rel=1e-12, abs=1e-12), key
        assert float(r["published"]) == pub, key
        assert r["ratio"] == "" if pub == 0 else float(r["ratio"]) == pytest.approx(ours / pub, rel=1e-12), key
        assert int(r["n"]) == page["seeds"], key
    # every other published number is there with no value of ours (an algorithm ci.toml does not run)
    empty = [r for k, r in got.items() if k not in expected]
    assert empty and all(r["ours"] == "" and r["n"] == "0" for r in empty)


def test_markdown_shows_the_csv_numbers(page):
    md = page["md"]
    # one line per published CWMS number: scenario, algorithm, metric, statistic, n, published, ours, ratio, ...
    section = md.split("### Table of CWMS statistics")[1].split("###")[0]
    cells_of = [[c.strip() for c in ln.strip("|").split("|")] for ln in section.splitlines()
                if ln.startswith("| paper")]
    lines = {tuple(c[:4]): c for c in cells_of}
    rows = [r for r in page["rows"] if r["table"] == "hover_cwms" and r["ours"]]
    assert rows
    for r in rows:
        cells = lines[(r["scenario"], r["algorithm"], r["metric"], r["statistic"])]
        col = 6 if r["variant"] == "paper" else 8
        assert cells[col] == rp._num(float(r["ours"]))
        assert cells[col + 1] == (f"{float(r['ratio']):.2f}" if r["ratio"] else "-")
        assert cells[4] == str(page["seeds"])   # every planned trial finished: not marked partial ("*")
    assert "## Summary" in md and "| ci | ci.sqlite | hover |" in md
    assert "| ci-init-normal | ci-normal.sqlite | route |" in md


def test_proposed_route_algorithm_starts_normal_by_itself(page):
    """PSO-NGDP's own start is Eq. 17's normal one: its trials of both experiments agree bit for bit."""
    own = {r["seed"]: r["f3"] for r in _trials(page["store"], "ci", "route") if r["algorithm"] == "pso-ngdp"}
    normal = {r["seed"]: r["f3"] for r in _trials(page["nstore"], "ci-init-normal", "route")
              if r["algorithm"] == "pso-ngdp"}
    assert own and own == normal


def test_published_tables_are_complete():
    sizes = {"hover_select": 2 * 8 * 6, "hover_seconds": 6 * 6, "hover_cwms": 2 * 2 * 4 * 8,
             "hover_tems": 2 * 2 * 4 * 8, "route_f3": 6 * 6, "route_seconds": 6 * 6, "route_stability": 2 * 4 * 6}
    for table, n in sizes.items():
        caption, rows = rp.published(table)
        assert len(rows) == n and caption, table
        assert all(math.isfinite(r["value"]) and r["value"] >= 0 for r in rows)
        assert len({(r["metric"], r["statistic"], r["algorithm"], r["scenario"]) for r in rows}) == n
    # spot checks against the paper's tables
    assert _published("hover_select")[("f1", "reported", "nsga2-kv", "paper-4")] == 435.0
    assert _published("hover_cwms")[("f2", "std", "kmeans", "paper-4")] == 133.52
    assert _published("hover_tems")[("f2", "mean", "spea2", "paper-4")] == 11610.69
    assert _published("route_stability")[("f3", "min", "pso-ngdp", "paper-4")] == 2520.21
    assert _published("route_seconds")[("seconds", "reported", "pso-ngdp", "paper-6")] == 110.97


def test_unknown_experiment_is_a_clear_error(page, capsys):
    assert rp.main([str(page["store"]), "--experiment", "nope"]) == 2
    assert "No experiment 'nope'" in capsys.readouterr().err


def test_relative_fit_and_mode_votes_by_hand():
    R = rp.Row
    rows = [R("route_f3", "paper-1", "pso-ngdp", "f3", "reported", "own", 3, 100.0, 50.0),
            R("route_f3", "paper-1", "cs", "f3", "reported", "own", 3, 300.0, 60.0),      # 3.0 vs 1.2
            R("route_f3", "paper-1", "pso-ngdp", "f3", "reported", "normal", 3, 100.0, 50.0),
            R("route_f3", "paper-1", "cs", "f3", "reported", "normal", 3, 130.0, 60.0),   # 1.3 vs 1.2
            R("route_f3", "paper-2", "pso-ngdp", "f3", "reported", "own", 3, 100.0, 50.0),
            R("route_f3", "paper-2", "cs", "f3", "reported", "own", 3, 900.0, 60.0),      # no normal: left out
            R("route_f3", "paper-1", "de", "f3", "reported", "own", 3, 200.0, 60.0),
            R("route_f3", "paper-1", "de", "f3", "reported", "normal", 0, math.nan, 60.0)]  # not run: left out
    fit = rp.relative_fit(rows)
    assert fit["own"] == pytest.approx(1.8) and fit["normal"] == pytest.approx(0.1)
    hover = [R("hover_cwms", "paper-1", "nsga2", "f1", "mean", "paper", 3, 110.0, 100.0),
             R("hover_cwms", "paper-1", "nsga2", "f1", "mean", "distinct", 3, 80.0, 100.0),
             R("hover_cwms", "paper-1", "kmeans", "f1", "mean", "paper", 3, 90.0, 100.0),   # both counts agree
             R("hover_cwms", "paper-1", "kmeans", "f1", "mean", "distinct", 3, 90.0, 100.0)]
    assert rp.mode_votes(hover) == {"paper": 1, "distinct": 0}
    assert rp.mode_votes(hover, "kmeans") == {"paper": 0, "distinct": 0}
