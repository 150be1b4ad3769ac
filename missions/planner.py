"""Collision-free paths on the inflated occupancy grid and a smooth trajectory along them.

Planning runs on a coarsened copy of the map (cells `plan_res_m`): a coarse cell is blocked
if any fine cell is occupied (after inflation by the vehicle radius + margin) or any part of
it lies outside the region setpoints may lead into (`Area.region`), and free only where the
fine map knows it free; unknown space is avoided, allowed at a higher cost only when no
known-free path exists. Paths are shortened by line-of-sight -- a shortcut must also lie
wholly in the region, so no leg cuts a concave corner of the area or of an obstacle polygon
-- and followed by a carrot along them at the environment's speed and acceleration limits.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

from froshe_flight.jit import kernel
from missions.area import segments_inside
from missions.gridgraph import INFLATE_M, GridGraph, inflated_occupancy
from missions.mapping import GridGeometry, OccupancyGrid


def coarse_masks(grid: OccupancyGrid, plan_res_m: float, inflate_m: float):
    """(blocked, known_free, k) on the coarse planning grid, computed once per map version."""
    return grid.derived(("coarse_masks", plan_res_m, inflate_m),
                        lambda: _coarse_masks(grid, plan_res_m, inflate_m))


def _coarse_masks(grid: OccupancyGrid, plan_res_m: float, inflate_m: float):
    k = max(1, int(round(plan_res_m / grid.res)))
    occ = inflated_occupancy(grid, inflate_m)
    nx, ny = grid.shape[0] // k, grid.shape[1] // k
    o = occ[:nx * k, :ny * k].reshape(nx, k, ny, k).any(axis=(1, 3)) | ~grid.region_cells(k)
    f = grid.free[:nx * k, :ny * k].reshape(nx, k, ny, k).all(axis=(1, 3))
    return o, f & ~o, k


class _CoarseGrid(GridGeometry):
    """The coarse planning cells: the map's geometry at k times its cell size."""

    def __init__(self, grid: OccupancyGrid, k: int, known: np.ndarray):
        self.res = grid.res * k
        self.origin = grid.origin
        self.known = known
        self.shape = known.shape


