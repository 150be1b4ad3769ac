"""`froshe` console script: one entry point, one subcommand per job."""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

from froshe_flight.errors import FlightCoreError
from froshe_flight.sim.world import MAX_AREA_M2, MIN_AREA_M2, ORIGIN_LIMITS

EXIT_COMPLETED, EXIT_USAGE, EXIT_INCOMPLETE, EXIT_INVALID = 0, 2, 3, 4
EPILOG = """exit status:
  0    completed (explore/gs: the explored target reached, every vehicle landed)
  1    an unexpected failure (a bug; the traceback says where)
  2    usage or input error, nothing flown (argparse's code; the message names the option,
       file or field and its allowed range)
  3    ran but did not complete (time cap, abort, lost link, a vehicle that never
       connected or ended in the air or armed, a scripted flight that timed out); the
       reason is printed and in the record
  4    invalid (explore/gs): a vehicle took no part in the exploration (e.g. its take-off
       failed), so the run is one of a smaller fleet; the record says which and why
  130  interrupted by SIGINT (Ctrl-C), 143 by SIGTERM: the vehicles were landed (or, after
       a second signal, left to their failsafe) and the partial record is marked
       "interrupted": true"""
STRATEGIES = ("froshe", "greedy", "burgard", "burgard2005", "fame")   # = missions.strategies.STRATEGY_NAMES
MAX_VEHICLES = 244                # sysid = instance + 1 stays below the ground station's 245
FLY_ALTITUDE_M = (0.5, 30.0)      # the scripted patterns climb and land within their 60 s time-outs


class UsageError(Exception):
    """A bad option or an unusable output path: one line, exit 2, nothing flown."""


_SUMMARY_LINES = {
    "takeoff": "TAKEOFF   {height_above_home_m:.2f} m above home on the estimate | true climb "
               "{true_climb_m:.2f} m (estimate {height_error_at_arming_m:+.2f} m off at arming)",
    "ekf": "EKF       position RMS {position_rms_m:.3f} m | velocity RMS {velocity_rms_m_s:.3f} m/s"
           " | attitude RMS {attitude_rms_deg:.2f} deg",
    "hover": "HOVER     horizontal RMS {horizontal_rms_m:.3f} m | vertical RMS {vertical_rms_m:.3f} m",
    "step": "STEP      within 0.2 m after {settle_time_s:.2f} s | overshoot {overshoot_pct:.1f} % | "
            "max speed {max_horizontal_speed_m_s:.2f} m/s",
    "square": "SQUARE    tracking RMS {horizontal_rms_m:.3f} m | EKF position RMS "
              "{ekf_position_rms_m:.3f} m",
}


def _number(kind, low: float, strict: bool = False, high: float = math.inf, unit: str = ""):
    """argparse type: a finite number above `low` (and up to `high`): a vehicle count of 0, a
    NaN time cap or a 10^10 m^2 area is a usage error, not a traceback later on."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a{'n integer' if kind is int else ' number'}: {text!r}")
        if high < math.inf:
            if not ((value > low if strict else value >= low) and value <= high):   # also NaN
                raise argparse.ArgumentTypeError(f"must be within {'(' if strict else '['}{_fmt(low)}, "
                                                 f"{_fmt(high)}]{unit}, got {text}")
        elif not (value > low if strict else value >= low):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict else '>='} {_fmt(low)}, got {text}")
        elif not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be finite, got {text}")
        return value
    return parse


def _fmt(value: float) -> str:
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


_COUNT = _number(int, 1, high=MAX_VEHICLES)
_SOME_COUNT = _number(int, 0, high=MAX_VEHICLES)
_POSITIVE = _number(float, 0, strict=True)
_NON_NEGATIVE = _number(float, 0)
_SEED = _number(int, 0, high=2 ** 32 - 1)
_AREA = _number(float, MIN_AREA_M2, high=MAX_AREA_M2, unit=" m^2 (the map memory limit)")
_FLY_ALTITUDE = _number(float, FLY_ALTITUDE_M[0], high=FLY_ALTITUDE_M[1], unit=" m")
_PORT = _number(int, 0, high=65535)


def _home(text: str) -> tuple[float, float, float]:
    """argparse type: LAT,LON,ALT within the ranges a world origin accepts."""
    try:
        home = tuple(float(x) for x in text.split(","))
    except ValueError:
        home = ()
    if len(home) != 3:
        raise argparse.ArgumentTypeError(f"must be LAT,LON,ALT, got {text!r}")
    for value, (name, lim) in zip(home, ORIGIN_LIMITS.items()):
        if not abs(value) <= lim:
            raise argparse.ArgumentTypeError(f"{name} must be within ±{lim:g}, got {value:g}")
    return home


def _out_dir(path, option: str) -> Path:
    """Create the output folder now and prove it writable, so no run flies for nothing."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p):
            pass
    except FileExistsError:
        raise UsageError(f"{option} {path}: exists and is not a folder") from None
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write there ({exc.strerror or exc})") from None
    return p


