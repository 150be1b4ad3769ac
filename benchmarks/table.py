"""The grid's numbers: per cell mean ± std and median exploration time, the change against
FroShe, the ratio to the swath bound T*, and the headline the paper quotes for three UAVs.

T* = (A − πL²) / (n · 2L · v_max): the time n UAVs need to sweep the area once with the
LiDAR's 2L-wide swath at the speed limit, never turning or overlapping, after the first
scan has seen the disc around the start. No strategy can beat it; T / T* says how far off
each one is.
"""
from __future__ import annotations

import math
import statistics

from froshe_flight.sim.lidar import LidarConfig
from ground_station.explore import ENVIRONMENT_LIMITS
from missions.strategies import STRATEGY_NAMES

LIDAR_RANGE_M = LidarConfig().range_m           # the range every `froshe explore` UAV carries
PAPER_HEADLINE = {"next_best_pct": -20.0, "others_pct": -25.0}   # abstract; Results, 3 UAVs


def strategy_order(names) -> list[str]:
    return sorted(set(names), key=lambda s: (STRATEGY_NAMES.index(s) if s in STRATEGY_NAMES
                                             else len(STRATEGY_NAMES), s))


def cells(rows) -> dict[tuple, list[dict]]:
    """Rows by (world, area m², UAVs, strategy), each cell in seed order."""
    out: dict[tuple, list[dict]] = {}
    for r in sorted(rows, key=lambda r: r["seed"]):
        out.setdefault((r["world"], float(r["area_m2"]), int(r["vehicles"]), r["strategy"]), []).append(r)
    order = {s: i for i, s in enumerate(strategy_order(k[3] for k in out))}
    return dict(sorted(out.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2], order[kv[0][3]])))


def swath_bound_s(world: str, area_m2: float, vehicles: int) -> float | None:
    limits = ENVIRONMENT_LIMITS.get(world)
    if limits is None:
        return None
    L = LIDAR_RANGE_M
    return max(0.0, area_m2 - math.pi * L ** 2) / (vehicles * 2 * L * limits["v_max_m_s"])


def change_pct(value: float, reference: float) -> float:
    return 100.0 * (value - reference) / reference


def summarise(rows) -> dict:
    """Every number of the table (and of the box labels), from the rows alone."""
    groups = cells(rows)
    out = []
    for (w, a, n, s), runs in groups.items():
        times = [r["exploration_time_s"] for r in runs]
        mean = statistics.fmean(times)
        froshe = groups.get((w, a, n, "froshe"))
        t_star = swath_bound_s(w, a, n)
        out.append({"world": w, "area_m2": a, "vehicles": n, "strategy": s, "runs": len(runs),
                    "completed": sum(bool(r["completed"]) for r in runs), "seeds": [r["seed"] for r in runs],
                    "mean_s": mean, "std_s": statistics.stdev(times) if len(times) > 1 else None,
                    "median_s": statistics.median(times),
                    "change_vs_froshe_pct": (change_pct(mean, statistics.fmean(
                        r["exploration_time_s"] for r in froshe)) if froshe and s != "froshe" else None),
                    "swath_bound_s": t_star,
                    "ratio_to_swath_bound": mean / t_star if t_star else None})
    return {"cells": out, "headline": headline(out), "safety": safety(rows)}


def safety(rows) -> dict:
    """The simulation's truth over every run: contacts, the closest trunk and whose run it
    was, fence and altitude excursions, geofence breaches, how the vehicles ended, and the
    lowest coverage of the reachable free area. Rows from before a field existed lack it
    (`recorded` says how many have each)."""
    rows = list(rows)

    def have(key):
        return [r for r in rows if r.get(key) is not None]
    near = min(have("min_clearance_m"), key=lambda r: r["min_clearance_m"], default=None)
    return {"runs": len(rows), "completed": sum(bool(r["completed"]) for r in rows),
            "collisions": sum(r["collisions"] for r in have("collisions")),
            "min_clearance_m": None if near is None else near["min_clearance_m"],
            "min_clearance_run": None if near is None else {k: near[k] for k in ("world", "shape", "area_m2",
                                                                                  "vehicles", "strategy", "seed")
                                                            if k in near},
            "max_fence_excursion_m": max((r["fence_excursion_m"] for r in have("fence_excursion_m")), default=None),
            "altitude_excursions": sum(r["altitude_excursions"] for r in have("altitude_excursions")),
            "geofence_breaches": sum(r["geofence_breaches"] for r in have("geofence_breaches")),
            "all_landed_disarmed": sum(bool(r["all_landed_disarmed"]) for r in have("all_landed_disarmed")),
            "min_coverage": min((r["coverage"] for r in have("coverage")), default=None),
            "recorded": {k: len(have(k)) for k in ("collisions", "min_clearance_m", "fence_excursion_m",
                                                    "altitude_excursions", "geofence_breaches",
                                                    "all_landed_disarmed", "coverage")}}


