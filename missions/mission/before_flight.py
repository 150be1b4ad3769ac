"""Connect, wait for health and home, configure, upload the fence, arm: the phases before the
vehicle leaves the ground.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as M
from shapely import affinity

from froshe_flight.mavlink.parameters import encode as encode_param
from missions.guard import SetpointGuard
from missions.mapping import MapBuilder
from missions.preflight import fence_items
from missions.mission.config import SETPOINT_HZ
from missions.mission.states import HOLD_MODE, State, TAKEOFF_MODE


class BeforeFlight:
    """Part of `Mission`; the module docstring says what it does."""

    def _s_connect(self, now):
        if self.custom_mode is not None:
            self._request_streams()
            self._go(State.WAIT_HEALTH, "heartbeat")

    def _s_wait_health(self, now):
        if self.armable and self.home and self.origin_seen and self.pos is not None:
            self._configure()
            self._go(State.UPLOAD_FENCE, f"home {self.home[0]:.6f}, {self.home[1]:.6f}")

    def _configure(self) -> None:
        cfg, send = self.cfg, self.link.send
        ts = self.link.target_system
        for name, value, ptype in () if cfg.envelope_on_vehicle else (
                                   ("MIS_TAKEOFF_ALT", cfg.altitude_m, "float"),  # PX4 raises
                                   ("RTL_RETURN_ALT", cfg.altitude_m, "float"),     # lower ones
                                   ("RTL_DESCEND_ALT", max(2.0, cfg.altitude_m), "float"),
                                   ("MPC_XY_CRUISE", max(3.0, cfg.v_max_m_s), "float"),
                                   ("COM_OBL_RC_ACT", 4, "int32")):       # offboard lost: land
            wire_value, wire_type = encode_param(value, ptype)             # PX4 bytewise int32
            send(M.MAVLink_param_set_message(ts, 1, name.encode(), wire_value, wire_type))
        self.builder = MapBuilder(self.grid, self.cfg.band_m, self.home[3], self.offset)
        local_fence = affinity.translate(self.geometry.fence, -self.offset[0], -self.offset[1])
        self.guard = SetpointGuard(local_fence, cfg.brake_m, self.home[3], cfg.band_m, cfg.v_max_m_s,
                                   cfg.v_z_m_s, SETPOINT_HZ, cfg.a_max_m_s2)

    def _s_upload_fence(self, now):
        if not self._fence_sent:
            items = fence_items(self.geometry, self.map_origin, self.link.target_system)
            self._fence_items = items
            self.link.send(M.MAVLink_mission_count_message(self.link.target_system, 1, len(items),
                                                           M.MAV_MISSION_TYPE_FENCE))
            self._fence_sent = True
        elif self.in_state_s() > 5.0:
            self._abort("no fence ACK within 5 s: no flight without the fence")

    @property
    def waiting_for_start(self) -> bool:
        return self.state == State.ARM and self.hold_for_start

    def start(self) -> None:
        """The operator's go: arm now (the arming time-outs count from here)."""
        if self.hold_for_start:
            self.hold_for_start = False
            if self.state == State.ARM:
                self._t_state = self.link.now_s()

    def _s_arm(self, now):
        if any("geofence invalid" in str(text).lower() for t, _, text in self.status_texts
               if t >= self._t_state - 1.0):            # PX4 took the upload, then dropped it
            self._abort(f"PX4 does not use the fence ({self.last_warning!r}): no flight without it")
            return
        if self.hold_for_start:
            return
        r = self.cmd.result(M.MAV_CMD_COMPONENT_ARM_DISARM)
        if self.armed:
            self.cmd.results.pop(M.MAV_CMD_COMPONENT_ARM_DISARM, None)
            # NaN altitude: home + MIS_TAKEOFF_ALT, home as PX4 set it at arming (MAVSDK's
            # takeoff); an AMSL figure from the home reported before arming could be 0.4 m off
            self.cmd.send(M.MAV_CMD_NAV_TAKEOFF, *(math.nan,) * 7)
            self._takeoff_seen = False
            self._expect(TAKEOFF_MODE, HOLD_MODE)
            self._go(State.TAKEOFF, f"armed, take off to {self.cfg.altitude_m} m")
        elif r is None and M.MAV_CMD_COMPONENT_ARM_DISARM not in self.cmd.pending:
            self.cmd.send(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            self._arm_sent = True
        elif r is not None and r != M.MAV_RESULT_ACCEPTED:
            self.cmd.results.pop(M.MAV_CMD_COMPONENT_ARM_DISARM, None)
            if self.in_state_s() > 30.0:
                self._abort("arming refused for 30 s")
