"""`froshe bench speed`: real-time factor of `froshe explore` for 1, 3 and 10 UAVs, next to
the flight stack alone hovering and bare JSBSim stepping the same number of models.

    froshe bench speed [--scenario 1:1600 3:1600 10:6400] [--seconds 20] [--repeat 3] [--json PATH]

All pinned to one core, each figure the median of --repeat runs (this machine's speed drifts
by a third with the host's load). A scenario `N:AREA` is N UAVs exploring a generated forest
of AREA m² with FroShe, the whole product in lockstep as `froshe explore` runs it (live map
picture included). Flight stack = JSBSim + sensors + EKF + PX4-style cascade + allocation per
vehicle, hovering, on one clock. Bare = the same JSBSim model at the same physics rate, motors
fixed at the hover command, nothing else. RTF = simulated seconds / wall seconds.

The explore runs also time the three libraries the product must use (JSBSim's step,
filterpy's Kalman predict/update, pymavlink's encode/decode): what is left of a target's
budget after them is what all of our own Python may spend per simulated second.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from collections import Counter
from contextlib import contextmanager, nullcontext

TARGETS = {3: 30.0, 10: 10.0}                  # explore RTF (issue 6)
STACK_TARGETS = {1: 300.0, 3: 100.0, 10: 30.0}  # flight stack hovering (issue 22)
DEFAULT_SCENARIOS = ("1:1600", "3:1600", "10:6400")


def physics_rate_hz() -> int:
    """The rate `froshe explore` steps JSBSim at (froshe_flight/data/simulation.toml)."""
    from froshe_flight.settings import load_settings
    return int(load_settings()["rates_hz"]["physics"])


def pin_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})   # one core, as targeted


LIBRARIES = ("jsbsim", "filterpy", "pymavlink")     # the libraries the product must use


def _timed_calls():
    """(part, owner, name): the entry points whose time is a part's. A part's figure is its
    exclusive time: a call into another timed entry point counts for that one's part."""
    from pymavlink.dialects.v20 import common

    import froshe_flight.px4.estimator as estimation
    from froshe_flight.mavlink.dialect import mavlink as development
    from froshe_flight.px4.autopilot import Autopilot
    from froshe_flight.px4.estimator import Ekf
    from froshe_flight.px4.flight_controller import FlightController
    from froshe_flight.sim.dynamics import JSBSimDynamics
    from froshe_flight.sim.lidar import Lidar
    from froshe_flight.sim.magnetic_field import WorldMagneticModel
    from froshe_flight.sim.sensors import Barometer, Gps, Imu, Magnetometer
    from ground_station.coordinator import Coordinator
    from missions.mapping import OccupancyGrid
    from missions.mission import Mission
    return (("jsbsim", JSBSimDynamics, "step"),
            ("filterpy", estimation, "kf_predict"), ("filterpy", estimation, "kf_update"),
            *(("pymavlink", d.MAVLink, name) for d in (development, common)
              for name in ("send", "parse_buffer", "decode")),     # (nested calls count once)
            ("sensors", Imu, "sample"), ("sensors", Gps, "measure"), ("sensors", Gps, "sample"),
            ("sensors", Barometer, "sample"), ("sensors", Magnetometer, "sample"),
            ("pygeomag", WorldMagneticModel, "field_ned_gauss"),
            ("estimator", Ekf, "propagate"), ("estimator", Ekf, "fuse"),
            ("estimator", Ekf, "predict_covariance"),
            ("flight control", FlightController, "step"),
            ("autopilot", Autopilot, "update"), ("autopilot", Autopilot, "publish"),
            ("autopilot", Autopilot, "publish_scan"),
            ("lidar", Lidar, "scan"),
            ("mission", Mission, "step"), ("mapping", OccupancyGrid, "insert_scan"),
            ("ground station", Coordinator, "step"))


def part_names() -> list[str]:
    return list(dict.fromkeys(part for part, _, _ in _timed_calls()))


