"""The setpoint guard every outgoing setpoint passes: finite, inside the fence polygon (area
of interest + margin), inside the altitude band, speed- and step-limited. Anything else is
clamped or refused, and counted; a refused setpoint is never sent."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.path import Path as PolygonPath


@dataclass
class GuardCounts:
    sent: int = 0
    clamped: int = 0
    refused: int = 0


def inflate_polygon(poly: np.ndarray, margin_m: float) -> np.ndarray:
    """Offset a convex-ish polygon outwards by pushing vertices away from its centroid."""
    c = poly.mean(axis=0)
    out = []
    for p in poly:
        d = p - c
        n = np.linalg.norm(d)
        out.append(p + d / n * margin_m * math.sqrt(2) if n > 0 else p)
    return np.array(out)


def nearest_point_on_polygon(poly: np.ndarray, p: np.ndarray) -> np.ndarray:
    best, best_d = poly[0], math.inf
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        ab = b - a
        t = np.clip(np.dot(p - a, ab) / max(np.dot(ab, ab), 1e-12), 0.0, 1.0)
        q = a + t * ab
        d = np.linalg.norm(p - q)
        if d < best_d:
            best, best_d = q, d
    return best


class SetpointGuard:
    def __init__(self, fence_polygon: np.ndarray, ground_down_m: float,
                 band_m: tuple[float, float] = (1.0, 4.0), max_speed_m_s: float = 1.0,
                 max_vertical_m_s: float = 1.0, rate_hz: float = 20.0):
        self.poly = np.asarray(fence_polygon, dtype=float)
        self.path = PolygonPath(self.poly)
        self.ground = ground_down_m
        self.band = band_m
        self.vmax, self.vzmax = max_speed_m_s, max_vertical_m_s
        self.dt = 1.0 / rate_hz
        self.counts = GuardCounts()
        self._last: np.ndarray | None = None
        self.inner = inflate_polygon(self.poly, -0.05)   # clamp targets just inside the fence

    def check(self, pos_ned, vel_ned=(0.0, 0.0, 0.0)):
        """(position, velocity) to send, or None when refused."""
        values = (*pos_ned, *vel_ned)
        if len(values) != 6 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            self.counts.refused += 1
            return None
        p = np.array(pos_ned, dtype=float)
        v = np.array(vel_ned, dtype=float)
        clamped = False
        if not self.path.contains_point(p[:2]):
            outside = p[:2].copy()
            p[:2] = nearest_point_on_polygon(self.inner, p[:2])
            clamped = True
            # a target held on the fence with a velocity through it would be flown through it
            # (PX4 adds the feed-forward to the position loop): drop the outward component
            n = outside - p[:2]
            out_speed = float(np.dot(v[:2], n))
            if out_speed > 0.0:
                v[:2] -= n * out_speed / float(np.dot(n, n))
        lo_d, hi_d = self.ground - self.band[1], self.ground - self.band[0]
        if not lo_d <= p[2] <= hi_d:
            p[2] = min(max(p[2], lo_d), hi_d)
            clamped = True
        sxy = math.hypot(v[0], v[1])
        if sxy > self.vmax:
            v[:2] *= self.vmax / sxy
            clamped = True
        if abs(v[2]) > self.vzmax:
            v[2] = math.copysign(self.vzmax, v[2])
            clamped = True
        if self._last is not None:                       # rate limit: no jumps of the setpoint
            step = p - self._last
            lim_xy = 2.0 * self.vmax * self.dt + 0.3
            lim_z = 2.0 * self.vzmax * self.dt + 0.2
            dxy = math.hypot(step[0], step[1])
            if dxy > lim_xy:
                p[:2] = self._last[:2] + step[:2] * lim_xy / dxy
                clamped = True
            if abs(step[2]) > lim_z:
                p[2] = self._last[2] + math.copysign(lim_z, step[2])
                clamped = True
        self._last = p.copy()
        self.counts.sent += 1
        self.counts.clamped += int(clamped)
        return tuple(p.tolist()), tuple(v.tolist())

    def reset_to(self, pos_ned) -> None:
        """Start rate limiting from the vehicle's present position (e.g. entering OFFBOARD)."""
        self._last = np.array(pos_ned, dtype=float)