def headline(cell_stats: list[dict]) -> dict | None:
    """FroShe's change against the next-best strategy and against the others' mean, per
    (world, area), averaged: at 3 UAVs, or the most UAVs these rows have."""
    by = {(c["world"], c["area_m2"], c["vehicles"], c["strategy"]): c for c in cell_stats}
    ns = sorted({k[2] for k in by if k[3] == "froshe"})
    if not ns:
        return None
    n = 3 if 3 in ns else ns[-1]
    per_cell = []
    for (w, a, m, s), c in by.items():
        if m != n or s != "froshe":
            continue
        others = {k[3]: v["mean_s"] for k, v in by.items() if k[:3] == (w, a, n) and k[3] != "froshe"}
        if not others:
            continue
        best = min(others, key=others.get)
        per_cell.append({"world": w, "area_m2": a, "froshe_mean_s": c["mean_s"], "next_best": best,
                         "next_best_mean_s": others[best],
                         "vs_next_best_pct": change_pct(c["mean_s"], others[best]),
                         "vs_others_pct": statistics.fmean(change_pct(c["mean_s"], t) for t in others.values())})
    if not per_cell:
        return None
    return {"vehicles": n, "cells": per_cell,
            "vs_next_best_pct": statistics.fmean(c["vs_next_best_pct"] for c in per_cell),
            "vs_others_pct": statistics.fmean(c["vs_others_pct"] for c in per_cell),
            "paper": PAPER_HEADLINE}


def _f(x, spec: str = ".1f", suffix: str = "") -> str:
    return "–" if x is None else f"{x:{spec}}{suffix}"


def safety_markdown(sf: dict) -> list[str]:
    n, rec = sf["runs"], sf["recorded"]

    def of(key, text):
        if rec[key] == 0:
            return "not recorded (rows from before the field existed)"
        return text if rec[key] == n else f"{text} ({rec[key]} of {n} runs record it)"
    run = sf["min_clearance_run"]
    where = "" if run is None else (f", {run['world']}{' ' + run['shape'] if run.get('shape', 'square') != 'square' else ''}"
                                    f" {run['area_m2']:g} m², {run['vehicles']} UAV{'s' * (run['vehicles'] != 1)}, "
                                    f"{run['strategy']}, seed {run['seed']}")
    return ["", "## Safety, on the simulation's truth", "",
            "| | |", "|---|---|",
            f"| runs completed | {sf['completed']} of {n} |",
            f"| trunk contacts (within the rotor-tip radius) | {of('collisions', str(sf['collisions']))} |",
            "| closest approach to a trunk | "
            + (f"{sf['min_clearance_m']:.3f} m{where}" if run else "no trunks") + " |",
            f"| furthest outside the fence | {of('fence_excursion_m', _f(sf['max_fence_excursion_m'], '.2f', ' m'))} |",
            f"| samples outside the altitude band | {of('altitude_excursions', str(sf['altitude_excursions']))} |",
            f"| geofence breaches (PX4's) | {of('geofence_breaches', str(sf['geofence_breaches']))} |",
            "| runs whose vehicles all landed and disarmed | "
            + of("all_landed_disarmed", f"{sf['all_landed_disarmed']} of {rec['all_landed_disarmed']}") + " |",
            "| lowest coverage of the reachable free area | "
            + of("coverage", _f(None if sf["min_coverage"] is None else 100 * sf["min_coverage"], ".1f", " %")) + " |"]


