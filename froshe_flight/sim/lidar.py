"""2-D LiDAR fixed to the body: 360 beams in the body's x-y plane, tilting with the vehicle.

Beams sweep clockwise from the nose in the body frame (FRD), as OBSTACLE_DISTANCE's
MAV_FRAME_BODY_FRD angles do, and each reports its range along the beam. The scan plane
follows the full attitude, so a beam pitched down meets the ground (the world's z = 0 plane)
at h / sin(depression) and one pitched up can pass over a trunk: hits are exact 3-D ray
tests against the ground, vertical trunk cylinders and obstacle prisms, both
`world.tree_height_m` tall. Rays that hit nothing within range return +inf ("no return").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from froshe_flight.jit import kernel
from froshe_flight.sim.world import World

from froshe_flight.mavlink.obstacle_distance import OBSTACLE_DISTANCE_BEAMS, Beams, beam_geometry


@dataclass(frozen=True)
class LidarConfig:
    range_m: float = 10.0
    beams: int = 360
    rate_hz: float = 10.0
    noise_m: float = 0.02
    min_range_m: float = 0.2


class Lidar:
    def __init__(self, world: World, config: LidarConfig = LidarConfig(),
                 rng: np.random.Generator | None = None):
        if config.beams < 360 or config.beams % OBSTACLE_DISTANCE_BEAMS:
            raise ValueError("beams must be >= 360 and a multiple of 72")
        self.world = world
        self.cfg = config
        self.rng = rng or np.random.default_rng(0)
        self.angles_rad = np.arange(config.beams) * (2 * math.pi / config.beams)
        self._tree_index = world.tree_index()
        segs = []
        for poly in world.obstacles:
            segs.extend(zip(poly, np.roll(poly, -1, axis=0)))
        self._seg_a = np.array([s[0] for s in segs]).reshape(-1, 2)
        self._seg_b = np.array([s[1] for s in segs]).reshape(-1, 2)
        self._prisms = shapely.union_all([Polygon(p) for p in world.obstacles]) if world.obstacles else None

    def scan(self, x: float, y: float, z_up: float, yaw: float, noise: bool = True,
             roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
        """Ranges (m) along each beam from the sensor at (x north, y east, z_up above the
        ground) with the body's attitude (roll, pitch, yaw)."""
        cfg, top = self.cfg, self.world.tree_height_m
        bm = beam_geometry(self.angles_rad, roll, pitch, yaw)
        ranges = np.full(cfg.beams, np.inf)
        # the interval of range along each beam inside the slab 0 <= z <= top
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = np.where(bm.s < 0, (z_up - top) / -bm.s, -np.inf)
            hi = np.where(bm.s > 0, (top - z_up) / bm.s, np.inf)
        if not 0.0 <= z_up <= top:                          # level beams never enter the slab
            lo[bm.s == 0] = np.inf
        down = bm.s < 0
        ranges[down] = z_up / -bm.s[down]                   # the ground plane
        if self._tree_index is not None:
            near = self._tree_index.query_ball_point((x, y), cfg.range_m + TREE_RADIUS_MAX)
            if near:
                t = self.world.trees[near]
                ox, oy = t[:, 0] - x, t[:, 1] - y                      # centre rel. sensor
                first, count = self._tree_beams(ox, oy, t[:, 2], yaw, bm.rel, roll, pitch)
                _trunk_hits(ranges, first, count, ox, oy, np.ascontiguousarray(t[:, 2]),
                            bm.ux, bm.uy, bm.c, lo, hi)
        if len(self._seg_a):
            ranges = np.minimum(ranges, self._prism_ranges(x, y, z_up, bm, lo, hi))
        if noise and cfg.noise_m > 0:
            finite = np.isfinite(ranges)
            ranges[finite] += self.rng.normal(0.0, cfg.noise_m, int(finite.sum()))
        ranges[ranges > cfg.range_m] = np.inf
        ranges[ranges < cfg.min_range_m] = cfg.min_range_m
        return ranges

    def _prism_ranges(self, x, y, z_up, bm: Beams, lo, hi) -> np.ndarray:
        """Nearest hit of each beam on an obstacle's walls (within the slab) or its roof."""
        ax, ay = self._seg_a[:, 0] - x, self._seg_a[:, 1] - y
        ex, ey = self._seg_b[:, 0] - self._seg_a[:, 0], self._seg_b[:, 1] - self._seg_a[:, 1]
        dx, dy = bm.ux, bm.uy
        den = np.outer(dx, ey) - np.outer(dy, ex)                  # cross(d, e)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_ray = (ax * ey - ay * ex) / den
            u_seg = (np.outer(dy, ax) - np.outer(dx, ay)) / den       # cross(a - o, d) / cross(d, e)
            slant = t_ray / bm.c[:, None]
        ok = (np.abs(den) > 1e-12) & (t_ray >= 0) & (u_seg >= 0) & (u_seg <= 1) \
            & (slant >= lo[:, None]) & (slant <= hi[:, None])
        out = np.where(ok, slant, np.inf).min(axis=1)
        roof = np.isfinite(lo) & (lo > 0)                           # descending from above the roofs
        if roof.any():
            h = lo[roof] * bm.c[roof]
            inside = shapely.contains_xy(self._prisms, x + h * dx[roof], y + h * dy[roof])
            out[roof] = np.where(inside, np.minimum(out[roof], lo[roof]), out[roof])
        return out

    def _tree_beams(self, ox, oy, radius, yaw, rel, roll, pitch):
        """The beams that can meet each trunk, as (first beam, number of beams) per trunk
        (beam indices wrap round): those whose horizontal bearing lies within the trunk's
        angular half-width asin(r / d) of its centre, padded by two of the widest beam gaps
        (the ray test decides). Bearings follow the beam order while |roll| and |pitch| stay
        below 90 deg (the tilt's 2x2 horizontal part then has positive eigenvalues); past
        that, or for a trunk nearer than r / sin 58 deg, a trunk gets every beam."""
        n = self.cfg.beams
        gap = float(np.max(np.diff(rel, append=rel[0] + 2 * math.pi)))
        ratio = radius / np.maximum(np.hypot(ox, oy), 1e-9)
        half = np.arcsin(np.minimum(ratio, 1.0)) + 2 * gap
        first_angle = rel[0] + np.mod(np.arctan2(oy, ox) - yaw - half - rel[0], 2 * math.pi)
        wrapped = np.concatenate([rel, rel + 2 * math.pi])
        lo = np.searchsorted(wrapped, first_angle)
        count = np.searchsorted(wrapped, first_angle + 2 * half, side="right") - lo
        every = (ratio > SIN_58) | (math.cos(roll) <= 0.0) | (math.cos(pitch) <= 0.0)
        lo[every], count[every] = 0, n
        return lo.astype(np.int64), np.minimum(count, n).astype(np.int64)


