"""The ablation on tuning seeds (docs/comparison-protocol.md): every variant of
`benchmarks/ablation.toml` flown with `froshe bench paper` into a folder of its own, then one
table: each variant's change of mean exploration time against the variant it is measured
from (paired by seed, 95 % bootstrap interval, Wilcoxon p), and, per setting, FroShe's mean
over the best headline baseline's.

    python -m benchmarks.ablation --out docs/results/ablation-tuning            # fly what is missing, then the table
    python -m benchmarks.ablation --out docs/results/ablation-tuning --table    # the table only
"""
from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from benchmarks.table import (BOOTSTRAP_RESAMPLES, CONFIDENCE, HEADLINE_BASELINES, bootstrap_rng,
                              change_pct, paired_change_interval, paired_times, wilcoxon_p)

SPEC = Path(__file__).with_name("ablation.toml")
SETTING_FIELDS = ("frontier_hz", "frontier_latency_s", "executor")


def load(path: Path = SPEC) -> tuple[dict, dict]:
    spec = tomllib.loads(path.read_text())
    return spec["run"], spec["variants"]


def bench_args(name: str, v: dict, run: dict, world: str, area: float, out: Path, workers: int) -> list[str]:
    """`froshe bench paper` arguments that fly one variant on one cell."""
    s = v["strategy"]
    args = ["--worlds", world, "--areas", f"{area:g}", "--vehicles", str(run["vehicles"]),
            "--strategies", s, "--seeds", run["seeds"], "--out", str(out / name), "--workers", str(workers)]
    for k, value in v.get("set", {}).items():
        args += ["--set", f"{s}.{k}={str(value).lower() if isinstance(value, bool) else value}"]
    if "frontier_hz" in v:
        args += ["--frontier-hz", f"{v['frontier_hz']:g}"]
    if "frontier_latency_s" in v:
        args += ["--frontier-latency", f"{v['frontier_latency_s']:g}"]
    if "executor" in v:
        args += ["--executor", v["executor"]]
    return args


def fly(run: dict, variants: dict, out: Path, workers: int) -> int:
    from benchmarks.paper import main as bench
    for name, v in variants.items():
        for world, area in run["cells"]:
            code = bench(bench_args(name, v, run, world, area, out, workers))
            if code != 0:
                return code
    return 0


def _times(out: Path, name: str) -> dict[tuple, dict[int, float]]:
    """(world, area) -> seed -> exploration time, valid rows only."""
    from benchmarks.results import read_rows, split_rows
    if not (out / name / "results.jsonl").exists():
        return {}
    rows, _, _ = read_rows(out / name / "results.jsonl")
    got: dict[tuple, dict[int, float]] = {}
    for r in split_rows(rows)[0]:
        got.setdefault((r["world"], float(r["area_m2"])), {})[r["seed"]] = r["exploration_time_s"]
    return got


def _cells_ratio(a: dict, b: dict, cells, rng_name: str) -> tuple[float | None, list | None]:
    """Mean over the cells of mean_a / mean_b (paired seeds), with a bootstrap interval that
    resamples the seeds within each cell."""
    ratios, draws = [], []
    for c in cells:
        seeds = sorted(a.get(c, {}).keys() & b.get(c, {}).keys())
        if len(seeds) < 2:
            return None, None
        x = np.array([a[c][s] for s in seeds]); y = np.array([b[c][s] for s in seeds])
        ratios.append(x.mean() / y.mean())
        idx = bootstrap_rng(f"{rng_name}|{c}").integers(0, len(seeds), (BOOTSTRAP_RESAMPLES, len(seeds)))
        draws.append(x[idx].mean(axis=1) / y[idx].mean(axis=1))
    mean = np.mean(draws, axis=0)
    lo, hi = np.quantile(mean, [(1 - CONFIDENCE) / 2, (1 + CONFIDENCE) / 2])
    return float(np.mean(ratios)), [float(lo), float(hi)]


