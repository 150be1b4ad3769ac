"""Real-time factor of the simulator: full stack hovering vs bare JSBSim, 1/3/10 vehicles,
per airframe (the flight-stack half of `froshe bench speed`; see benchmarks/speed.py), and
the flight stack's time by part against its target's budget.

    python benchmarks/sim_speed.py [--vehicles 1 3 10] [--seconds 20] [--json PATH]
"""
from __future__ import annotations

import argparse
import sys

from benchmarks import speed
from froshe_flight.sim.airframe import available
from ground_station.report import write_json_atomic


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vehicles", type=int, nargs="+", default=[1, 3, 10])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds measured")
    ap.add_argument("--airframes", nargs="+", default=available())
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure; the median is kept")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    speed.pin_one_core()
    results = []
    print(f"{'airframe':8s} {'vehicles':>8s} {'full stack RTF':>15s} {'bare JSBSim RTF':>16s}")
    for airframe in args.airframes:
        for n in args.vehicles:
            results.append(r := speed.stack_rtfs(n, args.seconds, airframe, args.repeat))
            print(f"{airframe:8s} {n:8d} {r['full_stack_rtf']:15.1f} {r['bare_jsbsim_rtf']:16.1f}")
    for airframe in args.airframes:
        print(f"\n{airframe}\n" + speed.stack_table([r for r in results if r["airframe"] == airframe]))
    if args.json:
        write_json_atomic(args.json, {"physics_rate_hz": speed.physics_rate_hz(), "results": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
