"""The mission planner on hand-built maps: clearance of planned paths, the bounded Dijkstra
and the batched line-of-sight test against their plain forms, the escape leg out of an
inflated obstacle, and paths and carrots round concave corners and obstacle polygons."""
from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import Polygon

from missions.area import Area, segments_inside
from missions.gridgraph import INFLATE_M, GridGraph, inflated_occupancy
from missions.mapping import OccupancyGrid
from missions.planner import (PathPlanner, TrajectoryFollower, _CoarseGrid, coarse_masks, shortcut,
                              stopping_point)

AREA = np.array([[0, 0], [20, 0], [20, 20], [0, 20]], float)
TRUNK = (10.0, 10.0)


def _forest_grid(trunks=(TRUNK,), radius=0.3):
    """All known free, trunks as occupied discs."""
    g = OccupancyGrid(AREA, 0.2, margin_m=0.0)
    g.logodds[:] = -1.0
    cx, cy = g.cell_centres()
    for tx, ty in trunks:
        g.logodds[np.hypot(cx - tx, cy - ty) <= radius] = 2.0
    return g


def test_planned_path_keeps_the_inflation_clearance_around_a_trunk():
    g = _forest_grid()
    path = PathPlanner().plan(g, (10.0, 4.0), (10.0, 16.0))             # trunk straight ahead
    assert path[0] == (10.0, 4.0) and math.dist(path[-1], (10.0, 16.0)) < 0.3
    s = np.linspace(0, 1, 400)
    clearance = min(math.dist((a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t), TRUNK) - 0.3
                    for a, b in zip(path, path[1:]) for t in s)
    assert clearance >= INFLATE_M - 0.2                                 # inflation, minus one cell


def test_bounded_dijkstra_gives_the_full_search_path():
    rng = np.random.default_rng(0)
    g = _forest_grid(trunks=[tuple(p) for p in rng.uniform(2, 18, (25, 2))])
    blocked, known_free, k = coarse_masks(g, 0.4, INFLATE_M)
    graph = GridGraph(_CoarseGrid(g, k, known_free), known_free)
    cells = np.argwhere(known_free)
    for _ in range(40):
        a, b = cells[rng.integers(len(cells))], cells[rng.integers(len(cells))]
        s, gcell, route = graph.route((a + 0.5) * 0.4, (b + 0.5) * 0.4)
        _, pred = dijkstra(graph.matrix, indices=[graph.flat(*s)], return_predecessors=True)
        assert route == graph.path(pred[0], gcell)


def _shortcut_reference(pts, mask, cg):
    """The plain loop: from each kept point, the furthest point with a free straight line."""
    def free(a, b):
        n = int(math.ceil(math.dist(a, b) / (cg.res * 0.5))) + 1
        ix, iy = cg.cell_of(np.linspace(a[0], b[0], n), np.linspace(a[1], b[1], n))
        return bool(cg.inside(ix, iy).all() and mask[ix, iy].all())
    out, i = [pts[0]], 0
    while i < len(pts) - 1:
        j = len(pts) - 1
        while j > i + 1 and not free(pts[i], pts[j]):
            j -= 1
        out.append(pts[j])
        i = j
    return out


def test_batched_line_of_sight_shortcut_equals_the_plain_loop():
    rng = np.random.default_rng(1)
    g = _forest_grid(trunks=[tuple(p) for p in rng.uniform(2, 18, (30, 2))])
    blocked, known_free, k = coarse_masks(g, 0.4, INFLATE_M)
    cg = _CoarseGrid(g, k, known_free)
    for _ in range(30):
        pts = [tuple(p) for p in rng.uniform(-1, 21, (int(rng.integers(3, 40)), 2))]
        assert shortcut(pts, known_free, cg) == _shortcut_reference(pts, known_free, cg)


def test_the_leg_out_of_an_inflated_trunk_is_not_a_blocked_path():
    """A thin trunk mapped late leaves the vehicle inside its inflation: leaving is fine,
    another obstacle further along the path is not."""
    g = _forest_grid()
    planner, follower = PathPlanner(), TrajectoryFollower(1.0, 1.0)
    follower.set_path([(10.0, 10.7), (10.0, 14.0)])                    # starts 0.4 m off the trunk
    assert not planner.path_blocked(g, follower)
    g2 = _forest_grid(trunks=(TRUNK, (10.0, 13.2)))
    assert planner.path_blocked(g2, follower)