def summarise(run: dict, variants: dict, out: Path) -> dict:
    cells = [(w, float(a)) for w, a in run["cells"]]
    times = {name: _times(out, name) for name in variants}
    changes = []
    pairs = [(name, v, ref) for name, v in variants.items()
             for ref in ([v["against"]] if isinstance(v.get("against"), str) else v.get("against", []))]
    for name, v, ref in pairs:
        per_cell = {}
        for c in cells:
            seeds, x, y = paired_times([{"seed": s, "exploration_time_s": t} for s, t in times[name].get(c, {}).items()],
                                       [{"seed": s, "exploration_time_s": t} for s, t in times[ref].get(c, {}).items()])
            per_cell[f"{c[0]} {c[1]:g}"] = {
                "pairs": len(seeds), "mean_s": float(x.mean()) if len(x) else None,
                "against_mean_s": float(y.mean()) if len(y) else None,
                "change_pct": change_pct(float(x.mean()), float(y.mean())) if len(x) else None,
                "interval_pct": paired_change_interval(x, y, bootstrap_rng(f"ablation|{name}|{c}")),
                "wilcoxon_p": wilcoxon_p(x, y)}
        ratio, iv = _cells_ratio(times[name], times[ref], cells, f"ablation|{name}")
        changes.append({"variant": name, "against": ref, "set": v.get("set", {}),
                        "setting": {k: v[k] for k in SETTING_FIELDS if k in v}, "cells": per_cell,
                        "mean_ratio": ratio, "mean_ratio_interval": iv})
    setting_of = lambda v: json.dumps({k: v[k] for k in SETTING_FIELDS if k in v}, sort_keys=True)
    baselines: dict[str, dict[str, str]] = {}            # setting -> baseline -> its variant
    for name, v in variants.items():
        if v["strategy"] in HEADLINE_BASELINES and not v.get("set"):
            baselines.setdefault(setting_of(v), {})[v["strategy"]] = name
    per_setting = []
    for name, v in variants.items():                     # every FroShe variant, in its setting
        key = setting_of(v)
        names = baselines.get(key, {})
        if v["strategy"] != "froshe" or not all(b in names for b in HEADLINE_BASELINES):
            continue
        f, best = times[name], {}
        for c in cells:
            means = {b: np.mean(list(times[names[b]].get(c, {0: np.inf}).values())) for b in HEADLINE_BASELINES}
            best[c] = min(means, key=means.get)
        ratio_cells = {f"{c[0]} {c[1]:g}": {"best": best[c], **dict(zip(("ratio", "interval"), _cells_ratio(
            f, times[names[best[c]]], [c], f"ablation|setting|{name}")))} for c in cells}
        ratios = [r["ratio"] for r in ratio_cells.values()]
        per_setting.append({"variant": name, "setting": json.loads(key) or {"default": True}, "cells": ratio_cells,
                            "mean_ratio": None if None in ratios else float(np.mean(ratios))})
    return {"run": run, "changes": changes, "settings": per_setting}


def _pct(x, iv=None) -> str:
    if x is None:
        return "–"
    return f"{x:+.1f} %" + (f" [{iv[0]:+.1f}, {iv[1]:+.1f}]" if iv else "")


def markdown(s: dict) -> str:
    run = s["run"]
    cells = [f"{w} {a:g}" for w, a in run["cells"]]
    lines = [f"# Ablation on tuning seeds {run['seeds']}, {run['vehicles']} UAVs (`python -m benchmarks.ablation`)", "",
             "Change of mean exploration time against the variant named (paired by seed; 95 % bootstrap "
             "interval; Wilcoxon signed-rank p). Negative: faster. Last column: the mean over the cells of "
             "the ratio of means, with its interval.", "",
             "| variant | against | " + " | ".join(f"{c}: change [95 %], p" for c in cells) + " | mean ratio |",
             "|---|---|" + "---:|" * (len(cells) + 1)]
    for ch in s["changes"]:
        what = ", ".join(f"{k}={v}" for k, v in {**ch["set"], **ch["setting"]}.items())
        row = [f"`{ch['variant']}` ({what})", f"`{ch['against']}`"]
        for c in cells:
            d = ch["cells"][c]
            p = "–" if d["wilcoxon_p"] is None else f"{d['wilcoxon_p']:.3f}"
            row.append(f"{_pct(d['change_pct'], d['interval_pct'])}, p {p} ({d['mean_s']:.1f} vs {d['against_mean_s']:.1f} s)"
                       if d["mean_s"] is not None else "–")
        iv = ch["mean_ratio_interval"]
        row.append("–" if ch["mean_ratio"] is None else f"{ch['mean_ratio']:.3f} [{iv[0]:.3f}, {iv[1]:.3f}]")
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", "FroShe's mean / the best headline baseline's mean (fame, burgard2005, greedy), per setting "
              "(every strategy flown in it alike):", "",
              "| FroShe variant | setting | " + " | ".join(f"{c}: ratio [95 %] (best)" for c in cells) + " | mean |",
              "|---|---|" + "---:|" * (len(cells) + 1)]
    for st in s["settings"]:
        row = [f"`{st['variant']}`", ", ".join(f"{k}={v}" for k, v in st["setting"].items())]
        for c in cells:
            d = st["cells"][c]
            row.append(f"{d['ratio']:.3f} [{d['interval'][0]:.3f}, {d['interval'][1]:.3f}] ({d['best']})"
                       if d["ratio"] is not None else "–")
        row.append("–" if st["mean_ratio"] is None else f"{st['mean_ratio']:.3f}")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.ablation", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/ablation", help="one folder per variant, and the table")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    ap.add_argument("--table", action="store_true", help="only the table, from what is flown")
    ap.add_argument("--spec", default=str(SPEC), help="the variants (default: benchmarks/ablation.toml)")
    args = ap.parse_args(argv)
    run, variants = load(Path(args.spec))
    out = Path(args.out)
    if not args.table:
        import os
        code = fly(run, variants, out, args.workers or os.cpu_count() or 1)
        if code:
            return code
    s = summarise(run, variants, out)
    (out / "ablation.json").write_text(json.dumps(s, indent=1))
    (out / "table.md").write_text(markdown(s))
    print(markdown(s))
    return 0


if __name__ == "__main__":
    sys.exit(main())