def _out_file(path, option: str) -> Path:
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{option} {path}: is a folder, give a file name")
    try:
        _out_dir(p.parent, option)
    except UsageError as exc:
        raise UsageError(f"{option} {path}: its folder {str(exc).split(' ', 1)[1]}") from None
    return p


def _add_web_options(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--web", action="store_true", help=f"serve the live ground-station page of {what}")
    parser.add_argument("--web-host", default="127.0.0.1", help="address the page binds to")
    parser.add_argument("--web-port", type=_PORT, default=8765, help="its TCP port (0: any free one)")
    parser.add_argument("--web-control", action="store_true",
                        help="the page's Start / Abort buttons act (vehicles wait for Start before arming)")


def _web_options(args):
    from ground_station.operator import WebOptions
    if not (args.web or args.web_control):
        return None
    return WebOptions(args.web_host, args.web_port, args.web_control)


def _page_error(exc) -> UsageError:
    return UsageError(f"{exc} (choose another --web-port)")


def _outcome_code(record: dict) -> int:
    """0 completed; 128 + signal when a signal interrupted it; 4 invalid (a vehicle took no
    part); 3 when it ran but did not complete."""
    import signal
    if record["completed"]:
        return EXIT_COMPLETED
    if record.get("status") == "invalid":
        return EXIT_INVALID
    sig = record.get("signal")
    return 128 + signal.Signals[sig].value if sig in signal.Signals.__members__ else EXIT_INCOMPLETE


def _fly(args: argparse.Namespace) -> int:
    from froshe_flight.fly import FlightError, fly_pattern, plot_track
    from froshe_flight.settings import load_settings
    from ground_station.report import write_json_atomic

    settings = load_settings(args.settings)
    out = _out_dir(args.out or f"out/fly-{args.pattern}", "--out")
    json_path = _out_file(args.json, "--json") if args.json else None
    print(f"-- Flying '{args.pattern}' with {args.airframe} (seed {args.seed})")
    wall0 = time.perf_counter()
    try:
        flight, summary = fly_pattern(args.pattern, args.airframe, args.seed, args.altitude, settings)
    except FlightError as exc:
        print(f"froshe: did not complete: {exc}", file=sys.stderr)
        return EXIT_INCOMPLETE
    wall = time.perf_counter() - wall0
    summary["wall_time_s"] = round(wall, 3)
    summary["real_time_factor"] = round(summary["sim_time_s"] / wall, 1)
    flight.recorder.write_csv(out / "track.csv")
    plot_track(flight, out / "track.png", f"froshe fly {args.pattern} ({args.airframe})")
    for key, line in _SUMMARY_LINES.items():
        if key in summary:
            print(line.format(**summary[key]))
    print(f"SIM TIME -- {summary['sim_time_s']:.2f} s | WALL TIME -- {wall:.2f} s | "
          f"REAL-TIME FACTOR -- {summary['real_time_factor']:.1f} x")
    print(f"Track: {out / 'track.csv'}  Plot: {out / 'track.png'}")
    if json_path:
        write_json_atomic(json_path, summary)
    return EXIT_COMPLETED


def _sitl(args: argparse.Namespace) -> int:
    from froshe_flight.sim.airframe import load_airframe
    from froshe_flight.sitl import serve

    airframes = args.airframe.split(",")
    reach = max(load_airframe(a).tip_radius_m for a in airframes)      # also: each one exists
    world = None
    if args.world:
        from froshe_flight.sim.world import check_spawns, resolve
        world = resolve(args.world, args.area, args.seed, args.shape)
        check_spawns(world, args.vehicles, reach, args.world)
    state_dir = _out_dir(args.state_dir, "--state-dir")
    tlog = _out_dir(args.tlog, "--tlog") if args.tlog else None
    return serve(args.vehicles, args.speed_factor, args.home, airframes, args.seed,
                 state_dir, tlog, args.host, args.duration, out=print, world=world)


def _explore(args: argparse.Namespace) -> int:
    # The CLI is the composition root: the only froshe_flight module that reaches into the
    # mission and ground-station side (lazily), so the core never depends on them.
    from froshe_flight.harness.explore import ExploreOptions, prepare_world, run_explore, run_explore_realtime
    from ground_station.report import fresh_folder, summary_table, write_json_atomic
    from ground_station.web.server import WebServerError

    web = _web_options(args)
    pace = args.pace if args.pace is not None else (5.0 if web and not args.realtime else 0.0)
    if args.out is None:                     # a run of its own: -2, -3 ... when the folder holds one
        shape = f"-{args.shape}" if args.shape != "square" else ""
        name = Path(args.world).stem + (f"{shape}-{args.area:g}" if args.world in ("grass", "forest") else "")
        out = fresh_folder(Path(f"out/explore/{name}-{args.strategy}-{args.vehicles}uav-s{args.seed}"))
    else:
        out = Path(args.out)
    opt = ExploreOptions(world=args.world, area_m2=args.area, shape=args.shape, vehicles=args.vehicles,
                         strategy=args.strategy, seed=args.seed, out=out,
                         tlogs=args.tlogs, time_cap_s=args.time_cap, airframes=tuple(args.airframe.split(",")),
                         web=web, pace=pace or None, terminal=sys.stdin if sys.stdin.isatty() else None,
                         frontier_hz=args.frontier_hz, frontier_latency_s=args.frontier_latency,
                         executor=args.executor)
    world = prepare_world(opt)
    _out_dir(opt.out, "--out")
    json_path = _out_file(args.json, "--json") if args.json else None
    if args.out is not None and (out / "record.json").exists():
        print(f"-- {out} holds an earlier run: this run replaces its outputs")
    print(f"-- Exploring {world.name} ({world.area_m2():g} m^2) with {args.vehicles} UAV(s), {args.strategy}")
    try:
        record = run_explore_realtime(opt, world=world) if args.realtime else run_explore(opt, world=world)
    except WebServerError as exc:
        raise _page_error(exc) from None
    print(summary_table(record))
    print(f"Output: {opt.out}/ (record.json, map.png, coverage.png, live_map.png, summary.txt, replay.npz; "
          f"watch it again: froshe replay {opt.out})")
    if json_path:
        write_json_atomic(json_path, record)
    return _outcome_code(record)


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
    _out_dir(args.out, "--out")
    env = "forest" if len(world.trees) or world.obstacles or args.world == "forest" else "grass"
    config = MissionConfig(**ENVIRONMENT_LIMITS[env])
    if args.preflight:
        envelope = _out_file(args.envelope, "--envelope") if args.envelope else None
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
                        scan_urls=args.scan, web=_web_options(args), terminal=sys.stdin)
    except WebServerError as exc:
        _put_back(urls, saved, "no flight")
        raise _page_error(exc) from None
    still_armed = [v["vehicle"] for v in record["vehicles"] if v["final_state"] != "done"
                   or "disarmed" not in (v.get("outcome") or "")]
    if still_armed:
        print(f"parameters NOT put back: vehicle(s) {', '.join(map(str, still_armed))} may still fly on "
              f"the envelope's failsafes; once landed: froshe gs --connect ... --restore {saved}")
    else:
        _put_back(urls, saved, "after the flight")
    print(summary_table(record))
    print(f"Output: {args.out}/ (record.json, map.png, coverage.png, live_map.png, replay.npz, vehicle*.tlog; "
          f"watch it again: froshe replay {args.out})")
    return _outcome_code(record)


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


