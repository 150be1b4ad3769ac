"""Real-time factor of `froshe explore` end to end, and where the wall time goes.

    python benchmarks/explore_speed.py [--scenario 3:1600 10:6400] [--seed 1] [--json PATH]

Each scenario `N:AREA` is N UAVs exploring a generated forest of AREA m^2 with FroShe, the
whole product in lockstep on one core (vehicles = JSBSim + sensors + EKF + cascade + the
emulated autopilot with its LiDAR and streams; missions = MAVLink decode, mapping, planning,
setpoints; ground station = merge, frontiers, the strategy). Targets (issue 6): 3 UAVs
>= 30x, 10 UAVs >= 10x. The floor is the flight stack itself, which
`benchmarks/sim_speed.py` measures alone.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

from ground_station.explore import ExploreOptions, run_explore

TARGETS = {3: 30.0, 10: 10.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", nargs="+", default=["3:1600", "10:6400"], help="vehicles:area_m2")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})   # one core, as targeted
    rows = []
    print(f"{'UAVs':>4s} {'area m2':>8s} {'sim s':>7s} {'wall s':>7s} {'RTF':>6s} {'target':>7s}   "
          "wall ms per simulated s: vehicles | missions | ground station | truth+pictures")
    for spec in args.scenario:
        n, area = (float(x) for x in spec.split(":"))
        with tempfile.TemporaryDirectory() as out:
            rec = run_explore(ExploreOptions(vehicles=int(n), area_m2=area, seed=args.seed, out=out,
                                             progress=False), log=lambda s: None)
        f = rec["fleet"]
        per_s = {k: round(1000 * v / f["sim_time_s"], 1) for k, v in f["wall_by_part_s"].items()}
        target = TARGETS.get(int(n))
        rows.append({"vehicles": int(n), "area_m2": area, "sim_time_s": f["sim_time_s"],
                     "wall_time_s": f["wall_time_s"], "real_time_factor": f["real_time_factor"],
                     "target": target, "wall_ms_per_sim_s": per_s,
                     "exploration_time_s": f["exploration_time_s"]})
        print(f"{int(n):4d} {area:8.0f} {f['sim_time_s']:7.0f} {f['wall_time_s']:7.1f} "
              f"{f['real_time_factor']:6.1f} {'' if target is None else f'>= {target:.0f}':>7s}   "
              + " | ".join(f"{v:6.1f}" for v in per_s.values()))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
