"""`froshe sitl`: N emulated PX4 vehicles on PX4 SITL's UDP ports."""
from __future__ import annotations

import argparse

from froshe_flight.cli.options import AREA, COUNT, POSITIVE, SEED, Formatter, out_dir
from froshe_flight.sim.world import MAX_AREA_M2, MIN_AREA_M2, ORIGIN_LIMITS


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
    state_dir = out_dir(args.state_dir, "--state-dir")
    tlog = out_dir(args.tlog, "--tlog") if args.tlog else None
    return serve(args.vehicles, args.speed_factor, args.home, airframes, args.seed,
                 state_dir, tlog, args.host, args.duration, out=print, world=world)


def add(sub) -> None:
    """`froshe sitl`: its options."""
    from froshe_flight.sim.world import SHAPES

    sitl = sub.add_parser("sitl", help="run N emulated PX4 vehicles on PX4 SITL's UDP ports",
                          formatter_class=Formatter)
    sitl.add_argument("--vehicles", type=COUNT, default=1, help="instances, one per PX4 SITL port set")
    sitl.add_argument("--speed-factor", type=POSITIVE, default=1.0,
                      help="simulated seconds per wall second (PX4_SIM_SPEED_FACTOR)")
    sitl.add_argument("--home", type=_home, default="47.397742,8.545594,488.0",
                      help="LAT,LON,ALT of vehicle 0 (|lat| <= 89, |lon| <= 180, |alt| <= 10000 m)")
    sitl.add_argument("--airframe", default="x500", help="airframe, or a comma list per vehicle")
    sitl.add_argument("--seed", type=SEED, default=0, help="seeds the noise and the generated world")
    sitl.add_argument("--state-dir", default=".froshe/sitl",
                      help="where each instance keeps its parameters")
    sitl.add_argument("--tlog", default=None, help="folder for per-link .tlog recordings")
    sitl.add_argument("--host", default="127.0.0.1", help="address the links bind and send to")
    sitl.add_argument("--duration", type=POSITIVE, default=None,
                      help="stop after this many simulated seconds (default: run until Ctrl-C)")
    sitl.add_argument("--world", default=None,
                      help="grass, forest or a world JSON file (adds the 360-degree LiDAR)")
    sitl.add_argument("--area", type=AREA, default=1600,
                      help=f"generated world area, {MIN_AREA_M2:g}-{MAX_AREA_M2:.0f} m^2")
    sitl.add_argument("--shape", choices=list(SHAPES), default="square", help="generated world's outline")
    sitl.set_defaults(func=_sitl)

