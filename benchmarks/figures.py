"""The paper's figures, drawn from results rows alone.

- boxes: exploration time per world × area panel, boxes per number of UAVs and strategy,
  each baseline's box labelled with its mean's change against FroShe's (Fig. 6's layout);
- coverage: explored area against time in the 6400 m² forest (else the largest world the
  rows have), FroShe against FAME (the paper's figure) and the best baseline when that is
  another, a panel per number of UAVs: mean of the
  seeds, with the band between the slowest and the fastest;
- rate monitor: E, ΔE, FMA and SMA of one FroShe UAV, the monitor's decisions (black: d_t
  changed, yellow: unchanged), d_t and the UAV's collecting/herding spells (the paper's Fig. 5).

Rows a vehicle of which took no part (`benchmarks.results.invalid_reason`) and rows of
interrupted runs are left out of every figure.

Each `draw_*` returns the matplotlib Figure with a gid on every artist that carries a
number, so a test can read back what was drawn.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks.results import valid_rows
from benchmarks.table import cells, change_pct, strategy_order

COLOURS = {"froshe": "tab:green", "greedy": "tab:blue", "burgard": "tab:orange", "burgard2005": "tab:brown",
           "fame": "tab:purple"}
MODE_COLOURS = {"collecting": "tab:cyan", "herding": "tab:pink"}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def draw_boxplots(rows):
    plt = _plt()
    groups = cells(rows)                                     # the valid rows only
    worlds = sorted({k[0] for k in groups})
    areas = sorted({k[1] for k in groups})
    strategies = strategy_order(k[3] for k in groups)
    fig, axes = plt.subplots(len(worlds), len(areas), figsize=(4.6 * len(areas), 3.8 * len(worlds)),
                             squeeze=False)
    width = 0.8 / len(strategies)
    for ax, (w, a) in zip(axes.ravel(), [(w, a) for w in worlds for a in areas]):
        keys = [k for k in groups if k[:2] == (w, a)]
        if not keys:
            ax.set_visible(False)
            continue
        ns = sorted({k[2] for k in keys})
        for j, s in enumerate(strategies):
            for i, n in enumerate(ns):
                runs = groups.get((w, a, n, s))
                if not runs:
                    continue
                times = [r["exploration_time_s"] for r in runs]
                x = i + (j - (len(strategies) - 1) / 2) * width
                box = ax.boxplot([times], positions=[x], widths=0.9 * width, patch_artist=True,
                                 manage_ticks=False, medianprops={"color": "black"})
                box["boxes"][0].set_facecolor(COLOURS.get(s, "tab:gray"))
                box["medians"][0].set_gid(f"median|{w}|{a:g}|{n}|{s}")
                froshe = groups.get((w, a, n, "froshe"))
                if froshe and s != "froshe":
                    pct = change_pct(np.mean(times), np.mean([r["exploration_time_s"] for r in froshe]))
                    q1, q3 = np.percentile(times, [25, 75])
                    ax.text(x, (q1 + q3) / 2, f"{pct:+.0f}%", ha="center", va="center", fontsize=7,
                            fontweight="bold", color="darkgreen" if pct > 0 else "darkred",
                            bbox={"facecolor": "white", "alpha": 0.8, "pad": 1, "linewidth": 0},
                            gid=f"change|{w}|{a:g}|{n}|{s}")
        ax.set_xticks(range(len(ns)), [f"{n} UAV" for n in ns])
        ax.set_title(f"{w}, {a:g} m²"), ax.set_ylabel("exploration time [s]")
        ax.grid(True, axis="y", alpha=0.3)
    handles = [plt.Rectangle((0, 0), 1, 1, color=COLOURS.get(s, "tab:gray")) for s in strategies]
    fig.legend(handles, strategies, loc="upper center", ncol=len(strategies), frameon=False)
    fig.text(0.5, 0.005, "numbers: change of the mean time against FroShe's (green: slower than FroShe)",
             ha="center", fontsize=8)
    fig.tight_layout(rect=(0, 0.03, 1, 0.95))
    return fig


def coverage_cell(rows) -> tuple[str, float] | None:
    """The paper's 6400 m² forest, else the largest forest, else the largest world."""
    have = {(r["world"], float(r["area_m2"])) for r in valid_rows(rows) if r.get("coverage_curve")}
    if not have:
        return None
    return max(have, key=lambda wa: (wa == ("forest", 6400.0), wa[0] == "forest", wa[1]))


def mean_curve(runs, area_m2: float, step_s: float = 1.0):
    """Explored m² against time since exploration began, per run on one time grid (a run
    keeps its last value once it ended): the grid, the mean, the lowest and the highest."""
    curves = [np.asarray(r["coverage_curve"], dtype=float) for r in runs]
    end = max(c[-1, 0] - c[0, 0] for c in curves)
    t = np.arange(0.0, end + step_s, step_s)
    m2 = np.array([np.interp(t, c[:, 0] - c[0, 0], c[:, 1] * area_m2) for c in curves])
    return t, m2.mean(axis=0), m2.min(axis=0), m2.max(axis=0)


