"""The grid's numbers: per cell mean ± std and median exploration time over the valid runs,
the ratio to the swath bound T*, the pre-registered comparison of FroShe with the paper's
three baselines (`PRE_REGISTRATION`), the runs left out as invalid, and the simulation's
truth over every run flown.

T* = (A − πL²) / (n · 2L · v_max): the time n UAVs need to sweep the area once with the
LiDAR's 2L-wide swath at the speed limit, never turning or overlapping, after the first
scan has seen the disc around the start. No strategy can beat it; T / T* says how far off
each one is.
"""
from __future__ import annotations

import math
import statistics
import zlib

import numpy as np

from benchmarks.results import participation_recorded, split_rows
from froshe_flight.sim.lidar import LidarConfig
from froshe_flight.harness.explore import ENVIRONMENT_LIMITS
from missions.strategies import STRATEGY_NAMES

LIDAR_RANGE_M = LidarConfig().range_m           # the range every `froshe explore` UAV carries

HEADLINE_BASELINES = ("fame", "burgard2005", "greedy")      # the paper's three
EXTRA_BASELINES = ("burgard",)                              # reported, outside the headline
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 20250601
CONFIDENCE = 0.95
MIN_PAIRS = 2                    # fewer paired seeds: no interval, no test ("–")
PAPER_VEHICLES = 3
PAPER_CLAIM_RATIO = 0.80         # "outperforms ... by an average of 20% with three UAVs"

PRE_REGISTRATION = f"""\
Pre-registered comparison (the protocol: `docs/comparison-protocol.md`). Fixed in \
`benchmarks/table.py` before any grid flown after it is read; the grids flown before it are \
re-read with it unchanged.

1. Rows: only valid rows count (`benchmarks.results.invalid_reason`: every vehicle took \
part, one path length per vehicle); rows of interrupted runs are not results. Invalid rows \
are listed, never counted.
2. Baselines: the paper's three, FAME (`fame`), Burgard et al. 2005 (`burgard2005`) and the \
greedy nearest frontier (`greedy`). `burgard` (re-assigned at 1 Hz) is an extra row: \
reported, but neither a headline baseline nor a candidate for the best one.
3. Per cell (world, area, UAVs) and baseline B: the seeds where FroShe and B both have a \
valid row, paired; the change (mean_F − mean_B) / mean_B over them (negative: FroShe faster).
4. Its {100 * CONFIDENCE:g} % interval: percentile interval of a paired bootstrap, the paired \
seeds resampled with replacement, {BOOTSTRAP_RESAMPLES:,} resamples, numpy's default Generator \
seeded with ({BOOTSTRAP_SEED}, CRC-32 of the comparison's name), the same bit for bit on \
every rendering. Its test: the two-sided Wilcoxon signed-rank test (`scipy.stats.wilcoxon`, \
its defaults: zero differences dropped) on the paired differences. Fewer than {MIN_PAIRS} \
pairs, or all differences zero: "–". No correction for multiple comparisons: the p-values \
are descriptive.
5. Best baseline: of the three, those flown in the cell, the one with the lowest mean over \
the seeds on which FroShe and each of them have a valid row (a tie: the first in the order \
above); FroShe against it on those seeds, the best chosen again in every resample.
6. Summary, per number of UAVs: the mean over the cells of mean_F / mean_best, its interval \
from resampling the seeds within each cell. The paper's claim ("outperforms state-of-the-art \
exploration strategies by an average of 20% with three UAVs", abstract: against the next-best \
approach) is this mean ≤ {PAPER_CLAIM_RATIO:.2f} at {PAPER_VEHICLES} UAVs: supported if the \
interval's upper end is ≤ {PAPER_CLAIM_RATIO:.2f}, contradicted if its lower end is above it, \
otherwise undecided."""


