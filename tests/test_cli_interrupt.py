"""`froshe explore` interrupted as users do it: SIGINT / SIGTERM mid-run stop cleanly (vehicles
landed, partial record marked interrupted, summary printed, 128 + signal); after a SIGKILL the
folder holds the killed run's own "running" record, never the previous run's result."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROGRESS = re.compile(r"\[gs\] sim\s+([\d.]+) s \| explored")


def _strict_json(path):
    """The record parses as standard JSON (no NaN / Infinity)."""
    def refuse(name):
        raise ValueError(f"non-standard JSON constant {name} in {path}")
    return json.loads(path.read_text(), parse_constant=refuse)


def _explore(out, *args):
    return subprocess.Popen([sys.executable, "-u", "-m", "froshe_flight.cli", "explore", "--out", str(out),
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})


def _wait_for_sim_time(proc, t_s: float) -> list[str]:
    """Read progress lines until one reports at least `t_s` simulated seconds."""
    lines = []
    for line in proc.stdout:
        lines.append(line)
        m = PROGRESS.search(line)
        if m and float(m.group(1)) >= t_s:
            return lines
    raise AssertionError("run ended before reaching %.0f s: %s %s" % (t_s, "".join(lines), proc.stderr.read()))


def _finish(proc, lines):
    out, err = proc.communicate(timeout=120)
    return proc.returncode, "".join(lines) + out, err


FOREST_1_UAV = ("--world", "forest", "--area", "1600", "--vehicles", "1", "--seed", "3")


def test_sigint_30_s_in_lands_the_fleet_and_records_what_was_measured(tmp_path):
    out = tmp_path / "run"
    proc = _explore(out, *FOREST_1_UAV)
    lines = _wait_for_sim_time(proc, 30.0)
    proc.send_signal(signal.SIGINT)
    code, printed, err = _finish(proc, lines)
    assert code == 130 and "Traceback" not in err, err
    assert "interrupted by SIGINT: landing the vehicles" in printed
    assert "result: INTERRUPTED - interrupted by SIGINT; explored" in printed      # the summary
    assert re.search(r"^\s+0\s+[\d.]+\s+\d+\s+\d+\s+\d+\s+\d+\s+\d+\s+\d+\s+done$", printed, re.M)
    rec = _strict_json(out / "record.json")
    assert (rec["status"], rec["interrupted"], rec["signal"], rec["completed"]) == \
        ("interrupted", True, "SIGINT", False)
    f = rec["fleet"]
    assert 30.0 <= f["sim_time_s"] < 30.0 + 120.0                      # stopped there, plus landing
    assert 0.05 < f["explored_fraction"] < 0.99 and len(f["coverage_curve"]) >= 10
    (v,) = rec["vehicles"]
    assert v["final_state"] == "done" and v["landed_at_end"] and not v["armed_at_end"]
    assert [t[1] for t in v["transitions"] if t[2] == "abort"] == ["explore"]    # landed in place
    assert v["path_length_m"] > 5.0 and rec["truth"]["collisions"] == 0
    assert "result: INTERRUPTED" in (out / "summary.txt").read_text()
    assert (out / "map.png").stat().st_size > 5_000


def test_a_second_signal_stops_at_once_and_still_records(tmp_path):
    """In-process, so the second signal lands while the vehicle is still descending."""
    from froshe_flight.harness.explore import ExploreOptions, run_explore

    said = []

    def log(line):
        said.append(line)
        m = PROGRESS.search(line)
        if (m and float(m.group(1)) >= 30.0) or "landing the vehicles" in line:
            os.kill(os.getpid(), signal.SIGTERM)             # handled at the next step
    rec = run_explore(ExploreOptions(world="forest", area_m2=1600, vehicles=1, seed=3, out=tmp_path), log=log)
    assert any("interrupted by SIGTERM: landing the vehicles" in s for s in said)
    assert "stopped at once: the vehicles are left where they are" in said[-1]
    assert (rec["status"], rec["signal"]) == ("interrupted", "SIGTERM")
    assert 30.0 <= rec["fleet"]["sim_time_s"] < 30.5                   # no landing waited for
    (v,) = rec["vehicles"]
    assert v["final_state"] != "done" and v["armed_at_end"] and not v["landed_at_end"]
    assert _strict_json(tmp_path / "record.json")["reason"].startswith("interrupted by SIGTERM")
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL         # the handler was put back


def test_after_a_sigkill_the_folder_never_shows_the_previous_run(tmp_path):
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "froshe_flight.cli", "explore", "--out", str(out),
                           "--world", "grass", "--area", "100", "--vehicles", "1", "--seed", "0"],
                          capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"}, timeout=300)
    assert done.returncode == 0, done.stderr
    first = _strict_json(out / "record.json")
    assert first["completed"] and first["world"] == "grass-100-s0"
    proc = _explore(out, *FOREST_1_UAV, "--tlogs")
    _wait_for_sim_time(proc, 30.0)
    proc.kill()
    proc.communicate(timeout=30)
    killed = _strict_json(out / "record.json")
    assert killed == {"world": "forest-1600-s3", "strategy": "froshe", "seed": 3, "vehicle_count": 1,
                      "status": "running", "completed": False,
                      "reason": "running, or killed before it could finish"}
    assert not (out / "summary.txt").exists() and not (out / "map.png").exists()
    assert (out / "vehicle0.tlog").stat().st_size > 0                # this run's, being written
    rerun = _explore(out, "--world", "forest", "--area", "400", "--vehicles", "1", "--seed", "3",
                     "--time-cap", "5")
    code, printed, err = _finish(rerun, [])
    assert code == 3 and "Traceback" not in err, err
    rec = _strict_json(out / "record.json")
    assert (rec["world"], rec["status"], rec["interrupted"]) == ("forest-400-s3", "incomplete", False)
    assert rec["reason"].startswith("time cap 5 s reached")
    assert not (out / "vehicle0.tlog").exists()                        # the killed run's tlog went


def test_paper_grid_interrupted_keeps_finished_runs_and_exits_130(tmp_path):
    out = tmp_path / "grid"
    grid = ["benchmarks/paper_grid.py", "--worlds", "grass", "--areas", "1600", "--vehicles", "1",
            "--strategies", "greedy", "--seeds", "0", "1", "--workers", "1", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-u", *grid], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "MPLBACKEND": "Agg"}, cwd=ROOT)
    for line in proc.stderr:                                           # progress: one line per run
        if line.startswith("[1/2] grass-1600-1UAV-greedy-seed"):
            break                                                      # the second run has begun
    proc.send_signal(signal.SIGINT)                                    # during the second run
    rest, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in err, err
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 1 and rows[0]["completed"] and not rows[0]["interrupted"]
    assert "cut short (interrupted" in err and "not recorded" in err   # not a result
    assert "-- grid interrupted (SIGINT): 1 run(s) cut short and 0 not started" in err
    assert "grass     1600    1 greedy" in rest and "    1     1" in rest   # the table of what is done
    again = subprocess.run([sys.executable, *grid], capture_output=True, text=True, cwd=ROOT,
                           env={**os.environ, "MPLBACKEND": "Agg"}, timeout=120)
    assert again.returncode == 0 and "1 of 2 runs already in" in again.stdout, again.stderr
    assert len((out / "results.jsonl").read_text().splitlines()) == 2
