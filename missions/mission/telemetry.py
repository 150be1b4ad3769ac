"""What the mission knows of its vehicle: MAVLink messages in, the state they give."""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as M

from froshe_flight.frames import GeoOrigin
from missions.link import TimeSync
from missions.mapping import MapBuilder
from missions.mission.config import LINK_LOST_S, OUTAGE_S
from missions.mission.states import State, WATCHED


# PX4's onboard streams the mission has no use for (turned off, as a field team saves a link)
_UNUSED_STREAMS = (M.MAVLINK_MSG_ID_HIGHRES_IMU, M.MAVLINK_MSG_ID_ODOMETRY, M.MAVLINK_MSG_ID_TIMESYNC,
                   M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
                   M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
                   M.MAVLINK_MSG_ID_SCALED_PRESSURE, M.MAVLINK_MSG_ID_VIBRATION,
                   M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, M.MAVLINK_MSG_ID_MISSION_CURRENT)


class Telemetry:
    """Part of `Mission`; the module docstring says what it does."""

    @property
    def last_warning(self) -> str:
        """PX4's last STATUSTEXT of severity WARNING or worse ('' when none came)."""
        for _, severity, text in reversed(self.status_texts):
            if severity <= M.MAV_SEVERITY_WARNING:
                return text if isinstance(text, str) else text.decode(errors="replace")
        return ""

    @property
    def position_map(self):
        """Vehicle position in the map (fleet) frame, from its own MAVLink telemetry."""
        if self.pos is None:
            return None
        return (self.pos[0] + self.offset[0], self.pos[1] + self.offset[1])

    def link_state(self, now: float) -> str:
        """"waiting" (never heard), "ok", or "lost" (no heartbeat for LINK_LOST_S)."""
        if self.last_heartbeat_s == -math.inf:
            return "waiting"
        return "ok" if now - self.last_heartbeat_s < LINK_LOST_S else "lost"

    @property
    def height_m(self) -> float:
        return (self.home[3] - self.pos[2]) if (self.home and self.pos) else 0.0

    # --- incoming ------------------------------------------------------------------------
    def _handle(self, m) -> None:
        t = m.get_type()
        if self.state == State.CONNECT and t == "HEARTBEAT" and m.get_srcComponent() == 1 \
                and m.autopilot != M.MAV_AUTOPILOT_INVALID:
            self.link.target_system = m.get_srcSystem()          # the autopilot we talk to
        if m.get_srcSystem() != self.link.target_system:
            return
        now = self.link.now_s()
        if now - self.last_heard_s > OUTAGE_S and self.last_heard_s > -math.inf:
            self._outage_end_s = now
        self.last_heard_s = now
        self.cmd.handle(m)
        if t == "TIMESYNC":
            for sync in (self.vehicle_sync, *self.companion_syncs.values()):
                if sync is not None:
                    sync.handle(m, now)
        elif t == "OBSTACLE_DISTANCE" and m.get_srcComponent() != 1 and self.scan_link is None:
            compid = m.get_srcComponent()                 # a companion's scan, in its own clock
            if self.vehicle_sync is None:
                self.vehicle_sync = TimeSync(self.link, component=1)
            sync = self.companion_syncs.setdefault(compid, TimeSync(self.link, component=compid))
            self._companion_scan(m, sync, now)
            return
        if t == "HEARTBEAT" and m.get_srcComponent() == 1:
            self.last_heartbeat_s = now
            self.custom_mode, self.armed = m.custom_mode, bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            self.system_status = m.system_status          # PX4: CRITICAL while a failsafe acts
            if m.custom_mode in self._settled:
                self._allowed = set(self._settled)
            elif self.state in WATCHED and m.custom_mode not in self._allowed:
                self.link.closed = True            # not ours: nothing more goes out until decided
        elif t == "LOCAL_POSITION_NED":
            offset = self.link.now_s() - m.time_boot_ms / 1000.0      # least-delayed sample wins
            if self._boot_offset_s is None or offset < self._boot_offset_s or \
                    offset - self._boot_offset_s > 1.0:              # (a jump: the vehicle rebooted)
                self._boot_offset_s = offset
            p = (m.x, m.y, m.z)
            if self._prev_pos is not None and self.armed:
                step = math.dist(p, self._prev_pos)
                self.record.path_length_m += step
                if self.state == State.EXPLORE:
                    self.record.explore_path_m += step
            self._prev_pos = self.pos = p
            self.vel_xy = (m.vx, m.vy)
        elif t == "ATTITUDE":
            self.yaw = m.yaw
        elif t == "SYS_STATUS":
            self.armable = bool(m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
            self.battery = m.battery_remaining if m.battery_remaining >= 0 else None
        elif t == "GPS_GLOBAL_ORIGIN" and not self.origin_seen:
            o = GeoOrigin(m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3)
            n, e, _ = self.map_origin.to_ned(math.radians(o.lat_deg), math.radians(o.lon_deg), o.alt_m)
            self.offset, self.ekf_origin, self.origin_seen = (n, e), o, True
        elif t == "HOME_POSITION":
            # PX4 sets home again at arming (the estimate's height has moved since boot): the
            # band, the guard and the map all follow the home PX4 reports now
            self.home = (m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3, m.z)
            if self.guard is not None:
                self.guard.ground = m.z
            if self.builder is not None:
                self.builder.ground_down_m = m.z
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and self._fence_items is not None:
            if m.seq < len(self._fence_items):
                self.link.send(self._fence_items[m.seq])
        elif t == "STATUSTEXT":
            self.status_texts.append((self.link.now_s(), m.severity, m.text))
        elif t == "MISSION_ACK" and self.state == State.UPLOAD_FENCE:
            if m.type == M.MAV_MISSION_ACCEPTED:
                self._go(State.ARM, "fence accepted")
            else:                                      # the envelope is on the vehicle, or no flight
                self._abort(f"fence refused (MISSION_ACK {m.type}): no flight without it")
        if t in MapBuilder.MESSAGES and self.builder is not None and \
                not (self.scan_link is not None and t == "OBSTACLE_DISTANCE"):
            self._map(m, now)

    def _handle_scan_link(self, m) -> None:
        """OBSTACLE_DISTANCE from the separate LiDAR connection."""
        now = self.link.now_s()
        self.scan_sync.handle(m, now)
        if m.get_type() == "OBSTACLE_DISTANCE":
            self._companion_scan(m, self.scan_sync, now)

    def _companion_scan(self, m, sync: TimeSync, now: float) -> None:
        """A companion's scan: its time_usec (the companion's clock) carried into the
        vehicle's boot clock with both TIMESYNC offsets, so it meets the poses; until both
        are known, stamped on arrival."""
        if self.builder is None:
            return
        lidar, vehicle = sync.offset_s, self.vehicle_sync.offset_s
        if lidar is not None and vehicle is not None:
            t_us = int(round((m.time_usec / 1e6 - lidar + vehicle) * 1e6))
        elif self._boot_offset_s is not None:
            t_us = int(round((now - self._boot_offset_s) * 1e6))
            self.scans_stamped_on_arrival += 1
        else:
            return
        self._map(m, now, scan_time_us=t_us)

    def _map(self, m, now: float, scan_time_us: int | None = None) -> None:
        """Feed the map builder; a scan it put in the map (not only heard) is the LiDAR's
        proof of life for the stale-scan guard."""
        inserted = self.builder.inserted
        self.builder.handle(m, scan_time_us=scan_time_us)
        if self.builder.inserted > inserted:
            self.last_scan_s = now

    def _request_streams(self) -> None:
        """Only what the mission uses, at the rates it needs (the rest is bandwidth and CPU)."""
        cfg, ts = self.cfg, self.link.target_system
        rates_hz = {M.MAVLINK_MSG_ID_ATTITUDE: cfg.pose_hz, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: cfg.pose_hz,
                    M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE: cfg.scan_hz if self.scan_link is None else 0,
                    M.MAVLINK_MSG_ID_SYS_STATUS: 1,
                    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 2,
                    M.MAVLINK_MSG_ID_VFR_HUD: 1, M.MAVLINK_MSG_ID_GPS_RAW_INT: 1,
                    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 0,
                    M.MAVLINK_MSG_ID_ALTITUDE: 0, M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 0,
                    **{mid: 0 for mid in _UNUSED_STREAMS}}                                 # 0: off
        for msg_id, hz in rates_hz.items():
            self.link.send(M.MAVLink_command_long_message(ts, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                                          1e6 / hz if hz else -1, 0, 0, 0, 0, 0))