@kernel("float64(float64, float64)")
def _over(a, c):
    """a / c for a beam's horizontal share c >= 0, inf (or NaN) for a vertical beam as numpy
    divides."""
    if c != 0.0:
        return a / c
    return math.inf if a > 0 else -math.inf if a < 0 else math.nan


@kernel("void(float64[::1], int64[::1], int64[::1], float64[::1], float64[::1], float64[::1], "
        "float64[::1], float64[::1], float64[::1], float64[::1], float64[::1])")
def _trunk_hits(ranges, first, count, ox, oy, radius, ux, uy, c, lo, hi):
    """Each trunk's nearest hit on each beam `first[j] + q` (q < count[j], wrapping) that may
    meet it: the ray's slant range into the vertical cylinder (centre (ox, oy) from the
    sensor) clipped to the slab [lo, hi] of range inside 0 <= z <= top, 0 for a sensor inside
    a trunk; `ranges` keeps the least per beam."""
    n = len(ranges)
    for j in range(len(first)):
        cc = ox[j] * ox[j] + oy[j] * oy[j] - radius[j] * radius[j]
        for q in range(count[j]):
            k = (first[j] + q) % n
            b = ux[k] * ox[j] + uy[k] * oy[j]               # horizontal, along the beam
            disc = b * b - cc
            if not (disc >= 0 and b > 0):
                continue
            root = math.sqrt(disc)
            enter, leave = _over(b - root, c[k]), _over(b + root, c[k])   # slant range in the side
            if math.isnan(enter) or math.isnan(lo[k]):
                continue                                    # (np.maximum's NaN: no hit)
            enter = max(enter, lo[k])                       # ... and in the slab
            if math.isnan(leave) or math.isnan(hi[k]):
                continue
            leave = min(leave, hi[k])
            if enter <= leave and leave >= 0:
                d = 0.0 if enter < 0 else enter             # sensor inside a trunk: 0
                if d < ranges[k]:
                    ranges[k] = d


TREE_RADIUS_MAX = 1.0    # KD-tree search pad covering any trunk radius
SIN_58 = math.sin(math.radians(58.0))
