"""CI regression on objective values: the golden file's exact numbers and the direction invariants.

Regenerate after an intended change: ``python -m tests.golden.runs --write`` (see tests/golden/runs.py).
"""

import json

import pytest

from tests.golden.runs import CASES, CONFIG, GOLDEN, run_case

#: floating-point noise only: the runs are seeded and deterministic
REL_TOL = 1e-7


@pytest.fixture(scope="module")
def golden():
    data = json.loads(GOLDEN.read_text())
    assert data["config"] == CONFIG, "budgets changed: regenerate the golden file"
    return {(c["scenario"], c["seed"]): c for c in data["cases"]}


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"paper-{c['scenario']}")
def test_golden_objectives_and_invariants(case, golden):
    got = run_case(case)
    want = golden[(got["scenario"], got["seed"])]
    for stage in ("heuristic", "refined"):
        for f in ("f1", "f2", "f3"):
            assert got[stage][f] == pytest.approx(want[stage][f], rel=REL_TOL), (stage, f)
    h, r = got["heuristic"], got["refined"]
    assert r["f1"] == h["f1"]
    assert r["f2"] <= h["f2"] * (1 + 1e-12)
    assert r["f3"] <= h["f3"] * (1 + 1e-12)
    assert got["verified"] is True
