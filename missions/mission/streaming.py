"""The guarded setpoint stream at SETPOINT_HZ, and the planned path it follows."""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as M

from missions.planner import stopping_point
from missions.mission.config import SETPOINT_HZ


class Streaming:
    """Part of `Mission`; the module docstring says what it does."""

    def _stream_from_here(self) -> None:
        """The stream starts again where the vehicle is (after PX4 flew it: take-off, a
        failsafe's hold, a link outage): the guard's step and the climb count from here."""
        self.guard.reset_to(self.pos)
        self._hold = tuple(self.pos)

    def _stream(self, pos, vel=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0)) -> None:
        out = self.guard.check(pos, vel, acc)
        if out is None:
            return
        (x, y, z), (vx, vy, vz), (ax, ay, az) = out
        self.link.send(M.MAVLink_set_position_target_local_ned_message(
            0, self.link.target_system, 1, M.MAV_FRAME_LOCAL_NED, 0b110000000000,
            x, y, z, vx, vy, vz, ax, ay, az, 0.0, 0.0))

    def _tick_setpoint(self, now) -> bool:
        if now + 1e-9 < self._next_sp:
            return False
        self._next_sp = max(self._next_sp + 1.0 / SETPOINT_HZ, now)
        return True

    def _setpoint_map(self):
        """The last setpoint sent, in the map frame (None before the first)."""
        last = self.guard._last if self.guard is not None else None
        return None if last is None else (float(last[0]) + self.offset[0], float(last[1]) + self.offset[1])

    def _follow(self, now, goal_map, replan_s: float, onward=()) -> None:
        if now - self._last_check >= 0.5:                  # obstacles seen since the last plan?
            self._last_check = now
            if self.planner.path_blocked(self.shared or self.grid, self.follower):
                self._last_plan = -math.inf
                self.replans_blocked += 1
        if goal_map is not None and now - self._last_plan >= replan_s:
            self._last_plan = now
            # from the last setpoint sent, not from the vehicle: the carrot goes on from where
            # it is, so no setpoint ever moves more than the speed limit allows (the vehicle
            # flies the old path's piece up to it, planned clear as well)
            start = self._setpoint_map() or self.position_map
            stop = stopping_point(start, self.vel_xy, self.cfg.a_max_m_s2)
            path = self.planner.plan_route(self.shared or self.grid, start, [goal_map, *onward], stop)
            self._planned = path is not None
            if path is None:
                self.follower.set_path([start], keep_speed=False)
            else:
                self.follower.set_path(path)
        if self._tick_setpoint(now):
            if not self.follower.path:
                self._stream(self._climb())
                return
            (x, y), (vx, vy), (ax, ay) = self.follower.step(1.0 / SETPOINT_HZ)
            z = self.home[3] - self.cfg.altitude_m
            self._stream((x - self.offset[0], y - self.offset[1], z), (vx, vy, 0.0), (ax, ay, 0.0))