def markdown(summary: dict, versions: dict[str, int]) -> str:
    cs = summary["cells"]
    capped = sum(c["runs"] - c["completed"] for c in cs)
    lines = ["# Exploration time (simulated seconds), `froshe bench paper`", "",
             f"{sum(c['runs'] for c in cs)} runs; software "
             + ", ".join(f"`{v}` ({k} rows)" for v, k in sorted(versions.items()))
             + f". Runs that missed the explored target count at the time cap ({capped} of them).",
             "Δ FroShe = (mean − FroShe's mean) / FroShe's mean (positive: slower than FroShe). "
             f"T* = (A − πL²)/(n·2L·v_max), L = {LIDAR_RANGE_M:g} m, v_max = "
             + ", ".join(f"{w} {lim['v_max_m_s']:g} m/s" for w, lim in ENVIRONMENT_LIMITS.items())
             + "; T/T* = mean / T*.", "",
             "| world | area m² | UAVs | strategy | runs | completed | mean ± std s | median s | Δ FroShe "
             "| T* s | T/T* |", "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for c in cs:
        lines.append(f"| {c['world']} | {c['area_m2']:g} | {c['vehicles']} | {c['strategy']} | {c['runs']} | "
                     f"{c['completed']} | {c['mean_s']:.1f} ± {_f(c['std_s'])} | {c['median_s']:.1f} | "
                     f"{_f(c['change_vs_froshe_pct'], '+.1f', ' %')} | {_f(c['swath_bound_s'])} | "
                     f"{_f(c['ratio_to_swath_bound'], '.2f')} |")
    h = summary["headline"]
    n = h["vehicles"] if h else 3
    lines += ["", f"## Headline: FroShe against the others, {n} UAV{'s' * (n != 1)}", ""]
    if h is None:
        lines.append("No cell with FroShe and another strategy in these rows.")
        return "\n".join(lines + safety_markdown(summary["safety"])) + "\n"
    if h["vehicles"] != 3:
        lines += [f"These rows have no 3-UAV cells (the paper's headline is for 3); this is for {n}.", ""]
    lines += ["Change of FroShe's mean time against the next-best strategy's and against each other "
              "strategy's (averaged), per world and area; negative: FroShe faster.", "",
              "| world | area m² | FroShe mean s | next best | its mean s | FroShe vs next best "
              "| FroShe vs the others |", "|---|---:|---:|---|---:|---:|---:|"]
    for c in h["cells"]:
        lines.append(f"| {c['world']} | {c['area_m2']:g} | {c['froshe_mean_s']:.1f} | {c['next_best']} | "
                     f"{c['next_best_mean_s']:.1f} | {c['vs_next_best_pct']:+.1f} % | {c['vs_others_pct']:+.1f} % |")
    lines += [f"| **mean of {len(h['cells'])} cells** | | | | | **{h['vs_next_best_pct']:+.1f} %** | "
              f"**{h['vs_others_pct']:+.1f} %** |",
              f"| *paper (3 UAVs)* | | | | | *{PAPER_HEADLINE['next_best_pct']:+.0f} %* | "
              f"*{PAPER_HEADLINE['others_pct']:+.0f} %* |", "",
              "The paper: \"outperforms state-of-the-art exploration strategies by an average of 20% "
              "with three UAVs\" (abstract: \"with the next-best approach\"), \"a 25% reduction in "
              "exploration time compared to other methods when using three agents\" (Results)."]
    return "\n".join(lines + safety_markdown(summary["safety"])) + "\n"


def console_table(summary: dict) -> str:
    """The short table printed at the end of a grid: median time and runs per cell."""
    lines = [f"{'world':7s} {'area':>6s} {'UAVs':>4s} {'strategy':9s} {'median s':>9s} {'runs':>5s} {'done':>5s}"]
    for c in summary["cells"]:
        lines.append(f"{c['world']:7s} {c['area_m2']:6.0f} {c['vehicles']:4d} {c['strategy']:9s} "
                     f"{c['median_s']:9.1f} {c['runs']:5d} {c['completed']:5d}")
    return "\n".join(lines)