class PathPlanner:
    SHARP_TURN_DEG = 45.0

    def __init__(self, plan_res_m: float = 0.4, inflate_m: float = INFLATE_M, unknown_cost: float = 4.0):
        self.plan_res = plan_res_m
        self.inflate = inflate_m
        self.unknown_cost = unknown_cost

    def plan(self, grid: OccupancyGrid, start_xy, goal_xy, stop_xy=None) -> list[tuple[float, float]] | None:
        """A path from `start_xy` to `goal_xy`, or None.

        `stop_xy` is where the vehicle comes to rest if it brakes now (`stopping_point`). A
        vehicle at speed cannot turn sharply on the spot: when the path turns away from the
        motion by more than SHARP_TURN_DEG, and the straight leg to the stopping point is clear
        and wholly inside the area and the region (`Area.inside`), the path runs through that
        point and is routed on from there, instead of being flown with the momentum carrying
        the vehicle sideways off it, towards whatever it passes close to."""
        path = self._plan(grid, start_xy, goal_xy)
        if stop_xy is None or path is None or len(path) < 2 or \
                math.dist(start_xy, stop_xy) <= 0.5 * self.plan_res:
            return path
        (ax, ay), (bx, by), (sx, sy) = start_xy, path[1], stop_xy
        u, w = (bx - ax, by - ay), (sx - ax, sy - ay)
        cos_turn = (u[0] * w[0] + u[1] * w[1]) / max(math.hypot(*u) * math.hypot(*w), 1e-9)
        if cos_turn >= math.cos(math.radians(self.SHARP_TURN_DEG)):
            return path
        blocked, _, k = coarse_masks(grid, self.plan_res, self.inflate)
        clear = ~blocked
        if not (_free_lines(start_xy, [stop_xy], clear, _CoarseGrid(grid, k, clear))[0]
                and segments_inside(grid.geometry.inside, start_xy, [stop_xy])[0]):
            return path                    # an obstacle, or the edge of the area, comes first
        rest = self._plan(grid, stop_xy, goal_xy)
        return path if rest is None else [tuple(map(float, start_xy))] + rest

    def plan_route(self, grid: OccupancyGrid, start_xy, waypoints, stop_xy=None):
        """One path through `waypoints` in turn: each leg planned as `plan` plans, joined at
        the waypoint, so the follower flies through it at its corner speed instead of
        stopping there. None when the first is unreachable; a later leg that cannot be
        planned ends the path where it would have begun."""
        path = self.plan(grid, start_xy, waypoints[0], stop_xy)
        for goal in waypoints[1:] if path is not None else ():
            leg = self._plan(grid, path[-1], goal)
            if leg is None:
                break
            path = path + leg[1:]
        return path

    def _plan(self, grid: OccupancyGrid, start_xy, goal_xy) -> list[tuple[float, float]] | None:
        blocked, known_free, k = coarse_masks(grid, self.plan_res, self.inflate)
        cg = _CoarseGrid(grid, k, known_free)
        for allow_unknown in (False, True):
            mask = known_free if not allow_unknown else ~blocked
            graph = grid.derived(("plan_graph", self.plan_res, self.inflate, self.unknown_cost, allow_unknown),
                                 lambda: GridGraph(cg, mask, self.unknown_cost))
            route = graph.route(start_xy, goal_xy)
            if route is None:
                continue
            s, g, cells = route
            if len(cells) >= 2 or s == g:
                pts = [tuple(map(float, cg.centre_of(*c))) for c in cells] or [tuple(map(float, cg.centre_of(*s)))]
                pts[0] = tuple(start_xy)
                return shortcut(pts, mask, cg, grid.geometry.region)
        return None

    def leg_clear(self, grid: OccupancyGrid, a, b) -> bool:
        """The straight leg a -> b crosses no inflated mapped obstacle (unknown space, the
        region's edge and the world beyond the map allowed: a leg back into the region after
        a failsafe), sampled every half cell."""
        occ = inflated_occupancy(grid, self.inflate)
        n = int(math.ceil(math.dist(a, b) / (0.5 * grid.res))) + 1
        ix, iy = grid.cell_of(np.linspace(a[0], b[0], n), np.linspace(a[1], b[1], n))
        on_map = grid.inside(ix, iy)
        return not occ[ix[on_map], iy[on_map]].any()

    def path_blocked(self, grid: OccupancyGrid, follower: "TrajectoryFollower",
                     lookahead_m: float = 4.0) -> bool:
        """True when newly mapped obstacles (inflated) now cover the path just ahead."""
        if len(follower.path) < 2:
            return False
        blocked, _, k = coarse_masks(grid, self.plan_res, self.inflate)
        cg = _CoarseGrid(grid, k, blocked)
        s = np.arange(follower.s, min(follower.length, follower.s + lookahead_m), cg.res * 0.5)
        if len(s) == 0:
            return False
        ix, iy = cg.cell_of(*follower.points(s))
        ok = cg.inside(ix, iy)
        hit = np.zeros(len(s), dtype=bool)
        hit[ok] = blocked[ix[ok], iy[ok]]
        # Inside an inflated obstacle (a thin trunk mapped late) the leg leading out is the
        # escape, not a new obstacle: replanning it every check flipped the escape between
        # two equally near free cells and the vehicle dithered beside the trunk.
        if hit.all():
            return False
        return bool(hit[int(np.argmin(hit)):].any())     # from the first clear sample on


def stopping_point(xy, v_xy, a_max: float):
    """Where a vehicle at `xy` moving at `v_xy` stops, braking at `a_max` (d = v^2 / 2a)."""
    k = math.hypot(*v_xy) / (2.0 * a_max)
    return (xy[0] + v_xy[0] * k, xy[1] + v_xy[1] * k)