def strategy_order(names) -> list[str]:
    return sorted(set(names), key=lambda s: (STRATEGY_NAMES.index(s) if s in STRATEGY_NAMES
                                             else len(STRATEGY_NAMES), s))


def _sorted_cells(out: dict) -> dict:
    order = {s: i for i, s in enumerate(strategy_order(k[3] for k in out))}
    return dict(sorted(out.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2], order[kv[0][3]])))


def cells(rows) -> dict[tuple, list[dict]]:
    """Valid rows by (world, area m², UAVs, strategy), each cell in seed order; invalid rows
    (`benchmarks.results.invalid_reason`) and interrupted ones are left out."""
    out: dict[tuple, list[dict]] = {}
    for r in sorted(split_rows(rows)[0], key=lambda r: r["seed"]):
        out.setdefault(_cell_key(r), []).append(r)
    return _sorted_cells(out)


def _cell_key(r: dict) -> tuple:
    return (r["world"], float(r["area_m2"]), int(r["vehicles"]), r["strategy"])


def swath_bound_s(world: str, area_m2: float, vehicles: int) -> float | None:
    limits = ENVIRONMENT_LIMITS.get(world)
    if limits is None:
        return None
    L = LIDAR_RANGE_M
    return max(0.0, area_m2 - math.pi * L ** 2) / (vehicles * 2 * L * limits["v_max_m_s"])


def change_pct(value: float, reference: float) -> float:
    return 100.0 * (value - reference) / reference


# --- the pre-registered statistics ------------------------------------------------------

def bootstrap_rng(name: str) -> np.random.Generator:
    """The fixed generator of one comparison, named "world|area|UAVs|baseline" (the best:
    "world|area|UAVs|best"; the mean over cells: "mean ratio to the best baseline|UAVs"), so
    its interval does not depend on which other cells the rows have."""
    return np.random.default_rng([BOOTSTRAP_SEED, zlib.crc32(name.encode())])


def paired_times(froshe_runs, other_runs) -> tuple[list[int], np.ndarray, np.ndarray]:
    """The seeds both have, and FroShe's and the other's times on them."""
    f = {r["seed"]: r["exploration_time_s"] for r in froshe_runs}
    o = {r["seed"]: r["exploration_time_s"] for r in other_runs}
    seeds = sorted(f.keys() & o.keys())
    return seeds, np.array([f[s] for s in seeds], dtype=float), np.array([o[s] for s in seeds], dtype=float)


def _interval(samples: np.ndarray) -> list[float]:
    lo, hi = np.quantile(samples, [(1 - CONFIDENCE) / 2, (1 + CONFIDENCE) / 2])
    return [float(lo), float(hi)]


def _resamples(rng: np.random.Generator, n: int, resamples: int) -> np.ndarray:
    return rng.integers(0, n, size=(resamples, n))


def bootstrap_ratio_to_best(froshe: np.ndarray, others: np.ndarray, rng: np.random.Generator,
                            resamples: int = BOOTSTRAP_RESAMPLES) -> np.ndarray:
    """mean_F / min over the others of their mean, per resample of the paired seeds.
    froshe: (n,), others: (k, n), columns the same seeds."""
    idx = _resamples(rng, len(froshe), resamples)
    return froshe[idx].mean(axis=1) / others[:, idx].mean(axis=2).min(axis=0)


def paired_change_interval(froshe, other, rng: np.random.Generator,
                           resamples: int = BOOTSTRAP_RESAMPLES) -> list[float] | None:
    """The bootstrap interval of (mean_F − mean_B) / mean_B in %, or None for too few pairs."""
    froshe, other = np.asarray(froshe, dtype=float), np.asarray(other, dtype=float)
    if len(froshe) < MIN_PAIRS:
        return None
    return _interval(100.0 * (bootstrap_ratio_to_best(froshe, other[None, :], rng, resamples) - 1.0))


