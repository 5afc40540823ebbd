"""City-size scenarios: ``Scenario.large`` and ``wpcn-opt scenario large`` (docs/scale.md)."""

import json

import numpy as np
import pytest

from wpcn_opt import Scenario
from wpcn_opt.cli import main
from wpcn_opt.core._errors import ValidationError
from wpcn_opt.core._large import CLUSTER_SPREAD_M, LARGE_HILLS, PAPER_HILL_HEIGHT_M

SMALL = dict(n_devices=3000, n_hover_points=30, area_m=1500.0, n_clusters=40)


def test_large_scenario_is_clustered_on_free_ground():
    sc = Scenario.large(**SMALL, seed=4)
    assert sc.n_devices == 3000 and sc.n_hover_points == 30
    assert sc.area_x_m == (0.0, 1500.0) == sc.area_y_m
    assert len(sc.obstacles) == LARGE_HILLS
    assert all(PAPER_HILL_HEIGHT_M[0] <= o.height <= PAPER_HILL_HEIGHT_M[1] for o in sc.obstacles)
    assert (sc.terrain.height(sc.devices_m[:, 0], sc.devices_m[:, 1]) < 1.0).all()
    # clustered: the devices' nearest neighbours are far closer than those of a uniform field of the same size
    from scipy.spatial import cKDTree
    near = cKDTree(sc.devices_m).query(sc.devices_m, k=2)[0][:, 1]
    uniform_mean = 0.5 * 1500.0 / np.sqrt(3000)
    assert np.median(near) < 0.5 * uniform_mean
    assert np.median(near) < CLUSTER_SPREAD_M[1]


def test_same_seed_same_scenario_other_seed_other():
    a, b, c = (Scenario.large(**SMALL, seed=s) for s in (7, 7, 8))
    assert a == b
    assert not np.array_equal(a.devices_m, c.devices_m)


@pytest.mark.parametrize("field,value", [("n_devices", 0), ("n_hover_points", 0), ("area_m", 100.0),
                                         ("n_clusters", 5000), ("seed", -1), ("n_devices", 1.5)])
def test_large_arguments_are_checked(field, value):
    with pytest.raises(ValidationError, match=field):
        Scenario.large(**{**SMALL, "seed": 0, field: value})


def test_cli_writes_the_same_file_for_the_same_seed(tmp_path, capsys):
    args = ["scenario", "large", "--devices", "2000", "--hover-points", "20", "--area", "1000", "--clusters", "25",
            "--seed", "3", "-q"]
    assert main([*args, "-o", str(tmp_path / "a.json")]) == 0
    assert main([*args, "-o", str(tmp_path / "b.json")]) == 0
    text = (tmp_path / "a.json").read_text()
    assert text == (tmp_path / "b.json").read_text()
    sc = Scenario.from_dict(json.loads(text))
    assert sc == Scenario.large(2000, 20, area_m=1000.0, n_clusters=25, seed=3)


@pytest.mark.parametrize("flags,named", [(["--devices", "0"], "--devices"), (["--area", "1e9"], "--area"),
                                         (["--clusters", "0"], "--clusters"), (["--hover-points", "-3"],
                                                                               "--hover-points"),
                                         (["--seed", "-2"], "--seed")])
def test_cli_refuses_each_bad_flag_in_one_line(tmp_path, capsys, flags, named):
    assert main(["scenario", "large", *flags, "-o", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and named in err and ">=" in err
    assert not (tmp_path / "x.json").exists()


def test_cli_refuses_large_flags_for_a_paper_scenario(capsys):
    assert main(["scenario", "paper-1", "--devices", "10"]) == 2
    assert "--devices" in capsys.readouterr().err
