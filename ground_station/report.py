"""Run record (JSON, written atomically), its outcome, summary table, coverage plot and map.

A record is written twice: at the start, marked `"status": "running"` (so what an earlier run
left in the folder never passes for this run's, even if this one is killed outright), and at
the end with what was measured, `completed`, `interrupted` and the `reason`.
"""
from __future__ import annotations

import json
import math
import numbers
import os
from pathlib import Path

STALE_OUTPUTS = ("record.json", "summary.txt", "map.png", "coverage.png", "live_map.png",
                 "replay.npz", "replay.gif", "replay.mp4", "vehicle*.tlog", "lidar*.tlog")


def write_json_atomic(path: Path, data) -> None:
    """Readers see the old file or the new one, never half of one (rename is atomic); the
    text is standard JSON (a NaN or infinity is written as null)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(_standard(data), indent=1, default=float))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def fresh_folder(path: Path) -> Path:
    """`path`, or `path-2`, `path-3` ... when it already holds a run (a record, even a running
    one): a run in a default folder never overwrites another. `begin_record` then claims it."""
    path = Path(path)
    candidate, k = path, 1
    while (candidate / "record.json").exists():
        k += 1
        candidate = path.with_name(f"{path.name}-{k}")
    return candidate


def _standard(data):
    if isinstance(data, dict):
        return {k: _standard(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [_standard(v) for v in data]
    if isinstance(data, numbers.Real) and not isinstance(data, numbers.Integral):
        return finite(float(data))
    return data


def begin_record(out: Path, header: dict) -> None:
    """Clear an earlier run's outputs from `out` and mark the record as this run's, running."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for pattern in STALE_OUTPUTS:
        for old in out.glob(pattern):
            old.unlink()
    write_json_atomic(out / "record.json", {**header, "status": "running", "completed": False,
                                            "reason": "running, or killed before it could finish"})


def conclude(record: dict, stop_reason: str | None, interrupted: bool, signal_name: str | None,
             target: float) -> dict:
    """Add `valid`, `completed`, `interrupted`, `status` and `reason` to a finished record:
    completed means the explored target was reached and every vehicle connected, explored,
    finished and landed (on the ground and disarmed, where the simulation knows). `valid`:
    every vehicle explored; a run in which some did and one never did is `invalid`, a run of
    a smaller fleet and never a result of this one. The reason also names every autopilot failsafe a vehicle met, and
    what its mission did about it."""
    f = record["fleet"]
    bad = problems(record, target, stop_reason)
    notes = [n for v in record["vehicles"] if (n := _failsafe_note(v))]
    took_part = [v.get("explored", True) for v in record["vehicles"]]
    record["valid"] = all(took_part)
    record["completed"] = not bad
    record["interrupted"] = interrupted
    # invalid: a smaller fleet explored; a run stopped before any vehicle explored is incomplete
    record["status"] = "completed" if not bad else "interrupted" if interrupted else \
        "invalid" if any(took_part) and not all(took_part) else "incomplete"
    record["reason"] = "; ".join((bad or [f"explored {100 * f['explored_fraction']:.1f} % in "
                                          f"{f['exploration_time_s']} s"]) + notes)
    if signal_name:
        record["signal"] = signal_name
    return record


def problems(record: dict, target: float = 0.99, stop_reason: str | None = None) -> list[str]:
    """What kept a run from completing, one line each (empty: completed): why it stopped, the
    target missed, and each vehicle that never connected, lost its link, did not finish, or
    ended in the air or armed (the simulation's truth, where the record has it)."""
    f = record["fleet"]
    out = [stop_reason] if stop_reason else []
    if f["exploration_time_s"] is None:
        out.append(f"explored {100 * f['explored_fraction']:.1f} %, short of the {100 * target:.0f} % target")
    for v in record["vehicles"]:
        i, state, end = v["vehicle"], v["final_state"], _end_of(v)
        if v.get("link") == "waiting":
            what = "never connected"
        elif not v.get("explored", True):
            what = f"took no part in the exploration ({v.get('outcome') or 'ended in ' + state})"
        elif state == "link_lost":
            what = "link lost (left to its failsafe)"
        elif state != "done" or end:
            what = v.get("outcome") or f"ended in {state}"
        else:
            continue
        out.append(f"vehicle {i} {what}" + (f", ended {end}" if end else ""))
    return out


