"""`froshe gs`: the ground station against live vehicles (real X500s or `froshe sitl`).

One mission per connection string, the shared map and one-to-one batch allocation, a live
terminal view and map picture, per-vehicle tlogs, and the final report. Link state comes from
heartbeats: a vehicle not yet heard is "waiting", one gone silent "lost" until it is heard
again (then it resumes). Ctrl-C or SIGTERM aborts every vehicle (RTL, or land where obstacles
make RTL unsafe) and still writes the record, marked interrupted; a second one stops at once,
leaving the vehicles to their offboard-loss failsafe. With `web`, the live ground-station
page watches (and, with control, starts and aborts) the run; every run keeps its replay.
Runs on wall time.
"""
from __future__ import annotations

import math
import time
from pathlib import Path


from froshe_flight.frames import GeoOrigin
from ground_station.coordinator import Coordinator
from ground_station.interrupt import StopRequest
from ground_station.operator import LivePage, OperatorConsole, WebOptions
from ground_station.progress import _duration
from ground_station.replay import FILE as REPLAY_FILE
from ground_station.report import begin_record, conclude, plot_coverage, vehicle_entries, write_json_atomic
from missions.link import RealtimeLink
from missions.map_picture import render_live_map, render_map
from missions.mission import Mission, MissionConfig
from missions.strategies import make_strategy

LAND_GRACE_S = 120.0               # wall s an aborted run waits for the vehicles to land


def status_lines(missions, gs, now) -> list[str]:
    rows = []
    for m in missions:
        p = m.position_map or (math.nan, math.nan)
        mode = gs.decision.debug.get("modes", {}).get(m.vehicle, "-") if gs.decision else "-"
        tgt = f"({m.target[0]:.1f}, {m.target[1]:.1f})" if m.target else "-"
        link = m.link_state(now)
        link = f"lost {now - m.last_heartbeat_s:.0f}s" if link == "lost" else link
        rows.append(f"  v{m.vehicle} {m.state.value:11s} {'ARMED' if m.armed else 'disarmed':8s} "
                    f"bat {m.battery if m.battery is not None else '-':>3}% pos ({p[0]:6.1f}, {p[1]:6.1f}) "
                    f"h {m.height_m:4.1f} m | ekf {'ok' if m.armable or m.armed else 'wait'} | link {link} "
                    f"| {mode:10s} -> {tgt}")
    E = gs.shared.explored_fraction()
    rows.append(f"  fleet: explored {100 * E:5.1f} % | elapsed {now - (gs.started_at or now):6.0f} s | "
                f"ETA {_duration(gs.eta_s(now))}")
    return rows


def run_gs(urls: list[str], world, strategy_name: str, out: Path, config: MissionConfig,
           seed: int = 0, duration_s: float | None = None, log=print, map_every_s: float = 5.0,
           stop=None, scan_urls: list[str] | None = None, explored_target: float = 0.99,
           web: WebOptions | None = None, terminal=None) -> dict:
    """`scan_urls[i]`, when given, is vehicle i's separate LiDAR connection (a companion
    driver sending OBSTACLE_DISTANCE); otherwise its scans come over its vehicle link.
    `stop()` true aborts the run like a signal (the record is marked interrupted);
    `terminal`, a text stream of the operator's typed commands (ground_station.terminal)."""
    origin = GeoOrigin(*world.home)
    area_latlon = world.area_geodetic()
    scan_urls = list(scan_urls or [])
    if len(scan_urls) > len(urls):
        raise ValueError(f"{len(scan_urls)} scan connections for {len(urls)} vehicles")
    links = [RealtimeLink(u, f"vehicle{i}") for i, u in enumerate(urls)]
    scans = [RealtimeLink(u, f"lidar{i}") for i, u in enumerate(scan_urls)]
    scans += [None] * (len(urls) - len(scans))
    out = Path(out)
    page = LivePage(web) if web is not None else None       # a busy port: nothing touched yet
    begin_record(out, {"world": world.name, "strategy": strategy_name, "connections": urls})
    missions = []
    for i, (link, scan) in enumerate(zip(links, scans)):
        link.start_tlog(out / f"vehicle{i}.tlog")                  # per-vehicle tlogs, as a GCS keeps
        if scan is not None:
            scan.start_tlog(out / f"lidar{i}.tlog")
        missions.append(Mission(i, link, area_latlon, origin, config, log=log, scan_link=scan,
                                obstacles_latlon=world.obstacles_geodetic()))
    gs = Coordinator(missions, make_strategy(strategy_name, len(missions), seed=seed,
                                             explored_target=explored_target,
                                             speed_m_s=config.v_max_m_s,
                                             accel_m_s2=config.a_max_m_s2),
                     explored_target=explored_target, log=log)
    run = {"world": world.name, "area_m2": None, "strategy": strategy_name, "vehicles": len(urls),
           "seed": seed, "connections": urls}
    console = OperatorConsole(gs, missions, run, page=page, log=log, terminal=terminal)
    t0 = time.monotonic()
    next_view = next_map = 0.0
    aborted, stop_reason, stopped_at = False, None, None
    with StopRequest(stop, "the caller asked to stop") as interrupt:
        while not gs.finished(aborted) and not interrupt.now:
            now = time.monotonic()
            for m in missions:
                m.step()
            gs.step(now)
            console.step(now)
            if not aborted and console.aborted_all:            # the page's Abort all
                stop_reason, aborted, stopped_at = f"operator abort at {now - t0:.0f} s", True, now
            if not aborted and (interrupt() or (duration_s is not None and now - t0 > duration_s)):
                stop_reason = interrupt.reason or f"duration {duration_s:g} s reached"
                log(f"-- {stop_reason}: aborting all vehicles"
                    + (" (again to stop at once)" if interrupt() else ""))
                gs.abort_all(stop_reason)
                aborted, stopped_at = True, now
            if now >= next_view:
                next_view = now + 2.0
                log("\n".join(status_lines(missions, gs, now)))
            if now >= next_map:
                next_map = now + map_every_s
                render_live_map(gs.shared, out / "live_map.png", frontiers=gs.frontiers,
                                vehicles=[m.position_map for m in missions if m.position_map])
            if aborted and now - stopped_at > LAND_GRACE_S:
                break
            time.sleep(0.01)
    if interrupt.now:
        log("-- stopped at once: vehicles still flying are left to their offboard-loss failsafe")
    console.finish(time.monotonic())
    record = {"world": world.name, "strategy": strategy_name, "connections": urls,
              "fleet": {"explored_fraction": round(gs.shared.explored_fraction(), 4),
                        "exploration_time_s": None if gs.done_at is None or gs.started_at is None
                        else round(gs.done_at - gs.started_at, 2),
                        "coverage_curve": gs.coverage_curve, "aborted": aborted, "sim_time_s": 0.0,
                        "links_lost": sorted(gs.lost), "link_events": gs.link_events,
                        "alerts": console.alerts, "operator_commands": console.commands},
              "vehicles": []}
    record["vehicles"] = vehicle_entries(missions, gs.mode_time, gs.role_switches, gs.mode_switches, gs.figures)
    record["fleet"]["map_redundancy"] = gs.map_redundancy()
    if trace := gs.strategy.trace():                                # FroShe's rate monitor
        record["strategy_trace"] = trace
    for m in missions:
        m.close()
    conclude(record, stop_reason, interrupt.source is not None, interrupt.signal_name, explored_target)
    write_json_atomic(out / "record.json", record)
    console.save_replay(out / REPLAY_FILE, record)
    console.close()
    render_map(gs.shared, out / "map.png")
    plot_coverage(gs.coverage_curve, out / "coverage.png")
    return record