def wilcoxon_p(froshe, other) -> float | None:
    """Two-sided Wilcoxon signed-rank p on the paired differences; None for fewer than
    MIN_PAIRS pairs or no difference at all."""
    from scipy.stats import wilcoxon

    d = np.asarray(froshe, dtype=float) - np.asarray(other, dtype=float)
    if len(d) < MIN_PAIRS or not np.any(d != 0):
        return None
    return float(wilcoxon(d).pvalue)


def _comparison(role: str, against: str, seeds, f, o, rng_name: str) -> dict:
    have = len(seeds) > 0
    return {"against": against, "role": role, "seeds": list(seeds), "pairs": len(seeds),
            "froshe_mean_s": float(f.mean()) if have else None,
            "other_mean_s": float(o.mean()) if have else None,
            "change_pct": change_pct(float(f.mean()), float(o.mean())) if have else None,
            "interval_pct": paired_change_interval(f, o, bootstrap_rng(rng_name)),
            "wilcoxon_p": wilcoxon_p(f, o), "flown": True}


def headline(groups: dict[tuple, list[dict]]) -> dict | None:
    """The pre-registered comparison (PRE_REGISTRATION) from the valid rows by cell."""
    per_n: dict[int, list[dict]] = {}
    for (w, a, n, s), froshe in groups.items():
        if s != "froshe":
            continue
        flown = [b for b in HEADLINE_BASELINES if groups.get((w, a, n, b))]
        if not flown:
            continue
        name = f"{w}|{a:g}|{n}"
        comparisons = []
        for b in HEADLINE_BASELINES + EXTRA_BASELINES:
            if not groups.get((w, a, n, b)):
                comparisons.append({"against": b, "role": "extra" if b in EXTRA_BASELINES else "baseline",
                                    "flown": False})
                continue
            seeds, f, o = paired_times(froshe, groups[(w, a, n, b)])
            comparisons.append(_comparison("extra" if b in EXTRA_BASELINES else "baseline", b,
                                           seeds, f, o, f"{name}|{b}"))
        # the best of the baselines flown, on the seeds FroShe and every one of them have
        times = {b: {r["seed"]: r["exploration_time_s"] for r in groups[(w, a, n, b)]} for b in flown}
        f_by = {r["seed"]: r["exploration_time_s"] for r in froshe}
        common = sorted(set(f_by).intersection(*(t.keys() for t in times.values())))
        f = np.array([f_by[s] for s in common], dtype=float)
        others = np.array([[times[b][s] for s in common] for b in flown],
                          dtype=float).reshape(len(flown), len(common))
        cell = {"world": w, "area_m2": a, "vehicles": n, "best_of": flown,
                "not_flown": [b for b in HEADLINE_BASELINES if b not in flown], "common_seeds": common}
        if common:
            means = others.mean(axis=1)
            best = flown[int(np.argmin(means))]
            o = others[flown.index(best)]
            ratio = float(f.mean() / means.min())
            interval = (_interval(100.0 * (bootstrap_ratio_to_best(f, others, bootstrap_rng(f"{name}|best")) - 1.0))
                        if len(common) >= MIN_PAIRS else None)
            comparisons.insert(len(HEADLINE_BASELINES), {
                "against": best, "role": "best", "seeds": common, "pairs": len(common),
                "froshe_mean_s": float(f.mean()), "other_mean_s": float(o.mean()),
                "change_pct": 100.0 * (ratio - 1.0), "interval_pct": interval,
                "wilcoxon_p": wilcoxon_p(f, o), "flown": True})
            cell.update(best=best, ratio_to_best=ratio, _f=f, _others=others)
        else:
            cell.update(best=None, ratio_to_best=None)
        cell["comparisons"] = comparisons
        per_n.setdefault(n, []).append(cell)
    if not per_n:
        return None
    out = []
    for n in sorted(per_n, key=lambda n: (n != PAPER_VEHICLES, -n)):    # the paper's case first
        cs = per_n[n]
        counted = [c for c in cs if c["ratio_to_best"] is not None]
        summary = {"vehicles": n, "cells": cs, "cells_counted": len(counted),
                   "mean_ratio_to_best": statistics.fmean(c["ratio_to_best"] for c in counted) if counted else None,
                   "interval": None, "verdict": None}
        if counted and all(len(c["common_seeds"]) >= MIN_PAIRS for c in counted):
            rng = bootstrap_rng(f"mean ratio to the best baseline|{n}")
            summary["interval"] = _interval(np.mean([bootstrap_ratio_to_best(c["_f"], c["_others"], rng)
                                                     for c in counted], axis=0))
        if n == PAPER_VEHICLES and summary["interval"] is not None:
            lo, hi = summary["interval"]
            summary["verdict"] = ("supported" if hi <= PAPER_CLAIM_RATIO else
                                  "contradicted" if lo > PAPER_CLAIM_RATIO else "undecided")
        for c in cs:
            c.pop("_f", None), c.pop("_others", None)
        out.append(summary)
    return {"pre_registration": PRE_REGISTRATION, "baselines": list(HEADLINE_BASELINES),
            "extra": list(EXTRA_BASELINES), "paper_claim_ratio": PAPER_CLAIM_RATIO,
            "paper_vehicles": PAPER_VEHICLES, "groups": out}


