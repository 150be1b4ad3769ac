"""`froshe bench paper`: the paper's comparison grid, full stack, resumable, on local worker
processes or a Dask cluster, with the paper's figures and a Markdown table.

    froshe bench paper --worlds forest grass --areas 1600 3600 6400 --vehicles 1 2 3 \\
        --strategies froshe greedy burgard --seeds 0-24 --out out/paper

Every run is `froshe explore` (JSBSim + EKF + emulated PX4 + missions + ground station in
lockstep), seeded, so a run is the same bit for bit on any worker. Each finished run is one
line of OUT/results.jsonl, written as it finishes; the same command again skips the runs
already there (for this software version) and runs the rest. At the end: OUT/boxplots.png,
coverage.png, rate_monitor.png and table.md, from the rows of the selection (runs in
which a vehicle took no part are invalid: left out, and listed in table.md).
`--set froshe.lambda_d=0.8` style overrides serve the tuning sweeps (part of each run's
configuration). `--plot FILES` only redraws from saved rows (results.jsonl, or the
results.json files of earlier versions).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

DEFAULTS = dict(worlds=["forest", "grass"], areas=[1600.0, 3600.0, 6400.0], vehicles=[1, 2, 3],
                strategies=["froshe", "greedy", "burgard", "burgard2005", "fame"], seeds=list(range(25)))


def _seeds(text: str) -> list[int]:
    """argparse type: a seed, or an inclusive range A-B."""
    first, dash, last = text.partition("-")
    try:
        lo, hi = int(first), int(last) if dash else int(first)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a seed or a range A-B: {text!r}")
    if lo < 0 or hi < lo:
        raise argparse.ArgumentTypeError(f"seeds must be >= 0 and ranges increasing: {text!r}")
    return list(range(lo, hi + 1))


def _positive(kind):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}")
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
        return value
    return parse


def build_parser(prog: str = "froshe bench paper") -> argparse.ArgumentParser:
    from missions.strategies import STRATEGY_NAMES

    ap = argparse.ArgumentParser(prog=prog, description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    d = DEFAULTS
    ap.add_argument("--worlds", nargs="+", choices=("forest", "grass"), default=d["worlds"],
                    help=f"default: {' '.join(d['worlds'])}")
    ap.add_argument("--shapes", nargs="+", choices=("square", "L", "U", "notched", "random"),
                    default=["square"], help="area outlines (non-convex ones as issue 24's evidence)")
    ap.add_argument("--areas", nargs="+", type=_positive(float), default=d["areas"],
                    help="square world areas, m² (default: 1600 3600 6400)")
    ap.add_argument("--vehicles", nargs="+", type=_positive(int), default=d["vehicles"],
                    help="numbers of UAVs (default: 1 2 3)")
    ap.add_argument("--strategies", nargs="+", choices=STRATEGY_NAMES, default=d["strategies"],
                    help=f"default: {' '.join(d['strategies'])}")
    ap.add_argument("--seeds", nargs="+", type=_seeds, default=None,
                    help="seeds and ranges A-B (default: 0-24, the paper's 25 runs per cell)")
    ap.add_argument("--time-cap", type=_positive(float), default=3600.0,
                    help="simulated seconds; a run that has not finished counts at the cap (default: 3600)")
    ap.add_argument("--set", action="append", default=[], metavar="STRATEGY.PARAM=VALUE",
                    help="strategy parameter override, repeatable (a number, true/false, or a "
                         "named option, e.g. froshe.allocation=greedy)")
    ap.add_argument("--frontier-hz", type=_positive(float), default=None,
                    help="frontier processor rate, every strategy alike (default: FroShe's r_f, 1 Hz)")
    ap.add_argument("--frontier-latency", type=_non_negative, default=0.0,
                    help="seconds from a map to its frontiers reaching the strategy (default: 0)")
    ap.add_argument("--executor", choices=("carrot", "goto"), default="carrot",
                    help="how targets are flown, every strategy alike (default: carrot)")
    ap.add_argument("--out", default="out/paper", help="results and figures folder (default: out/paper)")
    ap.add_argument("--workers", "--jobs", type=_positive(int), default=None,
                    help="local worker processes (default: all cores)")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                    help="run on this Dask distributed cluster instead of local processes")
    ap.add_argument("--any-version", action="store_true",
                    help="count rows written by other software versions as done (they are listed)")
    ap.add_argument("--plot", nargs="+", default=None, metavar="RESULTS",
                    help="only redraw: the figures and table of saved results.jsonl / results.json files")
    ap.add_argument("--json", default=None, help="also write the table's numbers to this file")
    return ap


def _value(text: str):
    """A --set value: a number, true / false, or the name of an option."""
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    try:
        return float(text)
    except ValueError:
        return text


def _non_negative(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def parse_sets(items: list[str], strategies: list[str]) -> dict[str, dict[str, float]]:
    """`froshe.lambda_d=0.8` -> {"froshe": {"lambda_d": 0.8}}, checked against the strategy."""
    from missions.strategies import make_strategy

    out: dict[str, dict[str, float]] = {}
    for item in items:
        key, eq, value = item.partition("=")
        strat, dot, name = key.partition(".")
        try:
            if not (eq and dot and name):
                raise ValueError("expected STRATEGY.PARAM=VALUE")
            if strat not in strategies:
                raise ValueError(f"{strat!r} is not among --strategies {' '.join(strategies)}")
            out.setdefault(strat, {})[name] = _value(value)
            make_strategy(strat, 1, **out[strat])                       # refuses unknown names
        except (ValueError, TypeError) as exc:
            raise ValueError(f"--set {item}: {exc}") from exc
    return out


def _versions(rows) -> dict[str, int]:
    counts: dict[str, int] = {}
    for r in rows:
        v = r.get("version", "unknown (row without a version)")
        counts[v] = counts.get(v, 0) + 1
    return counts


def _latest(rows) -> list[dict]:
    from benchmarks.grid import run_key
    return list({run_key(r): r for r in rows}.values())


def plan(rows, configs, version: str, any_version: bool) -> tuple[list[dict], list[str]]:
    """The runs still to do, longest first, and what the results file holds besides."""
    from benchmarks.grid import expected_cost, run_key

    wanted = {run_key(c): c for c in configs}
    mine = [r for r in rows if run_key(r) in wanted]
    others = _versions([r for r in mine if r.get("version") != version])
    lines = []
    if others:
        lines.append(f"{sum(others.values())} rows of this selection come from other software versions ("
                     + ", ".join(f"{v}: {n}" for v, n in sorted(others.items())) + f"); this is {version}: "
                     + ("counted (--any-version)" if any_version else
                        "not counted, their runs are run again (--any-version counts them)"))
    if len(rows) > len(mine):
        lines.append(f"{len(rows) - len(mine)} rows in the results file are outside this selection: "
                     "kept, not drawn")
    done = {run_key(r) for r in mine if any_version or r.get("version") == version}
    return sorted((c for k, c in wanted.items() if k not in done), key=expected_cost, reverse=True), lines


def write_outputs(rows, out: Path, json_path: str | None) -> None:
    from benchmarks.figures import write_figures
    from benchmarks.table import console_table, headline_line, markdown, summarise

    if not rows:
        print("no finished runs in this selection: nothing to draw")
        return
    summary = summarise(rows)
    print("\n" + console_table(summary))
    (out / "table.md").write_text(markdown(summary, _versions(rows)))
    if summary["invalid"]:
        print(f"\n{len(summary['invalid'])} invalid rows (a vehicle took no part): not counted, listed in table.md")
    line = headline_line(summary["headline"])
    if line:
        print("\n" + line)
    for line in write_figures(rows, out) + [f"table.md: {out / 'table.md'}"]:
        print(line)
    if json_path:
        Path(json_path).write_text(json.dumps(summary, indent=1))


def _plot(files: list[str], out: Path, json_path: str | None) -> int:
    from benchmarks.results import read_rows

    rows = []
    for f in files:
        if f.endswith(".jsonl"):
            got, problems, _ = read_rows(Path(f))
            for p in problems:
                print(p)
        else:
            got = json.loads(Path(f).read_text())["runs"]
        rows += got
    kept = _latest(rows)
    print(f"{len(kept)} runs from {len(files)} file(s)" + (f" ({len(rows) - len(kept)} repeated rows: "
          "the last kept)" if len(kept) < len(rows) else "") + "; versions: "
          + ", ".join(f"{v} ({n})" for v, n in sorted(_versions(kept).items())))
    write_outputs(kept, out, json_path)
    return 0


def main(argv: list[str] | None = None, prog: str = "froshe bench paper") -> int:
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    if args.workers and args.scheduler:
        parser.error("--workers sets local processes; a --scheduler's cluster has its own workers")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.plot:
        return _plot(args.plot, out, args.json)

    from benchmarks.grid import explore_options, grid_configs, label, run_key, software_version
    from benchmarks.results import ResultsFile, ResultsFileBusy, read_rows
    from benchmarks.scale import DaskWorkers, LocalWorkers, Outcome, Progress, run_all
    from froshe_flight.errors import FlightCoreError
    from froshe_flight.harness.explore import prepare_world
    from ground_station.interrupt import StopRequest

    seeds = sorted({s for group in args.seeds for s in group}) if args.seeds else DEFAULTS["seeds"]
    try:
        sets = parse_sets(args.set, args.strategies)
    except ValueError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    configs = grid_configs(args.worlds, args.areas, args.vehicles, args.strategies, seeds,
                           args.time_cap, sets, shapes=args.shapes, frontier_hz=args.frontier_hz,
                           frontier_latency_s=args.frontier_latency, executor=args.executor)
    try:                                           # every world checked before anything flies
        for w, sh, a, n in dict.fromkeys((c["world"], c["shape"], c["area_m2"], c["vehicles"])
                                         for c in configs):
            prepare_world(explore_options({**configs[0], "world": w, "shape": sh, "area_m2": a,
                                           "vehicles": n}, out))
    except FlightCoreError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    version = software_version()
    store = ResultsFile(out / "results.jsonl")
    try:
        store.open()
    except ResultsFileBusy as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    try:
        for p in store.problems:
            print(p)
        rows, _, _ = read_rows(store.path)
        todo, lines = plan(rows, configs, version, args.any_version)
        print("\n".join(lines + [f"{len(configs) - len(todo)} of {len(configs)} runs already in {store.path}; "
                                + (f"running the other {len(todo)}" if todo else "nothing to run")]))
        outcome, interrupt = Outcome(), None
        if todo:
            try:
                workers = (DaskWorkers(args.scheduler) if args.scheduler else
                           LocalWorkers(min(args.workers or len(os.sched_getaffinity(0)), len(todo))))
            except (OSError, RuntimeError) as exc:                 # no scheduler there, or no code
                print(f"{prog}: error: {exc}", file=sys.stderr)
                return 2
            print(f"software {version}; {workers.describe()}")
            progress = Progress(todo)
            try:
                with StopRequest() as interrupt:
                    outcome = run_all(todo, workers, store.append, progress, interrupt)
            except KeyboardInterrupt:                               # a third signal
                progress.note("interrupted: the finished runs are in the results file")
                return 130
            finally:
                progress.close()
                workers.close()
        for config, reason in outcome.failures:
            print(f"FAILED {label(config)}: {reason}")
        rows, _, _ = read_rows(store.path)
    finally:
        store.close()
    wanted = {run_key(c) for c in configs}
    use = _latest(r for r in rows if run_key(r) in wanted and (args.any_version or r.get("version") == version))
    write_outputs(use, out, args.json)
    if interrupt is not None and interrupt():
        print(f"-- grid interrupted ({interrupt.source}): {len(outcome.cut_short)} run(s) cut short and "
              f"{outcome.not_started} not started, not recorded; the same command runs them", file=sys.stderr)
        return interrupt.exit_code or 130
    return 1 if outcome.failures else 0


if __name__ == "__main__":
    sys.exit(main())
