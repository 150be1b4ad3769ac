"""The emulated PX4 autopilot of one vehicle: MAVLink endpoint, commander, parameters.

It speaks MAVLink 2 as PX4 SITL does (sysid instance+1, compid 1, PX4 heartbeat, streams
at PX4's default rates per link kind) and answers every command with PX4's COMMAND_ACK.
All of it runs on the simulation clock. It drives the flight controller it is given and never
sees the world: the vehicle bridge calls `update` before each physics tick and `publish`
after it, handing in the companion LiDAR's scans as a real X500's driver would.
"""
from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

from froshe_flight.mavlink.dialect import mavlink

from froshe_flight.px4.flight_controller import FlightController
from froshe_flight.px4.commander import (ACCEPTED, DENIED, FAILED, INFO, TEMPORARILY_REJECTED,
                                     UNSUPPORTED, WARNING, Commander, FORCE_MAGIC)
from froshe_flight.px4.geofence import FenceError, shapes_from_items
from froshe_flight.mavlink.obstacle_distance import obstacle_distance_messages
from froshe_flight.mavlink import streams
from froshe_flight.mavlink.link import LinkKind, MavlinkLink, next_slot_us
from froshe_flight.mavlink.mission import MissionServer
from froshe_flight.mavlink.parameters import ParamServer
from froshe_flight.mavlink.signing import Signing
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.msg import NAN, AttitudeTarget, Setpoint

M = mavlink
INT32_MAX = 2 ** 31 - 1
_SETPOINT_FRAMES = (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_NED)
_GLOBAL_FRAMES = (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                  M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, M.MAV_FRAME_GLOBAL,
                  M.MAV_FRAME_GLOBAL_RELATIVE_ALT)


