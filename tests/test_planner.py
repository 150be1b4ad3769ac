"""The mission planner on hand-built maps: clearance of planned paths, the bounded Dijkstra
and the batched line-of-sight test against their plain forms, and the escape leg out of an
inflated obstacle."""
from __future__ import annotations

import math

import numpy as np
from scipy.sparse.csgraph import dijkstra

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
    g2 = _forest_grid(trunks=(TRUNK, (10.0, 12.5)))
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
