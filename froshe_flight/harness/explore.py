"""`froshe explore`: vehicles, emulated autopilots, missions and the ground station in one
process, in lockstep, MAVLink travelling as encoded bytes through in-memory links.

This module is the harness's composition root (with the CLI, the one place that sees both sides). It
builds the simulated fleet (froshe_flight), connects one mission per vehicle over MAVLink,
and measures simulation-only truth (collisions, true coverage) that no strategy ever sees.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from froshe_flight.sim.airframe import load_airframe
from froshe_flight.frames import GeoOrigin
from froshe_flight.mavlink.link import LinkKind
from froshe_flight.mavlink.transport import MemoryTransport
from froshe_flight.sitl import build_world_fleet
from froshe_flight.sim.world import check_spawns, clearances, resolve
from ground_station.coordinator import Coordinator
from ground_station.interrupt import StopRequest
from ground_station.operator import LivePage, OperatorConsole, WebOptions
from ground_station.progress import Progress
from ground_station.replay import FILE as REPLAY_FILE
from ground_station.report import (begin_record, conclude, finite, plot_coverage, render_run_map, run_title,
                                   summary_table, vehicle_entries, write_json_atomic)
from missions.area import distance_outside
from missions.link import LockstepLink
from missions.map_picture import render_live_map
from missions.mapping import truth_coverage, truth_reachable_free
from missions.mission import Mission, MissionConfig, State
from missions.strategies import make_strategy

ENVIRONMENT_LIMITS = {                     # paper, RESULTS/Setup: (v, a) horizontal; vertical
    "forest": dict(v_max_m_s=1.0, a_max_m_s2=1.0, v_z_m_s=1.0, obstacles=True),
    "grass": dict(v_max_m_s=4.0, a_max_m_s2=2.0, v_z_m_s=2.0, obstacles=False),
}
LAND_GRACE_S = 120.0                       # simulated s an interrupted run waits for landings


@dataclass
class ExploreOptions:
    world: str = "forest"
    area_m2: float = 1600
    shape: str = "square"                   # of a generated world: square, L, U, notched, random
    vehicles: int = 3
    strategy: str = "froshe"
    seed: int = 0
    out: Path = Path("out/explore")
    tlogs: bool = False
    ulog: bool = True                       # each vehicle's ULog under out/logs/vehicle<i>
    time_cap_s: float = 3600.0
    explored_target: float = 0.99
    altitude_m: float = 2.0
    progress: bool = True
    cut_link_of: int | None = None          # test hook: vehicle whose link dies ...
    cut_link_at_s: float = 0.0              # ... at this simulated time ...
    cut_link_for_s: float = math.inf        # ... for this long
    abort_at_s: float | None = None         # operator abort at this simulated time
    airframes: tuple = ("x500",)
    separate_scan_link: bool = False        # scans on a companion-LiDAR link, not the vehicle's
    strategy_params: dict | None = None     # FroShe parameter overrides / baseline settings
    on_step: Callable | None = None         # test hook: f(t, fleet, missions) at mission rate
    terminal: object = None                 # a text stream of typed operator commands
    web: WebOptions | None = None           # serve the live ground-station page
    pace: float | None = None               # cap the real-time factor (a person watching)
    frontier_hz: float | None = None        # frontier processor rate (None: the strategy's r_f, else 1 Hz)
    frontier_latency_s: float = 0.0         # ... and how late its frontiers reach the strategy
    executor: str = "carrot"                # how targets are flown: carrot, or goto (to rest at each)


def _limits(world_spec: str, world) -> dict:
    if world_spec in ENVIRONMENT_LIMITS:
        return ENVIRONMENT_LIMITS[world_spec]
    return ENVIRONMENT_LIMITS["forest" if len(world.trees) or world.obstacles else "grass"]


def _mission_config(opt: ExploreOptions, world, fleet) -> MissionConfig:
    """The environment's limits, and the largest rotor-tip radius of the fleet's airframes."""
    tips = max(unit.vehicle.airframe.tip_radius_m for unit in fleet.units)
    return MissionConfig(altitude_m=opt.altitude_m, tip_radius_m=tips, executor=opt.executor,
                         **_limits(opt.world, world))


def run_info(opt: ExploreOptions, world) -> dict:
    """What names a run: in its folder, its pictures' titles and its replay."""
    x, y = np.asarray(world.area, float).T
    area = 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))
    generated = opt.world if opt.shape == "square" else f"{opt.world}-{opt.shape}"
    return {"world": generated if opt.world in ENVIRONMENT_LIMITS else world.name,
            "area_m2": round(area, 1), "strategy": opt.strategy, "vehicles": opt.vehicles,
            "seed": opt.seed, "airframes": list(opt.airframes)}


