"""`froshe explore` end to end: full stack in lockstep, the guard, abort, link loss, real UDP."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink import mavutil
from shapely.geometry import Polygon

from froshe_flight.clock import SimClock
from froshe_flight.frames import GeoOrigin
from froshe_flight.mavlink.link import LinkKind, MavlinkLink
from froshe_flight.mavlink.transport import MemoryTransport
from froshe_flight.harness.explore import ExploreOptions, run_explore, run_explore_realtime
from ground_station.report import problems
from missions.area import offset
from missions.guard import SetpointGuard
from missions.link import LockstepLink
from missions.mission import Mission, MissionConfig

RECORD_KEYS = {"world", "strategy", "vehicles", "fleet", "truth", "seed"}


def _check_success(rec, n):
    assert RECORD_KEYS <= set(rec)
    assert len(rec["vehicles"]) == n
    t = rec["truth"]
    assert t["coverage_reachable"] >= 0.99
    assert t["collisions"] == 0 and t["altitude_excursions"] == 0
    assert t["max_fence_excursion_m"] == 0.0 and t["geofence_breaches"] == 0
    for v in rec["vehicles"]:
        assert v["final_state"] == "done" and v["landed_at_end"] and not v["armed_at_end"]
        assert v["outcome"] == "landed and disarmed (over home)" and v["failsafes"] == []
        assert v["setpoints"]["sent"] > 0 and v["path_length_m"] > 1.0
        # the carrot runs on from the last setpoint at most at v_max: the guard's v_max dt
        # limit holds only the first climb from take-off height into the band (~5 ticks)
        assert v["setpoints"]["rate_limited"] <= 10
        assert {"collecting", "herding"} & set(v["mode_time_s"])
    assert rec["fleet"]["exploration_time_s"] > 0
    assert rec["fleet"]["coverage_curve"][-1][1] >= 0.99


@pytest.mark.parametrize("n", [1, 3])
def test_explore_small_forest_full_stack(tmp_path, n):
    rec = run_explore(ExploreOptions(world="forest", area_m2=400, vehicles=n, seed=2,
                                     out=tmp_path, progress=False))
    _check_success(rec, n)
    assert (tmp_path / "record.json").is_file() and (tmp_path / "map.png").is_file()
    swarm = rec["strategy_trace"]["swarm_estimator"]          # FroShe: r_s 10 Hz, r_f 1 Hz
    assert swarm["frontier_updates"] >= 10
    # 9 steps at r_s between consecutive frontier updates; none after the one that ends it
    assert swarm["steps"] == 9 * (swarm["frontier_updates"] - 1)


def test_same_seed_same_record(tmp_path):
    def run(d):
        rec = run_explore(ExploreOptions(world="forest", area_m2=400, vehicles=1, seed=4,
                                         out=tmp_path / d, progress=False))
        for k in ("wall_time_s", "real_time_factor", "wall_by_part_s"):
            rec["fleet"].pop(k)
        return rec
    assert run("a") == run("b")


def test_guard_keeps_hostile_setpoints_off_the_link():
    clock = SimClock(250)
    ours, theirs = MemoryTransport.pair()
    link = LockstepLink(ours, clock)
    origin = GeoOrigin(47.0, 8.0, 400.0)
    area = np.array([[0, 0], [20, 0], [20, 20], [0, 20]], float)
    latlon = np.array([origin.to_geodetic(x, y, 0)[:2] for x, y in area])
    m = Mission(0, link, latlon, origin, MissionConfig(), log=lambda s: None)
    m.home, m.offset = (47.0, 8.0, 400.0, 0.0), (0.0, 0.0)
    m.guard = SetpointGuard(offset(Polygon(area), 2.0), 0.0, 0.0, (1.0, 4.0), 1.0, 1.0)
    m.guard.reset_to((10.0, 10.0, -2.0))
    hostile = [((math.nan, 1.0, -2.0), (0, 0, 0)), ((10.0, 10.0, -10.0), (0, 0, 0)),
               ((200.0, 10.0, -2.0), (0, 0, 0)), ((10.0, 10.0, -2.0), (50.0, 0, 0)),
               ((10.0, math.inf, -2.0), (0, 0, 0)), ((10.0, 10.0, -2.0), (0, 0, math.nan))]
    for pos, vel in hostile * 5:
        m._stream(pos, vel)
    rx = MavlinkLink(theirs, LinkKind.ONBOARD, 1, 1, clock)
    sent = [x for x in rx.receive() if x.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    c = m.guard.counts
    assert len(sent) == c.sent == 15 and c.refused == 15 and c.clamped == 15
    for s in sent:
        assert all(math.isfinite(v) for v in (s.x, s.y, s.z, s.vx, s.vy, s.vz))
        assert -2.05 <= s.x <= 22.05 and -2.05 <= s.y <= 22.05
        assert -4.0 <= s.z <= -1.0 and math.hypot(s.vx, s.vy) <= 1.0 + 1e-9


def test_a_target_clamped_to_the_fence_keeps_no_velocity_through_it():
    """PX4 adds the velocity feed-forward to its position loop: held on the fence with 1 m/s
    outwards, the vehicle would settle beyond it. The tangential part stays."""
    area = np.array([[0, 0], [20, 0], [20, 20], [0, 20]], float)
    guard = SetpointGuard(offset(Polygon(area), 2.0), 0.0, 0.0, (1.0, 4.0), 1.0, 1.0)
    guard.reset_to((21.5, 10.0, -2.0))
    (x, y, _), (vx, vy, _), _ = guard.check((22.5, 10.0, -2.0), (0.6, 0.8, 0.0))
    assert x < 22.0 and y == 10.0 and vx == 0.0 and vy == 0.8 and guard.counts.clamped == 1
    _, (vx, vy, _), _ = guard.check((22.5, 10.0, -2.0), (-0.6, 0.8, 0.0))   # already heading back in
    assert (vx, vy) == (-0.6, 0.8)


def test_abort_mid_mission_lands_everyone_and_writes_the_record(tmp_path):
    rec = run_explore(ExploreOptions(world="forest", area_m2=400, vehicles=3, seed=5, out=tmp_path,
                                     abort_at_s=25.0, progress=False))   # explores 17-33 s
    assert rec["fleet"]["aborted"]
    for v in rec["vehicles"]:
        assert v["final_state"] == "done" and v["landed_at_end"] and not v["armed_at_end"]
        assert [t[1] for t in v["transitions"] if t[2] == "abort"] == ["explore"]
    assert rec["truth"]["collisions"] == 0
    assert (tmp_path / "record.json").is_file()
    assert not rec["completed"]                      # the record says so, and the CLI exits 3
    assert problems(rec, 0.99, "operator abort at 25 s") == [
        "operator abort at 25 s", f"explored {100 * rec['fleet']['explored_fraction']:.1f} %, short of the 99 % target"]
    assert rec["reason"] == "; ".join(problems(rec, 0.99, "operator abort at 25 s"))


def test_an_incomplete_run_exits_3_and_says_each_vehicles_outcome(tmp_path, capsys):
    from froshe_flight.cli import main
    rc = main(["explore", "--world", "forest", "--area", "400", "--vehicles", "1", "--seed", "5",
               "--time-cap", "22", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 3
    assert "(target not reached)" in out and "vehicle 0: aborted, disarmed (time cap 22 s reached -> land) -- landed, disarmed" in out
    assert "result: INCOMPLETE - time cap 22 s reached; explored " in out


def test_link_cut_reallocates_and_the_others_finish(tmp_path):
    rec = run_explore(ExploreOptions(world="forest", area_m2=400, vehicles=3, seed=6, out=tmp_path,
                                     cut_link_of=1, cut_link_at_s=30.0, progress=False))
    assert rec["fleet"]["links_lost"] == [1]
    assert rec["truth"]["coverage_reachable"] >= 0.99
    others = [v for v in rec["vehicles"] if v["vehicle"] != 1]
    assert all(v["final_state"] == "done" and v["landed_at_end"] for v in others)
    cut = rec["vehicles"][1]
    assert cut["landed_at_end"]                      # its own failsafe (COM_OBL_RC_ACT = Land)
    assert rec["truth"]["collisions"] == 0


def test_mission_over_real_udp_against_sitl_reaches_waypoints_and_lands(tmp_path):
    rec = run_explore_realtime(ExploreOptions(world=str(_tiny_world(tmp_path)), vehicles=1, seed=1,
                                              out=tmp_path / "out", time_cap_s=150.0),
                               log=lambda s: None)
    v = rec["vehicles"][0]
    states = [t[2] for t in v["transitions"]]
    assert "explore" in states and v["final_state"] == "done"
    assert v["path_length_m"] > 2.0 and v["setpoints"]["sent"] > 20
    assert rec["fleet"]["explored_fraction"] > 0.9
    tlog = mavutil.mavlink_connection(str(tmp_path / "out" / "vehicle0.tlog"))
    kinds = []
    while (m := tlog.recv_match()) is not None:
        kinds.append(m.get_type())
    assert kinds.count("HEARTBEAT") > 20 and "OBSTACLE_DISTANCE" in kinds     # the GS's tlog,
    assert kinds.count("SET_POSITION_TARGET_LOCAL_NED") > 20                   # both directions


def _tiny_world(tmp_path):
    from froshe_flight.sim.world import generate
    w = generate("grass", 100, seed=0)
    w.name = "tiny"
    path = tmp_path / "tiny.json"
    w.save(path)
    return path


def test_scans_can_come_over_a_separate_lidar_connection(tmp_path):
    rec = run_explore(ExploreOptions(world="forest", area_m2=400, vehicles=1, seed=3, out=tmp_path,
                                     separate_scan_link=True, progress=False))
    _check_success(rec, 1)
    (v,) = rec["vehicles"]
    configured = next(t[0] for t in v["transitions"] if t[1] == "wait_health")
    scans = v["scans"]["inserted"] + v["scans"]["dropped_band"]
    # the LiDAR link's full 10 Hz (the vehicle link, asked for 5 Hz, now sends none)
    assert scans == pytest.approx(10 * (rec["fleet"]["sim_time_s"] - configured), rel=0.03)
    assert v["scans"]["dropped_stale"] == 0


def test_a_stalled_record_says_what_happened_to_each_vehicle():
    """The run the issue reported: 63.9 % explored, a vehicle left hovering, exit status 0 and
    'explored 63.9 % in None s'. The summary, the reason and the exit status now say it."""
    from froshe_flight.cli import outcome_code
    from ground_station.report import conclude, summary_table
    rec = {"fleet": {"exploration_time_s": None, "explored_fraction": 0.639, "sim_time_s": 123.0},
           "truth": {"coverage_reachable": 0.64, "min_trunk_clearance_m": 0.6, "collisions": 0,
                     "altitude_excursions": 0, "max_fence_excursion_m": 0.0, "geofence_breaches": 1},
           "vehicles": [{"vehicle": 0, "path_length_m": 50.0, "mode_time_s": {}, "setpoints": {},
                         "final_state": "recover", "outcome": "still in recover at the end of the run (armed)",
                         "failsafes": [(80.5, "AUTO.LOITER", "Geofence violated", "recover")],
                         "landed_at_end": False, "armed_at_end": True},
                        {"vehicle": 1, "path_length_m": 60.0, "mode_time_s": {}, "setpoints": {},
                         "final_state": "done", "outcome": "landed and disarmed (over home)", "failsafes": [],
                         "landed_at_end": True, "armed_at_end": False}]}
    conclude(rec, "time cap 123 s reached", False, None, 0.99)
    text = summary_table(rec)
    assert "explored 63.9 % (target not reached)" in text and "None s" not in text
    assert "vehicle 0: still in recover at the end of the run (armed) -- IN THE AIR, ARMED" in text
    assert "vehicle 1: landed and disarmed (over home) -- landed, disarmed" in text
    assert problems(rec) == ["explored 63.9 %, short of the 99 % target",
                             "vehicle 0 still in recover at the end of the run (armed), ended in the air, armed"]
    assert (rec["completed"], rec["status"], outcome_code(rec)) == (False, "incomplete", 3)
    assert rec["reason"] == ("time cap 123 s reached; explored 63.9 %, short of the 99 % target; "
                             "vehicle 0 still in recover at the end of the run (armed), ended in the air, armed; "
                             "vehicle 0: 1 autopilot failsafe (AUTO.LOITER: 'Geofence violated') -> recover; "
                             "still in recover at the end of the run (armed)")
    assert f"result: INCOMPLETE - {rec['reason']}" in text


@pytest.mark.parametrize("outage_s, how", [
    (2.0, "during a link outage; airborne: taking back OFFBOARD control"),   # failsafe began landing
    (20.0, "link back; disarmed: arm and take off again"),                  # landed by its failsafe
])
def test_a_link_that_comes_back_is_reported_and_the_vehicle_resumes(tmp_path, outage_s, how):
    lines = []
    rec = run_explore(ExploreOptions(world="forest", area_m2=400, vehicles=1, seed=2, out=tmp_path,
                                     cut_link_of=0, cut_link_at_s=30.0, cut_link_for_s=outage_s),
                      log=lines.append)                                   # explores from 17 s
    assert rec["completed"] and rec["truth"]["coverage_reachable"] >= 0.99
    assert rec["truth"]["collisions"] == 0 and rec["truth"]["max_fence_excursion_m"] <= 0.3
    (v,) = rec["vehicles"]
    assert v["final_state"] == "done" and v["landed_at_end"] and not v["armed_at_end"]
    resumed = [t for t in v["transitions"] if how in t[3]]
    assert len(resumed) == 1 and 30.0 < resumed[0][0] <= 30.0 + outage_s + 1.0
    assert [t[2] for t in v["transitions"] if t[0] > resumed[0][0]][-4:] == ["explore", "return", "land", "done"]
    events = rec["fleet"]["link_events"]
    if outage_s < 3.0:                                        # shorter than a lost link
        assert events == [] and not any("link lost" in s for s in lines)
    else:                                                     # lost 3 s after the last heartbeat
        assert [(e[1], e[2]) for e in events] == [(0, "lost"), (0, "back")]
        assert 31.0 < events[0][0] < 33.5 and 30.0 + outage_s <= events[1][0] < 30.0 + outage_s + 1.5
        assert sum("vehicle 0 link lost" in s for s in lines) == sum("vehicle 0 link back" in s for s in lines) == 1


def test_the_record_says_where_each_vehicles_exploring_time_went(tmp_path):
    """Per vehicle: time exploring (as its transitions say), path and mean speed while
    exploring (within the forest's 1 m/s), time stopped and far from every frontier; for the
    fleet, how often the same cell was mapped (sum of own maps over their union, 1..n)."""
    rec = run_explore(ExploreOptions(world="forest", area_m2=400, vehicles=2, seed=5, out=tmp_path,
                                     progress=False))
    assert rec["completed"]
    for v in rec["vehicles"]:
        f, tr = v["figures"], v["transitions"]
        entered = next(t[0] for t in tr if t[2] == "explore")
        left = next(t[0] for t in tr if t[1] == "explore")
        assert abs(f["explore_s"] - (left - entered)) <= 1.5             # sampled at 1 Hz
        assert 0 < f["explore_path_m"] < v["path_length_m"]
        assert f["mean_speed_m_s"] == pytest.approx(f["explore_path_m"] / f["explore_s"], abs=5e-3)   # rounding
        assert 0.2 < f["mean_speed_m_s"] <= 1.0
        assert 0 <= f["stopped_s"] <= f["explore_s"] and 0 <= f["far_from_frontier_s"] <= f["explore_s"]
    assert 1.0 <= rec["fleet"]["map_redundancy"] <= 2.0