class Autopilot:
    def __init__(self, fc: FlightController, instance: int = 0, state_dir: Path | None = None,
                 speed_factor: float = 1.0, mavlink_rate_hz: float = 125.0):
        self.fc = fc
        self.clock = fc.clock
        self.params = fc.params
        self.instance = instance
        self.speed_factor = speed_factor
        self.commander = Commander(fc, timeout_scale=speed_factor)
        self.state_dir = Path(state_dir) if state_dir is not None else None
        store = self.state_dir / f"instance-{instance}" / "parameters.json" if self.state_dir else None
        self.param_server = ParamServer(self.params, store, self.commander.say)
        # PX4 SITL's start script sets MAV_SYS_ID = instance + 1; both ids are read at boot
        self.params.set("MAV_SYS_ID", instance + 1)
        self.sysid, self.compid = int(self.params["MAV_SYS_ID"]), int(self.params["MAV_COMP_ID"])
        self.missions = MissionServer(self.sysid, self.compid, self._apply_fence,
                                      self._apply_mission, store=self.state_dir / f"instance-{instance}"
                                      / "dataman.json" if self.state_dir else None)
        self.signing = Signing(self.state_dir / f"instance-{instance}" if self.state_dir else None,
                               self.commander.say)
        self.links: list[MavlinkLink] = []
        self.rejected = Counter()
        self.stream_errors = Counter()                 # message id -> times it could not be sent
        self._reported_rejects = 0
        self._rejects_total = 0                        # as of the last read of the links
        self._last_reject_report = -math.inf
        self._cmd_div = fc.rates.position_control
        self._mav_div = self.clock.divider(mavlink_rate_hz, "mavlink rate")
        self.peer_heartbeat_s: dict[str, float] = {}
        self._offboard_att: AttitudeTarget | None = None
        self.obstacle_rate_hz: float | None = None     # a companion LiDAR's scan rate, if any
        self._mission_reported: tuple | None = None    # (current, reached) last sent
        self._apply_mission(self.missions.stored[M.MAV_MISSION_TYPE_MISSION])
        if self.missions.load_error:
            self.commander.say(WARNING, self.missions.load_error[-50:])

    @property
    def mav_type(self) -> int:
        return self.params["MAV_TYPE"]

    @property
    def last_gps(self):
        return self.fc.last_gps

    # --- links --------------------------------------------------------------------------
    def add_link(self, transport, kind: LinkKind, name: str = "") -> MavlinkLink:
        link = MavlinkLink(transport, kind, self.sysid, self.compid, self.clock,
                           name or kind.value)
        link.intervals_us = streams.default_intervals_us(kind)
        link.next_due_us = {mid: 0 for mid in link.intervals_us}
        self.links.append(link)
        self.signing.attach(link)
        return link

    def add_scan_link(self, transport, name: str = "lidar") -> MavlinkLink:
        """A link that carries only the LiDAR's OBSTACLE_DISTANCE: the companion LiDAR driver's
        own connection to the mission computer, beside the autopilot's."""
        link = self.add_link(transport, LinkKind.ONBOARD, name)
        link.intervals_us.clear()
        return link

    def start_tlogs(self, folder: Path) -> list[Path]:
        paths = []
        for link in self.links:
            path = Path(folder) / f"vehicle{self.instance}-{link.name}.tlog"
            link.start_tlog(path)
            paths.append(path)
        return paths

    def close(self) -> None:
        self.param_server.save()
        self.signing.save()
        for link in self.links:
            link.close()

    # --- the tick -----------------------------------------------------------------------
    def update(self) -> None:
        """Before the physics tick: read the links, run the commander (position-control rate)."""
        if self.clock.tick % self._cmd_div == 0:
            for link in self.links:
                for msg in link.receive():
                    self._dispatch(link, msg)
            self._rejects_total = self._count_rejects()
            self.commander.update()
            self._offboard_attitude()
            self.missions.tick(self.clock.time_s, self.speed_factor)

    def publish(self) -> None:
        """After the physics tick: the telemetry streams that are due."""
        if self.clock.tick % self._mav_div == 0:
            self._report_mission()
            self._send_streams()

    def scan_links(self) -> list[MavlinkLink]:
        """The links that want a LiDAR scan now (none: the scan need not be taken)."""
        now = self.clock.time_us
        return [link for link in self.links if link.scan_due(now)]

    def publish_scan(self, ranges, lidar_config, links: list[MavlinkLink]) -> None:
        """A companion LiDAR's scan, sent as OBSTACLE_DISTANCE on `links`."""
        for msg in obstacle_distance_messages(ranges, self.clock.time_us, lidar_config):
            for link in links:
                link.send(msg)

    def _send_streams(self) -> None:
        now = self.clock.time_us
        built: dict[int, object] = {}
        for link in self.links:
            if now < link.next_stream_us:
                continue                               # nothing due on this link yet
            due = link.next_due_us
            for mid, interval in link.intervals_us.items():
                if now < due[mid]:
                    continue
                due[mid] = next_slot_us(due[mid], interval, now)
                try:
                    if mid not in built:
                        built[mid] = streams.BUILDERS[mid](self)
                    if built[mid] is not None:
                        link.send(built[mid])
                except Exception as exc:               # a value the wire cannot carry
                    built[mid] = None
                    self._stream_failed(mid, exc)
            link.next_stream_us = min((due[mid] for mid in link.intervals_us), default=now + 1_000_000)
        self._report_rejects()
        c = self.commander
        while c.statustexts:
            severity, text = c.statustexts.popleft()
            msg = M.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0)
            for link in self.links:
                link.send(msg)

    def _stream_failed(self, mid: int, exc: Exception) -> None:
        """Skip the message this once and say so (once per message id): a stream must never
        stop the vehicle."""
        self.stream_errors[mid] += 1
        if self.stream_errors[mid] == 1:
            name = M.mavlink_map[mid].msgname if mid in M.mavlink_map else str(mid)
            self.commander.say(WARNING, f"{name} not sent: {type(exc).__name__}")

    def _count_rejects(self) -> int:
        total = sum(self.rejected.values()) if self.rejected else 0
        for link in self.links:
            total += link.rx_bad
        return total

    def _report_rejects(self) -> None:
        """Counters change only where the links are read (`update`): nothing new since the
        last report, nothing to check."""
        if self._rejects_total <= self._reported_rejects:
            return
        now = self.clock.time_s
        if now - self._last_reject_report < 5.0:
            return                                     # at most one report per 5 s
        bad = sum(l.rx_bad for l in self.links)
        total = sum(self.rejected.values()) + bad
        if total > self._reported_rejects:
            self.commander.say(WARNING, f"MAVLink rejected {total} (bad {bad}, "
                               f"target {self.rejected['target']})")
            self._reported_rejects = total
            self._last_reject_report = now

    # --- incoming -----------------------------------------------------------------------
    def _targeted_here(self, msg) -> bool:
        """PX4's target rules: setpoints may be broadcast (target 0/0); commands (checked in
        `_on_command`), parameters, missions and modes must name this system, and this
        component or all (missions also the mission planner's id)."""
        t = msg.get_type()
        if t.startswith("COMMAND_") or t == "MANUAL_CONTROL":
            return True                                # checked by their handlers
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        systems = (0, self.sysid) if t in _BROADCAST_OK else (self.sysid,)
        components = (0, self.compid, M.MAV_COMP_ID_MISSIONPLANNER) if t.startswith("MISSION_") \
            else (0, self.compid)
        if ts not in systems or tc not in components:
            self.rejected["target"] += 1
            return False
        return True

    def _dispatch(self, link: MavlinkLink, msg) -> None:
        t = msg.get_type()
        try:
            handler = _HANDLERS.get(t)
            if handler is None:
                return
            if t not in ("HEARTBEAT", "PING", "TIMESYNC") and not self._targeted_here(msg):
                return
            handler(self, link, msg)
        except Exception as exc:                      # bad input must never stop the vehicle
            self.rejected["error"] += 1
            self.commander.say(WARNING, f"{t} rejected: {type(exc).__name__}")

    def _on_heartbeat(self, link, msg) -> None:
        self.peer_heartbeat_s[link.name] = self.clock.time_s
        # PX4 counts a GCS (any system) or an onboard controller of its own system as the
        # data link (handle_message_heartbeat); NAV_DLL_ACT watches it
        if (msg.type == M.MAV_TYPE_GCS and msg.get_srcSystem() != self.sysid) or \
                (msg.type == M.MAV_TYPE_ONBOARD_CONTROLLER and msg.get_srcSystem() == self.sysid):
            self.commander.gcs_heartbeat(self.clock.time_s)

    def _on_ping(self, link, msg) -> None:
        if msg.target_system == 0:
            link.send(M.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(),
                                             msg.get_srcComponent()))

    def _on_timesync(self, link, msg) -> None:
        if msg.tc1 == 0:
            link.send(M.MAVLink_timesync_message(self.clock.time_us * 1000, msg.ts1))

    def _on_setup_signing(self, link, msg) -> None:
        self.signing.setup(msg)

    def _on_params(self, link, msg) -> None:
        self.param_server.handle(link, msg)

    def _on_mission(self, link, msg) -> None:
        self.missions.handle(link, msg, self.clock.time_s)

    def _apply_mission(self, items) -> None:
        self.commander.navigator.mission.set_items(items)
        self._mission_reported = None

    def _report_mission(self) -> None:
        """MISSION_ITEM_REACHED and MISSION_CURRENT as soon as the mission moves on."""
        m = self.commander.navigator.mission
        now = (m.current, m.reached, m.finished)
        if now == self._mission_reported:
            return
        if self._mission_reported is not None and m.reached != self._mission_reported[1] \
                and m.reached >= 0:
            self._to_all(M.MAVLink_mission_item_reached_message(m.reached))
        self._mission_reported = now
        self._to_all(streams.mission_current(self))

    def _to_all(self, msg) -> None:
        for link in self.links:
            link.send(msg)

    def _apply_fence(self, items) -> str | None:
        c = self.commander
        origin = self.fc.ekf.origin
        if origin is None:
            c.say(WARNING, "Geofence upload refused: no position yet")
            return "no origin"
        try:
            shapes = shapes_from_items(items, origin)
        except FenceError as exc:                      # malformed: the whole upload fails
            c.say(mavlink.MAV_SEVERITY_CRITICAL, str(exc))
            return str(exc)
        home = c.home.ned[:2] if c.home else tuple(self.fc.ekf.p[:2])
        kept, dropped = c.geofence.usable(shapes, home)
        for k in dropped:
            c.say(mavlink.MAV_SEVERITY_CRITICAL, f"Geofence invalid, doesn't contain Home ({k})")
        c.geofence.shapes = kept
        c.geofence.breached = False
        c.say(INFO, f"Geofence: {len(kept)} of {len(shapes)} shape(s) in use")
        return None

    # --- commands -----------------------------------------------------------------------
    def _on_command(self, link, msg) -> None:
        cmd = msg.command
        if not ((msg.target_system == self.sysid and msg.target_component in (0, self.compid))
                or (msg.target_system == 0 and cmd in _BROADCAST_COMMANDS)):
            # PX4 (evaluate_target_ok): a command for another system, or a broadcast one
            # other than the capability and protocol requests, is refused with FAILED
            self.rejected["target"] += 1
            link.send(M.MAVLink_command_ack_message(cmd, FAILED, 0, 0, msg.get_srcSystem(),
                                                    msg.get_srcComponent()))
            return
        if msg.get_type() == "COMMAND_INT":
            def coord(v):
                return NAN if v == INT32_MAX else (v * 1e-7 if msg.frame in _GLOBAL_FRAMES else v)
            args = (msg.param1, msg.param2, msg.param3, msg.param4, coord(msg.x), coord(msg.y), msg.z)
        else:
            args = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                    msg.param7)
        handler = _COMMANDS.get(cmd)
        if handler is None:
            result = UNSUPPORTED
        else:
            try:
                result = handler(self, link, *args)
            except (ValueError, OverflowError, TypeError):
                result = DENIED                        # a parameter no conversion can take
            except Exception as exc:                   # never leave a command unanswered
                self.commander.say(WARNING, f"command {cmd} failed: {type(exc).__name__}")
                result = FAILED
        link.send(M.MAVLink_command_ack_message(cmd, result, 0, 0, msg.get_srcSystem(),
                                                msg.get_srcComponent()))

    def _cmd_arm(self, link, p1, p2, *_):
        force = int(p2) == FORCE_MAGIC if math.isfinite(p2) else False
        if p1 == 1:
            return self.commander.arm(force)
        if p1 == 0:
            return self.commander.disarm(force)
        return DENIED

    def _cmd_takeoff(self, link, p1, p2, p3, p4, lat, lon, alt):
        if not _on_earth(lat if math.isfinite(lat) else 0.0, lon if math.isfinite(lon) else 0.0,
                         alt if math.isfinite(alt) else 0.0):
            return DENIED
        return self.commander.takeoff(alt, lat, lon, math.radians(p4) if math.isfinite(p4) else NAN)

    def _cmd_land(self, link, *_):
        return self.commander.land()

    def _cmd_rtl(self, link, *_):
        return self.commander.set_mode(Px4Mode.AUTO_RTL)

    def _cmd_set_mode(self, link, base, main, sub, *_):
        if not int(base) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return UNSUPPORTED
        mode = Px4Mode.from_main_sub(int(main), int(sub) if math.isfinite(sub) else 0)
        if mode is None:
            return UNSUPPORTED
        return self.commander.set_mode(mode)

    def _cmd_reposition(self, link, speed, flags, p3, yaw, lat, lon, alt):
        if not _on_earth(lat if math.isfinite(lat) else 0.0, lon if math.isfinite(lon) else 0.0,
                         alt if math.isfinite(alt) else 0.0) or not math.isfinite(flags):
            return DENIED
        change_mode = int(flags) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if not change_mode and self.commander.mode != Px4Mode.AUTO_LOITER:
            return TEMPORARILY_REJECTED               # PX4 repositions only in Hold otherwise
        return self.commander.reposition(lat, lon, alt, math.radians(yaw) if math.isfinite(yaw)
                                         else NAN, speed if math.isfinite(speed) else -1)

    def _cmd_change_speed(self, link, kind, speed, *_):
        return self.commander.change_speed(speed if math.isfinite(speed) else -1)

    def _cmd_set_home(self, link, use_current, p2, p3, p4, lat, lon, alt):
        c = self.commander
        if use_current == 1:
            gp = c.global_position()
            return TEMPORARILY_REJECTED if gp is None else c.set_home(*gp)
        if not _on_earth(lat, lon, alt):
            return DENIED
        return c.set_home(lat, lon, alt)

    def _cmd_terminate(self, link, p1, *_):
        return self.commander.terminate() if p1 > 0.5 else DENIED

    def _cmd_inject_failure(self, link, unit, ftype, instance, *_):
        if not self.params["SYS_FAILURE_EN"]:
            return DENIED                              # PX4: failure injection is disabled
        if not all(math.isfinite(x) for x in (unit, ftype, instance)):
            return DENIED
        if not self.fc.failures.inject(int(unit), int(ftype), int(instance)):
            return UNSUPPORTED
        self.commander.say(WARNING, f"Failure injected: unit {int(unit)} type {int(ftype)}")
        return ACCEPTED

    def _cmd_actuator_test(self, link, value, timeout_s, p3, p4, function, *_):
        """PX4's handleCommandActuatorTest: a motor (function 101 + i) spun on the ground."""
        if self.commander.armed or not self.params["COM_MOT_TEST_EN"]:
            return DENIED
        if not math.isfinite(function) or not 101 <= function < 101 + self.fc.allocator.n:
            return UNSUPPORTED
        timeout = min(3.0, timeout_s) if math.isfinite(timeout_s) else 0.0
        self.fc.actuator_test(int(function) - 101, value if math.isfinite(value) else math.nan,
                              self.clock.time_us + int(max(0.0, timeout) * 1e6))
        return ACCEPTED

    def _cmd_orbit(self, link, radius, speed, yaw_behaviour, orbits, lat, lon, alt):
        if any(math.isinf(x) for x in (radius, speed, lat, lon, alt)) or not _on_earth(
                lat if math.isfinite(lat) else 0.0, lon if math.isfinite(lon) else 0.0,
                alt if math.isfinite(alt) else 0.0):
            return DENIED
        return self.commander.orbit(radius, speed, yaw_behaviour, lat, lon, alt)

    def _cmd_change_altitude(self, link, alt_amsl, frame, *_):
        return self.commander.change_altitude(alt_amsl)

    def _cmd_mission_start(self, link, first, *_):
        return self.commander.start_mission(first)

    def _cmd_set_mission_current(self, link, seq, reset, *_):
        if not math.isfinite(seq) or seq < -1 or reset not in (0.0, 1.0):
            return DENIED
        m = self.commander.navigator.mission
        target = m.current if seq == -1 else int(seq)
        return ACCEPTED if self.commander.set_mission_current(target, reset == 1.0) else FAILED

    def _on_mission_set_current(self, link, msg) -> None:
        if not self.commander.set_mission_current(msg.seq):
            self.commander.say(WARNING, "WPM: WP CURR CMD: Not in list")
        self._mission_reported = None                  # MISSION_CURRENT goes out at once

    def _cmd_reboot(self, link, p1, *_):
        if p1 not in (1, 2):
            return ACCEPTED                            # other components: nothing to do
        if self.commander.armed:
            return DENIED
        self.param_server.save()
        if p1 == 2:
            return UNSUPPORTED                         # a simulator does not power off
        self.commander = Commander(self.fc, timeout_scale=self.speed_factor)
        self._apply_mission(self.missions.stored[M.MAV_MISSION_TYPE_MISSION])
        self.commander.say(INFO, "Reboot: autopilot restarted")
        return ACCEPTED

    def _cmd_message_interval(self, link, msg_id, interval_us, *_):
        mid = int(msg_id)
        if mid == M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE and self.obstacle_rate_hz is not None:
            link.set_scan_interval(None if interval_us < 0 else 0 if interval_us == 0
                                   else max(int(interval_us), 1000), self.clock.time_us)
            return ACCEPTED
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT or mid not in streams.BUILDERS:
            return FAILED                              # PX4: the heartbeat is not negotiable
        if interval_us < 0:
            link.intervals_us.pop(mid, None)
        elif interval_us == 0:
            default = streams.default_intervals_us(link.kind).get(mid)
            if default is None:
                link.intervals_us.pop(mid, None)
            else:
                link.intervals_us[mid] = default
        else:
            link.intervals_us[mid] = max(int(interval_us), 1000)
        link.next_due_us[mid] = link.next_stream_us = self.clock.time_us
        return ACCEPTED

    def _cmd_get_message_interval(self, link, msg_id, *_):
        mid = int(msg_id)
        if mid == M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE and self.obstacle_rate_hz is not None:
            every_scan = int(1e6 / self.obstacle_rate_hz)
            interval = link.scan_interval_us
            interval = -1 if interval is None else max(interval, every_scan)
        else:
            interval = link.intervals_us.get(mid, -1)
        link.send(M.MAVLink_message_interval_message(mid, interval))
        return ACCEPTED

    def _cmd_request_message(self, link, msg_id, index=0.0, *_):
        if int(msg_id) == M.MAVLINK_MSG_ID_AVAILABLE_MODES:     # param2: mode index, 0 = all
            i = round(index) if math.isfinite(index) else 0     # PX4: roundf(NaN) -> 0
            if i > len(streams.LISTED_MODES):
                return DENIED                                   # PX4: past the last mode
            for msg in streams.available_modes(self, i):
                link.send(msg)
            return ACCEPTED
        # PX4's handle_request_message_command: DENIED whenever nothing was sent
        builder = streams.BUILDERS.get(int(msg_id))
        if builder is None:
            return DENIED
        msg = builder(self)
        if msg is None:
            return DENIED
        link.send(msg)
        return ACCEPTED

    def _cmd_protocol_version(self, link, *_):
        link.send(streams.protocol_version(self))
        return ACCEPTED

    def _cmd_autopilot_capabilities(self, link, *_):
        link.send(streams.autopilot_version(self))
        return ACCEPTED

    def _cmd_home(self, link, *_):
        return self._cmd_request_message(link, M.MAVLINK_MSG_ID_HOME_POSITION)

    # --- offboard setpoints -------------------------------------------------------------
    def _on_set_position_target_local(self, link, msg) -> None:
        c = self.commander
        if msg.coordinate_frame not in _SETPOINT_FRAMES:
            c.invalid_setpoints += 1
            c.say(WARNING, f"Offboard: frame {msg.coordinate_frame} unsupported")
            return
        sp = _setpoint_from_mask(msg.type_mask, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz),
                                 (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate)
        if sp is None:
            c.offboard_setpoint(Setpoint(position=(math.inf,) * 3))    # counted as invalid
            return
        if msg.coordinate_frame == M.MAV_FRAME_BODY_NED:
            sp = self._body_to_local(sp)
        self._offboard_att = None
        c.offboard_setpoint(sp)

    def _body_to_local(self, sp: Setpoint) -> Setpoint:
        yaw = self.fc.ekf.euler[2]
        cy, sy = math.cos(yaw), math.sin(yaw)

        def rot(v):
            return (v[0] * cy - v[1] * sy, v[0] * sy + v[1] * cy, v[2])
        p = self.fc.ekf.p
        pos = sp.position
        if not math.isnan(pos[0]):
            d = rot((pos[0], pos[1], 0.0))
            pos = (p[0] + d[0], p[1] + d[1], p[2] + pos[2] if not math.isnan(pos[2]) else NAN)
        vel = rot(sp.velocity) if not math.isnan(sp.velocity[0]) else sp.velocity
        acc = rot(sp.acceleration) if not math.isnan(sp.acceleration[0]) else sp.acceleration
        return Setpoint(position=pos, velocity=vel, acceleration=acc, yaw=sp.yaw,
                        yaw_rate=sp.yaw_rate)

    def _on_set_position_target_global(self, link, msg) -> None:
        c = self.commander
        if msg.coordinate_frame not in _GLOBAL_FRAMES or self.fc.ekf.origin is None or \
                c.home is None:
            c.invalid_setpoints += 1
            return
        m = msg.type_mask
        pos = (NAN, NAN, NAN)
        if not m & 0b111:
            alt = msg.alt
            if msg.coordinate_frame != M.MAV_FRAME_GLOBAL_INT:
                alt = c.home.alt_m + alt
            pos = c.local_from_global(msg.lat_int * 1e-7, msg.lon_int * 1e-7, alt)
        sp = _setpoint_from_mask(m | 0b111, (0.0, 0.0, 0.0), (msg.vx, msg.vy, msg.vz),
                                 (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate)
        if sp is None or not all(math.isfinite(x) or math.isnan(x) for x in pos):
            c.offboard_setpoint(Setpoint(position=(math.inf,) * 3))
            return
        self._offboard_att = None
        c.offboard_setpoint(Setpoint(position=pos, velocity=sp.velocity,
                                     acceleration=sp.acceleration, yaw=sp.yaw,
                                     yaw_rate=sp.yaw_rate))

    def _on_set_attitude_target(self, link, msg) -> None:
        c = self.commander
        m = msg.type_mask
        q = None if m & 0b10000000 else tuple(msg.q)
        rates = (0.0, 0.0, 0.0) if m & 0b111 else (msg.body_roll_rate, msg.body_pitch_rate,
                                                    msg.body_yaw_rate)
        limits = [self.params[n] * math.pi / 180.0 for n in
                  ("MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")]
        rates = tuple(max(-k, min(k, r)) if math.isfinite(r) else r for r, k in zip(rates, limits))
        thrust = self.fc.hover_thrust if m & 0b1000000 else msg.thrust
        values = (*(q or ()), *rates, thrust)
        if not all(math.isfinite(x) for x in values) or not 0.0 <= thrust <= 1.0 or \
                (q is not None and abs(sum(x * x for x in q) - 1.0) > 0.05):
            c.offboard_setpoint(Setpoint(position=(math.inf,) * 3))
            return
        self._offboard_att = AttitudeTarget(q, rates, thrust)
        c.offboard_setpoint(Setpoint(position=tuple(self.fc.ekf.p)))   # proof of life

    def _offboard_attitude(self) -> None:
        c = self.commander
        in_offboard = c.mode == Px4Mode.OFFBOARD and c.armed
        self.fc.attitude_target = self._offboard_att if in_offboard else \
            c.manual_target if c.armed else None

    def _on_manual_control(self, link, msg) -> None:
        """PX4 takes MANUAL_CONTROL addressed to it unless COM_RC_IN_MODE says RC only (0) or
        no manual control at all (4)."""
        if msg.target != self.sysid or self.params["COM_RC_IN_MODE"] in (0, 4):
            return
        if not self.commander.manual.receive(msg.x, msg.y, msg.z, msg.r, self.clock.time_s):
            self.commander.invalid_setpoints += 1


def _setpoint_from_mask(mask, pos, vel, acc, yaw, yaw_rate) -> Setpoint | None:
    """PX4's reading of POSITION_TARGET_TYPEMASK; None if a used field is not finite."""
    def pick(values, first_bit):
        out = []
        for k, x in enumerate(values):
            if mask & (1 << (first_bit + k)):
                out.append(NAN)
            elif not math.isfinite(x):
                return None
            else:
                out.append(float(x))
        return tuple(out)
    p, v, a = pick(pos, 0), pick(vel, 3), pick(acc, 6)
    if p is None or v is None or a is None:
        return None
    y = NAN if mask & 1024 else yaw
    yr = NAN if mask & 2048 else yaw_rate
    if not (math.isnan(y) or math.isfinite(y)) or not (math.isnan(yr) or math.isfinite(yr)):
        return None
    if (mask & 1024 == 0 and not math.isfinite(y)) or (mask & 2048 == 0 and not math.isfinite(yr)):
        return None
    if all(math.isnan(x) for x in (*p, *v, *a)):
        return None
    if mask & 512:                                     # force setpoints: not supported by PX4 MC
        return None
    return Setpoint(position=p, velocity=v, acceleration=a, yaw=y, yaw_rate=yr)


# messages PX4 takes with target_system 0 (setpoints; PING/TIMESYNC/HEARTBEAT carry no check)
_BROADCAST_OK = {"SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
                 "SET_ATTITUDE_TARGET"}
_BROADCAST_COMMANDS = {M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, M.MAV_CMD_REQUEST_PROTOCOL_VERSION}

def _on_earth(lat: float, lon: float, alt_m: float) -> bool:
    """A coordinate that can exist. PX4 checks only for NaN here; a home or target at
    latitude 1000 or 3000 km up cannot be flown to, nor carried by HOME_POSITION's fields."""
    return abs(lat) <= 90.0 and abs(lon) <= 180.0 and -1000.0 <= alt_m <= 50_000.0


_HANDLERS = {
    "HEARTBEAT": Autopilot._on_heartbeat,
    "PING": Autopilot._on_ping,
    "TIMESYNC": Autopilot._on_timesync,
    "COMMAND_LONG": Autopilot._on_command,
    "COMMAND_INT": Autopilot._on_command,
    "SET_POSITION_TARGET_LOCAL_NED": Autopilot._on_set_position_target_local,
    "SET_POSITION_TARGET_GLOBAL_INT": Autopilot._on_set_position_target_global,
    "SET_ATTITUDE_TARGET": Autopilot._on_set_attitude_target,
    "PARAM_REQUEST_LIST": Autopilot._on_params,
    "PARAM_REQUEST_READ": Autopilot._on_params,
    "PARAM_SET": Autopilot._on_params,
    "SETUP_SIGNING": Autopilot._on_setup_signing,
    "MISSION_SET_CURRENT": Autopilot._on_mission_set_current,
    "MANUAL_CONTROL": Autopilot._on_manual_control,
    **{t: Autopilot._on_mission for t in (
        "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
        "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL")},
}

_COMMANDS = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: Autopilot._cmd_arm,
    M.MAV_CMD_NAV_TAKEOFF: Autopilot._cmd_takeoff,
    M.MAV_CMD_NAV_LAND: Autopilot._cmd_land,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: Autopilot._cmd_rtl,
    M.MAV_CMD_DO_SET_MODE: Autopilot._cmd_set_mode,
    M.MAV_CMD_DO_REPOSITION: Autopilot._cmd_reposition,
    M.MAV_CMD_DO_CHANGE_SPEED: Autopilot._cmd_change_speed,
    M.MAV_CMD_DO_SET_HOME: Autopilot._cmd_set_home,
    M.MAV_CMD_DO_FLIGHTTERMINATION: Autopilot._cmd_terminate,
    M.MAV_CMD_MISSION_START: Autopilot._cmd_mission_start,
    M.MAV_CMD_INJECT_FAILURE: Autopilot._cmd_inject_failure,
    M.MAV_CMD_ACTUATOR_TEST: Autopilot._cmd_actuator_test,
    M.MAV_CMD_DO_CHANGE_ALTITUDE: Autopilot._cmd_change_altitude,
    M.MAV_CMD_DO_ORBIT: Autopilot._cmd_orbit,
    M.MAV_CMD_DO_SET_MISSION_CURRENT: Autopilot._cmd_set_mission_current,
    M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: Autopilot._cmd_reboot,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: Autopilot._cmd_message_interval,
    M.MAV_CMD_GET_MESSAGE_INTERVAL: Autopilot._cmd_get_message_interval,
    M.MAV_CMD_REQUEST_MESSAGE: Autopilot._cmd_request_message,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: Autopilot._cmd_autopilot_capabilities,
    M.MAV_CMD_REQUEST_PROTOCOL_VERSION: Autopilot._cmd_protocol_version,
    M.MAV_CMD_GET_HOME_POSITION: Autopilot._cmd_home,
}
