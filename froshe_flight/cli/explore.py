"""`froshe explore`: the main job, the lockstep harness on the chosen world."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from froshe_flight.cli.options import (AREA, COUNT, POSITIVE, SEED, STRATEGIES, Formatter,
                                       add_web_options, number, out_dir, out_file, outcome_code,
                                       page_error, web_options)
from froshe_flight.sim.world import MAX_AREA_M2, MIN_AREA_M2


def _explore(args: argparse.Namespace) -> int:
    # The CLI and the harness are the only froshe_flight code that reaches into the mission
    # and ground-station side (here lazily), so the core never depends on them.
    from froshe_flight.harness.explore import ExploreOptions, prepare_world, run_explore, run_explore_realtime
    from ground_station.report import fresh_folder, summary_table, write_json_atomic
    from ground_station.web.server import WebServerError

    web = web_options(args)
    pace = args.pace if args.pace is not None else (5.0 if web and not args.realtime else 0.0)
    if args.out is None:                     # a run of its own: -2, -3 ... when the folder holds one
        shape = f"-{args.shape}" if args.shape != "square" else ""
        name = Path(args.world).stem + (f"{shape}-{args.area:g}" if args.world in ("grass", "forest") else "")
        out = fresh_folder(Path(f"out/explore/{name}-{args.strategy}-{args.vehicles}uav-s{args.seed}"))
    else:
        out = Path(args.out)
    opt = ExploreOptions(world=args.world, area_m2=args.area, shape=args.shape, vehicles=args.vehicles,
                         strategy=args.strategy, seed=args.seed, out=out,
                         tlogs=args.tlogs, ulog=not args.no_ulog, time_cap_s=args.time_cap, airframes=tuple(args.airframe.split(",")),
                         web=web, pace=pace or None, terminal=sys.stdin if sys.stdin.isatty() else None,
                         frontier_hz=args.frontier_hz, frontier_latency_s=args.frontier_latency,
                         executor=args.executor)
    world = prepare_world(opt)
    out_dir(opt.out, "--out")
    json_path = out_file(args.json, "--json") if args.json else None
    if args.out is not None and (out / "record.json").exists():
        print(f"-- {out} holds an earlier run: this run replaces its outputs")
    print(f"-- Exploring {world.name} ({world.area_m2():g} m^2) with {args.vehicles} UAV(s), {args.strategy}")
    try:
        record = run_explore_realtime(opt, world=world) if args.realtime else run_explore(opt, world=world)
    except WebServerError as exc:
        raise page_error(exc) from None
    print(summary_table(record))
    print(f"Output: {opt.out}/ (record.json, map.png, coverage.png, live_map.png, summary.txt, replay.npz; "
          f"watch it again: froshe replay {opt.out})")
    if json_path:
        write_json_atomic(json_path, record)
    return outcome_code(record)


def add(sub) -> None:
    """`froshe explore`: its options."""
    from froshe_flight.sim.world import SHAPES

    ex = sub.add_parser("explore", help="the main job: UAVs explore a world with FroShe, all in lockstep",
                        formatter_class=Formatter)
    ex.add_argument("--world", default="forest", help="grass, forest or a world JSON file")
    ex.add_argument("--area", type=AREA, default=1600,
                    help=f"generated world area, {MIN_AREA_M2:g}-{MAX_AREA_M2:.0f} m^2")
    ex.add_argument("--shape", choices=list(SHAPES), default="square",
                    help="generated world's outline (random: a simple polygon drawn from --seed)")
    ex.add_argument("--vehicles", type=COUNT, default=3, help="UAVs")
    ex.add_argument("--strategy", choices=STRATEGIES, default="froshe", help="exploration strategy")
    ex.add_argument("--airframe", default="x500", help="airframe, or a comma list per vehicle")
    ex.add_argument("--seed", type=SEED, default=0, help="seeds the world, the noise and the strategy")
    ex.add_argument("--time-cap", type=POSITIVE, default=3600.0, help="simulated seconds")
    ex.add_argument("--frontier-hz", type=number(float, 0, strict=True, high=50.0, unit=" Hz"),
                    default=None, help="frontier processor rate, every strategy alike "
                                       "(default: FroShe's r_f, 1 Hz)")
    ex.add_argument("--frontier-latency", type=number(float, 0, high=60.0, unit=" s"), default=0.0,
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
    ex.add_argument("--no-ulog", action="store_true",
                    help="write no ULog (each vehicle's flight log, as PX4's logger: OUT/logs/vehicleN/)")
    ex.add_argument("--realtime", action="store_true",
                    help="UDP on PX4's ports at wall-clock pace (visible to MAVSDK/QGC)")
    add_web_options(ex, "the run")
    ex.add_argument("--pace", type=number(float, 0), default=None,
                    help="cap the run at this many simulated seconds per wall second so a person can "
                         "watch (default: 5 with --web, else none; 0: none)")
    ex.set_defaults(func=_explore)