def prepare_world(opt: ExploreOptions):
    """The world, checked for this fleet before anything flies (WorldError names the field)."""
    world = resolve(opt.world, opt.area_m2, opt.seed, opt.shape)
    reach = max(load_airframe(a).tip_radius_m for a in opt.airframes)
    check_spawns(world, opt.vehicles, reach, opt.world)
    return world


def run_explore(opt: ExploreOptions, log=print, stop=None, world=None) -> dict:
    """One run; SIGINT/SIGTERM (or `stop()`) lands the fleet and returns the record so far,
    marked interrupted. The record's `completed` and `reason` say how it ended. `world`:
    the one `prepare_world(opt)` gave, when the caller already checked it."""
    world = world or prepare_world(opt)
    out = Path(opt.out)
    page = LivePage(opt.web) if opt.web is not None else None    # a busy port: nothing touched yet
    try:
        begin_record(out, {"world": world.name, "strategy": opt.strategy, "seed": opt.seed,
                           "vehicle_count": opt.vehicles})
        with StopRequest(stop, "the caller asked to stop") as interrupt:
            return _run(opt, world, out, log, interrupt, page)
    finally:
        if page is not None:
            page.close()


def _run(opt: ExploreOptions, world, out: Path, log, interrupt: StopRequest, page: LivePage | None) -> dict:
    progress = Progress(opt.progress, log, opt.explored_target)
    log = progress.log
    fleet = build_world_fleet(world, opt.vehicles, airframes=opt.airframes, seed=opt.seed,
                              log_root=out / "logs" if opt.ulog else None)
    clock = fleet.clock
    origin = GeoOrigin(*world.home)
    area_latlon = world.area_geodetic()
    cfg = _mission_config(opt, world, fleet)
    missions, cut = [], {}
    for i, ap in enumerate(fleet.autopilots):
        ours, theirs = MemoryTransport.pair()
        ap.add_link(theirs, LinkKind.ONBOARD, "mission")
        link = LockstepLink(ours, clock, f"mission{i}")
        if opt.tlogs:
            link.start_tlog(out / f"vehicle{i}.tlog")
        scan = None
        if opt.separate_scan_link:
            lidar_side, ap_side = MemoryTransport.pair()
            ap.add_scan_link(ap_side, f"lidar{i}")
            scan = LockstepLink(lidar_side, clock, f"lidar{i}")
        missions.append(Mission(i, link, area_latlon, origin, cfg, scan_link=scan,
                                log=log if opt.progress else (lambda s: None),
                                obstacles_latlon=world.obstacles_geodetic()))
        cut[i] = ours
    strategy = make_strategy(opt.strategy, opt.vehicles, seed=opt.seed, explored_target=opt.explored_target,
                             speed_m_s=cfg.v_max_m_s, accel_m_s2=cfg.a_max_m_s2,
                             **(opt.strategy_params or {}))
    gs = Coordinator(missions, strategy, opt.frontier_hz, explored_target=opt.explored_target,
                     log=log if opt.progress else (lambda s: None),
                     frontier_latency_s=opt.frontier_latency_s)
    run = run_info(opt, world)
    console = OperatorConsole(gs, missions, run, page=page, pace=opt.pace, log=log, terminal=opt.terminal)
    fence = missions[0].geometry.fence                # the missions' own, in world coordinates
    truth = {"min_clearance": math.inf, "collisions": 0, "alt_exc": 0, "fence_exc": 0.0}
    tracks = [[] for _ in missions]
    mission_div = clock.divider(50, "mission rate")
    truth_div = clock.divider(10, "truth sampling")
    wall0 = time.perf_counter()
    spent = dict.fromkeys(("vehicles", "missions", "ground_station"), 0.0)   # wall s, for speed work
    next_live_map = 0.0
    aborted = False
    stop_reason, stopped_at = None, None
    radio = {}                                   # the cut vehicle's transport calls, while cut
    holding = console.holding()                  # changes only where the console or missions step
    while True:
        if holding and not interrupt():              # the operator has not pressed Start: time stands
            console.step(clock.time_s)
            holding = console.holding()
            time.sleep(0.05)
            continue
        w0 = time.perf_counter()
        fleet.sim.step()
        w1 = time.perf_counter()
        spent["vehicles"] += w1 - w0
        t = clock.time_s
        if clock.tick % mission_div == 0:
            if opt.cut_link_of is not None:
                quiet = opt.cut_link_at_s <= t < opt.cut_link_at_s + opt.cut_link_for_s
                link = cut[opt.cut_link_of]
                if quiet and not radio:                                 # the radio goes quiet ...
                    radio.update(send=link.send, receive=link.receive)
                    link.send, link.receive = (lambda data: None), (lambda: [])   # ... both ways
                    log(f"[test] {t:8.2f} s  link of vehicle {opt.cut_link_of} cut")
                elif radio and not quiet:                               # ... and comes back
                    link.send, link.receive = radio.pop("send"), radio.pop("receive")
                    log(f"[test] {t:8.2f} s  link of vehicle {opt.cut_link_of} back")
            if opt.on_step is not None:
                opt.on_step(t, fleet, missions)
            for m in missions:
                m.step()
            w2 = time.perf_counter()
            gs.step(t)
            spent["missions"] += w2 - w1
            spent["ground_station"] += time.perf_counter() - w2
            console.step(t)
            holding = console.holding()
            if console.aborted_all and not aborted:                     # the page's Abort all
                stop_reason, aborted = f"operator abort at {t:.0f} s", True
            if opt.abort_at_s is not None and t >= opt.abort_at_s and not aborted:
                log(f"[gs] {t:8.2f} s  operator abort")
                stop_reason = f"operator abort at {t:.0f} s"
                gs.abort_all(stop_reason)
                aborted = True
            if interrupt() and stopped_at is None:
                log(f"[gs] {t:8.2f} s  {interrupt.reason}: landing the vehicles (again to stop at once)")
                stop_reason, stopped_at = interrupt.reason, t
                gs.abort_all(stop_reason)
                aborted = True
        if clock.tick % truth_div == 0:
            _sample_truth(fleet, missions, world, fence, truth, tracks, cfg)
        # mission states change only at the mission rate (and an abort can come at any tick)
        if (aborted or clock.tick % mission_div == 0) and gs.finished(aborted) or interrupt.now:
            break
        if t >= opt.time_cap_s and not aborted:
            log(f"[gs] {t:8.2f} s  time cap reached")
            stop_reason = f"time cap {opt.time_cap_s:g} s reached"
            gs.abort_all(stop_reason)
            aborted = True
        if t >= opt.time_cap_s + 300 or (stopped_at is not None and t >= stopped_at + LAND_GRACE_S):
            break
        if opt.progress and clock.tick % mission_div == 0:
            progress.update(t, gs, missions)
            if t >= next_live_map:
                next_live_map = t + 30.0
                render_live_map(gs.shared, out / "live_map.png", frontiers=gs.frontiers,
                                vehicles=[m.position_map for m in missions if m.position_map])
    progress.close()
    wall = time.perf_counter() - wall0
    console.finish(clock.time_s)
    if interrupt.now:
        log(f"[gs] {clock.time_s:8.2f} s  stopped at once: the vehicles are left where they are")
    reachable = truth_reachable_free(gs.shared, world.trees, world.start)
    record = {
        "world": world.name, "strategy": opt.strategy, "vehicles": [], "seed": opt.seed,
        "fleet": {"exploration_time_s": None if gs.done_at is None or gs.started_at is None
                  else round(gs.done_at - gs.started_at, 2),
                  "explored_fraction": round(gs.shared.explored_fraction(), 4),
                  "sim_time_s": round(clock.time_s, 2), "wall_time_s": round(wall, 2),
                  "real_time_factor": round(clock.time_s / wall, 1),
                  "wall_by_part_s": {k: round(v, 2) for k, v in spent.items()}
                  | {"truth_and_pictures": round(wall - sum(spent.values()), 2)},
                  "coverage_curve": gs.coverage_curve, "map_delta_bytes": gs.delta_bytes,
                  "frontier_processor": gs.frontier_figures(),
                  "links_lost": sorted(gs.lost), "link_events": gs.link_events, "aborted": aborted,
                  "alerts": console.alerts, "operator_commands": console.commands},
        "truth": {"coverage_reachable": round(truth_coverage(gs.shared, reachable), 4),
                  "min_trunk_clearance_m": finite(round(truth["min_clearance"], 3)),
                  "collisions": truth["collisions"], "altitude_excursions": truth["alt_exc"],
                  "max_fence_excursion_m": round(truth["fence_exc"], 3),
                  "geofence_breaches": sum(ap.commander.geofence.breaches for ap in fleet.autopilots)},
    }
    record["vehicles"] = vehicle_entries(missions, gs.mode_time, gs.role_switches, gs.mode_switches, gs.figures)
    record["fleet"]["map_redundancy"] = gs.map_redundancy()
    if trace := gs.strategy.trace():                # what the strategy kept of its workings
        record["strategy_trace"] = trace
    for entry, unit in zip(record["vehicles"], fleet.units):      # simulation truth
        entry["armed_at_end"] = unit.autopilot.commander.armed
        entry["landed_at_end"] = unit.vehicle.dyn.height_agl_m() < 0.3
        entry["geofence_breaches"] = unit.autopilot.commander.geofence.breaches
    conclude(record, stop_reason, interrupt.source is not None, interrupt.signal_name, opt.explored_target)
    write_json_atomic(out / "record.json", record)
    console.save_replay(out / REPLAY_FILE, record, truth={"trees": world.trees, "tracks": tracks})
    console.close()
    render_run_map(console.view.map_frame(), out / "map.png", run, record["fleet"], trees=world.trees,
                   tracks=tracks, vehicles=[m.position_map for m in missions if m.position_map])
    plot_coverage(gs.coverage_curve, out / "coverage.png", run_title(run, record["fleet"]),
                  opt.explored_target, record["fleet"]["exploration_time_s"])
    fleet.close()
    for m in missions:
        m.close()
    (out / "summary.txt").write_text(summary_table(record) + "\n")
    return record


