"""PX4's multicopter land detector: ground contact, maybe landed, landed; auto-disarm after
COM_DISARM_LAND.
"""
from __future__ import annotations

import math

from froshe_flight.px4.commander.answers import INFO
from froshe_flight.px4.modes import LandedState, Px4Mode
from froshe_flight.px4.navigator import RtlPhase


class LandDetector:
    """Part of `Commander`; the module docstring says what it does."""

    def _land_detector(self) -> None:
        v, p = self.fc, self.params
        now = self.now
        if not v.armed:
            self.landed, self.landed_state = True, LandedState.ON_GROUND
            return
        h = self.height_above_home()
        vz = v.ekf.v[2]
        vxy = math.hypot(v.ekf.v[0], v.ekf.v[1])
        if self.landed:
            if h > 0.5 or (vz < -0.3 and v.thrust_sp > 0.5 * p["MPC_THR_HOVER"]):
                self.landed = False
                self._flew = True
                self._ground_since = now
                self.say(INFO, "Takeoff detected")
        else:
            on_ground = (h < 0.4 and abs(vz) < p["LNDMC_Z_VEL_MAX"] and vxy < p["LNDMC_XY_VEL_MAX"]
                         and v.thrust_sp < 0.9 * p["MPC_THR_HOVER"])
            if not on_ground:
                self._ground_since = now
            elif now - self._ground_since >= p["LNDMC_TRIG_TIME"]:
                self.landed = True
                self._landed_since = now
                self.say(INFO, "Landing detected")
                self.navigator.mission_landed()
        if self.landed:
            self.landed_state = LandedState.ON_GROUND
        elif self.mode == Px4Mode.AUTO_TAKEOFF:
            self.landed_state = LandedState.TAKEOFF
        elif self.mode == Px4Mode.AUTO_LAND or (self.mode == Px4Mode.AUTO_RTL and
                                                self.navigator.rtl_phase == RtlPhase.LAND):
            self.landed_state = LandedState.LANDING
        else:
            self.landed_state = LandedState.IN_AIR
        # auto-disarm: COM_DISARM_LAND after landing, COM_DISARM_PRFLT if never taking off
        if self.landed:
            if self._flew:
                wait, since, why = p["COM_DISARM_LAND"], self._landed_since, "Disarmed after landing"
            else:
                wait, since, why = (p["COM_DISARM_PRFLT"], self._armed_at,
                                    "Disarmed by auto preflight disarming")
            if wait > 0 and now - since >= wait:
                self.disarm(force=True, reason=why)
