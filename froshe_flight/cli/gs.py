"""`froshe gs`: the missions and ground station on live vehicles, with the preflight, the safety
envelope and its restore.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

from froshe_flight.cli.options import (AREA, EXIT_COMPLETED, EXIT_INCOMPLETE, MAX_VEHICLES,
                                       NON_NEGATIVE, POSITIVE, SEED, SOME_COUNT, STRATEGIES,
                                       Formatter, UsageError, add_web_options, number, out_dir,
                                       out_file, outcome_code, page_error, web_options)
from froshe_flight.sim.world import MAX_AREA_M2, MIN_AREA_M2


def _gs(args: argparse.Namespace) -> int:
    from froshe_flight.sim.world import resolve
    from froshe_flight.harness.explore import ENVIRONMENT_LIMITS
    from ground_station.gs import run_gs
    from ground_station.report import summary_table
    from ground_station.web.server import WebServerError
    from missions.link import normalise_url
    from missions.mission import MissionConfig

    urls = list(args.connect) + [f"udpin://0.0.0.0:{14540 + i if i <= 9 else 14549}"
                                 for i in range(args.sitl)]
    if len(urls) < 1:
        raise UsageError("give --connect URL (once per vehicle) or --sitl N")
    if len(urls) > MAX_VEHICLES:
        raise UsageError(f"{len(urls)} vehicles, more than {MAX_VEHICLES}")
    if len(args.scan) > len(urls):
        raise UsageError(f"{len(args.scan)} --scan for {len(urls)} vehicles")
    for option, url in [("--connect", u) for u in urls] + [("--scan", u) for u in args.scan]:
        try:
            normalise_url(url)
        except ValueError as exc:
            raise UsageError(f"{option} {url}: {exc}") from None
    if args.restore:
        return _restore(urls, Path(args.restore))
    if args.world is None:                  # never a default area over a real vehicle
        raise UsageError("--world is required: a world file with the real area and origin, or "
                         "forest / grass for a generated world flown by `froshe sitl` vehicles")
    world = resolve(args.world, args.area, args.seed, args.shape)
    out_dir(args.out, "--out")
    env = "forest" if len(world.trees) or world.obstacles or args.world == "forest" else "grass"
    config = MissionConfig(**ENVIRONMENT_LIMITS[env])
    if args.preflight:
        envelope = out_file(args.envelope, "--envelope") if args.envelope else None
        return _preflight(urls, world, args.max_home_distance, envelope, config)
    # before any arming: the preflight, and the envelope put on every vehicle and verified,
    # the vehicles' own values saved first (put back after the flight, or with --restore)
    saved = Path(args.out) / ORIGINALS
    if saved.exists():
        raise UsageError(f"{saved}: parameters saved before an earlier flight were never put back; "
                         f"run froshe gs --connect ... --restore {saved} first")
    if _preflight(urls, world, args.max_home_distance, saved, config, wait_s=args.preflight_wait) \
            != EXIT_COMPLETED:
        print("no flight: preflight NO-GO, nothing armed")
        if saved.exists():
            _put_back(urls, saved, "after the NO-GO")
        return EXIT_INCOMPLETE
    config = dataclasses.replace(config, envelope_on_vehicle=True, battery_low=args.battery_low / 100.0,
                                 battery_critical=min(config.battery_critical, args.battery_low / 100.0))
    try:
        record = run_gs(urls, world, args.strategy, Path(args.out), config, args.seed, args.duration,
                        scan_urls=args.scan, web=web_options(args), terminal=sys.stdin)
    except WebServerError as exc:
        _put_back(urls, saved, "no flight")
        raise page_error(exc) from None
    still_armed = [v["vehicle"] for v in record["vehicles"] if v["final_state"] != "done"
                   or "disarmed" not in (v.get("outcome") or "")]
    if still_armed:
        print(f"parameters NOT put back: vehicle(s) {', '.join(map(str, still_armed))} may still fly on "
              f"the envelope's failsafes; once landed: froshe gs --connect ... --restore {saved}")
    else:
        _put_back(urls, saved, "after the flight")
    if not args.no_log_download:
        _download_logs(urls, Path(args.out) / "logs")
    print(summary_table(record))
    print(f"Output: {args.out}/ (record.json, map.png, coverage.png, live_map.png, replay.npz, vehicle*.tlog; "
          f"watch it again: froshe replay {args.out})")
    return outcome_code(record)


def _download_logs(urls: list[str], folder: Path) -> None:
    """Each vehicle's newest ULog into `folder`/vehicleN (PX4's log download); a vehicle that
    does not answer is said so, and nothing already written is touched."""
    from missions.link import RealtimeLink
    from missions.preflight import Session
    from ground_station.log_download import download_newest
    print("downloading each vehicle's newest ULog:")
    for i, url in enumerate(urls):
        link = None
        try:
            link = RealtimeLink(url, f"vehicle{i}")
            beat = Session(link, time.sleep).expect("HEARTBEAT", 5.0,
                                                    where=lambda m: m.get_srcComponent() == 1)
            if beat is None:
                print(f"vehicle {i}: no heartbeat, no log downloaded")
                continue
            got = download_newest(link, beat.get_srcSystem(), folder / f"vehicle{i}")
            if got.path is None:
                print(f"vehicle {i}: {got.reason}")
            elif got.complete:
                print(f"vehicle {i}: ULog {got.path} ({got.size} bytes)")
            else:
                print(f"vehicle {i}: ULog INCOMPLETE, {got.reason}: kept as {got.path}")
        except OSError as exc:
            print(f"vehicle {i}: no log downloaded ({exc})")
        finally:
            if link is not None:
                link.close()


def _sessions(urls: list[str]):
    from missions.link import RealtimeLink
    from missions.preflight import Session
    return [Session(RealtimeLink(u, f"vehicle{i}"), time.sleep) for i, u in enumerate(urls)]


def _preflight(urls: list[str], world, max_home_distance_m: float, envelope: Path | None,
               config, wait_s: float = 0.0) -> int:
    """`froshe gs --preflight`: the go / no-go table per vehicle; never arms. With
    `--envelope FILE`, a GO vehicle's own values are saved to FILE, then the failsafe
    parameters and the fence are put on it and read back; a mismatch is a NO-GO. `wait_s`:
    how long a vehicle may take to come GO (an estimator converging, a GPS fix) before it
    counts as NO-GO (before a flight)."""
    from froshe_flight.frames import GeoOrigin
    from missions.preflight import Envelope, fence_holds_home, fence_items, preflight, table
    from missions.mission import mission_area
    origin, area = GeoOrigin(*world.home), world.area_geodetic()
    geometry = mission_area(area, world.obstacles_geodetic(), origin, config)     # the flight's own
    sessions, tables = _sessions(urls), []
    for i, session in enumerate(sessions):                 # 1. every vehicle GO ...
        t_end = time.monotonic() + wait_s
        checks = preflight(session, area, origin, max_home_distance_m)
        while not all(c.ok for c in checks) and time.monotonic() < t_end:
            print(f"vehicle {i}: waiting for GO ({', '.join(c.item for c in checks if not c.ok)})")
            time.sleep(1.0)
            checks = preflight(session, area, origin, max_home_distance_m)
        tables.append(checks)
    for session, checks in zip(sessions, tables):           # PX4 drops a fence without home
        checks.append(fence_holds_home(session, geometry, origin))
    go = all(c.ok for checks in tables for c in checks)
    if envelope is not None and go:                        # 2. ... before any is changed
        for i, (session, checks) in enumerate(zip(sessions, tables)):
            env = Envelope(session, config.altitude_m, config.band_m, config.v_max_m_s)
            checks += env.save_originals(envelope, i)
            if all(c.ok for c in checks):
                checks += env.apply_parameters()
                checks += env.apply_fence(fence_items(geometry, origin, session.link.target_system))
    for i, checks in enumerate(tables):
        print(table(i, checks))
    go = all(c.ok for checks in tables for c in checks)
    for session in sessions:
        session.link.close()
    print("preflight: GO" if go else "preflight: NO-GO")
    return EXIT_COMPLETED if go else EXIT_INCOMPLETE


ORIGINALS = "vehicle-parameters.json"         # the vehicles' own values, saved before a flight


def _put_back(urls: list[str], saved: Path, when: str) -> None:
    """Restore the saved parameters; the file is kept (renamed *.restored.json) once they
    are all read back, and left for --restore when not."""
    print(f"putting the vehicles' own parameters back ({when}):")
    if _restore(urls, saved) == EXIT_COMPLETED:
        os.replace(saved, saved.with_name(saved.stem + ".restored.json"))
    else:
        print(f"not all put back: run froshe gs --connect ... --restore {saved}")


def _restore(urls: list[str], path: Path) -> int:
    """`froshe gs --restore FILE`: the parameters saved before a flight, put back and read back."""
    import json as _json
    from missions.preflight import restore, table
    try:
        saved = _json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"--restore {path}: cannot read saved parameters ({exc})") from None
    ok = True
    for i, session in enumerate(_sessions(urls)):
        if str(i) not in saved:                     # never changed: nothing to put back
            print(f"vehicle {i}: nothing saved in {path}, left as it is")
            session.link.close()
            continue
        checks = restore(session, saved[str(i)])
        print(table(i, checks))
        ok = ok and all(c.ok for c in checks)
        session.link.close()
    return EXIT_COMPLETED if ok else EXIT_INCOMPLETE


def add(sub) -> None:
    """`froshe gs`: its options."""
    from froshe_flight.sim.world import SHAPES

    gs = sub.add_parser("gs", help="ground station: explore with live vehicles (--connect per vehicle)",
                        formatter_class=Formatter)
    gs.add_argument("--connect", action="append", default=[],
                    help="connection string (udpin://0.0.0.0:14540, serial:///dev/ttyACM0:921600, ...)")
    gs.add_argument("--scan", action="append", default=[],
                    help="the i-th vehicle's separate LiDAR connection (OBSTACLE_DISTANCE from a "
                         "companion driver); default: scans come over the vehicle link")
    gs.add_argument("--sitl", type=SOME_COUNT, default=0,
                    help="also connect to N local `froshe sitl` instances on PX4's API ports")
    gs.add_argument("--world", default=None,
                    help="required: the area of interest and origin, a world file (a real flight) "
                         "or forest / grass (a generated world, to fly `froshe sitl` vehicles)")
    gs.add_argument("--area", type=AREA, default=1600,
                    help=f"generated world area, {MIN_AREA_M2:g}-{MAX_AREA_M2:.0f} m^2")
    gs.add_argument("--shape", choices=list(SHAPES), default="square", help="generated world's outline")
    gs.add_argument("--strategy", choices=STRATEGIES, default="froshe", help="exploration strategy")
    gs.add_argument("--seed", type=SEED, default=0, help="seeds the generated world and the strategy")
    gs.add_argument("--duration", type=POSITIVE, default=None, help="abort after this many seconds")
    gs.add_argument("--out", default="out/gs", help="output folder")
    add_web_options(gs, "the flight")
    gs.add_argument("--preflight", action="store_true",
                    help="connect, print the go / no-go table per vehicle and exit (never arms); "
                         "exit 0 on GO, 3 on NO-GO")
    gs.add_argument("--max-home-distance", type=NON_NEGATIVE, default=2.0,
                    help="preflight: home must lie inside the area or at most this many metres "
                         "outside it (a launch point beside it; the fence must still hold home)")
    gs.add_argument("--envelope", metavar="FILE", default=None,
                    help="with --preflight: save each vehicle's parameters to FILE, then set and "
                         "read back the failsafe parameters and the fence")
    gs.add_argument("--battery-low", type=number(float, 0, high=100, unit=" %"), default=15.0,
                    help="below this charge a vehicle flies home inside the band and lands "
                         "(PX4's BAT_LOW_THR); below BAT_CRIT_THR (7 %%) it lands where it is")
    gs.add_argument("--preflight-wait", type=POSITIVE, default=60.0,
                    help="before a flight: seconds a vehicle may take to come GO (the preflight "
                         "and envelope run before any arming)")
    gs.add_argument("--no-log-download", action="store_true",
                    help="after the flight, do not download each vehicle's newest ULog into OUT/logs")
    gs.add_argument("--restore", metavar="FILE", default=None,
                    help="put back the parameters saved in FILE before a flight, read back, and exit")
    gs.set_defaults(func=_gs)

