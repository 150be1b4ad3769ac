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

from froshe_flight.mavlink import streams
from froshe_flight.mavlink.dialect import mavlink
from froshe_flight.mavlink.link import LinkKind, MavlinkLink, next_slot_us
from froshe_flight.mavlink.mission import MissionServer
from froshe_flight.mavlink.obstacle_distance import obstacle_distance_messages
from froshe_flight.mavlink.parameters import ParamServer
from froshe_flight.mavlink.signing import Signing
from froshe_flight.msg import AttitudeTarget
from froshe_flight.px4.autopilot.commands import Commands
from froshe_flight.px4.autopilot.mission_transfer import MissionTransfer
from froshe_flight.px4.autopilot.offboard_input import OffboardInput
from froshe_flight.px4.commander import Commander, WARNING
from froshe_flight.px4.autopilot.log_transfer import LogTransfer
from froshe_flight.px4.autopilot.ftp import MavlinkFtp
from froshe_flight.px4.autopilot.shell import MavlinkShell
from froshe_flight.px4.flight_controller import FlightController
from froshe_flight.px4.logger import Logger


M = mavlink
TUNE_FORMAT_QBASIC1_1 = 1                            # MAVLink's TUNE_FORMAT enum


class Autopilot(Commands, OffboardInput, MissionTransfer):
    def __init__(self, fc: FlightController, instance: int = 0, state_dir: Path | None = None,
                 speed_factor: float = 1.0, mavlink_rate_hz: float = 125.0,
                 log_dir: Path | None = None):
        self.fc = fc
        self.clock = fc.clock
        self.params = fc.params
        self.instance = instance
        self.speed_factor = speed_factor
        self.commander = Commander(fc, timeout_scale=speed_factor)
        self.state_dir = Path(state_dir) if state_dir is not None else None
        # the instance's own folder, as PX4 SITL's rootfs/N: parameters, dataman, keys, logs
        home = self.state_dir / f"instance-{instance}" if self.state_dir is not None else None
        self.param_server = ParamServer(self.params, home / "parameters.json" if home else None,
                                        self.commander.say)
        # PX4 SITL's start script sets MAV_SYS_ID = instance + 1; both ids are read at boot
        self.params.set("MAV_SYS_ID", instance + 1)
        self.sysid, self.compid = int(self.params["MAV_SYS_ID"]), int(self.params["MAV_COMP_ID"])
        self.missions = MissionServer(self.sysid, self.compid, self._apply_fence,
                                      self._apply_mission,
                                      store=home / "dataman.json" if home else None)
        self.signing = Signing(home, self.commander.say)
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
        self.tunes: list[str] = []                     # the tunes played (PLAY_TUNE[_V2])
        self.obstacle_rate_hz: float | None = None     # a companion LiDAR's scan rate, if any
        self._mission_reported: tuple | None = None    # (current, reached) last sent
        self._apply_mission(self.missions.stored[M.MAV_MISSION_TYPE_MISSION])
        # PX4 SITL's logger writes under the instance's working directory (rootfs/N/log)
        if log_dir is None and home is not None:
            log_dir = home / "log"
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.logger = Logger(self, self.log_dir) if self.log_dir is not None else None
        self.log_transfer = LogTransfer(self.log_dir, lambda: self.logger.writer.path
                                        if self.logger is not None and self.logger.writer else None)
        self.shell = MavlinkShell(self)
        self.ftp = MavlinkFtp(self, home)               # PX4 SITL serves its rootfs/N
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
        self.param_server.links = self.links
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
        if self.logger is not None:
            self.logger.close()
        self.log_transfer.close()
        self.ftp.close()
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
        if self.logger is not None:
            self.logger.update()
        if self.clock.tick % self._mav_div == 0:
            self._report_mission()
            self._send_streams()
            self.log_transfer.send()
            self.shell.send()
            self.ftp.send()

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
            if self.logger is not None:
                self.logger.log_message(severity, text)
            self.shell.console(severity, text)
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
            if t not in _UNTARGETED and not self._targeted_here(msg):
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

    def _on_log(self, link, msg) -> None:
        self.log_transfer.handle(link, msg)

    def _on_tune(self, link, msg) -> None:
        """PX4's tune_control takes QBasic 1.1 tunes (PLAY_TUNE; PLAY_TUNE_V2 format 1); there
        is no sound here, the tune is logged, and neither message is answered, as in PX4."""
        if msg.get_type() == "PLAY_TUNE_V2":
            if msg.format != TUNE_FORMAT_QBASIC1_1:
                self.commander.say(WARNING, f"Tune format {msg.format} not supported")
                return
            tune = msg.tune                            # pymavlink's text: up to the first NUL
        else:
            tune = msg.tune + (msg.tune2 if len(msg.tune) == 30 else "")
        self.tunes.append(tune)
        if self.logger is not None:
            self.logger.log_message(M.MAV_SEVERITY_INFO, f"[tune_control] {tune}"[:127])

    def _on_follow_target(self, link, msg) -> None:
        """PX4's receiver: the target's position and NED velocity at the time of receipt
        (its own timestamp, accelerations, attitude and covariances are not used)."""
        if self.fc.ekf.origin is None:
            return                                   # no local frame to put it in yet
        pos = self.commander.local_from_global(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt)
        self.commander.navigator.follow.measure(self.clock.time_s, tuple(pos), tuple(msg.vel))

    def _on_ftp(self, link, msg) -> None:
        self.ftp.handle(link, msg)

    def _on_serial_control(self, link, msg) -> None:
        self.shell.handle(link, msg)

    def _on_params(self, link, msg) -> None:
        self.param_server.handle(link, msg)

    def _to_all(self, msg) -> None:
        for link in self.links:
            link.send(msg)


# messages PX4 reads with no target check (SERIAL_CONTROL: mavlink_receiver's shell input)
# FILE_TRANSFER_PROTOCOL (target 0 or ours, checked by the FTP server) and FOLLOW_TARGET (none)
_UNTARGETED = {"HEARTBEAT", "PING", "TIMESYNC", "SERIAL_CONTROL", "FILE_TRANSFER_PROTOCOL",
               "FOLLOW_TARGET"}
# messages PX4 takes with target_system 0 (setpoints; PING/TIMESYNC/HEARTBEAT carry no check)
_BROADCAST_OK = {"SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
                 "SET_ATTITUDE_TARGET"}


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
    **{t: Autopilot._on_log for t in ("LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_ERASE",
                                       "LOG_REQUEST_END")},
    "SERIAL_CONTROL": Autopilot._on_serial_control,
    "FILE_TRANSFER_PROTOCOL": Autopilot._on_ftp,
    "FOLLOW_TARGET": Autopilot._on_follow_target,
    "PLAY_TUNE": Autopilot._on_tune,
    "PLAY_TUNE_V2": Autopilot._on_tune,
    **{t: Autopilot._on_mission for t in (
        "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
        "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL")},
}