def _free_lines(a, ends, mask, cg) -> np.ndarray:
    """For each end point: the straight line from `a` stays on traversable cells, sampled every
    half cell (the samples np.linspace(a, end, n) would give)."""
    ends = np.asarray(ends, dtype=float).reshape(-1, 2)
    dist = np.array([math.dist(a, b) for b in ends])
    n = np.ceil(dist / (cg.res * 0.5)).astype(np.int64) + 1
    return _lines_clear(float(a[0]), float(a[1]), np.ascontiguousarray(ends), n,
                        np.ascontiguousarray(mask, dtype=bool), float(cg.origin[0]), float(cg.origin[1]),
                        float(cg.res))


@kernel("boolean[::1](float64, float64, float64[:, ::1], int64[::1], boolean[:, ::1], float64, float64, "
        "float64)")
def _lines_clear(ax, ay, ends, n, mask, ox, oy, res):
    """Line j's samples q = 0 .. n[j] - 1 at a + q (end - a) / (n[j] - 1), the last one the end
    itself, each in a cell of `mask` (cells of `res` from (ox, oy)) that is set."""
    nx, ny = mask.shape
    out = np.ones(len(n), dtype=np.bool_)
    for j in range(len(n)):
        div = max(n[j] - 1, 1)
        step_x, step_y = (ends[j, 0] - ax) / div, (ends[j, 1] - ay) / div
        for q in range(n[j]):
            if q == n[j] - 1:
                x, y = ends[j, 0], ends[j, 1]
            else:
                x, y = q * step_x + ax, q * step_y + ay
            fx, fy = (x - ox) / res, (y - oy) / res
            # floor(f) in [0, size) <=> 0 <= f < size
            if not (0 <= fx < nx and 0 <= fy < ny and mask[int(math.floor(fx)), int(math.floor(fy))]):
                out[j] = False
                break
    return out


def shortcut(pts, mask, cg, region=None, chunk: int = 16):
    """Drop waypoints the vehicle can skip in a straight traversable line (wholly inside
    `region`, when given): from each kept point, on to the furthest point in sight (tried
    furthest first, `chunk` lines at a time)."""
    if len(pts) <= 2:
        return pts
    out, i = [pts[0]], 0
    while i < len(pts) - 1:
        j = i + 1
        for hi in range(len(pts) - 1, i + 1, -chunk):
            cand = list(range(hi, max(i + 1, hi - chunk), -1))
            free = _free_lines(pts[i], [pts[c] for c in cand], mask, cg)
            if region is not None and free.any():
                free[free] = segments_inside(region, pts[i], [pts[c] for c, f in zip(cand, free) if f])
            if free.any():
                j = cand[int(np.argmax(free))]
                break
        if j == i + 1 and i > 0 and region is not None:
            out.extend(_round_corner(region, pts[i], pts[j]))
        out.append(pts[j])
        i = j
    return out


def _round_corner(region, a, b) -> list:
    """A diagonal step between two cells wholly in the region passes through their shared
    corner; at a concave corner of the region that point is its edge. Step round it by the
    orthogonal neighbour inside instead (nothing to add for any other step)."""
    if segments_inside(region, a, [b])[0]:
        return []
    for c in ((a[0], b[1]), (b[0], a[1])):
        if segments_inside(region, a, [c])[0] and segments_inside(region, c, [b])[0]:
            return [c]
    return []


