"""`froshe fly` end to end, from the source tree and from a plain (non-editable) install."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from froshe_flight.cli import main

REPO = Path(__file__).resolve().parents[1]


def test_froshe_fly_writes_track_plot_and_summary(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["fly", "--pattern", "step", "--seed", "4", "--out", str(out),
               "--json", str(tmp_path / "s.json")])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "SIM TIME --" in printed and "REAL-TIME FACTOR --" in printed
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["step"]["overshoot_pct"] <= 10.0
    assert summary["real_time_factor"] > 1.0
    header = (out / "track.csv").read_text().splitlines()[0]
    assert header.startswith("t_s,true_n_m")
    assert (out / "track.png").stat().st_size > 10_000


def test_froshe_fly_writes_the_vehicles_ulog_whose_track_is_the_csvs_estimate(tmp_path, capsys):
    """The ULog of a `froshe fly` run: pyulog reads the logged topics, every parameter and the
    arm and disarm messages; its local position at each logged instant is track.csv's
    estimate at that instant (float32 against six decimals); --no-ulog writes none."""
    import numpy as np
    from pyulog import ULog

    out = tmp_path / "out"
    assert main(["fly", "--pattern", "hover", "--out", str(out)]) == 0
    (path,) = (out / "logs").glob("*/*.ulg")
    assert f"ULog: {path}" in capsys.readouterr().out
    log = ULog(str(path))
    assert {d.name for d in log.data_list} >= {"sensor_combined", "vehicle_local_position",
                                                "vehicle_attitude", "actuator_motors",
                                                "vehicle_status", "battery_status"}
    assert len(log.initial_parameters) > 200 and log.initial_parameters["MPC_XY_P"] > 0
    texts = [m.message for m in log.logged_messages]
    assert texts[0] == "Armed by external command" and "Disarmed by the script: landed" in texts
    assert set(log.get_dataset("vehicle_status").data["nav_state"]) == {14}      # Offboard
    battery = log.get_dataset("battery_status").data["remaining"]
    assert battery[-1] < battery[0]                                             # it drained
    track = np.genfromtxt(out / "track.csv", delimiter=",", names=True)
    by_us = {int(round(t * 1e6)): (n, e, d) for t, n, e, d in
             zip(track["t_s"], track["est_n_m"], track["est_e_m"], track["est_d_m"])}
    lp = log.get_dataset("vehicle_local_position").data
    pairs = [(by_us[int(t)], (x, y, z)) for t, x, y, z in zip(lp["timestamp"], lp["x"], lp["y"], lp["z"])
             if int(t) in by_us]
    assert len(pairs) > 200                                  # the whole flight, at 10 Hz or more
    assert max(abs(a - b) for est, logged in pairs for a, b in zip(est, logged)) < 2e-6
    assert main(["fly", "--pattern", "hover", "--no-ulog", "--out", str(tmp_path / "quiet")]) == 0
    assert not (tmp_path / "quiet" / "logs").exists()


def test_bad_settings_file_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rates_hz]\ngps = 7\n")
    assert main(["fly", "--settings", str(bad), "--out", str(tmp_path)]) == 2
    assert "rates_hz.gps: rate 7 Hz does not divide the physics rate" in capsys.readouterr().err


def test_non_editable_install_flies(tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--target", str(target), str(REPO)],
                   check=True, capture_output=True)
    assert (target / "vehicle_models" / "aircraft" / "x500" / "x500.xml").is_file()
    assert (target / "froshe_flight" / "px4" / "params.toml").is_file()
    env = {**os.environ, "PYTHONPATH": str(target), "MPLBACKEND": "Agg"}
    script = target / "bin" / "froshe"
    run = subprocess.run([sys.executable, str(script), "fly", "--pattern", "hover", "--out",
                          str(tmp_path / "o"), "--json", str(tmp_path / "h.json")],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    check = subprocess.run([sys.executable, "-c", "import froshe_flight; print(froshe_flight.__file__)"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, check=True)
    assert check.stdout.startswith(str(target))
    assert json.loads((tmp_path / "h.json").read_text())["hover"]["horizontal_rms_m"] <= 0.15


@pytest.mark.parametrize("argv", [["--help"], ["fly", "--help"]])
def test_help_shows_defaults(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    assert "froshe" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["explore", "--vehicles", "0"], "argument --vehicles: must be within [1, 244], got 0"),
    (["explore", "--time-cap", "nan"], "argument --time-cap: must be > 0, got nan"),
    (["explore", "--area", "-5"], "argument --area: must be within [16, 160000] m^2 (the map memory limit), got -5"),
    (["sitl", "--vehicles", "two"], "argument --vehicles: not an integer: 'two'"),
    (["gs", "--sitl", "-1"], "argument --sitl: must be within [0, 244], got -1"),
])
def test_out_of_range_numbers_are_usage_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == "froshe 0.1.0"


@pytest.mark.parametrize("command", ["fly", "sitl", "explore", "gs", "replay"])
def test_every_default_is_shown_once(command):
    from froshe_flight.cli import build_parser
    sub = build_parser()._subparsers._group_actions[0].choices[command]
    formatter = sub._get_formatter()
    for action in sub._actions:
        if not action.option_strings or action.dest == "help":
            continue
        text = formatter._expand_help(action)           # the line `froshe COMMAND --help` prints
        assert text.count("default") <= 1, text
        if action.default not in (None, False, []):
            assert text.count("default") == 1, (action.dest, text)


def test_runs_get_folders_of_their_own(tmp_path):
    from ground_station.report import fresh_folder
    base = tmp_path / "forest-1600-froshe-3uav-s0"
    assert fresh_folder(base) == base
    base.mkdir()
    assert fresh_folder(base) == base                   # an empty folder holds no run
    (base / "record.json").write_text("{}")
    assert fresh_folder(base) == tmp_path / "forest-1600-froshe-3uav-s0-2"
    (tmp_path / "forest-1600-froshe-3uav-s0-2").mkdir()
    (tmp_path / "forest-1600-froshe-3uav-s0-2" / "record.json").write_text("{}")
    assert fresh_folder(base) == tmp_path / "forest-1600-froshe-3uav-s0-3"
