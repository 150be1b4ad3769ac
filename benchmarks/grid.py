"""One run of the paper's grid: its configuration, the software it ran on, its results row.

A configuration is everything `froshe explore` needs to repeat the run bit for bit; its
canonical JSON is the run's identity, so a resumed grid knows which runs are done. Rows are
flat JSON: the configuration, the version, the outcome, the series the figures need, and
under "wall" what the host measured (the only part that differs between two runs of it).
"""
from __future__ import annotations

import functools
import hashlib
import itertools
import json
import signal
import socket
import subprocess
import tempfile
from importlib import metadata
from pathlib import Path

CONFIG_FIELDS = ("world", "area_m2", "vehicles", "strategy", "seed", "time_cap_s",
                 "strategy_params", "explored_target", "airframes", "shape", "frontier_hz",
                 "frontier_latency_s", "executor")
# rows written before a field existed
FIELD_DEFAULTS = {"shape": "square", "frontier_hz": None, "frontier_latency_s": 0.0,
                  "executor": "carrot"}


def grid_configs(worlds, areas, vehicles, strategies, seeds, time_cap_s: float,
                 params: dict[str, dict[str, float]], explored_target: float = 0.99,
                 airframes=("x500",), shapes=("square",), frontier_hz: float | None = None,
                 frontier_latency_s: float = 0.0, executor: str = "carrot") -> list[dict]:
    """Every combination, in grid order (world, shape, area, UAVs, strategy, seed); the
    frontier processor's rate and latency the same for every strategy."""
    return [{"world": w, "area_m2": float(a), "vehicles": int(n), "strategy": s, "seed": int(seed),
             "time_cap_s": float(time_cap_s), "strategy_params": dict(sorted(params.get(s, {}).items())),
             "explored_target": float(explored_target), "airframes": list(airframes), "shape": shape,
             "frontier_hz": frontier_hz, "frontier_latency_s": float(frontier_latency_s),
             "executor": executor}
            for w, shape, a, n, s, seed in itertools.product(worlds, shapes, areas, vehicles,
                                                             strategies, seeds)]


def expected_cost(config: dict) -> float:
    """A run's wall time relative to the others: ~ A^1.5 / v_max^0.6, fitted to the 162
    held-out runs of docs/results (within ~30 % per cell; the number of UAVs matters less).
    It orders the grid longest first (better packing on the workers) and weights the ETA."""
    from froshe_flight.harness.explore import ENVIRONMENT_LIMITS
    v = ENVIRONMENT_LIMITS.get(config["world"], ENVIRONMENT_LIMITS["forest"])["v_max_m_s"]
    return config["area_m2"] ** 1.5 / v ** 0.6


def run_key(row: dict) -> str:
    """The run's identity: its configuration as canonical JSON."""
    return json.dumps({k: row.get(k, FIELD_DEFAULTS.get(k)) for k in CONFIG_FIELDS}, sort_keys=True)


def label(row: dict) -> str:
    shape = row.get("shape", "square")
    return (f"{row['world']}{'' if shape == 'square' else '-' + shape}-{row['area_m2']:g}-"
            f"{row['vehicles']}UAV-{row['strategy']}-seed{row['seed']}"
            + "".join(f"-{k}={v if isinstance(v, str) else format(v, 'g')}"
                      for k, v in (row.get("strategy_params") or {}).items())
            + (f"-rf={row['frontier_hz']:g}Hz" if row.get("frontier_hz") else "")
            + (f"-latency={row['frontier_latency_s']:g}s" if row.get("frontier_latency_s") else "")
            + (f"-{row['executor']}" if row.get("executor", "carrot") != "carrot" else ""))


SOFTWARE = ("froshe_flight", "missions", "ground_station", "vehicle_models", "benchmarks", "pyproject.toml")


@functools.cache
def software_version() -> str:
    """`git describe` of the checkout this code runs from; uncommitted changes to the
    software (not to README or docs) add `-dirty-` and a hash of their diff, so two different
    edits are two versions. Cached: a process keeps the version it first saw."""
    root = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True,
                              check=True, timeout=30).stdout

    try:
        if Path(git("rev-parse", "--show-toplevel").strip()).resolve() != root:
            raise OSError("installed outside a checkout")      # e.g. a venv inside another repo
        version = git("describe", "--always", "--tags").strip()
        diff = git("diff", "HEAD", "--", *SOFTWARE)
        return version + (f"-dirty-{hashlib.sha1(diff.encode()).hexdigest()[:8]}" if diff else "")
    except (OSError, subprocess.SubprocessError):
        return f"froshe-flight {metadata.version('froshe-flight')} (not a git checkout)"