def _replay(args: argparse.Namespace) -> int:
    import threading

    from ground_station.replay import Replay
    from ground_station.web.server import WebServer, WebServerError

    try:
        replay = Replay(Path(args.folder))
    except (FileNotFoundError, ValueError) as exc:
        raise UsageError(exc) from None
    if args.video is not None:
        path = Path(args.video) if args.video else Path(args.folder) / "replay.gif"
        try:
            n = replay.write_video(path, fps=args.fps, every_s=args.every)
        except FileNotFoundError as exc:
            raise UsageError(exc) from None
        print(f"{path}: {n} pictures, {replay.start_s:.0f}-{replay.end_s:.0f} s of the run at {args.every:g} s each")
        return EXIT_COMPLETED
    server = WebServer(replay, args.web_host, args.web_port)
    try:
        url = server.start()
    except WebServerError as exc:
        raise _page_error(exc) from None
    print(f"-- Replay of {args.folder}: {url}  (Ctrl-C to stop)", flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return EXIT_COMPLETED


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Every default shown once: appended unless the help already says it, and never for an
    option whose default is 'not given' (None) or a flag's False; the exit-status epilog kept
    as written."""

    def _get_help_string(self, action):
        text = action.help or ""
        quiet = action.default is None or action.default is False or action.default in ([], argparse.SUPPRESS)
        if "default" in text or quiet or not action.option_strings:
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        """A usage error in one line (argparse's exit code 2), with where to read more."""
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _bench(args: argparse.Namespace) -> int:
    # each benchmark owns its options (`froshe bench paper --help`); imported only when run
    from importlib import import_module
    return import_module(f"benchmarks.{args.bench}").main(args.args, prog=f"froshe bench {args.bench}")


def build_parser() -> argparse.ArgumentParser:
    from froshe_flight.sim.airframe import available
    from froshe_flight.fly import PATTERNS
    from froshe_flight.sim.world import SHAPES

    parser = _Parser(prog="froshe", description=__doc__, epilog=EPILOG, formatter_class=_Formatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    fly = sub.add_parser("fly", help="fly a scripted pattern on one simulated vehicle",
                         formatter_class=_Formatter)
    fly.add_argument("--pattern", choices=PATTERNS, default="square", help="what to fly")
    fly.add_argument("--airframe", choices=available(), default="x500", help="vehicle model")
    fly.add_argument("--seed", type=_SEED, default=0, help="seeds every noise source")
    fly.add_argument("--altitude", type=_FLY_ALTITUDE, default=2.0,
                     help=f"metres above home (where the estimate is at arming, as PX4's "
                          f"MIS_TAKEOFF_ALT), {FLY_ALTITUDE_M[0]:g}-{FLY_ALTITUDE_M[1]:g}")
    fly.add_argument("--settings", type=Path, default=None,
                     help="TOML file overriding froshe_flight/data/simulation.toml")
    fly.add_argument("--out", default=None, help="output folder (default out/fly-PATTERN)")
    fly.add_argument("--json", default=None, help="write the summary figures to this file")
    fly.set_defaults(func=_fly)

    sitl = sub.add_parser("sitl", help="run N emulated PX4 vehicles on PX4 SITL's UDP ports",
                          formatter_class=_Formatter)
    sitl.add_argument("--vehicles", type=_COUNT, default=1, help="instances, one per PX4 SITL port set")
    sitl.add_argument("--speed-factor", type=_POSITIVE, default=1.0,
                      help="simulated seconds per wall second (PX4_SIM_SPEED_FACTOR)")
    sitl.add_argument("--home", type=_home, default="47.397742,8.545594,488.0",
                      help="LAT,LON,ALT of vehicle 0 (|lat| <= 89, |lon| <= 180, |alt| <= 10000 m)")
    sitl.add_argument("--airframe", default="x500", help="airframe, or a comma list per vehicle")
    sitl.add_argument("--seed", type=_SEED, default=0, help="seeds the noise and the generated world")
    sitl.add_argument("--state-dir", default=".froshe/sitl",
                      help="where each instance keeps its parameters")
    sitl.add_argument("--tlog", default=None, help="folder for per-link .tlog recordings")
    sitl.add_argument("--host", default="127.0.0.1", help="address the links bind and send to")
    sitl.add_argument("--duration", type=_POSITIVE, default=None,
                      help="stop after this many simulated seconds (default: run until Ctrl-C)")
    sitl.add_argument("--world", default=None,
                      help="grass, forest or a world JSON file (adds the 360-degree LiDAR)")
    sitl.add_argument("--area", type=_AREA, default=1600,
                      help=f"generated world area, {MIN_AREA_M2:g}-{MAX_AREA_M2:.0f} m^2")
    sitl.add_argument("--shape", choices=list(SHAPES), default="square", help="generated world's outline")
    sitl.set_defaults(func=_sitl)

    ex = sub.add_parser("explore", help="the main job: UAVs explore a world with FroShe, all in lockstep",
                        formatter_class=_Formatter)
    ex.add_argument("--world", default="forest", help="grass, forest or a world JSON file")
    ex.add_argument("--area", type=_AREA, default=1600,
                    help=f"generated world area, {MIN_AREA_M2:g}-{MAX_AREA_M2:.0f} m^2")
    ex.add_argument("--shape", choices=list(SHAPES), default="square",
                    help="generated world's outline (random: a simple polygon drawn from --seed)")
    ex.add_argument("--vehicles", type=_COUNT, default=3, help="UAVs")
    ex.add_argument("--strategy", choices=STRATEGIES, default="froshe", help="exploration strategy")
    ex.add_argument("--airframe", default="x500", help="airframe, or a comma list per vehicle")
    ex.add_argument("--seed", type=_SEED, default=0, help="seeds the world, the noise and the strategy")
    ex.add_argument("--time-cap", type=_POSITIVE, default=3600.0, help="simulated seconds")
    ex.add_argument("--frontier-hz", type=_number(float, 0, strict=True, high=50.0, unit=" Hz"),
                    default=None, help="frontier processor rate, every strategy alike "
                                       "(default: FroShe's r_f, 1 Hz)")
    ex.add_argument("--frontier-latency", type=_number(float, 0, high=60.0, unit=" s"), default=0.0,
                    help="how late each frontier set reaches the strategy (a 3-D mapping stack's delay)")
    ex.add_argument("--executor", choices=("carrot", "goto"), default="carrot",
                    help="how targets are flown: carrot (through them, replaced at once) or goto "
                         "(each flown to rest, as MRS's trajectory execution, then the next)")
    ex.add_argument("--out", default=None,
                    help="output folder (default: out/explore/WORLD-AREA-STRATEGY-Nuav-sSEED, e.g. "
                         "out/explore/forest-1600-froshe-3uav-s0, with -2, -3 ... added when it "
                         "already holds a run; a given folder is reused, its earlier run's outputs "
                         "replaced)")
    ex.add_argument("--json", default=None, help="also write the run record here")
    ex.add_argument("--tlogs", action="store_true", help="record each vehicle's mission link")
    ex.add_argument("--realtime", action="store_true",
                    help="UDP on PX4's ports at wall-clock pace (visible to MAVSDK/QGC)")
    _add_web_options(ex, "the run")
    ex.add_argument("--pace", type=_number(float, 0), default=None,
                    help="cap the run at this many simulated seconds per wall second so a person can "
                         "watch (default: 5 with --web, else none; 0: none)")
    ex.set_defaults(func=_explore)

    gs = sub.add_parser("gs", help="ground station: explore with live vehicles (--connect per vehicle)",
                        formatter_class=_Formatter)
    gs.add_argument("--connect", action="append", default=[],
                    help="connection string (udpin://0.0.0.0:14540, serial:///dev/ttyACM0:921600, ...)")
    gs.add_argument("--scan", action="append", default=[],
                    help="the i-th vehicle's separate LiDAR connection (OBSTACLE_DISTANCE from a "
                         "companion driver); default: scans come over the vehicle link")
    gs.add_argument("--sitl", type=_SOME_COUNT, default=0,
                    help="also connect to N local `froshe sitl` instances on PX4's API ports")
    gs.add_argument("--world", default=None,
                    help="required: the area of interest and origin, a world file (a real flight) "
                         "or forest / grass (a generated world, to fly `froshe sitl` vehicles)")
    gs.add_argument("--area", type=_AREA, default=1600,
                    help=f"generated world area, {MIN_AREA_M2:g}-{MAX_AREA_M2:.0f} m^2")
    gs.add_argument("--shape", choices=list(SHAPES), default="square", help="generated world's outline")
    gs.add_argument("--strategy", choices=STRATEGIES, default="froshe", help="exploration strategy")
    gs.add_argument("--seed", type=_SEED, default=0, help="seeds the generated world and the strategy")
    gs.add_argument("--duration", type=_POSITIVE, default=None, help="abort after this many seconds")
    gs.add_argument("--out", default="out/gs", help="output folder")
    _add_web_options(gs, "the flight")
    gs.add_argument("--preflight", action="store_true",
                    help="connect, print the go / no-go table per vehicle and exit (never arms); "
                         "exit 0 on GO, 3 on NO-GO")
    gs.add_argument("--max-home-distance", type=_NON_NEGATIVE, default=2.0,
                    help="preflight: home must lie inside the area or at most this many metres "
                         "outside it (a launch point beside it; the fence must still hold home)")
    gs.add_argument("--envelope", metavar="FILE", default=None,
                    help="with --preflight: save each vehicle's parameters to FILE, then set and "
                         "read back the failsafe parameters and the fence")
    gs.add_argument("--battery-low", type=_number(float, 0, high=100, unit=" %"), default=15.0,
                    help="below this charge a vehicle flies home inside the band and lands "
                         "(PX4's BAT_LOW_THR); below BAT_CRIT_THR (7 %%) it lands where it is")
    gs.add_argument("--preflight-wait", type=_POSITIVE, default=60.0,
                    help="before a flight: seconds a vehicle may take to come GO (the preflight "
                         "and envelope run before any arming)")
    gs.add_argument("--restore", metavar="FILE", default=None,
                    help="put back the parameters saved in FILE before a flight, read back, and exit")
    gs.set_defaults(func=_gs)

    rp = sub.add_parser("replay", help="the ground-station page on a recorded run, with a time slider",
                        formatter_class=_Formatter)
    rp.add_argument("folder", help="a run's output folder (it holds replay.npz)")
    rp.add_argument("--web-host", default="127.0.0.1", help="address the page binds to")
    rp.add_argument("--web-port", type=_PORT, default=8765, help="its TCP port (0: any free one)")
    rp.add_argument("--video", nargs="?", const="", default=None,
                    help="write an animation instead (.gif, or .mp4 when ffmpeg is installed; "
                         "without a name: FOLDER/replay.gif)")
    rp.add_argument("--fps", type=_POSITIVE, default=10.0, help="animation pictures per second")
    rp.add_argument("--every", type=_POSITIVE, default=1.0, help="run seconds per animation picture")
    rp.set_defaults(func=_replay)

    bench = sub.add_parser("bench", help="benchmarks: the paper's comparison grid, speed",
                           formatter_class=_Formatter)
    benches = bench.add_subparsers(dest="bench", required=True)
    for name, text in (("paper", "the paper's grid: resumable, local processes or a Dask cluster, "
                                 "the paper's figures and a Markdown table"),
                       ("speed", "real-time factor of froshe explore for 1, 3, 10 UAVs next to bare JSBSim")):
        benches.add_parser(name, help=text, add_help=False).set_defaults(func=_bench)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("froshe-flight")
    except PackageNotFoundError:                   # run from a source tree, not installed
        import tomllib
        pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
        return tomllib.loads(pyproject.read_text())["project"]["version"] if pyproject.is_file() else "unknown"


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"froshe: {message}", file=file or sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if args.command == "bench":
        args.args = rest                              # the benchmark's own options
    elif rest:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    warnings.showwarning = _one_line_warning
    try:
        return args.func(args)
    except (FlightCoreError, UsageError) as exc:
        print(f"froshe: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:              # outside a run loop (that lands and records first)
        print("froshe: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:                 # mid-run: disk full, a folder removed under us
        print(f"froshe: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
