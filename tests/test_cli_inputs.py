"""Bad input is refused before anything flies: one line naming the option, file or field and
its allowed range, exit 2, no record written; a run that did not complete exits 3."""
from __future__ import annotations

import json

import numpy as np
import pytest

from froshe_flight.cli import main
from froshe_flight.sim.world import MAX_TREES, WorldWarning, generate, load_world


def _run(argv, tmp_path, capsys):
    """`froshe ARGV --out OUT`: (exit code, the stderr lines, whether a record was written)."""
    out = tmp_path / "out"
    code = main([*argv, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    return code, err, (out / "record.json").exists()


def _world_file(tmp_path, **changes):
    data = generate("forest", 400, seed=2).to_json()
    data.update(changes)
    path = tmp_path / "w.json"
    path.write_text(json.dumps(data))
    return str(path)


SQUARE_20 = [[0, 0], [20, 0], [20, 20], [0, 20]]


@pytest.mark.parametrize("changes, words", [
    ({"area": [[0, 0], [10, 0], [20, 0]]}, ["'area'", "0 m^2", "minimum 16 m^2"]),          # zero area
    ({"area": [[0, 0], [1e-3, 0], [1e-3, 1e-3], [0, 1e-3]]}, ["'area'", "minimum 16 m^2"]),  # 1 mm^2
    ({"area": [[0, 0], [1000, 0], [1000, 1000], [0, 1000]]}, ["'area'", "map memory limit of 160000 m^2"]),
    ({"area": [[0, 0], [1e300, 0], [0, 1e300]]}, ["'area'", "±5000 m"]),
    ({"start": [50, 50]}, ["'start'", "outside 'area'"]),
    ({"start": [0.5, 10]}, ["'start'", "0.50 m from the edge", "at least 1 m inside"]),
    ({"area": SQUARE_20, "start": [10, 10], "trees": [[10.1, 10, 0.3]]}, ["'start'", "inside trunk 0",
                                                                          "within 0.5 m"]),
    ({"area": [[0, 0], [20, 20], [20, 0], [0, 20]], "start": [10, 3]},                        # a bow-tie
     ["'area'", "not a simple polygon (Self-intersection[10 10])"]),
    ({"area": SQUARE_20, "start": [3, 3], "obstacles": [[[8, 8], [12, 12], [12, 8], [8, 12]]]},
     ["'obstacles[0]'", "not a simple polygon"]),
    ({"area": SQUARE_20, "start": [10, 10], "trees": [], "obstacles": [[[8, 8], [12, 8], [12, 12], [8, 12]]]},
     ["'start'", "inside 'obstacles[0]'"]),
    ({"trees": [[5, 5, float("nan")]]}, ["'trees'", "finite"]),
    ({"trees": [[5, 5, 1e3]]}, ["'trees'", "radius_m", "(0, 5] m"]),
    ({"tree_height_m": 1e9}, ["'tree_height_m'", "(0, 500] m"]),
    ({"origin": {"lat_deg": 47.0, "lon_deg": 8.0, "alt_m": 3e6}}, ["'origin.alt_m'", "±10000"]),
    ({"origin": {"lat_deg": float("nan"), "lon_deg": 8.0, "alt_m": 400}}, ["'origin.lat_deg'", "±89"]),
])
def test_each_bad_world_field_is_named_and_nothing_flies(tmp_path, capsys, changes, words):
    code, err, recorded = _run(["explore", "--world", _world_file(tmp_path, **changes)], tmp_path, capsys)
    assert code == 2 and not recorded
    assert len(err) == 1 and "w.json" in err[0] and all(w in err[0] for w in words), err


def test_too_many_trees_and_a_crowded_start_are_refused(tmp_path, capsys):
    rng = np.random.default_rng(0)
    trees = np.column_stack([rng.uniform(5, 395, (MAX_TREES + 1, 2)), np.full(MAX_TREES + 1, 0.1)])
    big = [[0, 0], [400, 0], [400, 400], [0, 400]]
    code, err, recorded = _run(["explore", "--world", _world_file(tmp_path, area=big, start=[3, 3],
                                                                  trees=trees.tolist())], tmp_path, capsys)
    assert code == 2 and not recorded
    assert err == [f"froshe: error: {tmp_path / 'w.json'}: world field 'trees': {MAX_TREES + 1} trunks, "
                   f"more than the limit of {MAX_TREES}"]
    # ten vehicles spawn in two rows around 'start': at (3, 3) of a 4 m square they do not fit
    code, err, recorded = _run(["explore", "--world", "grass", "--area", "16", "--vehicles", "10"],
                               tmp_path, capsys)
    assert code == 2 and not recorded and len(err) == 1
    assert "10 vehicles do not fit at 'start'" in err[0] and "outside 'area'" in err[0]
    # a trunk under a spawn point (not the start itself): the rotors would be in it
    code, err, recorded = _run(["explore", "--world", _world_file(tmp_path, area=SQUARE_20, start=[10, 10],
                                                                  trees=[[10, 11.5, 0.2]]),
                                "--vehicles", "3"], tmp_path, capsys)
    assert code == 2 and not recorded and len(err) == 1
    assert "vehicle 2 would start at (10.0, 11.5)" in err[0] and "rotors reach 0.39 m" in err[0]


def test_broken_and_deeply_nested_json_are_one_line_errors(tmp_path, capsys):
    for text, words in (("{nope", "not valid JSON"), ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
                        ('{"name": "x", "origin": ' + "[" * 30 + "]" * 30 + "}", "missing world field")):
        path = tmp_path / "w.json"
        path.write_text(text)
        code, err, recorded = _run(["explore", "--world", str(path)], tmp_path, capsys)
        assert code == 2 and not recorded and len(err) == 1 and words in err[0], err
    code, err, _ = _run(["explore", "--world", str(tmp_path / "missing.json")], tmp_path, capsys)
    assert code == 2 and err == [f"froshe: error: {tmp_path / 'missing.json'}: cannot read world file: "
                                 "No such file or directory"]


def test_trees_outside_the_area_are_a_warning():
    data = generate("forest", 400, seed=2).to_json()
    data["trees"].append([50.0, 50.0, 0.2])
    from froshe_flight.sim.world import world_from_json
    with pytest.warns(WorldWarning, match="1 of 21 trees lie outside 'area'"):
        w = world_from_json(data, "w.json")
    assert len(w.trees) == 21


@pytest.mark.parametrize("argv, words", [
    (["explore", "--area", "0.5"], "argument --area: must be within [16, 160000] m^2 (the map memory limit), got 0.5"),
    (["explore", "--area", "1e10"], "argument --area: must be within [16, 160000] m^2"),
    (["explore", "--time-cap", "inf"], "argument --time-cap: must be finite, got inf"),
    (["explore", "--seed", "-1"], "argument --seed: must be within [0, 4294967295], got -1"),
    (["sitl", "--home", "nan,8,488"], "argument --home: lat_deg must be within ±89, got nan"),
    (["sitl", "--home", "47,8,3e6"], "argument --home: alt_m must be within ±10000, got 3e+06"),
    (["sitl", "--home", "47,8"], "argument --home: must be LAT,LON,ALT, got '47,8'"),
    (["fly", "--altitude", "500"], "argument --altitude: must be within [0.5, 30] m, got 500"),
])
def test_out_of_range_options_are_one_line_usage_errors(tmp_path, capsys, argv, words):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and len(err) == 1 and words in err[0], err


def test_unusable_output_paths_are_one_line_errors_before_flying(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    cases = [(["explore", "--out", "/proc/x"], "--out /proc/x: cannot write there (No such file or directory)"),
             (["explore", "--out", str(a_file)], f"--out {a_file}: exists and is not a folder"),
             (["explore", "--out", str(tmp_path / "o"), "--json", "/proc/x/r.json"],
              "--json /proc/x/r.json: its folder /proc/x: cannot write there"),
             (["explore", "--out", str(tmp_path / "o"), "--json", str(tmp_path)], "is a folder, give a file name"),
             (["fly", "--out", str(a_file)], f"--out {a_file}: exists and is not a folder"),
             (["gs", "--connect", "foo://x", "--out", str(tmp_path / "g")], "unsupported connection scheme 'foo'"),
             (["gs", "--connect", "udpin://127.0.0.1:14540", "--out", str(tmp_path / "g")],
              "--world is required: a world file with the real area and origin, or forest / grass")]
    for argv, words in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)
    assert not (tmp_path / "o" / "record.json").exists() and not (tmp_path / "g").exists()


def test_a_run_that_does_not_complete_exits_3_with_the_reason(tmp_path, capsys):
    json_path = tmp_path / "r.json"
    assert main(["explore", "--world", "forest", "--area", "400", "--vehicles", "1", "--time-cap", "5",
                 "--out", str(tmp_path / "o"), "--json", str(json_path)]) == 3
    printed = capsys.readouterr().out
    assert "in None s" not in printed and "explored 0.0 % (target not reached)" in printed
    assert "result: INCOMPLETE - time cap 5 s reached; explored 0.0 %, short of the 99 % target" in printed
    rec = json.loads(json_path.read_text())
    assert rec == json.loads((tmp_path / "o" / "record.json").read_text())
    assert (rec["status"], rec["completed"], rec["interrupted"]) == ("incomplete", False, False)
    assert rec["fleet"]["sim_time_s"] < 10 and rec["fleet"]["exploration_time_s"] is None


def test_a_world_file_that_loads_keeps_its_numbers(tmp_path):
    """The limits refuse nothing the paper flies: its largest forest round-trips."""
    w = generate("forest", 6400, seed=3)
    w.save(tmp_path / "f.json")
    assert len(load_world(tmp_path / "f.json").trees) == 320