# --- the tables -------------------------------------------------------------------------

def summarise(rows) -> dict:
    """Every number of the table (and of the box labels), from the rows alone."""
    rows = list(rows)
    valid, invalid, interrupted = split_rows(rows)
    groups = cells(valid)
    excluded: dict[tuple, int] = {}
    for r, _ in invalid:
        excluded[_cell_key(r)] = excluded.get(_cell_key(r), 0) + 1
    order = {s: i for i, s in enumerate(strategy_order(r["strategy"] for r, _ in invalid))}
    out = []
    for key in _sorted_cells({**{k: [] for k in excluded}, **groups}):
        (w, a, n, s), runs = key, groups.get(key, [])
        times = [r["exploration_time_s"] for r in runs]
        t_star = swath_bound_s(w, a, n)
        mean = statistics.fmean(times) if times else None
        out.append({"world": w, "area_m2": a, "vehicles": n, "strategy": s, "runs": len(runs),
                    "invalid": excluded.get(key, 0),
                    "completed": sum(bool(r["completed"]) for r in runs), "seeds": [r["seed"] for r in runs],
                    "mean_s": mean, "std_s": statistics.stdev(times) if len(times) > 1 else None,
                    "median_s": statistics.median(times) if times else None,
                    "swath_bound_s": t_star,
                    "ratio_to_swath_bound": mean / t_star if t_star and mean is not None else None,
                    "how": how_the_time_went(runs)})
    return {"cells": out, "headline": headline(groups),
            "invalid": [{**{k: r.get(k) for k in ("world", "shape", "area_m2", "vehicles", "strategy", "seed")},
                         "reason": reason} for r, reason in
                        sorted(invalid, key=lambda x: (*_cell_key(x[0])[:3], order.get(x[0]["strategy"]),
                                                       x[0]["seed"]))],
            "interrupted": interrupted,
            "participation_not_recorded": sum(not participation_recorded(r) for r in valid),
            "safety": safety([r for r in rows if not r.get("interrupted")], {id(r) for r, _ in invalid})}


