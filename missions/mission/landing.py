"""Land, abort, done: the vehicle brought down and disarmed."""
from __future__ import annotations

from pymavlink.dialects.v20 import common as M

from missions.mission.states import LAND_MODE, RTL_MODE, State


class Landing:
    """Part of `Mission`; the module docstring says what it does."""

    def _land(self, why: str) -> None:
        self.cmd.send(M.MAV_CMD_NAV_LAND)
        self._expect(LAND_MODE)
        self._land_why = why
        self._go(State.LAND, why)

    def _s_land(self, now):
        if not self.armed and self.in_state_s() > 0.5:
            self._go(State.DONE, f"landed and disarmed ({self._land_why})")
        elif self.cmd.result(M.MAV_CMD_NAV_LAND) not in (None, M.MAV_RESULT_ACCEPTED):
            self.cmd.results.pop(M.MAV_CMD_NAV_LAND, None)
            self.cmd.send(M.MAV_CMD_NAV_LAND)

    def _abort(self, why: str = "operator abort") -> None:
        if self.armed:
            if self.cfg.obstacles:
                self.cmd.send(M.MAV_CMD_NAV_LAND)
                self._expect(LAND_MODE)
            else:
                self.cmd.send(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
                self._expect(RTL_MODE)
        self._land_why = why + (" -> land" if self.cfg.obstacles else " -> RTL")
        self._go(State.ABORT, self._land_why)

    def _s_abort(self, now):
        if not self.armed and self.in_state_s() > 0.5:
            self._go(State.DONE, f"aborted, disarmed ({self._land_why})")

    def _s_done(self, now):
        pass
