"""Occupancy grid built only from MAVLink: OBSTACLE_DISTANCE scans placed at the vehicle pose
(LOCAL_POSITION_NED + ATTITUDE, interpolated to the scan's timestamp).

The LiDAR is a 2-D scanner fixed to the body, so its beams tilt with the vehicle: each beam's
elevation comes from the attitude at the scan time, a return whose point lies on the ground
(within GROUND_TOL_M of the home's level) is ground, not a trunk, and every beam is placed in
the map by its horizontal projection (as PX4's collision prevention scales a tilted range
sensor's reading by the cosine of its pitch).

Log-odds per cell; frames are the vehicle's local NED (x north, y east). Maps of several
vehicles merge by summing log-odds (order-independent) and travel as compact deltas.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from froshe_flight.jit import kernel
from froshe_flight.mavlink.obstacle_distance import beam_geometry, ranges_from_messages
from missions.area import Area, cells_inside, cells_within

L_FREE, L_OCC = -0.4, 0.85          # log-odds increments of a free / occupied observation
L_MIN, L_MAX = -2.0, 3.5
FREE_BELOW, OCC_ABOVE = -0.2, 0.5   # classification thresholds
QUANT = 20.0                        # delta quantisation: log-odds * 20 in int8
# A return whose point is less than this above the ground plane (home's level) is the ground.
# Its height is h + r sin(elevation), so it carries the estimator's height drift since arming
# (a barometer's few tenths of a metre), the attitude error (0.5 deg at 10 m: 0.09 m) and the
# range noise (0.02 m). Nothing this low can touch a vehicle kept 1 m up with its gear 0.2 m
# below; a trunk's lowest 0.5 m is lost to it, and the beams nearer the level hit it higher.
GROUND_TOL_M = 0.5


@dataclass(frozen=True)
class MapDelta:
    """Changed cells of a map since the last delta: flat indices and quantised log-odds."""
    indices: np.ndarray          # int32
    values: np.ndarray           # int8, log-odds * QUANT

    @property
    def nbytes(self) -> int:
        return self.indices.nbytes + self.values.nbytes


def in_bounds(ix, iy, shape):
    """Which cell indices fall inside an array of `shape`."""
    return (ix >= 0) & (iy >= 0) & (ix < shape[0]) & (iy < shape[1])


def dilate(mask: np.ndarray, structure: np.ndarray) -> np.ndarray:
    """Binary dilation of a 2-D mask by a symmetric, odd-sized structure (cells beyond the
    edge count as clear), as scipy.ndimage.binary_dilation gives it: the structure stamped
    round every set cell, so its cost follows the set cells, not the grid."""
    out = np.zeros(mask.shape, dtype=bool)
    _stamp(np.ascontiguousarray(mask, dtype=bool), np.ascontiguousarray(structure, dtype=bool), out)
    return out


@kernel("void(boolean[:, ::1], boolean[:, ::1], boolean[:, ::1])")
def _stamp(mask, structure, out):
    nx, ny = mask.shape
    rx, ry = structure.shape[0] // 2, structure.shape[1] // 2
    for i in range(nx):
        for j in range(ny):
            if not mask[i, j]:
                continue
            for di in range(-rx, rx + 1):
                ii = i + di
                if 0 <= ii < nx:
                    for dj in range(-ry, ry + 1):
                        jj = j + dj
                        if 0 <= jj < ny and structure[di + rx, dj + ry]:
                            out[ii, jj] = True


class GridGeometry:
    """Cells of `res` metres from `origin` (x north, y east); shared by map and planner grids."""
    origin: np.ndarray
    res: float
    shape: tuple[int, int]

    def cell_centres(self):
        ix, iy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        return self.origin[0] + (ix + 0.5) * self.res, self.origin[1] + (iy + 0.5) * self.res

    def cell_of(self, x, y):
        return (np.floor((np.asarray(x) - self.origin[0]) / self.res).astype(int),
                np.floor((np.asarray(y) - self.origin[1]) / self.res).astype(int))

    def centre_of(self, ix, iy):
        return (self.origin[0] + (np.asarray(ix) + 0.5) * self.res,
                self.origin[1] + (np.asarray(iy) + 0.5) * self.res)

    def inside(self, ix, iy):
        return in_bounds(ix, iy, self.shape)



class OccupancyGrid(GridGeometry):
    """`area` is an `Area` (outline, obstacles, margin and braking margin) or just an outline's
    (k, 2) vertices, taken with no obstacles, no braking margin and `margin_m` (default 2 m)
    around it. The grid covers the outline grown by the margin: the region paths may use."""

    def __init__(self, area, resolution_m: float = 0.2, margin_m: float | None = None):
        if isinstance(area, Area):
            if margin_m is not None:
                raise ValueError("margin_m comes from the Area; give one or the other")
            self.geometry = area
        else:
            self.geometry = Area(area, margin_m=2.0 if margin_m is None else margin_m)
        self.area = np.asarray(self.geometry.outline.exterior.coords)[:-1]
        self.res = resolution_m
        x0, y0, x1, y1 = self.geometry.bounds
        self.origin = np.array([x0, y0])
        self.shape = (int(math.ceil((x1 - x0) / resolution_m)),
                      int(math.ceil((y1 - y0) / resolution_m)))
        self.logodds = np.zeros(self.shape, dtype=np.float32)
        # cells of the area of interest (obstacles excluded) and of the region paths may use
        self.area_mask = cells_inside(self.geometry.area, self.origin, self.res, self.shape)
        self.region_mask = cells_inside(self.geometry.region, self.origin, self.res, self.shape)
        self._dirty = np.zeros(self.shape, dtype=bool)
        self._derived: dict = {}
        self._static: dict = {}

    def like(self) -> "OccupancyGrid":
        """An empty grid with the same geometry."""
        g = object.__new__(OccupancyGrid)
        g.__dict__.update({k: self.__dict__[k] for k in
                           ("geometry", "area", "res", "origin", "shape", "area_mask", "region_mask",
                            "_static")})
        g.logodds = np.zeros(self.shape, dtype=np.float32)
        g._dirty = np.zeros(self.shape, dtype=bool)
        g._derived = {}
        return g

    def region_cells(self, k: int) -> np.ndarray:
        """Cells of the k-times coarser grid lying wholly in the region (once per geometry)."""
        key = ("region_cells", k)
        if key not in self._static:
            shape = (self.shape[0] // k, self.shape[1] // k)
            self._static[key] = cells_within(self.geometry.region, self.origin, self.res * k, shape)
        return self._static[key]

    def derived(self, key, compute):
        """`compute()` memoised until the map next changes (planning masks, graphs)."""
        if key not in self._derived:
            self._derived[key] = compute()
        return self._derived[key]

    # --- classification -----------------------------------------------------------------
    @property
    def free(self) -> np.ndarray:
        return self.logodds < FREE_BELOW

    @property
    def occupied(self) -> np.ndarray:
        return self.logodds > OCC_ABOVE

    @property
    def known(self) -> np.ndarray:
        return self.free | self.occupied

    def explored_fraction(self) -> float:
        """E: known cells of the area of interest over all its cells."""
        return float(np.count_nonzero(self.known & self.area_mask) / np.count_nonzero(self.area_mask))

    def explored_area_m2(self) -> float:
        return float(np.count_nonzero(self.known)) * self.res ** 2

    # --- updates ------------------------------------------------------------------------
    def insert_scan(self, x: float, y: float, yaw: float, angles_body: np.ndarray,
                    ranges: np.ndarray, max_range_m: float, free_m: np.ndarray | None = None) -> None:
        """Carve free space along each beam and mark its end cell occupied (if it hit).

        Beams are horizontal here: `ranges` (inf: no obstacle) and `free_m` (the length known
        free; by default to the hit less half a cell, or `max_range_m`) are along the ground.

        Works in cell units inside the window the scan can reach, so its cost does not grow
        with the map; beams are sampled every 0.7 cell (360 beams overlap heavily near the
        sensor, and 0.7 changes < 0.2 % of the cells 0.5 would mark, at half the cost)."""
        res, f32 = self.res, np.float32
        reach = int(math.ceil(max_range_m / res)) + 1
        cx, cy = (x - self.origin[0]) / res, (y - self.origin[1]) / res
        i0, j0 = max(0, int(cx) - reach), max(0, int(cy) - reach)
        i1, j1 = min(self.shape[0], int(cx) + reach + 1), min(self.shape[1], int(cy) + reach + 1)
        if i0 >= i1 or j0 >= j1:
            return
        self._derived.clear()
        a = (yaw + np.asarray(angles_body)).astype(f32)
        ranges = np.ascontiguousarray(ranges, dtype=float)
        if free_m is None:
            free_m = np.where(np.isfinite(ranges), ranges - 0.5 * res, max_range_m)
        _carve_scan(self.logodds, self._dirty, i0, j0, i1 - i0, j1 - j0, f32(cx - i0), f32(cy - j0),
                    np.cos(a), np.sin(a), ranges, np.ascontiguousarray(free_m, dtype=float),
                    np.arange(0.0, max_range_m / res, 0.7, dtype=f32), res)

    # --- exchange -----------------------------------------------------------------------
    def take_delta(self) -> MapDelta:
        idx = np.flatnonzero(self._dirty).astype(np.int32)
        vals = np.round(self.logodds.reshape(-1)[idx] * QUANT).astype(np.int8)
        self._dirty[:] = False
        return MapDelta(idx, vals)

    def apply_delta(self, delta: MapDelta) -> None:
        self._derived.clear()
        self.logodds.reshape(-1)[delta.indices] = delta.values.astype(np.float32) / QUANT


@kernel("void(float32[:, ::1], boolean[:, ::1], int64, int64, int64, int64, float32, float32, "
        "float32[::1], float32[::1], float64[::1], float64[::1], float32[::1], float64)")
def _carve_scan(logodds, dirty, i0, j0, w, h, ox, oy, ca, sa, ranges, free_m, t, res):
    """One scan into the window [i0, i0 + w) x [j0, j0 + h) of the map, in cell units and
    float32 (the beam's samples at `t` cells from the sensor at (ox, oy) in the window):
    every cell a beam sample crosses while the beam is still free (t <= free_m / res) gets
    L_FREE once however many beams cross it, the end cell of each hit L_OCC instead; then
    the window is incremented, clipped to [L_MIN, L_MAX] and its changed cells marked dirty."""
    inc = np.zeros((w, h), dtype=np.float32)
    l_free, l_occ = np.float32(L_FREE), np.float32(L_OCC)
    lo, hi = np.float32(L_MIN), np.float32(L_MAX)
    for b in range(len(ca)):
        free_len = np.float32(free_m[b] / res)
        for k in range(len(t)):
            if not t[k] <= free_len:
                continue
            fx, fy = ox + ca[b] * t[k], oy + sa[b] * t[k]
            if 0 <= fx < w and 0 <= fy < h:                # floor(f) in [0, n) <=> 0 <= f < n
                inc[int(fx), int(fy)] = l_free
    for b in range(len(ca)):
        if not math.isfinite(ranges[b]):
            continue
        rh = np.float32(ranges[b] / res)
        fx, fy = ox + ca[b] * rh, oy + sa[b] * rh
        if 0 <= fx < w and 0 <= fy < h:
            inc[int(fx), int(fy)] = l_occ
    for i in range(w):
        for j in range(h):
            v = logodds[i0 + i, j0 + j] + inc[i, j]
            if v < lo:
                v = lo
            elif v > hi:
                v = hi
            logodds[i0 + i, j0 + j] = v
            if inc[i, j] != 0:
                dirty[i0 + i, j0 + j] = True


def merge(*grids: OccupancyGrid) -> OccupancyGrid:
    """Global map M: the log-odds of every vehicle's map summed, then clipped (commutative)."""
    out = grids[0].like()
    total = np.sum([g.logodds for g in grids], axis=0, dtype=np.float32)
    np.clip(total, L_MIN, L_MAX, out=out.logodds)
    return out


class PoseHistory:
    """Recent LOCAL_POSITION_NED / ATTITUDE samples, interpolated at a timestamp."""

    def __init__(self, horizon_s: float = 2.0, stale_s: float = 0.15):
        self.horizon_us = int(horizon_s * 1e6)
        self.stale_us = int(stale_s * 1e6)
        self.pos_t: list[int] = []
        self.pos: list[tuple[float, float, float]] = []
        self.att_t: list[int] = []
        self.att: list[tuple[float, float, float]] = []

    def _trim(self, ts, vals) -> None:
        cut = bisect.bisect_left(ts, ts[-1] - self.horizon_us)
        del ts[:cut], vals[:cut]

    def add_position(self, t_us: int, x: float, y: float, z: float) -> None:
        self.pos_t.append(t_us)
        self.pos.append((x, y, z))
        self._trim(self.pos_t, self.pos)

    def add_attitude(self, t_us: int, roll: float, pitch: float, yaw: float) -> None:
        self.att_t.append(t_us)
        self.att.append((roll, pitch, yaw))
        self._trim(self.att_t, self.att)

    def _interp(self, ts, vals, t_us, angle=False):
        if not ts:
            return None
        k = bisect.bisect_left(ts, t_us)
        if k < len(ts) and ts[k] == t_us:
            return vals[k]
        if k == 0 or k == len(ts):
            j = 0 if k == 0 else len(ts) - 1
            return vals[j] if abs(ts[j] - t_us) <= self.stale_us else None
        t0, t1 = ts[k - 1], ts[k]
        if t1 - t0 > self.stale_us:
            return None
        w = (t_us - t0) / (t1 - t0)
        v0, v1 = vals[k - 1], vals[k]
        if angle:
            return tuple(a + w * ((b - a + math.pi) % (2 * math.pi) - math.pi) for a, b in zip(v0, v1))
        return tuple(a + w * (b - a) for a, b in zip(v0, v1))

    def pose_at(self, t_us: int):
        """(x, y, z, roll, pitch, yaw) at t_us, or None when the pose there is stale/unknown."""
        p = self._interp(self.pos_t, self.pos, t_us)
        a = self._interp(self.att_t, self.att, t_us, angle=True)
        if p is None or a is None:
            return None
        return (*p, *a)


def project_scan(angles_body, ranges, max_range_m: float, roll: float, pitch: float,
                 height_m: float, free_top_m: float, res: float):
    """A body-fixed 2-D scan taken at (roll, pitch) and `height_m` above the ground, laid
    on the ground: (bearing of each beam from the heading, horizontal range of its obstacle
    hit or inf, horizontal length it saw free, ground-return mask).

    A return lower than GROUND_TOL_M is the ground: the beam saw free space all the way down
    to it and marks nothing. Obstacles stand on the ground (trunks, walls), so a beam crossing
    a column at any height up to `free_top_m` (the highest the vehicle may fly) proves that
    column free; above it the beam may have passed over something the vehicle would meet."""
    bm = beam_geometry(np.asarray(angles_body, dtype=float), roll, pitch, 0.0)
    hit = np.isfinite(ranges)
    along = np.where(hit, ranges, max_range_m)                  # how far the beam went
    ground = hit & (height_m + along * bm.s < GROUND_TOL_M)
    obstacle = hit & ~ground
    with np.errstate(divide="ignore"):
        below_top = np.where(bm.s > 0, (free_top_m - height_m) / np.where(bm.s > 0, bm.s, 1.0), np.inf)
    hit_h = np.where(obstacle, along * bm.c, np.inf)
    free_h = np.minimum(np.minimum(along, below_top) * bm.c,
                        np.where(obstacle, hit_h - 0.5 * res, np.inf))
    return bm.rel, hit_h, free_h, ground


class MapBuilder:
    """Feeds one vehicle's MAVLink stream into a grid; counts what it had to drop.

    A complete scan waits until the pose stream has passed its timestamp, so its pose is
    interpolated, never extrapolated from a sample up to a pose period old."""

    WAIT_FOR_POSE_US = 300_000

    def __init__(self, grid: OccupancyGrid, band_m: tuple[float, float] = (1.0, 4.0),
                 ground_down_m: float = 0.0, offset_xy: tuple[float, float] = (0.0, 0.0)):
        self.grid = grid
        self.offset = offset_xy                   # vehicle local frame -> map frame
        self.band = band_m
        self.ground_down_m = ground_down_m       # local z of the ground (home)
        self.poses = PoseHistory()
        self._scan_t: int | None = None
        self._parts: list = []
        self._complete: list[tuple[int, list]] = []
        self.inserted = self.dropped_band = self.dropped_stale = 0
        self.ground_returns = 0                  # beams of inserted scans that met the ground

    MESSAGES = frozenset(("LOCAL_POSITION_NED", "ATTITUDE", "OBSTACLE_DISTANCE"))   # all it reads

    def handle(self, msg, scan_time_us: int | None = None) -> None:
        """Feed one message. `scan_time_us` restamps an OBSTACLE_DISTANCE part in the vehicle's
        boot clock (a scan from a separate LiDAR connection carries its own clock's stamp)."""
        t = msg.get_type()
        if t == "LOCAL_POSITION_NED":
            self.poses.add_position(msg.time_boot_ms * 1000, msg.x, msg.y, msg.z)
        elif t == "ATTITUDE":
            self.poses.add_attitude(msg.time_boot_ms * 1000, msg.roll, msg.pitch, msg.yaw)
        elif t == "OBSTACLE_DISTANCE":
            if self._parts and msg.time_usec != self._parts[0].time_usec:
                self._close_scan()                   # parts of one scan share its stamp
            if not self._parts:
                self._scan_t = msg.time_usec if scan_time_us is None else scan_time_us
            self._parts.append(msg)
            covered = sum(len(m.distances) * (m.increment_f or m.increment) for m in self._parts)
            if covered >= 360.0 - 1e-6:
                self._close_scan()
        else:
            return
        self._insert_ready()

    def _close_scan(self) -> None:
        if self._parts:
            self._complete.append((self._scan_t, self._parts))
        self._parts, self._scan_t = [], None

    def _insert_ready(self) -> None:
        p = self.poses
        newest = min(p.pos_t[-1] if p.pos_t else -1, p.att_t[-1] if p.att_t else -1)
        latest_scan = self._complete[-1][0] if self._complete else -1
        while self._complete:
            t_us, parts = self._complete[0]
            if newest < t_us and latest_scan - t_us < self.WAIT_FOR_POSE_US:
                return                            # its pose has not arrived yet
            self._complete.pop(0)
            self._insert(t_us, parts)

    def _insert(self, t_us: int, parts: list) -> None:
        pose = self.poses.pose_at(t_us)
        if pose is None:
            self.dropped_stale += 1
            return
        x, y, z, roll, pitch, yaw = pose
        height = self.ground_down_m - z
        if not self.band[0] <= height <= self.band[1]:
            self.dropped_band += 1
            return
        angles, ranges, max_range = ranges_from_messages(parts)
        bearing, hit_h, free_h, ground = project_scan(angles, ranges, max_range, roll, pitch, height,
                                                      self.band[1], self.grid.res)
        self.grid.insert_scan(x + self.offset[0], y + self.offset[1], yaw, bearing, hit_h, max_range,
                              free_m=free_h)
        self.inserted += 1
        self.ground_returns += int(np.count_nonzero(ground))


def truth_reachable_free(grid: OccupancyGrid, trees: np.ndarray, start_xy,
                         offset_xy=(0.0, 0.0)) -> np.ndarray:
    """Harness only: cells inside the area, not in a trunk, connected to the start.

    `offset_xy` moves world coordinates into the grid's frame."""
    from scipy import ndimage
    from scipy.spatial import cKDTree
    cx, cy = grid.cell_centres()
    free = grid.area_mask.copy()
    if len(trees):
        pts = np.column_stack([cx.ravel(), cy.ravel()])
        centres = trees[:, :2] + np.asarray(offset_xy)
        d, i = cKDTree(centres).query(pts)
        free &= (d > trees[i, 2]).reshape(grid.shape)
    labels, _ = ndimage.label(free)
    sx, sy = grid.cell_of(start_xy[0] + offset_xy[0], start_xy[1] + offset_xy[1])
    return labels == labels[int(sx), int(sy)] if labels[int(sx), int(sy)] else free


def truth_coverage(grid: OccupancyGrid, reachable: np.ndarray) -> float:
    return float(np.count_nonzero(grid.known & reachable) / max(1, np.count_nonzero(reachable)))