def how_the_time_went(runs) -> dict:
    """Means over a cell's valid runs of what explains its time: metres flown while
    exploring per m² explored (all vehicles), the share of exploring time a vehicle spent
    farther than the LiDAR's range from every frontier, the map overlap (cells mapped, summed
    over vehicles, over cells mapped by any: 1 = no two mapped the same cell) and target
    reversals per vehicle-minute (a new target more than 90° off the way to the old one).
    None where the rows predate a field."""
    def mean(values):
        values = [v for v in values if v is not None]
        return statistics.fmean(values) if values else None

    def per_run(r, f):
        figs = r.get("vehicle_figures")
        return f(r, figs) if figs and all(x.get("explore_s") and "far_from_frontier_s" in x and
                                          "explore_path_m" in x for x in figs) else None
    return {
        "path_per_m2": mean(per_run(r, lambda r, figs: sum(x["explore_path_m"] for x in figs)
                                    / (r["explored_fraction"] * r["area_m2"])) for r in runs),
        "far_share": mean(per_run(r, lambda r, figs: sum(x["far_from_frontier_s"] for x in figs)
                                  / sum(x["explore_s"] for x in figs)) for r in runs),
        "overlap": mean(r.get("map_redundancy") for r in runs),
        "reversals_per_min": mean(per_run(r, lambda r, figs: sum(r["target_reversals"])
                                          / (sum(x["explore_s"] for x in figs) / 60.0))
                                  if "target_reversals" in r else None for r in runs)}


def how_markdown(cells_: list[dict]) -> list[str]:
    rows = [c for c in cells_ if c["runs"] and any(v is not None for v in c["how"].values())]
    if not rows:
        return []
    lines = ["", "## How the time went", "",
             "Means over each cell's valid runs: metres flown exploring per m² explored; share of the "
             "exploring time spent farther than the LiDAR's range from every frontier; map overlap "
             "(1: no two vehicles mapped the same cell); target reversals per vehicle-minute "
             "(– where the rows predate the field).", "",
             "| world | area m² | UAVs | strategy | path m / m² | far from frontiers | overlap | reversals / min |",
             "|---|---:|---:|---|---:|---:|---:|---:|"]
    for c in rows:
        h = c["how"]
        lines.append(f"| {c['world']} | {c['area_m2']:g} | {c['vehicles']} | {c['strategy']} | "
                     f"{_f(h['path_per_m2'], '.3f')} | {_f(None if h['far_share'] is None else 100 * h['far_share'], '.0f', ' %')} | "
                     f"{_f(h['overlap'], '.2f')} | {_f(h['reversals_per_min'], '.2f')} |")
    return lines