def _end_of(v: dict) -> str:
    """'in the air, armed', 'on the ground, armed', 'in the air, disarmed'; '' when landed
    and disarmed, or when the record has no truth (a real vehicle)."""
    if "landed_at_end" not in v or (v["landed_at_end"] and not v["armed_at_end"]):
        return ""
    return f"{'on the ground' if v['landed_at_end'] else 'in the air'}, {'armed' if v['armed_at_end'] else 'disarmed'}"


def _failsafe_note(v: dict) -> str | None:
    """'vehicle 0: 3 autopilot failsafes (AUTO.LOITER: 'Geofence violated') -> recover, recover,
    land; <its outcome>', or None when the autopilot never took a vehicle over."""
    fs = v.get("failsafes") or []
    if not fs:
        return None
    causes = ", ".join(dict.fromkeys(f"{mode}: {warning!r}" if warning else mode for _, mode, warning, _ in fs))
    return (f"vehicle {v['vehicle']}: {len(fs)} autopilot failsafe{'s' * (len(fs) > 1)} ({causes}) -> "
            f"{', '.join(f[3] for f in fs)}; {v.get('outcome') or v['final_state']}")


def finite(x: float) -> float | None:
    """JSON has no inf/NaN: None stands for 'none measured' (e.g. no trunk ever near)."""
    return x if math.isfinite(x) else None


def vehicle_entries(missions, mode_time, role_switches: dict | None = None,
                    mode_switches: list | None = None, figures: list | None = None) -> list[dict]:
    """The per-vehicle part of a run record, from each mission's own record; `role_switches`
    (strategies with roles, FAME) adds a count per vehicle, other records stay as they were;
    `mode_switches`, each vehicle's (time, new mode) from the strategy (FroShe); `figures`,
    where each vehicle's exploring time went (the coordinator's VehicleFigures)."""
    out = []
    for i, m in enumerate(missions):
        r = m.finalize_record()
        out.append({"vehicle": i, "path_length_m": round(r.path_length_m, 2),
                    "mode_time_s": {k: round(v, 1) for k, v in mode_time[i].items()},
                    "setpoints": r.setpoints, "scans": r.scans, "transitions": r.transitions,
                    "final_state": m.state.value, "outcome": r.outcome, "failsafes": r.failsafes,
                    "explored": any(to == "explore" for _, _, to, _ in r.transitions),
                    "target_reversals": r.target_reversals,
                    "link": m.link_state(m.link.now_s())})
        if figures is not None:
            out[-1]["figures"] = figures[i].as_dict(r.explore_path_m)
        if r.goals:
            out[-1]["goals"] = r.goals
        if r.pilot:
            out[-1]["pilot"] = {**r.pilot, "withheld": m.link.withheld}
        if role_switches and i in role_switches:
            out[-1]["role_switches"] = int(role_switches[i])
        if mode_switches and mode_switches[i]:
            out[-1]["mode_switches"] = mode_switches[i]
    return out