def _sample_truth(fleet, missions, world, fence, truth, tracks, cfg) -> None:
    airborne = []
    for i, unit in enumerate(fleet.units):
        n, e, d = unit.truth_position_world()
        if not -d < 0.3:                                # else on the ground
            airborne.append((i, unit, n, e, -d))
    if not airborne:
        return
    # every airborne vehicle's clearance in one query (each sample's clearance is its own)
    clearance = clearances(np.array([[n, e] for _, _, n, e, _ in airborne]), world)
    for (i, unit, n, e, h), c in zip(airborne, clearance.tolist()):
        tracks[i].append((n, e))
        truth["min_clearance"] = min(truth["min_clearance"], c)
        if h < world.tree_height_m and c < unit.vehicle.airframe.tip_radius_m:
            truth["collisions"] += 1                    # (above the canopy nothing is hit)
        if missions[i].state == State.EXPLORE and not cfg.band_m[0] - 0.05 <= h <= cfg.band_m[1] + 0.05:
            truth["alt_exc"] += 1
        truth["fence_exc"] = max(truth["fence_exc"], distance_outside(fence, n, e))


def run_explore_realtime(opt: ExploreOptions, log=print, world=None) -> dict:
    """The same mission code over real UDP at wall-clock pace: `froshe sitl` in a thread on
    PX4's ports, the ground station connecting to udpin://0.0.0.0:14540+i."""
    import threading

    from froshe_flight.sitl import add_udp_links, api_remote_port, run_realtime
    from ground_station.gs import run_gs

    world = world or prepare_world(opt)
    fleet = build_world_fleet(world, opt.vehicles, airframes=opt.airframes, seed=opt.seed,
                              log_root=Path(opt.out) / "logs" if opt.ulog else None)
    add_udp_links(fleet)
    stop = threading.Event()
    th = threading.Thread(target=run_realtime, args=(fleet, 1.0), kwargs={"stop": stop.is_set}, daemon=True)
    th.start()
    try:
        urls = [f"udpin://0.0.0.0:{api_remote_port(i)}" for i in range(opt.vehicles)]
        cfg = _mission_config(opt, world, fleet)
        return run_gs(urls, world, opt.strategy, opt.out, cfg, opt.seed, opt.time_cap_s, log,
                      explored_target=opt.explored_target, web=opt.web)
    finally:
        stop.set()
        th.join(timeout=10)
        fleet.close()