def explore_options(config: dict, out: Path):
    from froshe_flight.harness.explore import ExploreOptions
    return ExploreOptions(world=config["world"], shape=config.get("shape", "square"),
                          area_m2=config["area_m2"], vehicles=config["vehicles"],
                          strategy=config["strategy"], seed=config["seed"], out=Path(out),
                          time_cap_s=config["time_cap_s"], explored_target=config["explored_target"],
                          airframes=tuple(config["airframes"]), progress=False,
                          strategy_params=config["strategy_params"] or None,
                          frontier_hz=config.get("frontier_hz"),
                          frontier_latency_s=config.get("frontier_latency_s", 0.0),
                          executor=config.get("executor", "carrot"), ulog=False)


_stop_event = None                          # in a local worker process: the grid's stop request


def warm_up() -> str:
    """Import the run's code, then stamp the version: a worker's rows carry the version of
    the checkout when it started, the code it loaded, whatever is edited after."""
    import froshe_flight.harness.explore  # noqa: F401
    import missions.strategies.fame.strategy  # noqa: F401
    import missions.strategies.froshe.strategy  # noqa: F401
    return software_version()


def init_worker(stop_event) -> None:
    """Local workers leave Ctrl-C to the grid, which stops the runs in flight through the event."""
    global _stop_event
    _stop_event = stop_event
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    warm_up()


def run_one(config: dict) -> dict:
    """One `froshe explore` run of the grid (in a scratch folder), as its results row. Runs
    that do not reach the explored target within the cap count at the cap, as the paper did.
    A run stopped by the grid comes back with "interrupted": True; it is not a result."""
    from froshe_flight.harness.explore import run_explore

    with tempfile.TemporaryDirectory(prefix="froshe-bench-") as out:
        rec = run_explore(explore_options(config, Path(out)), log=lambda line: None,
                          stop=_stop_event.is_set if _stop_event is not None else None)
    fleet, truth = rec["fleet"], rec["truth"]
    t = fleet["exploration_time_s"]
    return {**{k: config[k] for k in CONFIG_FIELDS}, "version": software_version(),
            "exploration_time_s": t if t is not None else config["time_cap_s"],
            "completed": t is not None and rec.get("valid", True), "status": rec["status"],
            "reason": rec["reason"], "valid": rec.get("valid", True),
            "vehicles_explored": [v.get("explored", True) for v in rec["vehicles"]],
            "interrupted": rec["interrupted"], "coverage": truth["coverage_reachable"],
            "explored_fraction": fleet["explored_fraction"], "sim_time_s": fleet["sim_time_s"],
            "collisions": truth["collisions"],
            "min_clearance_m": truth["min_trunk_clearance_m"],                 # None: no trunks
            "fence_excursion_m": truth["max_fence_excursion_m"],
            "altitude_excursions": truth["altitude_excursions"],
            "geofence_breaches": truth.get("geofence_breaches", 0),
            "all_landed_disarmed": all(v["landed_at_end"] and not v["armed_at_end"] for v in rec["vehicles"]),
            "path_length_m": [v["path_length_m"] for v in rec["vehicles"]],
            "vehicle_figures": [v["figures"] for v in rec["vehicles"]],
            "target_reversals": [v["target_reversals"] for v in rec["vehicles"]],
            "map_redundancy": fleet["map_redundancy"],
            "coverage_curve": fleet["coverage_curve"],
            "mode_switches": [v.get("mode_switches", []) for v in rec["vehicles"]],
            "role_switches": [v.get("role_switches") for v in rec["vehicles"]],
            "rate_monitor": rec.get("strategy_trace", {}).get("rate_monitor"),
            "wall": {"wall_time_s": fleet["wall_time_s"], "real_time_factor": fleet["real_time_factor"],
                     "host": socket.gethostname()}}
