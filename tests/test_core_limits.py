"""Inputs are held to named limits before any work, and arrays of parsed files hold numbers only."""

import numpy as np
import pytest

from wpcn_opt import Scenario, ValidationError
from wpcn_opt.core._grid import DeviceGrid
from wpcn_opt.core._limits import MAX_AREA_EXTENT_M, MAX_GRID_CELLS, MAX_PENALTY_S


@pytest.fixture(scope="module")
def base():
    return Scenario.paper(1, seed=0).to_dict()


@pytest.mark.parametrize("change, match", [
    ({"penalty_s": 1e308}, f"'penalty_s' field of Scenario must be a finite number >= 0 and <= {MAX_PENALTY_S:.0f}"),
    ({"area": {"x": [0, 1e7], "y": [0, 500]}}, "'area.x' field of Scenario must be an interval of width"),
    ({"area": {"x": [0, 1e308], "y": [0, 500]}}, "area.x"),
    ({"altitude": {"min": 5, "max": 1e9}}, "'altitude.max' field"),
    ({"name": "a\ud800b"}, "lone surrogate"),
    ({"name": "x" * 1000}, "at most 200 characters"),
    ({"name": "tab\there"}, "printable"),
    ({"n_hover_points": 10**6}, "'n_hover_points' field"),
])
def test_limits_refuse_before_any_work(base, change, match):
    with pytest.raises(ValidationError, match=match):
        Scenario.from_dict({**base, **change})


@pytest.mark.parametrize("bad", ["10", True, None])
def test_numbers_inside_arrays_must_be_json_numbers(base, bad):
    devices = [list(d) for d in base["devices"]]
    devices[3][1] = bad
    with pytest.raises(ValidationError, match=r"'devices' field of Scenario must hold numbers only.*index \[3, 1\]"):
        Scenario.from_dict({**base, "devices": devices})


def test_f2_stays_finite_at_the_largest_penalty(base):
    from wpcn_opt.heuristics.upaop import place

    sc = Scenario.from_dict({**base, "penalty_s": MAX_PENALTY_S})
    assert np.isfinite(place(sc, "rs", seed=0).objectives.f2)


def test_the_device_grid_stays_bounded_on_the_largest_area():
    rng = np.random.default_rng(0)
    devices = rng.uniform(0, MAX_AREA_EXTENT_M, (1000, 2))
    grid = DeviceGrid(devices, (0, MAX_AREA_EXTENT_M), (0, MAX_AREA_EXTENT_M), 5.0)
    assert grid.nx * grid.ny <= MAX_GRID_CELLS and grid.cell_m >= 5.0
    # every device within 5 m of a query is still among its candidates
    q = devices[:50] + 1.0
    row, dev = grid.candidates(q)
    near = np.linalg.norm(devices[None] - q[:, None], axis=-1) <= 5.0
    found = np.zeros_like(near)
    found[row, dev] = True
    assert not (near & ~found).any()


def test_the_device_grid_table_gives_the_lists_of_the_per_query_blocks(monkeypatch):
    """A small grid answers from its per-cell table, a large one per query: the same pairs in the same order (the
    evaluator's sums depend on it), and exactly the devices of the 3 x 3 cells around each query."""
    from wpcn_opt.core import _grid

    rng = np.random.default_rng(1)
    devices = rng.uniform(0, 500, (700, 2))
    grid = DeviceGrid(devices, (0, 500), (0, 500), 20.0)
    q = np.concatenate([rng.uniform(-30, 530, (300, 2)), [[0, 0], [500, 500], [499.9, 0.1]]])
    row, dev = grid.candidates(q)
    monkeypatch.setattr(_grid, "BLOCK_TABLE_MAX_CELLS", 0)
    row0, dev0 = grid.candidates(q)
    assert np.array_equal(row, row0) and np.array_equal(dev, dev0)
    cx, cy = grid._cell_xy(q[:, 0], q[:, 1])
    dx, dy = grid._cell_xy(devices[:, 0], devices[:, 1])
    for i in range(len(q)):
        want = np.flatnonzero((np.abs(dx - cx[i]) <= 1) & (np.abs(dy - cy[i]) <= 1))
        assert sorted(dev[row == i].tolist()) == want.tolist()
