"""Files users hand in are parsed strictly: duplicate keys, deep nesting and non-finite numbers are refused."""

import json

import pytest

from wpcn_opt import Scenario, ValidationError, read_json
from wpcn_opt.cli import main
from wpcn_opt.core._jsonio import MAX_JSON_DEPTH, nesting_depth, parse_json


@pytest.mark.parametrize("text, depth", [("1", 0), ("[]", 1), ('{"a": [[1], [2, [3]]]}', 4),
                                         ('["[[[[", "]]"]', 1), (r'["\"[[[", 2]', 1), ('{"a": "}}}"}', 1)])
def test_nesting_depth_ignores_brackets_in_strings(text, depth):
    assert nesting_depth(text) == depth


def test_duplicate_keys_are_refused_naming_the_key():
    with pytest.raises(ValidationError, match="duplicate key 'clearance_m'"):
        parse_json('{"clearance_m": 0.5, "radio": {}, "clearance_m": 5}')
    with pytest.raises(ValidationError, match="duplicate key 'x'"):
        parse_json('[{"y": 1}, {"x": 1, "x": 1}]')


def test_nesting_is_capped_before_the_parser_recurses():
    assert parse_json("[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH) is not None
    with pytest.raises(ValidationError, match=f"{MAX_JSON_DEPTH + 1} deep"):
        parse_json("[" * (MAX_JSON_DEPTH + 1) + "]" * (MAX_JSON_DEPTH + 1))
    with pytest.raises(ValidationError, match="100000 deep"):
        parse_json("[" * 100000 + "]" * 100000)


@pytest.mark.parametrize("constant", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_constants_are_refused(constant):
    with pytest.raises(ValidationError, match="non-finite"):
        parse_json(f'{{"x": {constant}}}')


def test_a_real_scenario_round_trips_under_the_strict_parser(tmp_path):
    sc = Scenario.paper(1, seed=0)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(sc.to_dict()))
    assert Scenario.from_dict(read_json(path)).to_dict() == sc.to_dict()


@pytest.mark.parametrize("text", ['{"format": "wpcn-scenario", "format": "wpcn-scenario"}',
                                  "[" * 100000 + "]" * 100000])
def test_cli_refuses_in_one_line_with_exit_2(tmp_path, capsys, text):
    bad = tmp_path / "bad.json"
    bad.write_text(text)
    out = tmp_path / "front.json"
    assert main(["hover", str(bad), "--algorithm", "kmeans", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("wpcn-opt: error:") and "\n" not in err and "Traceback" not in err
    assert not out.exists()


def test_outputs_never_replace_what_is_not_a_regular_file(tmp_path):
    import os

    from wpcn_opt.core._jsonio import write_text_atomic

    with pytest.raises(ValidationError, match="empty"):
        write_text_atomic("", "x")
    with pytest.raises(ValidationError, match="is a folder"):
        write_text_atomic(tmp_path, "x")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(ValidationError, match="not a regular file"):
        write_text_atomic(fifo, "x")
    assert fifo.is_fifo()
    target = tmp_path / "t.txt"
    target.write_text("keep")
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    with pytest.raises(ValidationError, match="a link"):
        write_text_atomic(link, "x")
    assert link.is_symlink() and target.read_text() == "keep"
    assert write_text_atomic(target, "new").read_text() == "new"
    with pytest.raises(ValidationError, match="not a regular file"):
        write_text_atomic("/dev/null", "x")


def test_cli_output_paths_are_checked_before_the_command_runs(tmp_path, capsys):
    sc = tmp_path / "s.json"
    assert main(["scenario", "paper-1", "-o", str(sc)]) == 0
    before = sc.read_text()
    capsys.readouterr()
    for out, match in ((str(sc), "is the input file"), ("", "empty"), ("-", "standard output")):
        # a picture is not streamed: '-' is refused by plot, while hover can print its front
        cmd = ["plot", str(sc), "--kind", "pareto"] if out == "-" else ["hover", str(sc), "--algorithm", "kmeans"]
        assert main([*cmd, "-o", out]) == 2
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1
    assert sc.read_text() == before
    # the same file under another name is the same file
    (tmp_path / "link").symlink_to(sc)
    assert main(["hover", str(tmp_path / "link"), "--algorithm", "kmeans", "-o", str(sc)]) == 2
    # '-' prints where the command can
    capsys.readouterr()
    assert main(["scenario", "paper-1", "-o", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["format"] == "wpcn-scenario"
    assert not (tmp_path / "-").exists()


def test_cli_battery_cases(tmp_path, capsys):
    from wpcn_opt.heuristics.upaop import place

    plan = place(Scenario.paper(1, seed=0), "kmeans")
    p = tmp_path / "p.json"
    plan.save(p)
    cases = [(["route", str(p), "--iterations", "0", "-o", str(tmp_path / "r.json")], "--iterations must be"),
             (["evaluate", str(p), "--spacing", "1e-9"], "--spacing (1e-09 m) would take"),
             (["verify", str(p), "--margin", "0"], "--margin must be")]
    for argv, match in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1, (argv, err)
    few = {**Scenario.paper(1, seed=0).to_dict(), "n_hover_points": 4}
    few["devices"] = few["devices"][:3]
    (tmp_path / "few.json").write_text(json.dumps(few))
    assert main(["place", str(tmp_path / "few.json"), "--method", "kmeans", "-o", str(tmp_path / "q.json")]) == 2
    assert "at least as many devices (3) as hover points" in capsys.readouterr().err
    # a negative latitude in the space form of --origin
    assert main(["export", str(p), "--format", "geojson", "--origin", "-33.9,151.2,0", "--force", "-o",
                 str(tmp_path / "m.geojson")]) == 0
    doc = json.loads((tmp_path / "m.geojson").read_text())
    area = next(f for f in doc["features"] if f["properties"]["layer"] == "area")
    assert area["geometry"]["coordinates"][0][0][1] == pytest.approx(-33.9, abs=0.01)
