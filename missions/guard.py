"""The setpoint guard every outgoing setpoint passes: finite, inside the fence shrunk by the
vehicle's braking margin (stopping distance at the speed limit + rotor-tip radius), inside
the altitude band, speed- and acceleration-limited, and moving at most v_max dt per tick (no
jump, whatever the plan does). Anything else is clamped or refused, and
counted; a refused setpoint is never sent. The fence may be any polygon, concave corners
and holes included: containment and the nearest point inside are exact (shapely)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from missions.area import contains, inner_or_self, nearest_inside, offset

CLAMP_INSET_M = 0.05            # a clamped target is put this far inside the region's edge


@dataclass
class GuardCounts:
    sent: int = 0
    clamped: int = 0            # moved into the fence region or the band, or slowed to v_max
    refused: int = 0            # not finite: never sent
    rate_limited: int = 0       # held to the guard's largest step from the last one (the plan jumped)


class SetpointGuard:
    def __init__(self, fence, margin_m: float, ground_down_m: float,
                 band_m: tuple[float, float] = (1.0, 4.0), max_speed_m_s: float = 1.0,
                 max_vertical_m_s: float = 1.0, rate_hz: float = 20.0,
                 max_accel_m_s2: float = 1.0):
        """`fence`: a shapely polygon or (k, 2) vertices in the vehicle's local frame;
        `margin_m`: how far inside it every setpoint stays."""
        self.fence = fence if hasattr(fence, "geom_type") else Polygon(np.asarray(fence, dtype=float))
        self.region = offset(self.fence, -margin_m)
        if self.region.is_empty:
            raise ValueError(f"fence: nothing is left of it {margin_m:.2f} m inside its edge")
        shapely.prepare(self.region)           # every setpoint asks it (the same answers, faster)
        self._inner = inner_or_self(self.region, CLAMP_INSET_M)
        self.ground = ground_down_m
        self.band = band_m
        self.vmax, self.vzmax, self.amax = max_speed_m_s, max_vertical_m_s, max_accel_m_s2
        self.dt = 1.0 / rate_hz
        # per tick: the speed limit's v_max dt (the mission's carrot runs on from the last
        # setpoint at most at v_max, so this holds only a plan that jumps)
        self.step_xy = self.vmax * self.dt
        self.step_z = self.vzmax * self.dt
        self.counts = GuardCounts()
        self._last: np.ndarray | None = None

    def check(self, pos_ned, vel_ned=(0.0, 0.0, 0.0), acc_ned=(0.0, 0.0, 0.0)):
        """(position, velocity, acceleration) to send, or None when refused."""
        values = (*pos_ned, *vel_ned, *acc_ned)
        if len(values) != 9 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            self.counts.refused += 1
            return None
        p = np.array(pos_ned, dtype=float)
        v = np.array(vel_ned, dtype=float)
        a = np.array(acc_ned, dtype=float)
        clamped = self._into_region(p, v, a)
        lo_d, hi_d = self.ground - self.band[1], self.ground - self.band[0]
        if not lo_d <= p[2] <= hi_d:
            p[2] = min(max(p[2], lo_d), hi_d)
            clamped = True
        sxy = math.hypot(v[0], v[1])
        if sxy > self.vmax * (1 + 1e-9):             # (a carrot at v_max is not slowed)
            v[:2] *= self.vmax / sxy
            clamped = True
        if abs(v[2]) > self.vzmax * (1 + 1e-9):
            v[2] = math.copysign(self.vzmax, v[2])
            clamped = True
        an = math.hypot(a[0], a[1], a[2])
        if an > self.amax * (1 + 1e-9):
            a *= self.amax / an
            clamped = True
        if self._last is not None and self._rate_limit(p, v, a):
            self.counts.rate_limited += 1
        self._last = p.copy()
        self.counts.sent += 1
        self.counts.clamped += int(clamped)
        return tuple(p.tolist()), tuple(v.tolist()), tuple(a.tolist())

    def _rate_limit(self, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> bool:
        """Move p (in place) at most `step_xy` horizontally and `step_z` vertically from the
        last setpoint sent. Containment wins when the last one lay outside (after `reset_to`
        outside the region or the band); from inside, the step stays inside: a straight step
        that would cut a concave corner is put on the nearest point inside (still within the
        limit), or the setpoint holds for this tick -- with no velocity or acceleration, which
        PX4 would add to its position loop and fly past the held point."""
        last, limited = self._last, False
        step_xy = p[:2] - last[:2]
        dxy = math.hypot(step_xy[0], step_xy[1])
        if dxy > self.step_xy * (1 + 1e-9) and contains(self.region, last[0], last[1]):
            limited = True
            q = last[:2] + step_xy * (self.step_xy / dxy)
            if not contains(self.region, q[0], q[1]):
                q = np.array(nearest_inside(self._inner, q[0], q[1]))
                d = math.hypot(*(q - last[:2]))
                if d > self.step_xy:
                    q = last[:2] + (q - last[:2]) * (self.step_xy / d)
                if not contains(self.region, q[0], q[1]):
                    q = last[:2]
                    v[:2] = 0.0
                    a[:2] = 0.0
            p[:2] = q
        lo_d, hi_d = self.ground - self.band[1], self.ground - self.band[0]
        dz = p[2] - last[2]
        if abs(dz) > self.step_z * (1 + 1e-9) and lo_d <= last[2] <= hi_d:
            p[2] = last[2] + math.copysign(self.step_z, dz)
            limited = True
        return limited

    def _into_region(self, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> bool:
        """Move p (in place) to the nearest point inside the region when it lies outside, and
        drop the outward part of the velocity and the acceleration: PX4 adds the feed-forward
        to its position loop, so a target held at the edge with a velocity or acceleration
        through it would be flown through it."""
        if contains(self.region, p[0], p[1]):
            return False
        outside = p[:2].copy()
        p[:2] = nearest_inside(self._inner, p[0], p[1])
        n = outside - p[:2]
        nn = float(np.dot(n, n))
        for ff in (v, a):
            out = float(np.dot(ff[:2], n))
            if out > 0.0:
                ff[:2] -= n * out / nn
        return True

    def reset_to(self, pos_ned) -> None:
        """Start rate limiting from the vehicle's present position (e.g. entering OFFBOARD)."""
        self._last = np.array(pos_ned, dtype=float)
