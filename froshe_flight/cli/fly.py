"""`froshe fly`: a scripted pattern on one simulated vehicle, and its figures."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from froshe_flight.cli.options import (EXIT_COMPLETED, EXIT_INCOMPLETE, SEED, Formatter, number,
                                       out_dir, out_file)


FLY_ALTITUDE_M = (0.5, 30.0)      # the scripted patterns climb and land within their 60 s time-outs
_FLY_ALTITUDE = number(float, FLY_ALTITUDE_M[0], high=FLY_ALTITUDE_M[1], unit=" m")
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


def _fly(args: argparse.Namespace) -> int:
    from froshe_flight.fly import FlightError, fly_pattern, plot_track
    from froshe_flight.settings import load_settings
    from ground_station.report import write_json_atomic

    settings = load_settings(args.settings)
    out = out_dir(args.out or f"out/fly-{args.pattern}", "--out")
    json_path = out_file(args.json, "--json") if args.json else None
    print(f"-- Flying '{args.pattern}' with {args.airframe} (seed {args.seed})")
    wall0 = time.perf_counter()
    try:
        flight, summary = fly_pattern(args.pattern, args.airframe, args.seed, args.altitude, settings,
                                      log_dir=None if args.no_ulog else out / "logs")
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
    if flight.autopilot is not None and flight.autopilot.logger.files:
        print(f"ULog: {flight.autopilot.logger.files[-1]}")
    if json_path:
        write_json_atomic(json_path, summary)
    return EXIT_COMPLETED


def add(sub) -> None:
    """`froshe fly`: its options."""
    from froshe_flight.fly import PATTERNS
    from froshe_flight.sim.airframe import available

    fly = sub.add_parser("fly", help="fly a scripted pattern on one simulated vehicle",
                         formatter_class=Formatter)
    fly.add_argument("--pattern", choices=PATTERNS, default="square", help="what to fly")
    fly.add_argument("--airframe", choices=available(), default="x500", help="vehicle model")
    fly.add_argument("--seed", type=SEED, default=0, help="seeds every noise source")
    fly.add_argument("--altitude", type=_FLY_ALTITUDE, default=2.0,
                     help=f"metres above home (where the estimate is at arming, as PX4's "
                          f"MIS_TAKEOFF_ALT), {FLY_ALTITUDE_M[0]:g}-{FLY_ALTITUDE_M[1]:g}")
    fly.add_argument("--settings", type=Path, default=None,
                     help="TOML file overriding froshe_flight/data/simulation.toml")
    fly.add_argument("--out", default=None, help="output folder (default out/fly-PATTERN)")
    fly.add_argument("--json", default=None, help="write the summary figures to this file")
    fly.add_argument("--no-ulog", action="store_true",
                     help="write no ULog (default: the vehicle's PX4 log in OUT/logs)")
    fly.set_defaults(func=_fly)

