"""`froshe bench paper`: the same rows on local processes and on a Dask cluster, resumed after
SIGKILL, a cut-short last row run again, a lost worker's run retried, and figures and table
whose numbers are the rows' (recomputed here from the rows, not through the bench's code)."""
from __future__ import annotations

import json
import math
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from benchmarks import figures
from benchmarks.grid import run_key, software_version
from benchmarks.paper import _versions, main
from benchmarks.results import read_rows
from benchmarks.table import markdown, summarise

ROOT = Path(__file__).resolve().parents[1]
# four seeded runs of the smallest world the paper uses; about 2 s each here
GRID = ["--worlds", "grass", "--areas", "1600", "--vehicles", "1", "--strategies", "froshe", "greedy",
        "--seeds", "0", "1", "--time-cap", "300"]


def _rows(out: Path) -> list[dict]:
    rows, problems, tail = read_rows(out / "results.jsonl")
    assert problems == [] and tail is None
    return rows


def _by_run(rows) -> dict[str, dict]:
    """Rows by run, without what the host measured (wall time, RTF, host name)."""
    return {run_key(r): {k: v for k, v in r.items() if k != "wall"} for r in rows}


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    assert main(GRID + ["--workers", "2", "--out", str(out), "--json", str(out / "summary.json")]) == 0
    return out


def test_local_processes_and_a_dask_cluster_give_identical_rows(local, tmp_path):
    from distributed import LocalCluster

    rows = _rows(local)
    assert len(rows) == 4 and len(_by_run(rows)) == 4
    assert all(r["completed"] and r["coverage"] >= 0.99 and r["collisions"] == 0
               and r["version"] == software_version() for r in rows)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        assert main(GRID + ["--scheduler", cluster.scheduler_address, "--out", str(tmp_path)]) == 0
    assert _by_run(_rows(tmp_path)) == _by_run(rows)