def test_a_replan_at_speed_starts_its_route_where_the_vehicle_can_stop():
    """Moving east at 1 m/s (1 m/s^2 braking), a goal to the north: the path runs 0.5 m on
    east to the stopping point and turns there, instead of turning on the spot."""
    g = _forest_grid(trunks=((3.0, 3.0),))
    stop = stopping_point((10.0, 6.0), (1.0, 0.0), 1.0)
    assert stop == (10.5, 6.0)
    path = PathPlanner().plan(g, (10.0, 6.0), (10.0, 16.0), stop)
    assert path[:2] == [(10.0, 6.0), (10.5, 6.0)] and math.dist(path[-1], (10.0, 16.0)) < 0.3
    assert PathPlanner().plan(g, (10.0, 6.0), (10.0, 16.0))[1] != (10.5, 6.0)


def test_no_detour_through_the_stopping_point_when_an_obstacle_lies_before_it():
    g = _forest_grid(trunks=((11.0, 6.0),))                            # 0.7 m from the trunk surface
    stop = stopping_point((10.0, 6.0), (1.0, 0.0), 1.0)
    path = PathPlanner().plan(g, (10.0, 6.0), (10.0, 16.0), stop)
    assert path[0] == (10.0, 6.0) and stop not in path


def test_inflation_is_a_disk_in_metres():
    """0.7 m around one occupied cell of 0.2 m: centre offsets up to 3.5 cells, so (3, 1)
    (0.63 m) is inflated and (3, 2) (0.72 m) is not -- not rounded up to a 4-cell disk."""
    g = _forest_grid(trunks=())
    g.logodds[50, 50] = 2.0
    occ = inflated_occupancy(g, 0.7)
    assert occ[53, 51] and occ[50, 53] and not occ[53, 52] and not occ[50, 54]
    cx, cy = g.cell_centres()
    d = np.hypot(cx - cx[50, 50], cy - cy[50, 50])
    assert occ[d <= 0.7].all() and not occ[d > 0.7 + 1e-6].any()


def _known_free(area):
    g = OccupancyGrid(area, 0.2)
    g.logodds[:] = -1.0                                  # everything mapped free, outside too
    return g


def _carrots_inside(region, path, v=1.0, a=1.0):
    f = TrajectoryFollower(v, a)
    f.set_path(path, keep_speed=False)
    carrots = []
    while not f.finished:
        carrots.append(f.step(0.05)[0])
    xy = np.array(carrots)
    return bool(shapely.intersects_xy(region, xy[:, 0], xy[:, 1]).all()), len(carrots)


def test_paths_and_carrots_round_the_concave_corner_of_an_l():
    """From one arm of an L to the other, the free map alone would cut across the notch; the
    path keeps to the region (2 m beyond the area, 0.886 m inside the 2.886 m fence)."""
    area = Area(np.array([(0, 0), (40, 0), (40, 20), (20, 20), (20, 40), (0, 40)], float),
                margin_m=2.0, brake_m=0.886)
    g = _known_free(area)
    start, goal = (35.0, 15.0), (15.0, 35.0)
    assert not segments_inside(area.region, start, [goal])[0]              # the notch's way
    path = PathPlanner().plan(g, start, goal)
    assert math.dist(path[-1], goal) < 0.3
    legs = [segments_inside(area.region, p, [q])[0] for p, q in zip(path, path[1:])]
    assert all(legs) and len(path) >= 3                                     # bent round the corner
    inside, n = _carrots_inside(area.region, path)
    assert inside and n > 100
    # the stopping-point detour is not taken across the notch either
    stop = stopping_point(start, (0.0, 1.0), 1.0)                           # moving east at 1 m/s
    detoured = PathPlanner().plan(g, start, goal, stop)
    assert all(segments_inside(area.region, p, [q])[0] for p, q in zip(detoured, detoured[1:]))


def test_an_obstacle_polygon_is_flown_round_at_the_braking_margin():
    hole = np.array([(8, 4), (12, 4), (12, 16), (8, 16)], float)
    area = Area(AREA, [hole], margin_m=2.0, brake_m=0.886)
    g = _known_free(area)                                # the hole itself not even mapped
    path = PathPlanner().plan(g, (10.0, 2.0), (10.0, 18.0))
    assert math.dist(path[-1], (10.0, 18.0)) < 0.3
    assert all(segments_inside(area.region, p, [q])[0] for p, q in zip(path, path[1:]))
    pts = shapely.points(np.array([pt for p, q in zip(path, path[1:])
                                   for pt in np.linspace(p, q, 50)]))
    assert shapely.distance(Polygon(hole), pts).min() >= 0.886 - 1e-6
    assert _carrots_inside(area.region, path)[0]


