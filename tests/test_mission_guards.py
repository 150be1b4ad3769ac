"""The mission's own guards, flown in lockstep through the whole stack: one vehicle's battery
falls below PX4's BAT_LOW_THR (SIM_BAT_MIN_PCT lowered, as one tests low-battery behaviour in
PX4 SITL) (it flies home inside the 1-4 m band and lands; the others
finish), and one vehicle's LiDAR stops (it holds where it can stop, then lands)."""
from __future__ import annotations

import math
import os
import time

from froshe_flight.harness.explore import ExploreOptions, run_explore


def _fly(tmp_path, hook):
    return run_explore(ExploreOptions(world="forest", area_m2=900, vehicles=2, seed=5, out=tmp_path,
                                      progress=False, time_cap_s=400, on_step=hook))


def test_a_low_battery_sends_that_vehicle_home_inside_the_band_and_the_other_finishes(tmp_path):
    def drain(t, fleet, missions):
        bat = fleet.autopilots[0].commander.battery
        if t >= 22.0 and bat.remaining > 0.14:
            bat.params["SIM_BAT_MIN_PCT"] = 0.0             # PX4 SITL's floor (50 %) lowered
            bat.consumed_mah = 0.86 * bat.params["BAT1_CAPACITY"]      # 14 % left
    rec = _fly(tmp_path, drain)
    v0, v1 = rec["vehicles"]
    went_home = [t for t in v0["transitions"] if tuple(t[1:3]) == ("explore", "return")]
    assert len(went_home) == 1 and went_home[0][3] == "battery low (14 % < 15 %)"
    assert 22.0 <= went_home[0][0] <= 24.0                          # SYS_STATUS at 1 Hz
    assert v0["outcome"] == "landed and disarmed (over home)" and v0["landed_at_end"]
    assert v1["outcome"] == "landed and disarmed (over home)"
    t = rec["truth"]
    assert t["altitude_excursions"] == 0 and t["collisions"] == 0
    assert rec["fleet"]["explored_fraction"] >= 0.99 and rec["completed"]


def test_a_silent_lidar_holds_the_vehicle_then_lands_it(tmp_path):
    held = []

    def blind(t, fleet, missions):
        unit, m = fleet.units[0], missions[0]
        if t >= 22.0 and unit.lidar is not None:
            unit.lidar = None                                          # the LiDAR stops
        if m._scan_hold is not None and m.position_map is not None:
            held.append(math.dist(m.position_map, m._scan_hold))
    rec = _fly(tmp_path, blind)
    v0, v1 = rec["vehicles"]
    landed = [t for t in v0["transitions"] if t[2] == "land"]
    assert landed[0][3] == "no LiDAR scan for 10 s, landing here"
    assert 31.5 <= landed[0][0] <= 33.5                             # last scan ~22 s, + 10 s
    assert held and max(held[len(held) // 2:]) < 0.3              # it stopped where it could
    assert v0["final_state"] == "done" and v0["landed_at_end"] and not v0["armed_at_end"]
    assert v1["outcome"] == "landed and disarmed (over home)"
    assert rec["truth"]["collisions"] == 0 and rec["fleet"]["explored_fraction"] >= 0.99


def test_a_typed_abort_lands_that_vehicle_and_the_other_explores_on(tmp_path):
    """The operator types `abort 1` (and a line that is no command) at the terminal: vehicle
    1 lands, vehicle 0 finishes the area; the record lists the command."""
    read, write = os.pipe()
    typed = os.fdopen(write, "w", buffering=1)
    log = []

    def type_in(t, fleet, missions):
        if t >= 22.0 and not missions[1].abort_requested and not log.count("typed"):
            log.append("typed")
            typed.write("hello\nabort 7\nabort 1\n")
            for _ in range(200):                      # the reader thread has it before we go on
                if missions[1].abort_requested:
                    break
                time.sleep(0.01)
    rec = run_explore(ExploreOptions(world="forest", area_m2=900, vehicles=2, seed=5, out=tmp_path,
                                     progress=False, time_cap_s=400, on_step=type_in,
                                     terminal=os.fdopen(read)), log=log.append)
    v0, v1 = rec["vehicles"]
    assert [tuple(t[1:3]) for t in v1["transitions"]].count(("explore", "abort")) == 1
    assert v1["outcome"].startswith("aborted, disarmed") and v1["landed_at_end"]
    assert v0["outcome"] == "landed and disarmed (over home)" and rec["fleet"]["explored_fraction"] >= 0.99
    assert [c["action"] for c in rec["fleet"]["operator_commands"]] == ["abort"]
    assert any("not a command: 'hello'" in s for s in log) and any("no vehicle 7 (vehicles 0-1)" in s for s in log)