class TrajectoryFollower:
    """A carrot along a polyline: speed ramps at a_max and is capped so it can slow to each
    corner's speed (v^2 = v_c^2 + 2 a d) and stop at the end; sharper corners are slower, so
    the vehicle tracks the path through narrow gaps instead of cutting the turn."""

    CORNER_MIN_M_S = 0.25

    def __init__(self, v_max: float, a_max: float):
        self.v_max, self.a_max = v_max, a_max
        self.path: list[tuple[float, float]] = []
        self.s = 0.0
        self.v = 0.0
        self.length = 0.0

    def set_path(self, path, keep_speed: bool = True) -> None:
        """Follow `path` from its start. `keep_speed` keeps only the part of the current speed
        along the new path's first leg: a replan that turns back starts from rest instead of
        throwing the carrot backwards at full speed while the vehicle still moves forwards."""
        old_u = self.point(self.s)[1] if self.path and self.v > 0 else (0.0, 0.0)
        self.path = [(float(p[0]), float(p[1])) for p in path]
        seg = [math.dist(a, b) for a, b in zip(self.path, self.path[1:])]
        self.cum = np.concatenate([[0.0], np.cumsum(seg)]) if seg else np.array([0.0])
        self._cum_list = self.cum.tolist()
        self.length = float(self.cum[-1])
        self.s = 0.0
        new_u = self.point(0.0)[1]
        self.v = max(0.0, self.v * (old_u[0] * new_u[0] + old_u[1] * new_u[1])) if keep_speed else 0.0
        # speed allowed at each interior waypoint, from the turn angle there
        self.corner_s, self.corner_v = [], []
        for k in range(1, len(self.path) - 1):
            a, b, c = (np.array(self.path[j]) for j in (k - 1, k, k + 1))
            u, w = b - a, c - b
            nu, nw = np.linalg.norm(u), np.linalg.norm(w)
            if nu < 1e-9 or nw < 1e-9:
                continue
            cos_t = float(np.clip(np.dot(u, w) / (nu * nw), -1.0, 1.0))
            v_c = max(self.CORNER_MIN_M_S, self.v_max * (1.0 + cos_t) / 2.0)
            self.corner_s.append(float(self.cum[k]))
            self.corner_v.append(min(v_c, self.v_max))

    def point(self, s: float):
        """(x, y) at arc length s and the unit direction there."""
        if len(self.path) == 1 or self.length == 0:
            return self.path[0], (0.0, 0.0)
        cum = self._cum_list
        k = min(max(bisect.bisect_right(cum, s) - 1, 0), len(self.path) - 2)
        (ax, ay), (bx, by) = self.path[k], self.path[k + 1]
        seg = max(cum[k + 1] - cum[k], 1e-9)
        ux, uy = (bx - ax) / seg, (by - ay) / seg
        d = min(max(s - cum[k], 0.0), seg)
        return (ax + ux * d, ay + uy * d), (ux, uy)

    def points(self, s: np.ndarray):
        """(x, y) arrays of the path at arc lengths `s`."""
        xy = np.asarray(self.path)
        return np.interp(s, self.cum, xy[:, 0]), np.interp(s, self.cum, xy[:, 1])

    def step(self, dt: float):
        """Advance; returns ((x, y), (vx, vy), (ax, ay)) of the carrot: its acceleration along
        the path is the feed-forward PX4's position loop adds, so the vehicle brakes for a
        corner with the carrot instead of running ahead of it until its error builds up."""
        remaining = self.length - self.s
        target_v = min(self.v_max, math.sqrt(max(0.0, 2.0 * self.a_max * remaining)))
        for cs, cv in zip(self.corner_s, self.corner_v):
            if cs >= self.s:
                target_v = min(target_v, math.sqrt(cv * cv + 2.0 * self.a_max * (cs - self.s)))
        v0 = self.v
        if self.v < target_v:
            self.v = min(target_v, self.v + self.a_max * dt)
        else:
            self.v = max(target_v, self.v - self.a_max * dt)
        self.s = min(self.length, self.s + self.v * dt)
        p, u = self.point(self.s)
        a = (self.v - v0) / dt
        return p, (u[0] * self.v, u[1] * self.v), (u[0] * a, u[1] * a)

    @property
    def finished(self) -> bool:
        return self.s >= self.length - 1e-6