def test_a_square_area_leaves_every_planning_cell_usable():
    """The region of a square is the grid itself: no coarse cell is lost to it (the square
    worlds plan exactly as before the region existed)."""
    g = _known_free(Area(AREA, margin_m=2.0, brake_m=0.886))
    assert g.region_cells(2).all() and g.region_mask.all()


def test_a_collecting_route_flies_through_p_c_without_stopping():
    """FroShe's two legs as one path (grass limits, 4 m/s, 2 m/s^2): start -> P_c -> C_m
    with a right-angle turn at P_c. The carrot never stops before C_m and passes P_c at the
    corner speed v_max (1 + cos 90 deg) / 2 = 2 m/s; flown to P_c alone it stops there."""
    g = _forest_grid(trunks=((3.0, 17.0),))
    start, p_c, c_m = (2.0, 5.0), (15.0, 5.0), (15.0, 15.0)
    path = PathPlanner().plan_route(g, start, [p_c, c_m])
    assert math.dist(path[-1], c_m) < 0.3 and any(math.dist(p, p_c) < 0.3 for p in path)

    def fly(path):
        f = TrajectoryFollower(4.0, 2.0)
        f.set_path(path, keep_speed=False)
        track = []
        while not f.finished and len(track) < 2000:
            xy, v, _ = f.step(0.05)
            track.append((xy, math.hypot(*v)))
        return track
    track = fly(path)
    up = next(k for k, (_, v) in enumerate(track) if v >= 2.0)
    moving = [v for xy, v in track[up:] if math.dist(xy, c_m) > 1.0]   # up to speed, short of C_m
    assert min(moving) > 1.9                                   # never below the corner speed
    at_p_c = min(track, key=lambda t: math.dist(t[0], p_c))
    assert math.dist(at_p_c[0], p_c) < 0.2 and at_p_c[1] == pytest.approx(2.0, abs=0.2)   # 0.05 s steps
    alone = fly(PathPlanner().plan(g, start, p_c))
    assert math.dist(alone[-1][0], p_c) < 0.3                  # the old first leg: brakes to a stop
    assert min(v for xy, v in alone[up:] if math.dist(xy, p_c) < 0.5) < 1.0


def test_a_mission_keeps_its_path_when_the_route_moves_on_past_p_c():
    """assign(P_c, [C_m]) plans one path; assign(C_m) next (the strategy passed P_c) keeps
    it, no replan; any other change, or a lone target moved over 0.5 m, replans."""
    from froshe_flight.clock import SimClock
    from froshe_flight.frames import GeoOrigin
    from froshe_flight.mavlink.transport import MemoryTransport
    from missions.link import LockstepLink
    from missions.mission import Mission, MissionConfig

    origin = GeoOrigin(47.0, 8.0, 400.0)
    latlon = np.array([origin.to_geodetic(x, y, 0)[:2] for x, y in AREA])
    ours, _ = MemoryTransport.pair()
    m = Mission(0, LockstepLink(ours, SimClock(250)), latlon, origin, MissionConfig(), log=lambda s: None)
    m.assign((15.0, 5.0), [(15.0, 15.0)])
    assert (m.target, m.onward) == ((15.0, 5.0), ((15.0, 15.0),)) and m._last_plan == -math.inf
    m._last_plan = 3.0                                        # planned at 3 s
    m.assign((15.2, 5.1), [(15.0, 15.3)])                     # the same route, within 0.5 m
    assert m._last_plan == 3.0 and m.target == (15.0, 5.0)
    m.assign((15.0, 15.0))                                    # moved on past P_c
    assert (m.target, m.onward) == ((15.0, 15.0), ()) and m._last_plan == 3.0
    m.assign((15.0, 15.8))                                    # C_m moved 0.8 m: replan
    assert m.target == (15.0, 15.8) and m._last_plan == -math.inf
    m._last_plan = 4.0
    m.assign((2.0, 2.0), [(15.0, 15.8)])                      # a new first leg: replan
    assert m._last_plan == -math.inf
    m.assign(None)
    assert (m.target, m.onward) == (None, ())
