"""PX4's take-off, then the setpoint stream and the switch to OFFBOARD, climbing to the band's
altitude.
"""
from __future__ import annotations

from pymavlink.dialects.v20 import common as M

from missions.mission.config import SETPOINT_HZ
from missions.mission.states import HOLD_MODE, OFFBOARD_MODE, State, TAKEOFF_MODE


class Takeoff:
    """Part of `Mission`; the module docstring says what it does."""

    def _s_takeoff(self, now):
        if not self.armed and self.in_state_s() > 3.0:
            self._go(State.DONE, "disarmed during take-off")
            return
        # done when PX4 says so: Takeoff hands over to Hold at whatever height its own
        # acceptance (NAV_MC_ALT_RAD) left the vehicle; OFFBOARD climbs on to the band's altitude
        self._takeoff_seen |= self.custom_mode == TAKEOFF_MODE
        if self.custom_mode == HOLD_MODE and (self._takeoff_seen or self.height_m >= self.cfg.band_m[0]):
            self._stream_from_here()
            self._go(State.PRESTREAM, f"take-off done by PX4 at {self.height_m:.2f} m")
        elif self.in_state_s() > 60.0:
            self._abort("take-off timed out")

    def _climb(self) -> tuple:
        """The hold setpoint moved one tick (v_z / SETPOINT_HZ) towards the band's altitude:
        the climb from where PX4's take-off ended, flown in OFFBOARD."""
        x, y, z = self._hold
        step = self.cfg.v_z_m_s / SETPOINT_HZ
        self._hold = (x, y, z + max(-step, min(step, self.home[3] - self.cfg.altitude_m - z)))
        return self._hold

    def _s_prestream(self, now):
        if self._tick_setpoint(now):
            self._stream(self._climb())
        if self.in_state_s() >= 1.0:
            self.cmd.send(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
            self._expect(OFFBOARD_MODE)
            self._go(State.OFFBOARD, "setpoints streaming")

    def _s_offboard(self, now):
        if self._tick_setpoint(now):
            self._stream(self._climb())
        if self.custom_mode == OFFBOARD_MODE:
            self._go(State.EXPLORE, "OFFBOARD in heartbeat")
        elif self.cmd.result(M.MAV_CMD_DO_SET_MODE) not in (None, M.MAV_RESULT_ACCEPTED) or self.in_state_s() > 5:
            self.cmd.results.pop(M.MAV_CMD_DO_SET_MODE, None)
            self.cmd.send(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
            if self.in_state_s() > 15:
                self._abort("OFFBOARD refused")