def draw_coverage(rows):
    plt = _plt()
    rows = valid_rows(rows)
    cell = coverage_cell(rows)
    w, a = cell
    groups = {k: v for k, v in cells(r for r in rows if r.get("coverage_curve")).items() if k[:2] == cell}
    ns = sorted({k[2] for k in groups})
    fig, axes = plt.subplots(1, len(ns), figsize=(max(7.0, 4.6 * len(ns)), 3.8), squeeze=False, sharey=True)
    for ax, n in zip(axes[0], ns):
        others = {k[3]: np.mean([r["exploration_time_s"] for r in v]) for k, v in groups.items()
                  if k[2] == n and k[3] != "froshe"}
        best = min(others, key=others.get) if others else None
        shown = [s for s in dict.fromkeys(("froshe", "fame", best)) if (w, a, n, s) in groups]
        for s in shown:                      # the paper's figure: FroShe and FAME; + the best
            t, mean, lo, hi = mean_curve(groups[(w, a, n, s)], a)
            colour = COLOURS.get(s, "tab:gray")
            ax.fill_between(t, lo, hi, color=colour, alpha=0.2, linewidth=0)
            ax.plot(t, mean, color=colour, gid=f"coverage|{n}|{s}",
                    label=f"{s} ({len(groups[(w, a, n, s)])} runs)" + (", best baseline" if s == best else ""))
        ax.axhline(a, color="gray", linestyle=":", linewidth=1)
        ax.set_title(f"{n} UAV"), ax.set_xlabel("time since exploration began [s]")
        ax.legend(fontsize=8, loc="lower right"), ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel("explored area [m²]")
    fig.suptitle(f"{w}, {a:g} m²: explored area, mean of the seeds (band: lowest to highest)", fontsize=10)
    fig.tight_layout()
    return fig


def monitor_run(rows) -> dict | None:
    """One FroShe UAV as the paper shows it: the single-UAV 6400 m² forest if the rows have
    it (else the fewest UAVs, a forest, the largest area), the run of median time."""
    runs = [r for r in valid_rows(rows) if r["strategy"] == "froshe" and r.get("rate_monitor")
            and r["rate_monitor"]["t_s"]]
    if not runs:
        return None
    cell = min({(r["vehicles"], r["world"] != "forest", -float(r["area_m2"]), r["world"]) for r in runs})
    same = sorted((r for r in runs if (r["vehicles"], r["world"] != "forest", -float(r["area_m2"]),
                                       r["world"]) == cell), key=lambda r: (r["exploration_time_s"], r["seed"]))
    return same[(len(same) - 1) // 2]


def draw_rate_monitor(row):
    plt = _plt()
    rm = row["rate_monitor"]
    t0 = row["coverage_curve"][0][0]
    t = np.asarray(rm["t_s"], dtype=float) - t0
    E = 100 * np.asarray(rm["E"], dtype=float)
    fig, (ax_e, ax_d, ax_m) = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True,
                                           gridspec_kw={"height_ratios": [2, 2, 1]})
    ax_e.plot(t, E, color="black", linewidth=1, gid="E")
    d_t = np.asarray(rm["d_t"], dtype=float)
    decided = np.array([d is not None for d in rm["decision"]])
    moved = decided & (d_t != np.concatenate([d_t[:1], d_t[:-1]]))     # raised or lowered
    kept = decided & ~moved                                            # kept, or already at a bound
    ax_e.scatter(t[moved], E[moved], s=12, color="black", zorder=3, gid="moved", label="d_t changed")
    ax_e.scatter(t[kept], E[kept], s=12, color="gold", zorder=3, gid="kept", label="d_t unchanged")
    ax_e.set_ylabel("E [%]"), ax_e.legend(fontsize=8, loc="lower right"), ax_e.grid(True, alpha=0.3)
    for name, style in (("dE", dict(color="gray", linewidth=0.8)), ("FMA", dict(color="tab:red")),
                        ("SMA", dict(color="tab:blue"))):
        ax_d.plot(t, 100 * np.asarray(rm[name], dtype=float), gid=name, label=name.replace("dE", "ΔE"), **style)
    ax_d.set_ylabel("per update [% of area]"), ax_d.legend(fontsize=8), ax_d.grid(True, alpha=0.3)
    ax_m.step(t, rm["d_t"], where="post", color="black", gid="d_t")
    switches = row["mode_switches"][0]
    ends = [s[0] for s in switches[1:]] + [t0 + t[-1]]
    for (start, mode), end in zip(switches, ends):
        ax_m.axvspan(start - t0, end - t0, color=MODE_COLOURS.get(mode, "lightgray"), alpha=0.35,
                     linewidth=0, gid=f"mode|{mode}")
    ax_m.legend([plt.Rectangle((0, 0), 1, 1, color=c, alpha=0.35) for c in MODE_COLOURS.values()],
                list(MODE_COLOURS), fontsize=8, loc="upper right", ncol=2)
    ax_m.set_ylabel("d_t [m]"), ax_m.set_xlabel("time since exploration began [s]")
    fig.suptitle(f"FroShe's exploration rate monitor: {row['world']} {row['area_m2']:g} m², "
                 f"{row['vehicles']} UAV (UAV 0's modes), seed {row['seed']}", fontsize=10)
    fig.tight_layout()
    return fig


def write_figures(rows, out: Path) -> list[str]:
    """Draw what the rows allow into `out`; one line per figure, written or why not."""
    plt = _plt()
    rows = valid_rows(rows)
    notes = []
    drawn = [("boxplots.png", draw_boxplots, rows if rows else None),
             ("coverage.png", draw_coverage, rows if coverage_cell(rows) else None),
             ("rate_monitor.png", draw_rate_monitor, monitor_run(rows))]
    for name, draw, data in drawn:
        if data is None:
            notes.append(f"{name}: not drawn (these rows have no "
                         + {"boxplots.png": "runs", "coverage.png": "coverage series",
                            "rate_monitor.png": "FroShe rate-monitor series"}[name] + ")")
            continue
        fig = draw(data)
        fig.savefig(Path(out) / name, dpi=100)
        plt.close(fig)
        notes.append(f"{name}: {Path(out) / name}")
    return notes