def safety(rows, invalid_ids=frozenset()) -> dict:
    """The simulation's truth over every run flown, the invalid ones included (a contact
    counts wherever it happened; an invalid run does not count as completed): contacts, the
    closest trunk and whose run it was, fence and altitude excursions, geofence breaches, how
    the vehicles ended, and the lowest coverage of the reachable free area. Rows from before a
    field existed lack it (`recorded` says how many have each)."""
    rows = list(rows)

    def have(key):
        return [r for r in rows if r.get(key) is not None]
    near = min(have("min_clearance_m"), key=lambda r: r["min_clearance_m"], default=None)
    return {"runs": len(rows), "invalid": sum(id(r) in invalid_ids for r in rows),
            "completed": sum(bool(r["completed"]) and id(r) not in invalid_ids for r in rows),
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


def _f(x, spec: str = ".1f", suffix: str = "") -> str:
    return "–" if x is None else f"{x:{spec}}{suffix}"


def _p(p: float | None) -> str:
    return "–" if p is None else (f"{p:.3f}" if p >= 0.001 else f"{p:.1e}")


def _interval_text(iv, spec: str = "+.1f", suffix: str = " %") -> str:
    return "–" if iv is None else f"[{iv[0]:{spec}}, {iv[1]:{spec}}]{suffix}"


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
            "Over every run flown, the invalid ones included; an invalid run does not count as completed.", "",
            "| | |", "|---|---|",
            f"| runs completed | {sf['completed']} of {n} |",
            f"| invalid runs (a vehicle took no part; not counted above) | {sf['invalid']} |",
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


def invalid_markdown(summary: dict) -> list[str]:
    lines = ["", "## Invalid runs (not counted)", ""]
    bad = summary["invalid"]
    unchecked = summary["participation_not_recorded"]
    note = (f" {unchecked} counted rows predate the per-vehicle figures: whether each of their vehicles took part "
            "is not recorded (only their path lengths are checked, where they have them)." if unchecked else "")
    if not bad:
        return lines + [("None found." if unchecked else "None: in every row each vehicle took part.") + note]
    lines += [f"{len(bad)} rows in which a vehicle took no part: runs with fewer UAVs than their cell, left out of "
              "every table and figure above and below (not of the safety figures)." + note, "",
              "| world | area m² | UAVs | strategy | seed | reason |", "|---|---:|---:|---|---:|---|"]
    for r in bad:
        shape = r.get("shape") or "square"
        lines.append(f"| {r['world']}{'' if shape == 'square' else ' ' + shape} | {r['area_m2']:g} | {r['vehicles']} | "
                     f"{r['strategy']} | {r['seed']} | {r['reason']} |")
    return lines


def headline_markdown(h: dict | None) -> list[str]:
    lines = ["", "## Headline: FroShe against the paper's baselines (pre-registered)", "",
             *PRE_REGISTRATION.splitlines()]
    if h is None:
        return lines + ["", "No cell with FroShe and one of the paper's baselines in these rows."]
    if PAPER_VEHICLES not in [g["vehicles"] for g in h["groups"]]:
        lines += ["", f"These rows have no {PAPER_VEHICLES}-UAV cells: the paper's claim is not tested here."]
    for g in h["groups"]:
        n = g["vehicles"]
        lines += ["", f"### {n} UAV{'s' * (n != 1)}", "",
                  "Means over the paired seeds (they differ from the table above's where a strategy lacks a seed). "
                  "Negative: FroShe faster.", "",
                  "| world | area m² | against | seeds paired | FroShe mean s | its mean s | FroShe vs it "
                  f"| {100 * CONFIDENCE:g} % interval | Wilcoxon p |",
                  "|---|---:|---|---:|---:|---:|---:|---:|---:|"]
        for c in g["cells"]:
            for cmp in c["comparisons"]:
                label = {"baseline": cmp["against"],
                         "best": f"**best: {cmp['against']}**"
                         + (f" (of {', '.join(c['best_of'])})" if c["not_flown"] else ""),
                         "extra": f"*{cmp['against']} (extra, not in the headline)*"}[cmp["role"]]
                if not cmp["flown"]:
                    lines.append(f"| {c['world']} | {c['area_m2']:g} | {label} | not flown | | | | | |")
                    continue
                lines.append(f"| {c['world']} | {c['area_m2']:g} | {label} | {cmp['pairs']} | "
                             f"{_f(cmp['froshe_mean_s'])} | {_f(cmp['other_mean_s'])} | "
                             f"{_f(cmp['change_pct'], '+.1f', ' %')} | {_interval_text(cmp['interval_pct'])} | "
                             f"{_p(cmp['wilcoxon_p'])} |")
        short = [c for c in g["cells"] if c["not_flown"]]
        missing = {b: sum(b in c["not_flown"] for c in short) for b in HEADLINE_BASELINES}
        flown_note = ("" if not short else " Best of the baselines flown: " + ", ".join(
            f"{b} not flown in {k} of {len(g['cells'])} cells" for b, k in missing.items() if k) + ".")
        claim = (f" The paper's claim at {PAPER_VEHICLES} UAVs: ≤ {PAPER_CLAIM_RATIO:.2f}: "
                 f"**{g['verdict'] or 'not testable (too few seeds)'}**." if n == PAPER_VEHICLES else
                 f" (The paper's claim is for {PAPER_VEHICLES} UAVs.)")
        lines += ["", f"**Mean over {g['cells_counted']} cell{'s' * (g['cells_counted'] != 1)} of FroShe's mean / the "
                      f"best baseline's mean, {n} UAV{'s' * (n != 1)}: {_f(g['mean_ratio_to_best'], '.3f')}, "
                      f"{100 * CONFIDENCE:g} % interval {_interval_text(g['interval'], '.3f', '')}.**" + claim + flown_note]
    return lines


def markdown(summary: dict, versions: dict[str, int]) -> str:
    cs = summary["cells"]
    counted = sum(c["runs"] for c in cs)
    invalid = len(summary["invalid"])
    capped = sum(c["runs"] - c["completed"] for c in cs)
    lines = ["# Exploration time (simulated seconds), `froshe bench paper`", "",
             f"{counted + invalid} runs; software "
             + ", ".join(f"`{v}` ({k} rows)" for v, k in sorted(versions.items()))
             + f". {invalid} invalid (a vehicle took no part; listed below), not counted: {counted} runs counted"
             + (f" ({summary['interrupted']} interrupted rows ignored: not results)" if summary["interrupted"] else "")
             + f". Runs that missed the explored target count at the time cap ({capped} of them).",
             f"T* = (A − πL²)/(n·2L·v_max), L = {LIDAR_RANGE_M:g} m, v_max = "
             + ", ".join(f"{w} {lim['v_max_m_s']:g} m/s" for w, lim in ENVIRONMENT_LIMITS.items())
             + "; T/T* = mean / T*. runs: the valid runs counted; invalid: the rows of the cell left out.", "",
             "| world | area m² | UAVs | strategy | runs | invalid | completed | mean ± std s | median s "
             "| T* s | T/T* |", "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for c in cs:
        mean_std = "–" if c["mean_s"] is None else f"{c['mean_s']:.1f} ± {_f(c['std_s'])}"
        lines.append(f"| {c['world']} | {c['area_m2']:g} | {c['vehicles']} | {c['strategy']} | {c['runs']} | "
                     f"{c['invalid']} | {c['completed']} | {mean_std} | {_f(c['median_s'])} | "
                     f"{_f(c['swath_bound_s'])} | {_f(c['ratio_to_swath_bound'], '.2f')} |")
    lines += invalid_markdown(summary) + headline_markdown(summary["headline"]) + how_markdown(cs) \
        + safety_markdown(summary["safety"])
    return "\n".join(lines) + "\n"


def headline_line(h: dict | None) -> str | None:
    """One line for the console: the mean ratio to the best baseline of the paper's case."""
    if h is None:
        return None
    g = h["groups"][0]
    n = g["vehicles"]
    flown = [b for b in h["baselines"] if any(b in c["best_of"] for c in g["cells"])]
    return (f"FroShe, {n} UAV(s), mean over {g['cells_counted']} cells of its mean / the best of "
            f"{', '.join(flown)}{' (of the three, those flown)' if flown != h['baselines'] else ''}: "
            f"{_f(g['mean_ratio_to_best'], '.3f')} "
            f"({100 * CONFIDENCE:g} % interval {_interval_text(g['interval'], '.3f', '')}); "
            f"the paper's claim at {PAPER_VEHICLES} UAVs: <= {PAPER_CLAIM_RATIO:.2f}"
            + (f" ({g['verdict']})" if g["verdict"] else ""))


def console_table(summary: dict) -> str:
    """The short table printed at the end of a grid: median time and runs per cell."""
    lines = [f"{'world':7s} {'area':>6s} {'UAVs':>4s} {'strategy':9s} {'median s':>9s} {'runs':>5s} {'done':>5s} "
             f"{'invalid':>7s}"]
    for c in summary["cells"]:
        lines.append(f"{c['world']:7s} {c['area_m2']:6.0f} {c['vehicles']:4d} {c['strategy']:9s} "
                     f"{_f(c['median_s'], '9.1f') if c['median_s'] is not None else '–':>9s} {c['runs']:5d} "
                     f"{c['completed']:5d} {c['invalid']:7d}")
    return "\n".join(lines)
