"""The mission's own guards (battery, LiDAR) and what it does when PX4's failsafes take the
vehicle: follow, recover inside the area, or land.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as M

from missions.area import nearest_inside
from missions.mission.config import FAILSAFE_TEXT_S, RECOVER_TIMEOUT_S, SETPOINT_HZ
from missions.mission.states import HOLD_MODE, LAND_MODE, RTL_MODE, State, mode_label


class Failsafes:
    """Part of `Mission`; the module docstring says what it does."""

    def _guards(self, now) -> bool:
        """The mission's own guards while it flies the vehicle: the battery (low: home along
        a planned path inside the band; critical: land where it is) and the LiDAR (scans
        stale -- none put in the map, e.g. no pose to place it at: hold position; lost: land).
        True when one acted."""
        pct = self.battery
        if pct is not None and pct < 100 * self.cfg.battery_critical:
            self._land(f"battery critical ({pct} % < {100 * self.cfg.battery_critical:.0f} %), landing here")
            return True
        if pct is not None and pct < 100 * self.cfg.battery_low and self.state == State.EXPLORE:
            self._go_home(f"battery low ({pct} % < {100 * self.cfg.battery_low:.0f} %)")
            return True
        silent = now - (self.last_scan_s if self.last_scan_s is not None else self._t_state)
        if silent >= self.cfg.scan_lost_s:
            self._land(f"no LiDAR scan for {silent:.0f} s, landing here")
            return True
        if silent >= self.cfg.scan_stale_s:
            if self._scan_hold is None:
                self._scan_hold = self._setpoint_map() or self.position_map   # on its path
                self.follower.set_path([self._scan_hold], keep_speed=False)
                self.log(f"[vehicle {self.vehicle}] {now:8.2f} s  no LiDAR scan for {silent:.1f} s: holding")
            if self._tick_setpoint(now):
                (x, y), *_ = self.follower.step(1.0 / SETPOINT_HZ)
                self._stream((x - self.offset[0], y - self.offset[1], self.home[3] - self.cfg.altitude_m))
            return True
        if self._scan_hold is not None:
            self._scan_hold, self._last_plan = None, -math.inf
            self.log(f"[vehicle {self.vehicle}] {now:8.2f} s  LiDAR scans back: carrying on")
        return False

    def _failsafe_now(self, now) -> bool:
        """PX4 reports a failsafe acting: HEARTBEAT system_status CRITICAL or worse, or a
        failsafe announced (STATUSTEXT, WARNING or worse) in the last FAILSAFE_TEXT_S."""
        if self.system_status in (M.MAV_STATE_CRITICAL, M.MAV_STATE_EMERGENCY,
                                  M.MAV_STATE_FLIGHT_TERMINATION):
            return True
        return any(t >= now - FAILSAFE_TEXT_S and severity <= M.MAV_SEVERITY_WARNING and
                   ("failsafe" in str(text).lower() or "fence" in str(text).lower())
                   for t, severity, text in self.status_texts[-8:])

    # --- the autopilot's failsafes ---------------------------------------------------------
    def _autopilot_took_over(self) -> None:
        """The vehicle left OFFBOARD on its own: apply the rule of `mission.py`'s docstring."""
        self._allowed, self._settled = {self.custom_mode}, set()      # the failsafe's mode, known
        mode = mode_label(self.custom_mode)
        cause = f"{mode}" + (f", PX4: {self.last_warning!r}" if self.last_warning else "")
        self.log(f"[vehicle {self.vehicle}] {self.link.now_s():8.2f} s  OPERATOR: the vehicle left "
                 f"OFFBOARD ({cause})")
        if self.custom_mode == HOLD_MODE and "fence" not in self.last_warning.lower():
            action, why = "follow", "the autopilot holds it (a failsafe's delay, COM_FAIL_ACT_T)"
        elif self.custom_mode == HOLD_MODE:
            used = sum(1 for f in self.record.failsafes if f[3] == "recover")
            goal = self._recovery_point()
            if used >= self.cfg.fence_recoveries:
                action, why = "land", f"no recovery left after {used}"
            elif goal is None:
                action, why = "land", "the straight leg back inside is not clear"
            else:
                action, why = "recover", f"back to ({goal[0]:.1f}, {goal[1]:.1f}) inside the area"
        elif self.custom_mode == LAND_MODE:
            action, why = "follow", "the autopilot lands it"
        elif self.custom_mode == RTL_MODE:
            action, why = ("follow", "the autopilot returns it") if not self.cfg.obstacles else \
                ("land", "PX4's straight return is unsafe among obstacles")
        else:                              # a mode an operator chose: theirs to fly
            action, why = "pilot", f"left to whoever chose {mode}"
        self.record.failsafes.append((round(self.link.now_s(), 3), mode, self.last_warning, action))
        if action == "recover":
            self._recover_xy = goal
            self._reposition(goal)
            self._go(State.RECOVER, f"failsafe ({cause}): {why}")
        elif action == "follow":
            self._land_why = f"failsafe ({cause}): {why}"
            self._expect(self.custom_mode)
            self._go(State.LAND, self._land_why)
        elif action == "pilot":
            self._pilot_took_over(f"failsafe ({cause}): {why}")
        else:
            self._land(f"failsafe ({cause}): {why}, landing in place")

    def _reposition(self, xy) -> None:
        """DO_REPOSITION to a map point at the speed limit, holding the altitude."""
        lat, lon, _ = self.map_origin.to_geodetic(xy[0], xy[1], 0.0)
        self.cmd.send_int(M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, self.cfg.v_max_m_s,
                          M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan,
                          int(round(lat * 1e7)), int(round(lon * 1e7)), math.nan)
        self._expect(HOLD_MODE)

    def _recovery_point(self) -> tuple[float, float] | None:
        """The nearest point a braking margin + RECOVER_INSET_M inside the area, when the
        straight leg there is clear of mapped obstacles (the way the vehicle went out)."""
        if self.position_map is None:
            return None
        goal = nearest_inside(self._recover_into, *self.position_map)
        clear = self.planner.leg_clear(self.shared or self.grid, self.position_map, goal)
        return goal if clear else None

    def _s_recover(self, now):
        if not self.armed:
            self._go(State.DONE, "disarmed while recovering from a failsafe")
            return
        if self.custom_mode not in (HOLD_MODE, None):
            self._autopilot_took_over()
            return
        speed = math.hypot(*self.vel_xy)
        if self.position_map is not None and math.dist(self.position_map, self._recover_xy) < 0.5 \
                and speed < 0.3:
            self._stream_from_here()
            self.follower.set_path([self.position_map], keep_speed=False)
            self._last_plan = -math.inf
            self._go(State.PRESTREAM, "back inside the area, re-entering OFFBOARD")
        elif self.cmd.result(M.MAV_CMD_DO_REPOSITION) not in (None, M.MAV_RESULT_ACCEPTED):
            self._land(f"reposition refused ({self.cmd.result(M.MAV_CMD_DO_REPOSITION)}), landing in place")
        elif self.in_state_s() > RECOVER_TIMEOUT_S:
            self._land(f"not back inside within {RECOVER_TIMEOUT_S:.0f} s, landing in place")
