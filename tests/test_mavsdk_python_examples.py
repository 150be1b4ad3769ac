"""MAVSDK-Python's own examples, unchanged (tests/mavsdk_python_examples), against the
emulated PX4 over UDP through the gRPC binding and its mavsdk_server, as a user runs them
against PX4 SITL: each exits 0 and the vehicle did what the script asked."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from pyulog import ULog

from tests.sitl_harness import running_fleet

EXAMPLES = Path(__file__).resolve().parent / "mavsdk_python_examples"


def _wait_until(condition, timeout_s: float) -> None:
    t_end = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < t_end:
        time.sleep(0.1)


def _run(example: str, cwd: Path, timeout_s: float = 120.0) -> str:
    done = subprocess.run([sys.executable, "-u", str(EXAMPLES / "run_example.py"), str(EXAMPLES / example)],
                          cwd=cwd, env={**os.environ, "PYTHONUNBUFFERED": "1"}, capture_output=True,
                          text=True, timeout=timeout_s)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-3000:]
    return out


def test_the_examples_fly_tune_follow_and_download_the_log_unchanged(tmp_path):
    with running_fleet(1, speed_factor=1.0, state_dir=tmp_path / "st") as fleet:
        ap = fleet.autopilots[0]
        out = _run("takeoff_and_land.py", tmp_path)
        assert "-- Global position estimate OK" in out and "-- Landing" in out
        _wait_until(lambda: not ap.commander.armed and ap.logger.writer is None, 60.0)   # it left once Land was sent
        assert not ap.commander.armed and ap.logger.writer is None
        (flown,) = ap.logger.files
        out = _run("logfile_download.py", tmp_path)
        (got,) = tmp_path.glob("log-*.ulog")
        assert got.read_bytes() == flown.read_bytes() and "Downloading: log 0 from" in out
        out = _run("tune.py", tmp_path, 60.0)
        _wait_until(lambda: ap.tunes, 10.0)          # the datagram may still wait in the socket
        assert ap.tunes and ap.tunes[-1].startswith("MFT200O2") and ap.tunes[-1].endswith("G")
        out = _run("follow_me_example.py", tmp_path, 180.0)
        assert out.count("-- Following Target") == 3 and "-- Landing" in out
        assert ap.params["FLW_TGT_DST"] == 2.0 and ap.params["FLW_TGT_ALT_M"] == 2
        _wait_until(lambda: not ap.commander.armed and ap.logger.writer is None, 60.0)
        follow_log = ap.logger.files[-1]
    nav = set(ULog(str(follow_log)).get_dataset("vehicle_status").data["nav_state"])
    assert {19, 4, 18} <= nav                    # Follow Target, then Hold (stop), then Land