def test_killed_grid_resumes_and_runs_only_the_rest(local, tmp_path, capsys):
    results = tmp_path / "results.jsonl"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "froshe_flight.cli", "bench", "paper", *GRID,
                             "--workers", "1", "--out", str(tmp_path)], env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not (results.exists() and results.read_bytes().count(b"\n") >= 2):
            assert proc.poll() is None and time.monotonic() < deadline, "two rows never came"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)                  # the grid and its worker, at once
        proc.wait()
    kept = results.read_bytes()
    kept = kept[:kept.rfind(b"\n") + 1]                     # the finished rows (a third may have made it)
    done = kept.count(b"\n")
    assert 2 <= done < 4
    capsys.readouterr()
    assert main(GRID + ["--workers", "1", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr()
    assert f"{done} of 4 runs already in" in printed.out and f"running the other {4 - done}" in printed.out
    assert printed.err.count("] grass-1600-1UAV") == 4 - done            # one progress line per run
    assert results.read_bytes().startswith(kept)                          # kept as written
    assert _by_run(_rows(tmp_path)) == _by_run(_rows(local))


def test_cut_short_last_row_and_other_versions_are_reported_and_run_again(local, tmp_path, capsys):
    lines = (local / "results.jsonl").read_text().splitlines()
    first = json.loads(lines[0]) | {"version": "v0.0-other"}
    cut = lines[3][: len(lines[3]) // 2]                     # the write of row 4 never finished
    (tmp_path / "results.jsonl").write_text("\n".join([json.dumps(first), *lines[1:3], cut]))
    assert main(GRID + ["--workers", "1", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "last line 4 is cut short" in out
    assert "1 rows of this selection come from other software versions (v0.0-other: 1)" in out
    assert "2 of 4 runs already in" in out and "running the other 2" in out
    assert (tmp_path / "results.jsonl.rejected").read_text() == cut + "\n"
    rows = _rows(tmp_path)
    assert len(rows) == 5 and sum(r["version"] == "v0.0-other" for r in rows) == 1   # kept, not used
    assert _by_run(r for r in rows if r["version"] != "v0.0-other") == _by_run(_rows(local))
    assert main(GRID + ["--out", str(tmp_path), "--any-version"]) == 0           # counts it as done
    assert "4 of 4 runs already in" in capsys.readouterr().out


def _worker_cpu_s() -> dict[int, float]:
    """CPU seconds of each process-pool worker this process spawned (Linux /proc)."""
    out = {}
    for task in Path(f"/proc/{os.getpid()}/task").iterdir():
        for pid in (task / "children").read_text().split():
            try:
                if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes():
                    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
                    out[int(pid)] = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
            except FileNotFoundError:                        # it has just exited
                pass
    return out


def test_a_lost_local_worker_s_run_is_run_again(local, tmp_path, capsys):
    grid = GRID[:GRID.index("--seeds")] + ["--seeds", "0", "--time-cap", "300"]
    result = {}
    bench = threading.Thread(target=lambda: result.update(rc=main(grid + ["--workers", "1", "--out", str(tmp_path)])))
    bench.start()
    deadline = time.monotonic() + 60
    while True:         # mid-run at 2 s of CPU: imports take ~1 s here, then the froshe run ~2.4 s
        assert time.monotonic() < deadline and bench.is_alive(), "no worker ran"
        busy = [pid for pid, cpu_s in _worker_cpu_s().items() if cpu_s > 2.0]
        if busy:
            os.kill(busy[0], signal.SIGKILL)
            break
        time.sleep(0.05)
    bench.join(120)
    assert result["rc"] == 0
    assert "worker lost during grass-1600-1UAV-froshe-seed0: run again (attempt 2 of 3)" in capsys.readouterr().err
    rows = _rows(tmp_path)
    assert len(rows) == 2
    assert _by_run(rows).items() <= _by_run(_rows(local)).items()       # the rerun is the same run


def _table_rows(md: str) -> dict[str, list[str]]:
    return {cells[3]: cells for line in md.splitlines() if line.startswith("| grass | 1600 | 1 |")
            for cells in [[c.strip() for c in line.strip("|").split("|")]]}


def test_figures_and_table_are_the_rows_numbers(local):
    rows = _rows(local)
    times = {s: [r["exploration_time_s"] for r in sorted(rows, key=lambda r: r["seed"]) if r["strategy"] == s]
             for s in ("froshe", "greedy")}
    mean = {s: statistics.fmean(t) for s, t in times.items()}
    change = 100 * (mean["greedy"] - mean["froshe"]) / mean["froshe"]
    t_star = (1600 - math.pi * 10 ** 2) / (1 * 2 * 10 * 4.0)          # grass: v_max 4 m/s, L 10 m

    table = _table_rows((local / "table.md").read_text())
    for s in ("froshe", "greedy"):
        runs, completed, mean_std, median, delta, ts, ratio = table[s][4:]
        assert (runs, completed) == ("2", "2")
        assert mean_std == f"{mean[s]:.1f} ± {statistics.stdev(times[s]):.1f}"
        assert median == f"{statistics.median(times[s]):.1f}"
        assert ts == f"{t_star:.1f}" and ratio == f"{mean[s] / t_star:.2f}"
    assert table["froshe"][8] == "–" and table["greedy"][8] == f"{change:+.1f} %"
    headline = 100 * (mean["froshe"] - mean["greedy"]) / mean["greedy"]
    md = (local / "table.md").read_text()
    assert f"| **mean of 1 cells** | | | | | **{headline:+.1f} %** | **{headline:+.1f} %** |" in md
    assert "*-20 %*" in md and "*-25 %*" in md
    n, done = len(rows), sum(r["completed"] for r in rows)
    landed = sum(r["all_landed_disarmed"] for r in rows)
    assert md.split("## Safety, on the simulation's truth\n\n")[1].splitlines()[2:] == [
        f"| runs completed | {done} of {n} |",
        f"| trunk contacts (within the rotor-tip radius) | {sum(r['collisions'] for r in rows)} |",
        "| closest approach to a trunk | no trunks |",                                  # grass
        f"| furthest outside the fence | {max(r['fence_excursion_m'] for r in rows):.2f} m |",
        f"| samples outside the altitude band | {sum(r['altitude_excursions'] for r in rows)} |",
        f"| geofence breaches (PX4's) | {sum(r['geofence_breaches'] for r in rows)} |",
        f"| runs whose vehicles all landed and disarmed | {landed} of {n} |",
        f"| lowest coverage of the reachable free area | {100 * min(r['coverage'] for r in rows):.1f} % |"]
    summary = json.loads((local / "summary.json").read_text())
    assert summary["headline"]["vs_next_best_pct"] == pytest.approx(headline)
    assert [c["mean_s"] for c in summary["cells"]] == pytest.approx([mean["froshe"], mean["greedy"]])

    for name in ("boxplots.png", "coverage.png", "rate_monitor.png"):
        assert (local / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (local / name).stat().st_size > 10_000

    def drawn(fig):
        return {a.get_gid(): a for ax in fig.axes for a in ax.get_children() if a.get_gid()}

    box = drawn(figures.draw_boxplots(rows))
    for s in ("froshe", "greedy"):
        assert box[f"median|grass|1600|1|{s}"].get_ydata()[0] == pytest.approx(statistics.median(times[s]))
    assert box["change|grass|1600|1|greedy"].get_text() == f"{change:+.0f}%"
    assert "change|grass|1600|1|froshe" not in box

    cov = drawn(figures.draw_coverage(rows))
    for s in ("froshe", "greedy"):                           # greedy: the only, so the best, baseline
        curves = [np.array(r["coverage_curve"]) for r in rows if r["strategy"] == s]
        end = max(c[-1, 0] - c[0, 0] for c in curves)
        t = np.arange(0.0, end + 1.0)
        expected = np.mean([np.interp(t, c[:, 0] - c[0, 0], 1600 * c[:, 1]) for c in curves], axis=0)
        assert np.allclose(cov[f"coverage|1|{s}"].get_ydata(), expected)

    froshe = sorted((r for r in rows if r["strategy"] == "froshe"), key=lambda r: (r["exploration_time_s"], r["seed"]))
    shown = froshe[0]                                        # median of two: the lower
    mon = drawn(figures.draw_rate_monitor(figures.monitor_run(rows)))
    rm = shown["rate_monitor"]
    assert np.allclose(mon["E"].get_ydata(), 100 * np.array(rm["E"]))
    for name in ("dE", "FMA", "SMA"):
        assert np.allclose(mon[name].get_ydata(), 100 * np.array(rm[name]))
    assert np.allclose(mon["E"].get_xdata(), np.array(rm["t_s"]) - shown["coverage_curve"][0][0])
    changed = [i for i, d in enumerate(rm["decision"]) if d is not None and i and rm["d_t"][i] != rm["d_t"][i - 1]]
    decided = [i for i, d in enumerate(rm["decision"]) if d is not None]
    assert len(mon["moved"].get_offsets()) == len(changed)
    assert len(mon["kept"].get_offsets()) == len(decided) - len(changed)
    modes = [a for ax in figures.draw_rate_monitor(shown).axes for a in ax.get_children()
             if (a.get_gid() or "").startswith("mode|")]
    assert [a.get_gid() for a in modes] == [f"mode|{m}" for _, m in shown["mode_switches"][0]]
    assert len(shown["mode_switches"][0]) >= 2 and len(rm["t_s"]) > 20


def test_saved_heldout_grid_figures_are_its_rows():
    """The held-out grid in docs/results (216 runs): the rate monitor of the paper's case,
    one UAV in the 6400 m² forest, with many decisions; the coverage panels of 1-3 UAVs."""
    rows, problems, _ = read_rows(ROOT / "docs" / "results" / "paper-heldout" / "results.jsonl")
    assert problems == [] and len(rows) == 216
    cell = sorted((r for r in rows if (r["world"], r["area_m2"], r["vehicles"], r["strategy"])
                   == ("forest", 6400.0, 1, "froshe")), key=lambda r: (r["exploration_time_s"], r["seed"]))
    shown = figures.monitor_run(rows)
    assert shown is cell[1]                                  # the median of three
    rm = shown["rate_monitor"]
    fig = figures.draw_rate_monitor(shown)
    mon = {a.get_gid(): a for ax in fig.axes for a in ax.get_children() if a.get_gid()}
    changed = [i for i, d in enumerate(rm["decision"]) if d is not None and i and rm["d_t"][i] != rm["d_t"][i - 1]]
    decided = [i for i, d in enumerate(rm["decision"]) if d is not None]
    assert len(changed) > 50 and len(decided) - len(changed) > 50
    sf = summarise(rows)["safety"]                       # the forest's closest trunk and whose run
    forest = [r for r in rows if r["world"] == "forest"]
    closest = min(forest, key=lambda r: r["min_clearance_m"])
    assert sf["min_clearance_m"] == closest["min_clearance_m"] and sf["recorded"]["min_clearance_m"] == len(forest)
    assert sf["min_clearance_run"] == {k: closest[k] for k in ("world", "shape", "area_m2", "vehicles", "strategy", "seed")}
    assert sf["recorded"]["geofence_breaches"] == 0                 # rows from before the field
    assert "| geofence breaches (PX4's) | not recorded (rows from before the field existed) |" in \
        markdown(summarise(rows), {})
    assert len(mon["moved"].get_offsets()) == len(changed)
    assert len(mon["kept"].get_offsets()) == len(decided) - len(changed)
    assert np.allclose(mon["d_t"].get_ydata(), rm["d_t"])
    cov = {a.get_gid(): a for ax in figures.draw_coverage(rows).axes for a in ax.get_children() if a.get_gid()}
    for n in (1, 2, 3):
        means = {s: statistics.fmean(r["exploration_time_s"] for r in rows if (r["world"], r["area_m2"],
                 r["vehicles"], r["strategy"]) == ("forest", 6400.0, n, s)) for s in ("greedy", "burgard", "fame")}
        best = min(means, key=means.get)
        assert set(g for g in cov if g.startswith(f"coverage|{n}|")) == \
            {f"coverage|{n}|froshe", f"coverage|{n}|fame", f"coverage|{n}|{best}"}   # the paper's pair
        for s in ("froshe", "fame", best):
            curves = [np.array(r["coverage_curve"]) for r in rows
                      if (r["world"], r["area_m2"], r["vehicles"], r["strategy"]) == ("forest", 6400.0, n, s)]
            t = np.arange(0.0, max(c[-1, 0] - c[0, 0] for c in curves) + 1.0)
            expected = np.mean([np.interp(t, c[:, 0] - c[0, 0], 6400 * c[:, 1]) for c in curves], axis=0)
            assert np.allclose(cov[f"coverage|{n}|{s}"].get_ydata(), expected)


def test_saved_one_two_uav_grid_is_what_the_readme_says():
    """docs/results/one-two-uav-seeds-10-12: 180 rows, every cell (2 worlds x 3 areas x 1-2
    UAVs x 5 strategies) three seeds, all completed and landed, no contact; the README's
    headline and safety rows are the ones its table gives."""
    folder = ROOT / "docs" / "results" / "one-two-uav-seeds-10-12"
    rows, problems, _ = read_rows(folder / "results.jsonl")
    assert problems == [] and len(rows) == 180
    cells = {(r["world"], r["area_m2"], r["vehicles"], r["strategy"]) for r in rows}
    assert len(cells) == 60 and all(r["completed"] and r["all_landed_disarmed"] for r in rows)
    forest = [r for r in rows if r["world"] == "forest"]           # (grass has no trunks)
    assert sum(r["collisions"] for r in rows) == 0 and min(r["min_clearance_m"] for r in forest) > 0.386
    table = markdown(summarise(rows), _versions(rows))
    assert table == (folder / "table.md").read_text()
    readme = (ROOT / "README.md").read_text()
    for line in table.splitlines():
        if line.startswith(("| **mean of 6 cells**", "| closest approach", "| runs completed",
                            "| forest | 6400 | 2 | froshe")):
            assert line in readme, line


def test_saved_setpoint_feed_forward_reflight_is_what_the_readme_says():
    """docs/results/setpoint-feed-forward: the 105 held-out runs flown again with the strict
    step and the acceleration feed-forward, all completed and landed, no contact, none
    closer to a trunk than the same runs with the stream before; the README's rows are the
    ones the rows give."""
    folder = ROOT / "docs" / "results" / "setpoint-feed-forward"
    rows, problems, _ = read_rows(folder / "results.jsonl")
    assert problems == [] and len(rows) == 105
    assert all(r["completed"] and r["all_landed_disarmed"] for r in rows)
    assert sum(r["collisions"] + r["altitude_excursions"] + r["geofence_breaches"] for r in rows) == 0
    assert max(r["fence_excursion_m"] for r in rows) == 0.0
    table = markdown(summarise(rows), _versions(rows))
    assert table == (folder / "table.md").read_text()
    before = {}
    for name in ("three-uav-seeds-10-19", "one-two-uav-seeds-10-12"):
        for r in read_rows(ROOT / "docs" / "results" / name / "results.jsonl")[0]:
            before[(r["world"], r["area_m2"], r["vehicles"], r["strategy"], r["seed"])] = r
    pairs = [(r, before[(r["world"], r["area_m2"], r["vehicles"], r["strategy"], r["seed"])]) for r in rows]
    forest = [(r, b) for r, b in pairs if r["world"] == "forest"]
    closest, closest_before = (min(x[k]["min_clearance_m"] for x in forest) for k in (0, 1))
    assert (closest, closest_before) == (0.546, 0.499)
    assert round(statistics.median(r["min_clearance_m"] for r, _ in forest), 2) == 0.76
    assert round(statistics.median(b["min_clearance_m"] for _, b in forest), 2) == 0.72
    change = [(r["exploration_time_s"] - b["exploration_time_s"]) / b["exploration_time_s"] for r, b in pairs]
    assert round(-100 * statistics.mean(change), 1) == 3.3 and sum(c < 0 for c in change) == 71
    readme = (ROOT / "README.md").read_text()
    assert "| closest approach to a trunk (median of the forest runs) | 0.546 m (0.76 m) | 0.499 m (0.72 m) |" in readme
    assert "| exploration time | 3.3 % shorter on average (71 of 105 runs faster) | |" in readme
