"""Full stack over non-convex areas: no fence excursion, no geofence failsafe, everyone landed;
and a vehicle the autopilot's geofence takes out of OFFBOARD is recovered or landed, never
left hovering. (The whole shape x seed x strategy x fleet matrix is a measurement in
docs/results/README.md, `froshe bench paper --shapes`; here a handful of its combinations.)"""
from __future__ import annotations

import re

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from froshe_flight.px4.geofence import FenceShape
from froshe_flight.sim.world import generate
from froshe_flight.harness.explore import ExploreOptions, run_explore
from ground_station.report import problems


def _check_clean(rec, n):
    t = rec["truth"]
    assert t["coverage_reachable"] >= 0.99
    assert t["collisions"] == 0 and t["altitude_excursions"] == 0
    assert t["max_fence_excursion_m"] == 0.0 and t["geofence_breaches"] == 0
    assert rec["completed"] and problems(rec) == [] and rec["reason"].startswith("explored ")
    assert "failsafe" not in rec["reason"]
    assert len(rec["vehicles"]) == n
    for v in rec["vehicles"]:
        assert v["landed_at_end"] and not v["armed_at_end"] and v["failsafes"] == []
        assert v["outcome"] == "landed and disarmed (over home)"


@pytest.mark.parametrize("world,shape,seed,strategy,n", [
    ("forest", "L", 0, "froshe", 3),
    ("forest", "U", 1, "greedy", 2),
    ("forest", "notched", 2, "burgard", 3),
    ("forest", "random", 3, "froshe", 2),
    ("grass", "random", 4, "burgard", 3),            # 4 m/s: the fence lies 6.4 m out
])
def test_non_convex_area_flown_clean(tmp_path, world, shape, seed, strategy, n):
    rec = run_explore(ExploreOptions(world=world, shape=shape, seed=seed, strategy=strategy,
                                     vehicles=n, out=tmp_path, progress=False, time_cap_s=600))
    _check_clean(rec, n)


def test_a_geofence_failsafe_is_recovered_twice_then_landed_and_its_batch_reallocated(tmp_path):
    """Vehicle 0's autopilot gets a fence 10 m inside the area (tighter than the mission's,
    which lies 2.886 m outside it): every approach to an edge trips GF_ACTION = Hold."""
    # 3600 m2: exploring lasts long enough for three trips of the fence (1600 m2 is explored
    # in ~60 s, with two)
    world = generate("forest", 3600, seed=0, shape="L")
    tight = np.asarray(Polygon(world.area).buffer(-10.0, join_style="mitre").exterior.coords)[:-1]
    log = []

    def tighten(t, fleet, missions):
        m = missions[0]
        if t >= 18.0 and m.guard is not None and not getattr(m, "_tightened", False):
            fleet.autopilots[0].commander.geofence.shapes = [
                FenceShape(True, polygon_ned=[tuple(p) for p in tight - np.asarray(m.offset)])]
            m._tightened = True

    rec = run_explore(ExploreOptions(world="forest", area_m2=3600, shape="L", seed=0, vehicles=3,
                                     out=tmp_path, on_step=tighten, time_cap_s=600), log=log.append)
    v0 = rec["vehicles"][0]
    assert [f[1:] for f in v0["failsafes"]] == [("AUTO.LOITER", "Geofence violated", "recover")] * 2 + \
        [("AUTO.LOITER", "Geofence violated", "land")]
    assert v0["geofence_breaches"] >= 3            # (a breach may flicker at the edge while it holds)
    assert [t[1:3] for t in v0["transitions"]].count(("recover", "prestream")) == 2
    assert "no recovery left after 2, landing in place" in v0["outcome"]
    assert v0["landed_at_end"] and not v0["armed_at_end"]
    told = [s for s in log if "OPERATOR: the vehicle left OFFBOARD (AUTO.LOITER, PX4: 'Geofence violated')" in s]
    assert len(told) == 3
    # while it recovered, the ground station handed its batch on; the others finished the job
    assert sum(bool(re.search(r"vehicle 0 stopped exploring \((recover|prestream|offboard)\): its batch goes "
                              "to the others", s)) for s in log) >= 1
    assert rec["truth"]["coverage_reachable"] >= 0.99 and rec["completed"]
    for v in rec["vehicles"][1:]:
        assert v["failsafes"] == [] and v["outcome"] == "landed and disarmed (over home)"
    assert problems(rec) == [] and rec["truth"]["collisions"] == 0
    # the run completed, and its reason still says what the autopilot did to vehicle 0
    assert "; vehicle 0: 3 autopilot failsafes (AUTO.LOITER: 'Geofence violated') -> recover, recover, " \
           "land; landed and disarmed (failsafe (AUTO.LOITER, PX4: 'Geofence violated'): no recovery " \
           "left after 2, landing in place)" in rec["reason"]


def test_an_obstacle_polygon_is_a_hole_of_the_area_flown_round_and_fenced_out(tmp_path):
    """An L-shaped building inside a forest: no frontier inside it, no path across its corners,
    an exclusion fence for PX4, and the truth clearance counts its walls."""
    w = generate("forest", 900, seed=1)
    hole = np.array([(12, 10), (20, 10), (20, 14), (16, 14), (16, 20), (12, 20)], float)
    building = Polygon(hole)
    w.trees = np.array([t for t in w.trees if building.distance(Point(t[0], t[1])) > 1.5])
    w.obstacles = [hole]
    path = tmp_path / "building.json"
    w.save(path)
    fences = {}

    def look(t, fleet, missions):
        fences.update({i: [s.inclusion for s in ap.commander.geofence.shapes]
                       for i, ap in enumerate(fleet.autopilots)})

    rec = run_explore(ExploreOptions(world=str(path), vehicles=2, out=tmp_path / "run", progress=False,
                                     time_cap_s=600, on_step=look))
    _check_clean(rec, 2)
    assert fences == {0: [True, False], 1: [True, False]}               # PX4: area in, building out
    assert rec["truth"]["min_trunk_clearance_m"] >= 0.386               # walls and trunks alike
