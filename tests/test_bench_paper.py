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
from scipy import stats

from benchmarks import figures
from benchmarks.grid import run_key, software_version
from benchmarks.paper import _versions, main
from benchmarks.results import invalid_reason, read_rows
from benchmarks.table import markdown, paired_change_interval, summarise, wilcoxon_p

ROOT = Path(__file__).resolve().parents[1]
# four seeded runs of a small grass world (400 m², 1 UAV): a few simulated seconds each
GRID = ["--worlds", "grass", "--areas", "400", "--vehicles", "1", "--strategies", "froshe", "greedy",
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
    assert printed.err.count("] grass-400-1UAV") == 4 - done            # one progress line per run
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
    assert "worker lost during grass-400-1UAV-froshe-seed0: run again (attempt 2 of 3)" in capsys.readouterr().err
    rows = _rows(tmp_path)
    assert len(rows) == 2
    assert _by_run(rows).items() <= _by_run(_rows(local)).items()       # the rerun is the same run


def _table_rows(md: str) -> dict[str, list[str]]:
    return {cells[3]: cells for line in md.split("\n## ")[0].splitlines() if line.startswith("| grass | 400 | 1 |")
            for cells in [[c.strip() for c in line.strip("|").split("|")]]}


def test_figures_and_table_are_the_rows_numbers(local):
    rows = _rows(local)
    times = {s: [r["exploration_time_s"] for r in sorted(rows, key=lambda r: r["seed"]) if r["strategy"] == s]
             for s in ("froshe", "greedy")}
    mean = {s: statistics.fmean(t) for s, t in times.items()}
    change = 100 * (mean["greedy"] - mean["froshe"]) / mean["froshe"]
    t_star = (400 - math.pi * 10 ** 2) / (1 * 2 * 10 * 4.0)          # grass: v_max 4 m/s, L 10 m

    table = _table_rows((local / "table.md").read_text())
    for s in ("froshe", "greedy"):
        runs, invalid, completed, mean_std, median, ts, ratio = table[s][4:]
        assert (runs, invalid, completed) == ("2", "0", "2")
        assert mean_std == f"{mean[s]:.1f} ± {statistics.stdev(times[s]):.1f}"
        assert median == f"{statistics.median(times[s]):.1f}"
        assert ts == f"{t_star:.1f}" and ratio == f"{mean[s] / t_star:.2f}"
    md = (local / "table.md").read_text()
    assert "## Invalid runs (not counted)\n\nNone: in every row each vehicle took part.\n" in md
    headline = 100 * (mean["froshe"] - mean["greedy"]) / mean["greedy"]        # seeds 0 and 1 both
    p = stats.wilcoxon(np.array(times["froshe"]) - np.array(times["greedy"])).pvalue
    hl = {c[2]: c for line in md.split("### 1 UAV\n")[1].splitlines() if line.startswith("| grass | 400 |")
          for c in [[x.strip() for x in line.strip("|").split("|")]]}
    for label in ("greedy", "**best: greedy** (of greedy)"):
        assert hl[label][3:7] == ["2", f"{mean['froshe']:.1f}", f"{mean['greedy']:.1f}", f"{headline:+.1f} %"]
        assert hl[label][8] == (f"{p:.3f}" if np.any(np.array(times["froshe"]) != np.array(times["greedy"])) else "–")
        lo, hi = (float(x) for x in hl[label][7].removesuffix(" %").strip("[]").split(", "))
        assert lo <= round(headline, 1) <= hi
    for label in ("fame", "burgard2005"):
        assert hl[label][3] == "not flown"
    assert f"of FroShe's mean / the best baseline's mean, 1 UAV: {mean['froshe'] / mean['greedy']:.3f}, " in md
    assert "(The paper's claim is for 3 UAVs.) Best of the baselines flown: fame not flown in 1 of 1 cells, " \
        "burgard2005 not flown in 1 of 1 cells." in md
    n, done = len(rows), sum(r["completed"] for r in rows)
    landed = sum(r["all_landed_disarmed"] for r in rows)
    assert md.split("## Safety, on the simulation's truth\n\n")[1].splitlines()[4:] == [
        f"| runs completed | {done} of {n} |",
        "| invalid runs (a vehicle took no part; not counted above) | 0 |",
        f"| trunk contacts (within the rotor-tip radius) | {sum(r['collisions'] for r in rows)} |",
        "| closest approach to a trunk | no trunks |",                                  # grass
        f"| furthest outside the fence | {max(r['fence_excursion_m'] for r in rows):.2f} m |",
        f"| samples outside the altitude band | {sum(r['altitude_excursions'] for r in rows)} |",
        f"| geofence breaches (PX4's) | {sum(r['geofence_breaches'] for r in rows)} |",
        f"| runs whose vehicles all landed and disarmed | {landed} of {n} |",
        f"| lowest coverage of the reachable free area | {100 * min(r['coverage'] for r in rows):.1f} % |"]
    summary = json.loads((local / "summary.json").read_text())
    (group,) = summary["headline"]["groups"]
    assert group["mean_ratio_to_best"] == pytest.approx(mean["froshe"] / mean["greedy"])
    assert [c["mean_s"] for c in summary["cells"]] == pytest.approx([mean["froshe"], mean["greedy"]])

    for name in ("boxplots.png", "coverage.png", "rate_monitor.png"):
        assert (local / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (local / name).stat().st_size > 10_000

    def drawn(fig):
        return {a.get_gid(): a for ax in fig.axes for a in ax.get_children() if a.get_gid()}

    box = drawn(figures.draw_boxplots(rows))
    for s in ("froshe", "greedy"):
        assert box[f"median|grass|400|1|{s}"].get_ydata()[0] == pytest.approx(statistics.median(times[s]))
    assert box["change|grass|400|1|greedy"].get_text() == f"{change:+.0f}%"
    assert "change|grass|400|1|froshe" not in box

    cov = drawn(figures.draw_coverage(rows))
    for s in ("froshe", "greedy"):                           # greedy: the only, so the best, baseline
        curves = [np.array(r["coverage_curve"]) for r in rows if r["strategy"] == s]
        end = max(c[-1, 0] - c[0, 0] for c in curves)
        t = np.arange(0.0, end + 1.0)
        expected = np.mean([np.interp(t, c[:, 0] - c[0, 0], 400 * c[:, 1]) for c in curves], axis=0)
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
    assert len(shown["mode_switches"][0]) >= 2 and len(rm["t_s"]) >= 8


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


def test_saved_one_two_uav_grid_is_its_table():
    """docs/results/one-two-uav-seeds-10-12: 180 rows, every cell (2 worlds x 3 areas x 1-2
    UAVs x 5 strategies) three seeds, all completed and landed, no contact, none invalid; its
    table.md is the one the rows give."""
    folder = ROOT / "docs" / "results" / "one-two-uav-seeds-10-12"
    rows, problems, _ = read_rows(folder / "results.jsonl")
    assert problems == [] and len(rows) == 180
    cells = {(r["world"], r["area_m2"], r["vehicles"], r["strategy"]) for r in rows}
    assert len(cells) == 60 and all(r["completed"] and r["all_landed_disarmed"] for r in rows)
    assert [invalid_reason(r) for r in rows] == [None] * 180
    forest = [r for r in rows if r["world"] == "forest"]           # (grass has no trunks)
    assert sum(r["collisions"] for r in rows) == 0 and min(r["min_clearance_m"] for r in forest) > 0.386
    assert markdown(summarise(rows), _versions(rows)) == (folder / "table.md").read_text()


def test_the_one_two_uav_heldout_re_flight_is_its_table_and_the_page_quotes_it():
    """docs/results/one-two-uav-heldout-seeds-10-12 (amendment 4): 144 valid rows of the four
    headline strategies, 1 and 2 UAVs, every cell three paired seeds, one software version,
    no contact, all landed; its table.md is the one the rows give; the page quotes each
    cell's best-baseline row and both means, the README both means."""
    import re
    folder = ROOT / "docs" / "results" / "one-two-uav-heldout-seeds-10-12"
    rows, problems, _ = read_rows(folder / "results.jsonl")
    assert problems == [] and len(rows) == 144 and [invalid_reason(r) for r in rows] == [None] * 144
    assert {r["strategy"] for r in rows} == {"froshe", "fame", "burgard2005", "greedy"}
    assert {r["vehicles"] for r in rows} == {1, 2} and {r["seed"] for r in rows} == {10, 11, 12}
    assert {r["version"] for r in rows} == {"a40bfab"} and not (folder / "IN-PROGRESS.md").exists()
    assert sum(r["collisions"] for r in rows) == 0 and all(r["all_landed_disarmed"] for r in rows)
    table = (folder / "table.md").read_text()
    assert markdown(summarise(rows), _versions(rows)) == table
    assert all(len(c["common_seeds"]) == 3 for g in summarise(rows)["headline"]["groups"] for c in g["cells"])
    for n in ("2 UAVs", "1 UAV"):
        part = table.split(f"### {n}\n")[1].split("\n## ")[0].split("\n### ")[0]
        assert _page_copies(part, ("**Mean over",)) == []
        assert [line for line in _page_copies(part, ("| forest |", "| grass |")) if "**best:" in line] == []
        ratio, lo, hi = re.search(r": ([0-9.]+), 95 % interval \[([0-9.]+), ([0-9.]+)\]", part).groups()
        assert f"**{ratio} [{lo}, {hi}]**" in (ROOT / "README.md").read_text()


def _page_copies(table: str, starts: tuple[str, ...], page: str = "docs/paper-comparison.md") -> list[str]:
    """The lines of a saved grid's table.md that the page quotes, missing from it."""
    readme = (ROOT / page).read_text()
    quoted = [line for line in table.splitlines() if line.startswith(starts)]
    assert quoted, starts
    return [line for line in quoted if line not in readme]


def test_the_comparison_page_quotes_the_heldout_re_flight_as_its_table_says():
    """docs/paper-comparison.md, *Reproducing the paper*, quotes the pre-registered re-flight's table.md: every cell's
    comparison with each headline baseline and the best, the mean over the cells and its
    verdict, and how the time went; the rows are all valid, all landed, no contact."""
    folder = ROOT / "docs" / "results" / "three-uav-heldout-seeds-10-19"
    rows, problems, _ = read_rows(folder / "results.jsonl")
    assert problems == [] and markdown(summarise(rows), _versions(rows)) == (folder / "table.md").read_text()
    assert {r["strategy"] for r in rows} == {"froshe", "fame", "burgard2005", "greedy"}
    assert sum(r["collisions"] for r in rows) == 0 and all(r["all_landed_disarmed"] for r in rows)
    table = (folder / "table.md").read_text()
    headline = table.split("### 3 UAVs\n")[1].split("\n## ")[0]
    how = table.split("## How the time went\n")[1].split("\n## ")[0]
    assert _page_copies(headline, ("| forest |", "| grass |", "**Mean over")) == []
    assert _page_copies(how, ("| forest |", "| grass |")) == []


@pytest.mark.parametrize("folder", ["three-uav-heldout-seeds-10-29", "three-uav-heldout-slow-frontiers-seeds-10-29"])
def test_the_readme_headline_is_the_heldout_tables(folder):
    """The README's finding quotes each held-out re-flight's mean ratio and interval as its
    table.md states them, and the verdict."""
    import re
    table = (ROOT / "docs" / "results" / folder / "table.md").read_text()
    ratio, lo, hi = re.search(r"best baseline's mean, 3 UAVs: ([0-9.]+), 95 % interval \[([0-9.]+), ([0-9.]+)\]",
                              table).groups()
    readme = (ROOT / "README.md").read_text()
    assert f"**{ratio} [{lo}, {hi}]**" in readme and float(ratio) > 0.80
    assert "**contradicted**" in table and "not reproduced" in readme


def _twenty_seeds_on_the_first_ten(folder: str, first: str) -> list[dict]:
    """A 20-seed grid whose seeds 10-19 are the rows of `first`, unchanged, and whose seeds
    20-29 were flown in the same configuration: 480 valid rows, no contact, all landed, the
    table the rows give, every cell with 20 paired seeds, the page quoting its headline."""
    rows, problems, _ = read_rows(ROOT / "docs" / "results" / folder / "results.jsonl")
    earlier, _, _ = read_rows(ROOT / "docs" / "results" / first / "results.jsonl")
    assert problems == [] and len(rows) == 480 and [invalid_reason(r) for r in rows] == [None] * 480
    assert [r for r in rows if r["seed"] <= 19] == earlier
    assert {run_key({**r, "seed": 0}) for r in rows if r["seed"] >= 20} == {run_key({**r, "seed": 0}) for r in earlier}
    assert sum(r["collisions"] for r in rows) == 0 and all(r["all_landed_disarmed"] for r in rows)
    table = (ROOT / "docs" / "results" / folder / "table.md").read_text()
    assert markdown(summarise(rows), _versions(rows)) == table
    (group,) = summarise(rows)["headline"]["groups"]
    assert all(len(c["common_seeds"]) == 20 for c in group["cells"])
    headline = table.split("### 3 UAVs\n")[1].split("\n## ")[0]
    assert [line for line in _page_copies(headline, ("| forest |", "| grass |", "**Mean over"))
            if "not flown" not in line] == []
    return rows


def test_the_twenty_seed_headline_adds_seeds_20_to_29_to_the_same_rows():
    """docs/results/three-uav-heldout-seeds-10-29: the 240 rows of seeds 10-19, unchanged,
    plus seeds 20-29 flown with the same configuration on later software: 480 valid rows,
    every cell with 20 paired seeds, no contact; the page quotes its headline."""
    _twenty_seeds_on_the_first_ten("three-uav-heldout-seeds-10-29", "three-uav-heldout-seeds-10-19")


def test_the_comparison_page_quotes_the_slow_frontier_re_flight_as_its_table_says():
    """The slow-frontier re-flight (0.5 Hz, 2 s late, every strategy alike): the 240 rows of
    seeds 10-19 as first flown, plus seeds 20-29 in the same configuration: 480 valid rows of
    the four headline strategies, every cell with 20 paired seeds, no contact; the page
    quotes its table's headline rows and mean."""
    rows = _twenty_seeds_on_the_first_ten("three-uav-heldout-slow-frontiers-seeds-10-29",
                                          "three-uav-heldout-slow-frontiers-seeds-10-19")
    assert {(r["frontier_hz"], r["frontier_latency_s"], r["executor"]) for r in rows} == {(0.5, 2.0, "carrot")}
    assert {r["strategy"] for r in rows} == {"froshe", "fame", "burgard2005", "greedy"}


def test_saved_three_uav_grid_leaves_out_the_seed_19_runs():
    """docs/results/three-uav-seeds-10-19: in every seed-19 run vehicle 0 never explored (its
    explore_s is 0): those 30 rows, and only they, are invalid, left out of the tables and
    listed; the table.md is the one the rows give."""
    folder = ROOT / "docs" / "results" / "three-uav-seeds-10-19"
    rows, problems, _ = read_rows(folder / "results.jsonl")
    assert problems == [] and len(rows) == 300
    invalid = [r for r in rows if invalid_reason(r) is not None]
    assert [r["seed"] for r in invalid] == [19] * 30 and sum(r["seed"] == 19 for r in rows) == 30
    assert all(r["vehicle_figures"][0]["explore_s"] == 0 and invalid_reason(r) == "vehicle 0 never explored (explore_s 0)"
               for r in invalid)
    summary = summarise(rows)
    assert all(c["runs"] == 9 and c["invalid"] == 1 and 19 not in c["seeds"] for c in summary["cells"])
    table = markdown(summary, _versions(rows))
    assert table == (folder / "table.md").read_text()
    listed = table.split("## Invalid runs (not counted)\n")[1].split("\n## ")[0]
    assert listed.count("| 19 | vehicle 0 never explored (explore_s 0) |") == 30
    (group,) = summary["headline"]["groups"]
    assert group["vehicles"] == 3 and all(len(c["common_seeds"]) == 9 for c in group["cells"])


def test_saved_setpoint_feed_forward_reflight_is_what_its_page_says():
    """docs/results/setpoint-feed-forward: the 105 held-out runs flown again with the strict
    step and the acceleration feed-forward, all completed and landed, no contact, none
    closer to a trunk than the same runs with the stream before; docs/setpoint-stream.md's rows
    are the ones the rows give."""
    folder = ROOT / "docs" / "results" / "setpoint-feed-forward"
    rows, problems, _ = read_rows(folder / "results.jsonl")
    assert problems == [] and len(rows) == 105 and all(r["all_landed_disarmed"] for r in rows)
    assert [r["completed"] for r in rows] == [invalid_reason(r) is None for r in rows]   # 5 re-read
    assert sum(r["collisions"] + r["altitude_excursions"] + r["geofence_breaches"] for r in rows) == 0
    assert max(r["fence_excursion_m"] for r in rows) == 0.0
    table = markdown(summarise(rows), _versions(rows))
    assert table == (folder / "table.md").read_text()
    before = {}
    for name in ("three-uav-seeds-10-19", "one-two-uav-seeds-10-12"):
        for r in read_rows(ROOT / "docs" / "results" / name / "results.jsonl")[0]:
            before[(r["world"], r["area_m2"], r["vehicles"], r["strategy"], r["seed"])] = r
    pairs = [(r, before[(r["world"], r["area_m2"], r["vehicles"], r["strategy"], r["seed"])]) for r in rows]
    assert sum(r["min_clearance_m"] < 0.546 for r, _ in pairs if r["world"] == "forest") == 0
    pairs = [(r, b) for r, b in pairs if invalid_reason(r) is None and invalid_reason(b) is None]
    assert len(pairs) == 100                                  # the 5 seed-19 pairs left out
    forest = [(r, b) for r, b in pairs if r["world"] == "forest"]
    closest, closest_before = (min(x[k]["min_clearance_m"] for x in forest) for k in (0, 1))
    assert (closest, closest_before) == (0.546, 0.499)
    assert round(statistics.median(r["min_clearance_m"] for r, _ in forest), 2) == 0.76
    assert round(statistics.median(b["min_clearance_m"] for _, b in forest), 2) == 0.71
    change = [(r["exploration_time_s"] - b["exploration_time_s"]) / b["exploration_time_s"] for r, b in pairs]
    assert round(-100 * statistics.mean(change), 1) == 3.4 and sum(c < 0 for c in change) == 67
    readme = (ROOT / "docs" / "setpoint-stream.md").read_text()
    assert "| closest approach to a trunk (median of the valid forest runs) | 0.546 m (0.76 m) | 0.499 m (0.71 m) |" in readme
    assert "| exploration time, valid pairs | 3.4 % shorter on average (67 of 100 runs faster) | |" in readme


def _row(strategy: str, seed: int, t: float, vehicles: int = 3, **extra) -> dict:
    """A hand-made row of the 1600 m² grass, every vehicle exploring unless told otherwise."""
    return {"world": "grass", "area_m2": 1600.0, "vehicles": vehicles, "strategy": strategy, "seed": seed,
            "time_cap_s": 600.0, "strategy_params": {}, "explored_target": 0.99, "airframes": ["x500"],
            "shape": "square", "version": "test", "exploration_time_s": t, "completed": True,
            "status": "completed", "interrupted": False, "coverage": 0.995, "collisions": 0,
            "min_clearance_m": None, "fence_excursion_m": 0.0, "altitude_excursions": 0,
            "geofence_breaches": 0, "all_landed_disarmed": True, "path_length_m": [100.0] * vehicles,
            "vehicle_figures": [{"explore_s": t} for _ in range(vehicles)], **extra}


def test_invalid_rows_are_left_out_of_tables_and_figures_and_listed():
    fro = {0: 20.0, 1: 22.0, 2: 19.0, 3: 25.0, 4: 21.0, 5: 60.0}
    gre = {0: 24.0, 1: 27.0, 2: 26.0, 3: 23.0, 4: 28.0, 5: 30.0}
    rows = [_row("froshe", s, t) for s, t in fro.items() if s != 5] + [_row("greedy", s, t) for s, t in gre.items()
                                                                       if s not in (2, 3)]
    legacy = _row("froshe", 5, fro[5])                            # an older row: vehicle 1 never explored
    legacy["vehicle_figures"][1]["explore_s"] = 0.0
    new = _row("greedy", 2, gre[2], vehicles_explored=[True, False, False], valid=False, status="invalid",
               completed=False)                                   # the simulator's verdict
    short = _row("greedy", 3, gre[3], path_length_m=[100.0, 100.0])   # two path lengths for three UAVs
    stopped = _row("greedy", 6, 5.0, interrupted=True)            # not a result at all
    rows += [legacy, new, short, stopped]
    assert invalid_reason(legacy) == "vehicle 1 never explored (explore_s 0)"
    assert invalid_reason(new) == "vehicles 1, 2 took no part (vehicles_explored)"
    assert invalid_reason(short) == "path_length_m has 2 entries for 3 vehicles"
    assert invalid_reason(_row("fame", 0, 1.0, valid=True, vehicles_explored=[True] * 3,
                               vehicle_figures=[{"explore_s": 0.0}] * 3)) is None   # the new fields decide
    assert invalid_reason(_row("fame", 0, 1.0, valid=False, status="invalid", reason="x")) \
        == "marked invalid by the run: x"
    assert all(invalid_reason(r) is None for r in rows[:9])

    summary = summarise(rows)
    by = {c["strategy"]: c for c in summary["cells"]}
    assert (by["froshe"]["runs"], by["froshe"]["invalid"], by["froshe"]["seeds"]) == (5, 1, [0, 1, 2, 3, 4])
    assert (by["greedy"]["runs"], by["greedy"]["invalid"], by["greedy"]["seeds"]) == (4, 2, [0, 1, 4, 5])
    assert by["froshe"]["mean_s"] == statistics.fmean(fro[s] for s in range(5))
    assert summary["safety"]["runs"] == 12 and summary["safety"]["completed"] == 9
    md = markdown(summary, _versions(r for r in rows if not r["interrupted"]))
    assert "12 runs; software `test` (12 rows). 3 invalid (a vehicle took no part; listed below), not counted: " \
        "9 runs counted (1 interrupted rows ignored: not results)." in md
    assert "| grass | 1600 | 3 | froshe | 5 | 1 | 5 |" in md and "| grass | 1600 | 3 | greedy | 4 | 2 | 4 |" in md
    section = md.split("## Invalid runs (not counted)\n")[1].split("\n## ")[0]
    assert [line for line in section.splitlines() if line.startswith("| grass")] == [
        "| grass | 1600 | 3 | froshe | 5 | vehicle 1 never explored (explore_s 0) |",
        "| grass | 1600 | 3 | greedy | 2 | vehicles 1, 2 took no part (vehicles_explored) |",
        "| grass | 1600 | 3 | greedy | 3 | path_length_m has 2 entries for 3 vehicles |"]
    (group,) = summary["headline"]["groups"]
    greedy = next(c for c in group["cells"][0]["comparisons"] if c["against"] == "greedy" and c["role"] == "baseline")
    assert greedy["seeds"] == [0, 1, 4]                          # 2, 3: greedy invalid; 5: FroShe invalid
    assert greedy["change_pct"] == pytest.approx(100 * (sum(fro[s] for s in (0, 1, 4)) / sum(gre[s] for s in (0, 1, 4)) - 1))

    box = {a.get_gid(): a for ax in figures.draw_boxplots(rows).axes for a in ax.get_children() if a.get_gid()}
    assert box["median|grass|1600|3|froshe"].get_ydata()[0] == statistics.median(fro[s] for s in range(5))
    assert box["median|grass|1600|3|greedy"].get_ydata()[0] == statistics.median(gre[s] for s in (0, 1, 4, 5))
    assert figures.coverage_cell(rows) is None                   # no curves in these rows


def test_the_bootstrap_interval_holds_the_estimate_narrows_with_seeds_and_repeats():
    gen = np.random.default_rng(7)
    widths = []
    for n in (5, 40):
        b = gen.normal(100.0, 15.0, n)
        f = 0.9 * b + gen.normal(0.0, 8.0, n)
        point = 100 * (f.mean() - b.mean()) / b.mean()
        lo, hi = paired_change_interval(f, b, np.random.default_rng(1))
        assert lo < point < hi
        assert paired_change_interval(f, b, np.random.default_rng(1)) == [lo, hi]   # bit for bit
        widths.append(hi - lo)
    assert widths[1] < 0.6 * widths[0]
    assert paired_change_interval([10.0], [12.0], np.random.default_rng(1)) is None  # one pair: no interval
    # the table's intervals: the same on every rendering, whatever else the rows hold
    rows = [_row(s, seed, t) for seed in range(8) for s, t in (("froshe", 20.0 + seed % 3), ("fame", 23.0 + seed % 2))]
    more = rows + [_row(s, seed, 50.0 + seed, vehicles=2) for seed in range(4) for s in ("froshe", "greedy")]
    first = summarise(rows)["headline"]["groups"][0]["cells"][0]["comparisons"][0]
    assert first["against"] == "fame" and first["interval_pct"] == \
        summarise(more)["headline"]["groups"][0]["cells"][0]["comparisons"][0]["interval_pct"]


def test_wilcoxon_p_is_scipy_s_on_the_paired_differences():
    f = [61.0, 70.0, 55.0, 80.0, 66.0, 59.0, 73.0]
    b = [64.0, 69.0, 63.0, 88.0, 75.0, 59.0, 71.0]
    expected = stats.wilcoxon(np.subtract(f, b)).pvalue          # one zero difference, dropped
    assert wilcoxon_p(f, b) == expected and 0.05 < expected < 0.5
    rows = [_row("froshe", s, t) for s, t in enumerate(f)] + [_row("burgard2005", s, t) for s, t in enumerate(b)]
    md = markdown(summarise(rows), {"test": len(rows)})
    (line,) = [x for x in md.splitlines() if x.startswith("| grass | 1600 | burgard2005 |")]
    assert line.endswith(f"| {expected:.3f} |")
    assert wilcoxon_p(f, f) is None and wilcoxon_p([1.0], [2.0]) is None          # no difference; one pair
    same = [_row(s, seed, 30.0) for seed in range(4) for s in ("froshe", "greedy")]
    (line,) = [x for x in markdown(summarise(same), {}).splitlines() if x.startswith("| grass | 1600 | greedy |")]
    assert line == "| grass | 1600 | greedy | 4 | 30.0 | 30.0 | +0.0 % | [+0.0, +0.0] % | – |"


def test_pairing_drops_a_seed_one_strategy_lacks():
    fro = {0: 40.0, 1: 44.0, 2: 38.0, 3: 50.0, 4: 90.0}
    fame = {0: 48.0, 1: 47.0, 2: 45.0, 3: 52.0}                  # seed 4 never flown
    greedy = {s: 45.0 + s for s in range(5)}
    rows = ([_row("froshe", s, t) for s, t in fro.items()] + [_row("fame", s, t) for s, t in fame.items()]
            + [_row("greedy", s, t) for s, t in greedy.items()])
    (group,) = summarise(rows)["headline"]["groups"]
    (cell,) = group["cells"]
    cmp = {(c["role"], c["against"]): c for c in cell["comparisons"]}
    paired = cmp[("baseline", "fame")]
    assert paired["seeds"] == [0, 1, 2, 3] and paired["pairs"] == 4
    assert paired["froshe_mean_s"] == statistics.fmean(fro[s] for s in range(4))   # not seed 4's 90 s
    assert paired["wilcoxon_p"] == stats.wilcoxon([fro[s] - fame[s] for s in range(4)]).pvalue
    assert cmp[("baseline", "greedy")]["seeds"] == [0, 1, 2, 3, 4]
    assert cmp[("baseline", "burgard2005")] == {"against": "burgard2005", "role": "baseline", "flown": False}
    assert cell["common_seeds"] == [0, 1, 2, 3] and cell["best_of"] == ["fame", "greedy"]
    means = {"fame": statistics.fmean(fame.values()), "greedy": statistics.fmean(greedy[s] for s in range(4))}
    best = min(means, key=means.get)
    assert cell["best"] == best == cmp[("best", best)]["against"]
    assert cell["ratio_to_best"] == pytest.approx(statistics.fmean(fro[s] for s in range(4)) / means[best])
    assert group["mean_ratio_to_best"] == cell["ratio_to_best"] and group["verdict"] in ("supported", "contradicted",
                                                                                        "undecided")
    lo, hi = group["interval"]
    assert lo <= cell["ratio_to_best"] <= hi
