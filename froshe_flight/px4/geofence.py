"""PX4-style geofence: a cylinder around home (GF_MAX_*) plus uploaded polygon/circle fences."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from froshe_flight.mavlink.dialect import mavlink

from froshe_flight.frames import GeoOrigin
from froshe_flight.jit import kernel


class FenceError(ValueError):
    """An uploaded fence is malformed or would exclude home."""


@kernel("boolean(float64[::1], float64[::1], float64, float64)")
def inside_polygon(north: np.ndarray, east: np.ndarray, n: float, e: float) -> bool:
    """PX4's Geofence::insidePolygon (W. R. Franklin's PNPOLY crossing-number test) on the
    vertices (north, east): an edge is crossed where it spans the point's east and passes
    north of it or through it."""
    inside = False
    j = north.size - 1
    for i in range(north.size):
        if (east[i] >= e) != (east[j] >= e) and \
                n <= (north[j] - north[i]) * (e - east[i]) / (east[j] - east[i]) + north[i]:
            inside = not inside
        j = i
    return inside


@dataclass
class FenceShape:
    inclusion: bool
    polygon_ned: list[tuple[float, float]] | None = None   # (north, east) vertices
    center_ned: tuple[float, float] | None = None
    radius_m: float = 0.0
    _vertices: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def contains(self, n: float, e: float) -> bool:
        if self.polygon_ned is not None:
            if self._vertices is None:
                ne = np.array(self.polygon_ned, dtype=float).reshape(-1, 2)
                self._vertices = (np.ascontiguousarray(ne[:, 0]), np.ascontiguousarray(ne[:, 1]))
            return inside_polygon(*self._vertices, n, e)
        return math.hypot(n - self.center_ned[0], e - self.center_ned[1]) <= self.radius_m

    def allows(self, n: float, e: float) -> bool:
        return self.contains(n, e) == self.inclusion


def shapes_from_items(items, origin: GeoOrigin) -> list[FenceShape]:
    """Fence shapes from MISSION_ITEM_INT fence items (MAV_CMD_NAV_FENCE_*), as MAVSDK sends."""
    shapes: list[FenceShape] = []
    i = 0
    while i < len(items):
        it = items[i]
        cmd = it.command
        if not math.isfinite(it.param1):
            raise FenceError(f"fence item {i}: param1 {it.param1} is not a number")
        if cmd in (mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            if it.param1 < 0:
                raise FenceError(f"fence item {i}: circle radius {it.param1} is negative")
            n, e, _ = origin.to_ned(math.radians(it.x * 1e-7), math.radians(it.y * 1e-7), origin.alt_m)
            shapes.append(FenceShape(cmd == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                                     center_ned=(n, e), radius_m=float(it.param1)))
            i += 1
        elif cmd in (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                     mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            count = int(it.param1)
            if count < 3 or i + count > len(items):
                raise FenceError(f"fence item {i}: polygon of {it.param1} vertices is invalid")
            verts = []
            for j in range(i, i + count):
                v = items[j]
                if v.command != cmd or not math.isfinite(v.param1) or int(v.param1) != count:
                    raise FenceError(f"fence item {j}: vertex does not belong to the polygon "
                                     f"started at item {i}")
                n, e, _ = origin.to_ned(math.radians(v.x * 1e-7), math.radians(v.y * 1e-7),
                                        origin.alt_m)
                verts.append((n, e))
            shapes.append(FenceShape(cmd == mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                     polygon_ned=verts))
            i += count
        else:
            raise FenceError(f"fence item {i}: command {cmd} is not a fence item")
    return shapes


class Geofence:
    def __init__(self):
        self.shapes: list[FenceShape] = []
        self.breached = False
        self.breaches = 0                    # breaches since boot (each one trips GF_ACTION)

    def check(self, params, north_from_home_m: float, east_from_home_m: float,
              up_from_home_m: float, n_local: float, e_local: float) -> str | None:
        """Reason for a breach, or None when inside every limit."""
        hor = params["GF_MAX_HOR_DIST"]
        if hor > 0 and math.hypot(north_from_home_m, east_from_home_m) > hor:
            return "Geofence exceeded max distance"
        ver = params["GF_MAX_VER_DIST"]
        if ver > 0 and up_from_home_m > ver:
            return "Geofence exceeded max altitude"
        for shape in self.shapes:
            if not shape.allows(n_local, e_local):
                return "Geofence violated"
        return None

    @staticmethod
    def usable(shapes: list[FenceShape], home_ne: tuple[float, float] | None):
        """PX4's Geofence::_updateFence: each shape that would not let the vehicle stand at
        home is dropped on its own (an inclusion circle of radius 0 contains nothing); the
        others stay. Returns (kept, indices dropped)."""
        if home_ne is None:
            return list(shapes), []
        kept = [s for s in shapes if s.allows(*home_ne)]
        return kept, [k for k, s in enumerate(shapes) if not s.allows(*home_ne)]