def summary_table(record: dict) -> str:
    """The run in a few lines; every column is explained in the README ("Reading the summary")."""
    froshe = any(k in v["mode_time_s"] for v in record["vehicles"]     # FroShe's tasks; the others'
                 for k in ("collecting", "herding"))                   # have none (FAME: roles)
    lines = [f"{'vehicle':>7} {'path m':>8} {'collect s':>9} {'herd s':>7} {'sent':>6} {'clamped':>7} "
             f"{'refused':>7} {'held':>6} {'final state':>12}"]
    for v in record["vehicles"]:
        mt = v["mode_time_s"]
        sp = v["setpoints"]
        collect, herd = (f"{mt.get('collecting', 0):.0f}", f"{mt.get('herding', 0):.0f}") if froshe else ("-", "-")
        lines.append(f"{v['vehicle']:>7} {v['path_length_m']:>8.1f} {collect:>9} "
                     f"{herd:>7} {sp.get('sent', 0):>6} {sp.get('clamped', 0):>7} "
                     f"{sp.get('refused', 0):>7} {sp.get('rate_limited', 0):>6} {v['final_state']:>12}")
    f = record["fleet"]
    t = record.get("truth", {})
    done = f"in {f['exploration_time_s']} s" if f["exploration_time_s"] is not None else "(target not reached)"
    speed = f", {f['real_time_factor']:.1f} x real time" if f.get("real_time_factor") else ""
    lines.append(f"fleet: explored {100 * f['explored_fraction']:.1f} % {done} "
                 f"(simulated {f['sim_time_s']:.0f} s in all{speed})")
    if t:
        clearance = t["min_trunk_clearance_m"]          # None in a written record: no trunk near
        clearance = "no trunks" if clearance is None or not math.isfinite(clearance) else f"{clearance:.2f} m"
        lines.append(f"truth: coverage {100 * t['coverage_reachable']:.1f} % of reachable free area | "
                     f"min trunk clearance {clearance} | collisions "
                     f"{t['collisions']} | altitude excursions {t['altitude_excursions']} | "
                     f"fence excursion {t['max_fence_excursion_m']:.2f} m | geofence breaches "
                     f"{t.get('geofence_breaches', 0)}")
    for v in record["vehicles"]:
        end = _end_of(v)
        lines.append(f"vehicle {v['vehicle']}: {v.get('outcome') or v['final_state']}"
                     + ("" if "landed_at_end" not in v else f" -- {end.upper() if end else 'landed, disarmed'}"))
    if "completed" in record:
        lines.append(f"result: {'completed' if record['completed'] else record['status'].upper()} - "
                     f"{record['reason']}")
    return "\n".join(lines)


def run_title(run: dict, fleet: dict) -> str:
    """Two lines naming the run and its result, for every picture of it."""
    area = f" {run['area_m2']:g} m²" if run.get("area_m2") else ""
    n = run["vehicles"]
    head = f"{run['world']}{area} · {run['strategy']} · {n} UAV{'s' if n != 1 else ''} · seed {run['seed']}"
    t = fleet.get("exploration_time_s")
    done = f"explored in {t:.1f} s (simulated)" if t is not None else "exploration not complete"
    return f"{head}\n{100 * fleet['explored_fraction']:.1f} % of the area known · {done}"


def render_run_map(frame, path: Path, run: dict, fleet: dict, trees=None, tracks=(), vehicles=()) -> None:
    """`map.png`: drawn by the run and, from its replay alone, by `froshe replay`."""
    from missions.map_picture import render_map
    render_map(frame, path, trees=trees, tracks=tracks, vehicles=vehicles, title=run_title(run, fleet))


def plot_coverage(curve, path: Path, title: str = "", target: float | None = None,
                  completed_after_s: float | None = None) -> None:
    """Known fraction of the area against time since exploring began; the target as a line and
    the moment the ground station declared exploration complete."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.2))
    if curve:
        t, e = zip(*curve)
        t0 = t[0]
        ax.plot([x - t0 for x in t], [100 * x for x in e], label="explored (shared map)")
    if target is not None:
        ax.axhline(100 * target, color="tab:red", ls="--", lw=1, label=f"target {100 * target:g} %")
    if completed_after_s is not None:
        ax.axvline(completed_after_s, color="tab:green", ls=":", lw=1.5,
                   label=f"complete after {completed_after_s:.1f} s")
    ax.set_xlabel("simulated time since exploring began [s]"), ax.set_ylabel("explored [%]")
    ax.set_ylim(0, 101)
    ax.set_title(title or "coverage vs time", fontsize=10), ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:                 # a run that never explored has none
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
