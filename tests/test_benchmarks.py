"""The benchmark scripts run headless and print their figures (speed targets live in them)."""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def _jsonl(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_sim_speed_prints_full_stack_and_bare_rtf(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert _load("sim_speed").main(["--vehicles", "1", "--seconds", "2", "--repeat", "1",
                                    "--json", str(out)]) == 0
    res = json.loads(out.read_text())["results"]
    assert {r["airframe"] for r in res} == {"x500", "f550"}
    assert all(r["bare_jsbsim_rtf"] > r["full_stack_rtf"] > 1.0 for r in res)
    assert "full stack RTF" in capsys.readouterr().out
    # the flight stack's own time by part: the libraries and the flight software all appear,
    # and together they are the hover's wall time per simulated second at that RTF (+- the
    # part clock's own cost and the other run's noise: the two runs are timed apart, and
    # with the suite's workers sharing two cores one of them may be held up by a third)
    for r in res:
        parts = r["part_ms_per_sim_s"]
        assert {"jsbsim", "filterpy", "estimator", "flight control", "sensors"} <= set(parts)
        assert all(v > 0 for v in parts.values())
        assert 0.33 < sum(parts.values()) / (1000 / r["full_stack_rtf"]) < 3.0


def test_mapping_speed_prints_each_figure(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert _load("mapping_speed").main(["--repeat", "20", "--json", str(out)]) == 0
    ms = json.loads(out.read_text())["median_ms"]
    assert set(ms) == {"lidar_scan", "scan_insert", "frontiers", "merge_3_maps"}
    assert all(v > 0 for v in ms.values())


def test_paper_grid_runs_the_full_stack_and_plots(tmp_path, capsys):
    grid = _load("paper_grid")
    assert grid.main(["--worlds", "grass", "--areas", "100", "--vehicles", "1", "--strategies", "greedy",
                      "--seeds", "0", "1", "--time-cap", "300", "--jobs", "2", "--out", str(tmp_path)]) == 0
    runs = sorted(_jsonl(tmp_path / "results.jsonl"), key=lambda r: r["seed"])   # in finishing order
    assert [r["seed"] for r in runs] == [0, 1]
    assert all(r["completed"] and r["coverage"] >= 0.99 and r["min_clearance_m"] is None
               and r["fence_excursion_m"] == 0.0 and r["altitude_excursions"] == 0
               and r["geofence_breaches"] == 0 and r["all_landed_disarmed"] for r in runs)
    assert grid.main(["--worlds", "grass", "--areas", "100", "--vehicles", "1", "--strategies", "greedy",
                      "--seeds", "1", "--time-cap", "300", "--out", str(tmp_path / "one")]) == 0
    (alone,) = _jsonl(tmp_path / "one" / "results.jsonl")
    assert {k: v for k, v in alone.items() if k != "wall"} == {k: v for k, v in runs[1].items() if k != "wall"}
    assert (tmp_path / "boxplots.png").stat().st_size > 5_000
    capsys.readouterr()
    assert _load("paper_grid").main(["--plot", str(tmp_path / "results.jsonl"), str(ROOT / "docs" / "results"
                                     / "grass-1600-heldout.json"), "--out", str(tmp_path / "again")]) == 0
    table = capsys.readouterr().out
    assert "grass     1600    3 froshe         22.0     3     3" in table      # the saved held-out runs
    assert "grass      100    1 greedy" in table
    assert (tmp_path / "again" / "boxplots.png").stat().st_size > 5_000


def test_explore_speed_accounts_for_the_wall_time(tmp_path, capsys):
    out = tmp_path / "e.json"
    assert _load("explore_speed").main(["--scenario", "1:100", "--repeat", "2", "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())
    parts_s = sum(row["wall_ms_per_sim_s"].values()) * row["sim_time_s"] / 1000
    assert parts_s == pytest.approx(row["wall_time_s"], rel=0.05)
    assert row["real_time_factor"] > 1.0 and row["exploration_time_s"] is not None
    libs = row["library_ms_per_sim_s"]                     # every library the stack must use ran
    assert set(libs) == {"jsbsim", "filterpy", "pymavlink"} and min(libs.values()) > 0
    assert sum(libs.values()) < sum(row["wall_ms_per_sim_s"].values())
    parts = row["part_ms_per_sim_s"]                       # every timed part ran, and they add up
    assert min(v for k, v in parts.items() if k != "other") > 0
    assert sum(parts.values()) == pytest.approx(sum(row["wall_ms_per_sim_s"].values()), rel=0.02)
    assert {k: parts[k] for k in libs} == libs
    printed = capsys.readouterr().out
    assert "RTF they allow" in printed and "RTF of the 2 runs" in printed


def test_control_fidelity_px4_reference_of_the_offboard_step():
    """PX4's cascade with its default gains on a point mass: the issue's ~1.5 s rise and
    ~8 % overshoot for a 10 m offboard step, tilt up to (not past) MPC_TILTMAX_AIR."""
    import numpy as np
    from froshe_flight.px4.params import Params
    cf = _load("control_fidelity")
    params = Params()
    t, pos, tilt, _ = cf.px4_cascade(lambda t: (np.array([10.0, 0.0]), np.zeros(2)), 0.004,
                                     15.0, params)
    fig = cf.step_figures(t, pos[:, 0], 10.0, tilt)
    assert 1.3 < fig["rise_10_90_s"] < 1.5 and 7.0 < fig["overshoot_pct"] < 10.0
    assert 40.0 < fig["max_tilt_deg"] <= params["MPC_TILTMAX_AIR"]