@contextmanager
def part_clock(spent: Counter):
    """Add each part's exclusive wall time (seconds) to `spent` while the block runs."""
    calls = _timed_calls()
    originals = [(owner, name, owner.__dict__[name]) for _, owner, name in calls]
    stack = []                                   # [part, time inside nested timed calls]
    clock = time.perf_counter

    def timed(part, fn):
        def call(*args, **kwargs):
            frame = [part, 0.0]
            stack.append(frame)
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                dt = clock() - t0
                stack.pop()
                spent[part] += dt - frame[1]
                if stack:
                    stack[-1][1] += dt
        return call

    for (part, owner, name), (_, _, fn) in zip(calls, originals):
        setattr(owner, name, timed(part, fn))
    try:
        yield spent
    finally:
        for owner, name, fn in originals:
            setattr(owner, name, fn)


def measure_explore(n: int, area: float, seed: int) -> dict:
    """One `froshe explore` run: its wall split and the libraries' share, per simulated s."""
    from froshe_flight.harness.explore import ExploreOptions, run_explore

    with tempfile.TemporaryDirectory() as out, part_clock(Counter()) as spent:
        rec = run_explore(ExploreOptions(vehicles=n, area_m2=area, seed=seed, out=out, progress=True,
                                         ulog=False),
                          log=lambda s: None)
    f = rec["fleet"]
    sim_s = f["sim_time_s"]
    return {"vehicles": n, "area_m2": area, "sim_time_s": sim_s, "wall_time_s": f["wall_time_s"],
            "real_time_factor": f["real_time_factor"], "target": TARGETS.get(n),
            "wall_ms_per_sim_s": {k: round(1000 * v / sim_s, 1) for k, v in f["wall_by_part_s"].items()},
            "library_ms_per_sim_s": {lib: round(1000 * spent[lib] / sim_s, 1) for lib in LIBRARIES},
            "part_ms_per_sim_s": {part: round(1000 * spent[part] / sim_s, 1) for part in part_names()}
            | {"other": round(1000 * (f["wall_time_s"] - sum(spent.values())) / sim_s, 1)},
            "exploration_time_s": f["exploration_time_s"]}


def explore_median(n: int, area: float, seed: int, repeat: int) -> dict:
    """The median of `repeat` runs (by wall time), parts and all, with every run's RTF."""
    runs = sorted((measure_explore(n, area, seed) for _ in range(repeat)), key=lambda r: r["wall_time_s"])
    return runs[len(runs) // 2] | {"rtf_of_runs": [r["real_time_factor"] for r in runs]}


def full_stack_rtf(n: int, seconds: float, airframe: str = "x500", rate_hz: int | None = None,
                   spent: Counter | None = None) -> float:
    """RTF of n vehicles hovering; with `spent`, the measured window runs under the part
    clock and adds each part's exclusive time to it."""
    from froshe_flight.clock import SimClock
    from froshe_flight.msg import Setpoint
    from froshe_flight.frames import GeoOrigin
    from froshe_flight.vehicle import DEFAULT_HOME, Simulation, Vehicle, wait_until

    clock = SimClock(rate_hz or physics_rate_hz())
    origin = GeoOrigin(*DEFAULT_HOME)
    vehicles = [Vehicle(clock, airframe, home=(*origin.to_geodetic(0.0, 4.0 * i, 0.0)[:2],
                                               DEFAULT_HOME[2]), seed=i) for i in range(n)]
    sim = Simulation(clock, vehicles)
    if not wait_until(sim, lambda: all(v.ekf.status.converged for v in vehicles), 60.0):
        raise RuntimeError("estimators did not converge")
    for v in vehicles:
        v.fc.arm()
        v.fc.setpoint = Setpoint(position=(v.ekf.p[0], v.ekf.p[1], v.fc.ground_down_m - 2.0), yaw=0.0)
    sim.run(8.0)
    with part_clock(spent) if spent is not None else nullcontext():
        wall0 = time.perf_counter()
        sim.run(seconds)
        wall = time.perf_counter() - wall0
    assert all(v.dyn.height_agl_m() > 1.5 for v in vehicles), "a vehicle is not hovering"
    return seconds / wall


def bare_jsbsim_rtf(n: int, seconds: float, airframe: str = "x500", rate_hz: int | None = None) -> float:
    from froshe_flight.sim.airframe import load_airframe
    from froshe_flight.sim.dynamics import JSBSimDynamics
    from froshe_flight.vehicle import DEFAULT_HOME

    rate_hz = rate_hz or physics_rate_hz()
    af = load_airframe(airframe)
    dyns = [JSBSimDynamics(af, 1.0 / rate_hz, *DEFAULT_HOME) for _ in range(n)]
    hover = af.omega_max_rad_s * math.sqrt(af.hover_thrust_norm)      # rad/s
    for d in dyns:
        d.set_motor_commands([hover] * len(af.rotors))
    runs = [d.fdm.run for d in dyns]
    steps = round(seconds * rate_hz)
    wall0 = time.perf_counter()
    for _ in range(steps):
        for run in runs:
            run()
    return seconds / (time.perf_counter() - wall0)


def stack_rtfs(n: int, seconds: float, airframe: str, repeat: int) -> dict:
    """Median RTFs of the flight stack and of bare JSBSim, and one more flight-stack run under
    the part clock (its own wall time, the clock's ~15 % included, is not an RTF figure)."""
    spent = Counter()
    full_stack_rtf(n, seconds, airframe, spent=spent)
    return {"airframe": airframe, "vehicles": n,
            "full_stack_rtf": round(statistics.median(full_stack_rtf(n, seconds, airframe) for _ in range(repeat)), 1),
            "bare_jsbsim_rtf": round(statistics.median(bare_jsbsim_rtf(n, seconds, airframe) for _ in range(repeat)), 1),
            "part_ms_per_sim_s": {p: round(1000 * v / seconds, 2) for p, v in spent.most_common()}}


def stack_table(rows: list[dict]) -> str:
    """The flight stack's parts, and what the libraries leave of its target's budget."""
    parts = list(dict.fromkeys(p for r in rows for p in r["part_ms_per_sim_s"]))
    lines = [f"{'UAVs':>4s}   flight stack hovering, wall ms per simulated s by part (under the part clock)",
             f"{'':4s}   " + " ".join(f"{p[:9]:>9s}" for p in parts)
             + f" {'target':>7s} {'budget':>7s} {'JSBSim+filterpy':>16s}"]
    for r in rows:
        ms = r["part_ms_per_sim_s"]
        target = STACK_TARGETS.get(r["vehicles"])
        budget = f">= {target:.0f} {1000 / target:7.2f}" if target else f"{'':>7s} {'':>7s}"
        lines.append(f"{r['vehicles']:4d}   " + " ".join(f"{ms.get(p, 0.0):9.2f}" for p in parts)
                     + f" {budget} {ms.get('jsbsim', 0.0) + ms.get('filterpy', 0.0):16.2f}")
    return "\n".join(lines)


def explore_tables(rows: list[dict]) -> str:
    """Wall time per part of the run, then the libraries' share and the budget left."""
    lines = [f"{'UAVs':>4s} {'area m2':>8s} {'sim s':>7s} {'wall s':>7s} {'RTF':>6s} {'target':>7s}   "
             "wall ms per simulated s: vehicles | missions | ground station | truth+pictures"]
    for r in rows:
        target = "" if r["target"] is None else f">= {r['target']:.0f}"
        spread = ", ".join(f"{x:.1f}" for x in r["rtf_of_runs"])
        lines.append(f"{r['vehicles']:4d} {r['area_m2']:8.0f} {r['sim_time_s']:7.0f} {r['wall_time_s']:7.1f} "
                     f"{r['real_time_factor']:6.1f} {target:>7s}   "
                     + " | ".join(f"{v:6.1f}" for v in r["wall_ms_per_sim_s"].values())
                     + (f"   (RTF of the {len(r['rtf_of_runs'])} runs: {spread})" if len(r["rtf_of_runs"]) > 1 else ""))
    lines.append(f"\n{'UAVs':>4s}   library ms per simulated s: " + " | ".join(rows[0]["library_ms_per_sim_s"])
                 + "  = floor   RTF they allow   ms per sim s left for our code at the target (using now)")
    for r in rows:
        libs, floor = r["library_ms_per_sim_s"], sum(r["library_ms_per_sim_s"].values())
        ours = 1000 * r["wall_time_s"] / r["sim_time_s"] - floor
        left = "" if r["target"] is None else f"{1000 / r['target'] - floor:6.1f} ({ours:.1f})"
        lines.append(f"{r['vehicles']:4d}   " + " | ".join(f"{v:6.1f}" for v in libs.values())
                     + f"  = {floor:6.1f}   {1000 / max(floor, 1e-9):14.1f}   {left}")
    parts = list(rows[0]["part_ms_per_sim_s"])
    lines.append(f"\n{'UAVs':>4s}   wall ms per simulated s, by part (each part's own time; "
                 "other = the explore loop, vehicle glue, truth and pictures)")
    lines.append(f"{'':4s}   " + " ".join(f"{p[:9]:>9s}" for p in parts))
    for r in rows:
        lines.append(f"{r['vehicles']:4d}   " + " ".join(f"{r['part_ms_per_sim_s'][p]:9.1f}" for p in parts))
    return "\n".join(lines)


def scenario(text: str) -> tuple[int, float]:
    """argparse type: N:AREA."""
    n, colon, area = text.partition(":")
    try:
        out = int(n), float(area)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected VEHICLES:AREA_M2, got {text!r}")
    if not colon or out[0] < 1 or not out[1] > 0:
        raise argparse.ArgumentTypeError(f"expected VEHICLES:AREA_M2 (both > 0), got {text!r}")
    return out


def main(argv: list[str] | None = None, prog: str = "froshe bench speed") -> int:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", nargs="+", type=scenario, default=[scenario(s) for s in DEFAULT_SCENARIOS],
                    help=f"VEHICLES:AREA_M2 forests (default: {' '.join(DEFAULT_SCENARIOS)})")
    ap.add_argument("--seconds", type=float, default=20.0,
                    help="simulated seconds of hover / bare stepping measured (default: 20)")
    ap.add_argument("--seed", type=int, default=1, help="explore seed (default: 1)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per figure, the median kept (default: 3)")
    ap.add_argument("--json", default=None, help="write the figures to this file")
    args = ap.parse_args(argv)
    pin_one_core()
    rows = []
    print(f"{'UAVs':>4s} {'area m2':>8s} {'explore RTF':>12s} {'target':>7s} {'flight stack RTF':>17s} "
          f"{'bare JSBSim RTF':>16s}")
    for n, area in args.scenario:
        ex = explore_median(n, area, args.seed, args.repeat)
        stack = stack_rtfs(n, args.seconds, "x500", args.repeat)
        rows.append({"vehicles": n, "area_m2": area, "explore": ex, "flight_stack_rtf": stack["full_stack_rtf"],
                     "bare_jsbsim_rtf": stack["bare_jsbsim_rtf"],
                     "flight_stack_part_ms_per_sim_s": stack["part_ms_per_sim_s"]})
        target = "" if ex["target"] is None else f">= {ex['target']:.0f}"
        print(f"{n:4d} {area:8.0f} {ex['real_time_factor']:12.1f} {target:>7s} "
              f"{stack['full_stack_rtf']:17.1f} {stack['bare_jsbsim_rtf']:16.1f}", flush=True)
    print("\n" + explore_tables([r["explore"] for r in rows]))
    print("\n" + stack_table([{"vehicles": r["vehicles"], "part_ms_per_sim_s": r["flight_stack_part_ms_per_sim_s"]}
                              for r in rows]))
    if args.json:
        from ground_station.report import write_json_atomic
        write_json_atomic(args.json, {"physics_rate_hz": physics_rate_hz(), "seed": args.seed,
                                      "repeat": args.repeat, "hover_seconds": args.seconds,
                                      "airframe": "x500", "scenarios": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
