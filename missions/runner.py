"""The offboard exploration mission of one vehicle, as a state machine over MAVLink.

connect -> wait for health and home -> configure (RTL altitudes, stream rates) -> upload the
fence (PX4 fence, second safety layer) -> arm -> take off -> stream setpoints, then OFFBOARD
-> explore (targets from the coordinator, planned paths, guarded setpoints at 20 Hz) ->
return along a planned path -> land -> disarmed. Abort at any point: RTL where the way home
is clear of obstacles, else land in place. Every transition is logged with its time.
Everything the mission knows of the vehicle arrives as MAVLink messages.

The link is "waiting" until the first HEARTBEAT, "ok" while heartbeats keep coming, "lost"
after LINK_LOST_S without one: the mission then waits in LINK_LOST (the vehicle's own PX4
failsafe flies it, COM_OBL_RC_ACT = land) and resumes when heartbeats return: airborne, it
takes back OFFBOARD control; landed and disarmed, it arms and takes off again.

A vehicle that leaves OFFBOARD on its own while exploring or returning (and not just after a
link outage, which the resume above handles) has been taken by one of the autopilot's
failsafes (PX4's geofence action, GF_ACTION = Hold, puts it in AUTO.LOITER). It is never left
hovering. The mission tells the operator (with PX4's last warning), the vehicle drops out of
the allocation so its batch goes to the others, and:
- in Hold, up to `fence_recoveries` times a flight, when the straight leg to the nearest
  point a braking margin + 0.5 m inside the area is clear of mapped obstacles: it is
  repositioned there (DO_REPOSITION, which PX4 takes in Hold and refuses outside the fence),
  and once there it re-enters OFFBOARD (PX4 allows the switch) and carries on, exploring or
  returning home;
- otherwise -- no recovery left, the leg blocked, not back inside within RECOVER_TIMEOUT_S --
  it lands in place; an autopilot Land is followed to the ground, an RTL too where no
  obstacles make PX4's straight return unsafe (else it lands in place, as in an abort); any
  other mode is an operator's choice and left to them.
The record's `outcome` says how each vehicle's flight ended.
"""
from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M
from shapely import affinity

from froshe_flight.frames import GeoOrigin
from froshe_flight.mavlink.parameters import encode as encode_param
from missions.area import Area, braking_margin_m, inner_or_self, nearest_inside, to_plane
from missions.guard import SetpointGuard
from missions.link import CommandSender, TimeSync
from missions.mapping import MapBuilder, OccupancyGrid
from missions.planner import PathPlanner, TrajectoryFollower, stopping_point
from missions.preflight import fence_items

OFFBOARD_MODE = 6 << 16
TAKEOFF_MODE = (4 << 16) | (2 << 24)
HOLD_MODE = (4 << 16) | (3 << 24)
RTL_MODE = (4 << 16) | (5 << 24)
LAND_MODE = (4 << 16) | (6 << 24)
MODE_LABELS = {OFFBOARD_MODE: "OFFBOARD", TAKEOFF_MODE: "AUTO.TAKEOFF", HOLD_MODE: "AUTO.LOITER",
               RTL_MODE: "AUTO.RTL", LAND_MODE: "AUTO.LAND"}


def mode_label(custom_mode: int | None) -> str:
    """PX4's name of a HEARTBEAT's custom_mode (the sub-mode's for AUTO)."""
    return "-" if custom_mode is None else MODE_LABELS.get(custom_mode) or \
        mavutil.interpret_px4_mode(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)


FAILSAFE_TEXT_S = 2.0           # PX4 announces a failsafe (STATUSTEXT, WARNING or worse) as it acts
SETPOINT_HZ = 20.0
RECOVER_TIMEOUT_S = 30.0
RECOVER_INSET_M = 0.5           # the recovery point lies this much deeper than the braking margin
LINK_LOST_S = 3.0                  # three missed 1 Hz heartbeats (QGC, MAVSDK: 3 s)
OUTAGE_S = 1.0                     # a silence this long starves PX4's offboard (COM_OF_LOSS_T)
# PX4's onboard streams the mission has no use for (turned off, as a field team saves a link)
_UNUSED_STREAMS = (M.MAVLINK_MSG_ID_HIGHRES_IMU, M.MAVLINK_MSG_ID_ODOMETRY, M.MAVLINK_MSG_ID_TIMESYNC,
                   M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
                   M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
                   M.MAVLINK_MSG_ID_SCALED_PRESSURE, M.MAVLINK_MSG_ID_VIBRATION,
                   M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, M.MAVLINK_MSG_ID_MISSION_CURRENT)


class State(enum.Enum):
    CONNECT = "connect"
    WAIT_HEALTH = "wait_health"
    UPLOAD_FENCE = "upload_fence"
    ARM = "arm"
    TAKEOFF = "takeoff"
    PRESTREAM = "prestream"
    OFFBOARD = "offboard"
    EXPLORE = "explore"
    RETURN = "return"
    RECOVER = "recover"
    LAND = "land"
    DONE = "done"
    ABORT = "abort"
    LINK_LOST = "link_lost"
    PILOT = "pilot"


# states in which the vehicle flies as the mission commanded: any other mode is not ours
WATCHED = (State.TAKEOFF, State.PRESTREAM, State.OFFBOARD, State.EXPLORE, State.RETURN,
           State.RECOVER, State.LAND, State.ABORT)


class ControlGate:
    """The mission's one way out to its vehicle. Closed (a pilot has control, or the mission
    is finding out whose the vehicle is), nothing but the ground station's HEARTBEAT passes,
    whatever any state or retry still tries (counted)."""

    def __init__(self, link):
        self.link, self.closed, self.withheld = link, False, 0
        self.now_s = link.now_s                 # asked many times a step: no lookup through the gate

    def __getattr__(self, name):
        return getattr(self.link, name)

    def send(self, msg) -> None:
        if self.closed and msg.get_type() != "HEARTBEAT":
            self.withheld += 1
            return
        self.link.send(msg)


@dataclass
class MissionConfig:
    altitude_m: float = 2.0
    band_m: tuple[float, float] = (1.0, 4.0)
    v_max_m_s: float = 1.0                  # forest (paper): 1 m/s, 1 m/s^2; grass: 4, 2
    a_max_m_s2: float = 1.0
    v_z_m_s: float = 1.0
    beyond_area_m: float = 2.0              # how far beyond the area's edge paths may lead
    tip_radius_m: float = 0.386             # X500 rotor tips (airframe.toml); the harness sets it
    fence_recoveries: int = 2               # failsafe holds a flight resumes from before landing
    obstacles: bool = True                  # forest: RTL (straight line) is unsafe
    replan_s: float = 2.0                   # exploring; the way home is replanned only when blocked
    scan_hz: float = 5.0                    # scans mapped per second (0.2 m apart at 1 m/s)
    pose_hz: float = 10.0                   # ATTITUDE, LOCAL_POSITION_NED (interpolated at scans)
    battery_low: float = 0.15               # PX4's BAT_LOW_THR: below it the vehicle goes home
    battery_critical: float = 0.07          # PX4's BAT_CRIT_THR: below it, it lands where it is
    scan_stale_s: float = 1.0               # no LiDAR scan this long: hold position ...
    scan_lost_s: float = 10.0               # ... and this long: land where it is
    envelope_on_vehicle: bool = False       # preflight put (and read back) the parameters it
                                            # would set: it sets none (froshe gs)
    executor: str = "carrot"                # "carrot": targets flown through, replaced at once;
                                            # "goto": each flown to rest there (MRS's goto), then the next

    @property
    def brake_m(self) -> float:
        """The fence lies this far beyond where setpoints may lead: stopping distance at the
        speed limit plus the rotor tips."""
        return braking_margin_m(self.v_max_m_s, self.a_max_m_s2, self.tip_radius_m)


@dataclass
class MissionRecord:
    vehicle: int
    transitions: list = field(default_factory=list)
    path_length_m: float = 0.0
    explore_path_m: float = 0.0                        # of it, flown while exploring
    mode_time_s: dict = field(default_factory=dict)
    setpoints: dict = field(default_factory=dict)
    scans: dict = field(default_factory=dict)
    failsafes: list = field(default_factory=list)      # (time, mode, PX4's last warning, action)
    pilot: dict = field(default_factory=dict)          # when and in which mode a pilot took over
    outcome: str = ""
    goals: dict = field(default_factory=dict)          # goto executor: why each goal ended
    target_reversals: int = 0                          # new targets behind the vehicle (> 90 deg)


def mission_area(area_latlon, obstacles_latlon, origin: GeoOrigin, config: MissionConfig) -> Area:
    """The mission's area, fence and setpoint region in the map plane of `origin` (the one
    preflight's envelope and the flight both use)."""
    return Area(to_plane(area_latlon, origin), [to_plane(o, origin) for o in obstacles_latlon],
                config.beyond_area_m, config.brake_m)


class Mission:
    def __init__(self, vehicle: int, link, area_latlon: np.ndarray, map_origin: GeoOrigin,
                 config: MissionConfig = MissionConfig(), log=print, resolution_m: float = 0.2,
                 scan_link=None, obstacles_latlon=()):
        """`area_latlon`: the area of interest's outline, (lat, lon) degrees; `obstacles_latlon`:
        polygons inside it the vehicle must keep out of (holes of the area, no-fly for PX4)."""
        self.vehicle, self.link, self.cfg, self.log = vehicle, ControlGate(link), config, log
        self.scan_link = scan_link            # a companion LiDAR's own connection, if any
        self._boot_offset_s: float | None = None   # our clock - the vehicle's boot clock
        # a companion's scans are stamped in its own clock: TIMESYNC with it and with the
        # vehicle carries them into the vehicle's boot clock, the poses' (MAVROS does the same).
        # A companion is the --scan link, or a component other than the autopilot's (1) that
        # sends OBSTACLE_DISTANCE over the vehicle link (through a router or PX4's forwarding).
        self.vehicle_sync = TimeSync(self.link, component=1) if scan_link is not None else None
        self.scan_sync = TimeSync(scan_link) if scan_link is not None else None
        self.companion_syncs: dict[int, TimeSync] = {}      # vehicle-link companions by component
        self.scans_stamped_on_arrival = 0      # companion scans before both clocks were known
        self.area_latlon = np.asarray(area_latlon, dtype=float)
        self.map_origin = map_origin
        self.geometry = mission_area(self.area_latlon, obstacles_latlon, map_origin, config)
        # failsafe recovery: the nearest point this deep inside the area and the region
        self._recover_into = inner_or_self(self.geometry.inside, config.brake_m + RECOVER_INSET_M)
        self.grid = OccupancyGrid(self.geometry, resolution_m)     # built from our own scans
        self.shared: OccupancyGrid | None = None                   # the fleet's map M, for planning
        self.cmd = CommandSender(self.link)
        self.planner = PathPlanner()
        self.follower = TrajectoryFollower(config.v_max_m_s, config.a_max_m_s2)
        self.state = State.CONNECT
        self.record = MissionRecord(vehicle)
        self.builder: MapBuilder | None = None
        self.guard: SetpointGuard | None = None
        self._takeoff_seen = False            # PX4 reported its Takeoff mode since we asked
        self.offset = (0.0, 0.0)              # vehicle local -> map frame
        self.pos = None                       # local NED
        self.vel_xy = (0.0, 0.0)              # local NED, horizontal
        self.yaw = 0.0
        self.home = None                      # (lat, lon, alt, local z)
        self.origin_seen = self.armable = False
        self.custom_mode, self.armed = None, False
        self.system_status = M.MAV_STATE_UNINIT
        self._arm_sent = False                # the mission asked to arm (else an armed vehicle is a pilot's)
        self.target: tuple[float, float] | None = None
        self.onward: tuple = ()               # waypoints after the target, flown through
        self._queued_goal = None              # goto executor: the newest target, until at rest
        self._goal_due_s = math.inf           # ... or until the current goal is overdue
        self.last_heard_s = -math.inf         # any message from the vehicle
        self.last_heartbeat_s = -math.inf     # its autopilot's HEARTBEAT: the link state
        self._outage_end_s = -math.inf        # when the vehicle was heard again after a silence
        self._lost_from: State | None = None
        self._t_state = link.now_s()
        self._next_sp = 0.0
        self._last_plan = -math.inf
        self._planned = False                   # the last plan found a path
        self._last_check = -math.inf
        self.replans_blocked = 0
        self._fence_items: list | None = None
        self._fence_sent = False
        self._prev_pos = None
        self.battery = None                   # % remaining (SYS_STATUS), None: not reported
        self.last_scan_s: float | None = None   # when the last scan was put in the map
        self._scan_hold: tuple | None = None     # where it holds while scans are stale
        self.abort_requested = False
        self.abort_why = "operator abort"        # what asked for it (the coordinator says)
        self._next_heartbeat_s = -math.inf
        self.finish_requested = False
        self._recover_xy: tuple[float, float] | None = None
        self._land_why = ""
        self.hold_for_start = False           # the operator's start gate (arming waits for it)
        self.status_texts: list[tuple[float, int, str]] = []      # STATUSTEXT heard: (t, severity, text)
        self._allowed: set = set()            # modes the mission's own commands lead to
        self._settled: set = set()            # ... narrowed to these once the first is seen

    # --- bookkeeping ---------------------------------------------------------------------
    def _go(self, state: State, why: str = "") -> None:
        now = self.link.now_s()
        self.log(f"[vehicle {self.vehicle}] {now:8.2f} s  {self.state.value} -> {state.value}"
                 + (f" ({why})" if why else ""))
        self.record.transitions.append((round(now, 3), self.state.value, state.value, why))
        self.state, self._t_state = state, now
        if state == State.DONE:
            self.record.outcome = why

    @property
    def last_warning(self) -> str:
        """PX4's last STATUSTEXT of severity WARNING or worse ('' when none came)."""
        for _, severity, text in reversed(self.status_texts):
            if severity <= M.MAV_SEVERITY_WARNING:
                return text if isinstance(text, str) else text.decode(errors="replace")
        return ""

    def in_state_s(self) -> float:
        return self.link.now_s() - self._t_state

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

    # --- the step ----------------------------------------------------------------------
    def step(self) -> None:
        for m in self.link.poll():
            self._handle(m)
        if self.scan_link is not None:
            for m in self.scan_link.poll():
                self._handle_scan_link(m)
        self.cmd.tick()
        now = self.link.now_s()
        if self.vehicle_sync is not None and self.state not in (State.DONE, State.PILOT):
            for sync in (self.vehicle_sync, self.scan_sync, *self.companion_syncs.values()):
                if sync is not None:
                    sync.tick(now)
        if now >= self._next_heartbeat_s and self.state != State.DONE:
            # the ground station's 1 Hz HEARTBEAT: PX4's data-link check (NAV_DLL_ACT) watches it
            self._next_heartbeat_s = now + 1.0
            self.link.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID,
                                                       0, 0, M.MAV_STATE_ACTIVE, 3))
        link = self.link_state(now)
        if self.state == State.PILOT:
            return
        if self.state == State.LINK_LOST:
            if link == "ok":
                self._resume("link back")
            return
        if link == "lost" and self.state != State.DONE:
            self._lost_from = self.state
            self._go(State.LINK_LOST, f"no heartbeat for {LINK_LOST_S:.0f} s; the vehicle's failsafe flies it")
            return
        if self.state in WATCHED and self._not_ours(now):
            return
        if self.state in (State.WAIT_HEALTH, State.UPLOAD_FENCE, State.ARM) and self.armed and \
                not self._arm_sent:
            self._pilot_took_over("armed by someone else before the mission did")
            return
        if self.abort_requested and self.state not in (State.ABORT, State.DONE, State.LAND):
            if self.state == State.CONNECT:
                self._go(State.DONE, f"aborted before the vehicle connected ({self.abort_why})")
                return
            self._abort(self.abort_why)
        self._STEPS[self.state](self, now)

    def _s_connect(self, now):
        if self.custom_mode is not None:
            self._request_streams()
            self._go(State.WAIT_HEALTH, "heartbeat")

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

    def _s_takeoff(self, now):
        if not self.armed and self.in_state_s() > 3.0:
            self._go(State.DONE, "disarmed during take-off")
            return
        # done when PX4 says so: Takeoff hands over to Hold at whatever height its own
        # acceptance (NAV_MC_ALT_RAD) left the vehicle; OFFBOARD climbs on to the band's altitude
        self._takeoff_seen |= self.custom_mode == TAKEOFF_MODE
        if self.custom_mode == HOLD_MODE and (self._takeoff_seen or self.height_m >= self.cfg.band_m[0]):
            self.guard.reset_to(self.pos)
            self._hold = tuple(self.pos)
            self._go(State.PRESTREAM, f"take-off done by PX4 at {self.height_m:.2f} m")
        elif self.in_state_s() > 60.0:
            self._abort("take-off timed out")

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

    def assign(self, target_map_xy, onward=()) -> None:
        """A new exploration target from the coordinator (map frame), or None to hold.
        `onward`: waypoints to fly on to after it, through the target without stopping. When
        the new route is the old one less the waypoint just passed, the path flown already
        runs on through it and is kept."""
        if self.cfg.executor == "goto":
            self._queued_goal = target_map_xy
            return
        if target_map_xy is None:
            self.target, self.onward = None, ()
            return
        new = (tuple(target_map_xy), *(tuple(w) for w in onward))
        old = () if self.target is None else (self.target, *self.onward)

        def same(a, b):
            return len(a) == len(b) and all(math.dist(p, q) <= 0.5 for p, q in zip(a, b))
        if same(new, old):
            return
        self._note_reversal(new[0])
        self.target, self.onward = new[0], new[1:]
        if not same(new, old[1:]):
            self._last_plan = -math.inf

    def _note_reversal(self, new) -> None:
        """Count a new target that lies more than 90 degrees off the way to the old one, both
        over a metre away: the vehicle turns back (a figure of how steady a strategy is)."""
        here, old = self.position_map, self.target
        if here is None or old is None:
            return
        a = (old[0] - here[0], old[1] - here[1])
        b = (new[0] - here[0], new[1] - here[1])
        if math.hypot(*a) > 1.0 and math.hypot(*b) > 1.0 and a[0] * b[0] + a[1] * b[1] < 0:
            self.record.target_reversals += 1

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

    def _expect(self, *modes) -> None:
        """The mission just commanded a mode change: the mode now and `modes` are its own
        (narrowed to `modes` once the vehicle reports the first of them)."""
        current = {self.custom_mode} if self.custom_mode in self._allowed or not self._allowed else set()
        self._allowed = current | set(modes)
        self._settled = set(modes)

    def _not_ours(self, now) -> bool:
        """True when the vehicle flies a mode the mission did not command, or was disarmed by
        someone else. A failsafe says so: PX4's HEARTBEAT reports MAV_STATE_CRITICAL (or
        worse) while one acts, and it announces it (STATUSTEXT "Failsafe ..." or the cause,
        WARNING or worse); the rule of the module docstring meets it. Anything else is a
        pilot's doing, and the vehicle is theirs from then on (`_pilot_took_over`)."""
        self.link.closed = False                    # decided now: only a pilot's closes it again
        disarm_handled = self.state in (State.TAKEOFF, State.RECOVER, State.LAND, State.ABORT)
        if not self.armed and disarm_handled:       # (PX4 holds a disarmed vehicle: any mode)
            return False
        if self.custom_mode in self._allowed or self.custom_mode is None:
            if self.armed:
                return False
            self._go(State.DONE, "disarmed, not by the mission: it sends the vehicle nothing more")
            return True
        label = mode_label(self.custom_mode)
        failsafe = self._failsafe_now(now)
        if now - self._outage_end_s < 5.0 and self.state in (State.EXPLORE, State.RETURN) and failsafe:
            self._lost_from = self.state            # PX4's offboard-loss failsafe, link back
            self._resume(f"vehicle left OFFBOARD ({label}) during a link outage")
        elif failsafe:
            self._autopilot_took_over()
        else:
            self._pilot_took_over(f"{label}, not commanded by the mission, no failsafe")
        return True

    def _failsafe_now(self, now) -> bool:
        """PX4 reports a failsafe acting: HEARTBEAT system_status CRITICAL or worse, or a
        failsafe announced (STATUSTEXT, WARNING or worse) in the last FAILSAFE_TEXT_S."""
        if self.system_status in (M.MAV_STATE_CRITICAL, M.MAV_STATE_EMERGENCY,
                                  M.MAV_STATE_FLIGHT_TERMINATION):
            return True
        return any(t >= now - FAILSAFE_TEXT_S and severity <= M.MAV_SEVERITY_WARNING and
                   ("failsafe" in str(text).lower() or "fence" in str(text).lower())
                   for t, severity, text in self.status_texts[-8:])

    def _pilot_took_over(self, why: str) -> None:
        """From now on the vehicle is the pilot's: the mission sends it nothing but the ground
        station's HEARTBEAT (the gate withholds the rest), forgets every pending command, and
        drops out of the allocation; PX4's own failsafes still protect it."""
        self.cmd.pending.clear()
        self.link.closed = True
        label = mode_label(self.custom_mode)
        self.record.pilot = {"t_s": round(self.link.now_s(), 3), "mode": self.custom_mode,
                             "mode_label": label, "state": self.state.value}
        self.log(f"[vehicle {self.vehicle}] {self.link.now_s():8.2f} s  OPERATOR: a pilot has control "
                 f"({why}); the mission sends it nothing more")
        self._go(State.PILOT, f"pilot has control: {why}")

    def _resume(self, why: str) -> None:
        """Carry on after the link came back: where the vehicle is now decides how."""
        was = self._lost_from
        self._lost_from = None
        if self.armed and self.custom_mode not in self._allowed and \
                not self._failsafe_now(self.link.now_s()) and not self.abort_requested:
            self._pilot_took_over(f"{mode_label(self.custom_mode)} chosen while the link was down, "
                                  "no failsafe")
            return
        self._allowed, self._settled = {self.custom_mode}, set()   # where it is now is the start
        if self.abort_requested:
            if self.armed:
                self._abort(f"{why}; {self.abort_why} pending")
            else:
                self._go(State.DONE, f"{why}; disarmed, {self.abort_why} pending")
        elif not self.armed:
            if self.finish_requested or was in (State.RETURN, State.LAND, State.ABORT):
                self._go(State.DONE, f"{why}; landed and disarmed")
            else:                                    # from the start: it may have rebooted
                self._request_streams()
                self._fence_sent = False
                self._go(State.WAIT_HEALTH, f"{why}; disarmed: arm and take off again")
        elif was in (State.ARM, State.TAKEOFF):
            self._takeoff_seen = False
            self._expect(TAKEOFF_MODE, HOLD_MODE)
            self._go(State.TAKEOFF, f"{why}; taking off")
        elif was in (State.LAND, State.ABORT):
            self._land(f"{why}; landing")
        elif was == State.RECOVER:                   # still on its way back inside the area
            self._reposition(self._recover_xy)
            self._go(State.RECOVER, f"{why}; on to the recovery point")
        else:                                        # airborne: take back OFFBOARD control
            self.guard.reset_to(self.pos)
            self._hold = tuple(self.pos)
            self._go(State.PRESTREAM, f"{why}; airborne: taking back OFFBOARD control")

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

    def _go_home(self, why: str) -> None:
        hn, he = self.home_local_xy()
        self._last_plan = -math.inf
        self._home_goal = (hn + self.offset[0], he + self.offset[1])
        self._go(State.RETURN, why)

    def _s_explore(self, now):
        if self._guards(now):
            return
        if self.finish_requested:
            self._go_home("exploration complete")
            return
        if self.cfg.executor == "goto":
            self._next_goal(now)
        self._follow(now, self.target, self.cfg.replan_s, self.onward)

    def _next_goal(self, now) -> None:
        """The goto executor: the goal flown now stays until the vehicle rests on it (within
        0.5 m, under 0.2 m/s), no path to it was found, or it is overdue (10 s + twice its
        distance at v_max); then the strategy's newest target becomes the goal."""
        goal = self._queued_goal
        if self.target is not None and self.position_map is not None:
            at_rest = math.dist(self.position_map, self.target) < 0.5 and \
                math.hypot(*self.vel_xy) < 0.2 and self.follower.finished
            if not (at_rest or not self._planned or now > self._goal_due_s):
                return
        if goal is None or (self.target is not None and math.dist(goal, self.target) <= 0.5):
            return
        if self.target is not None:
            why = "at_rest" if at_rest else "no_path" if not self._planned else "overdue"
            self.record.goals[why] = self.record.goals.get(why, 0) + 1
        self._note_reversal(goal)
        self.target, self.onward = tuple(goal), ()
        self._last_plan = -math.inf
        d = math.dist(self.position_map, goal) if self.position_map is not None else 0.0
        self._goal_due_s = now + 10.0 + 2.0 * d / self.cfg.v_max_m_s

    def home_local_xy(self):
        o = self.ekf_origin
        n, e, _ = o.to_ned(math.radians(self.home[0]), math.radians(self.home[1]), o.alt_m)
        return (n, e)

    def _s_return(self, now):
        # The explored map hardly changes on the way home and the goal stays put: a path found
        # is kept until newly mapped obstacles block it (a whole-map search every replan_s was
        # a tenth of a 10-UAV run's wall time); until one is found, retry every replan_s.
        if self._guards(now):
            return
        self._follow(now, self._home_goal, math.inf if self._planned else self.cfg.replan_s)
        if self.position_map is not None and math.dist(self.position_map, self._home_goal) < 0.5 \
                and self.follower.finished:
            self._land("over home")
        elif self.in_state_s() > 600:
            self._land("return timed out, landing here")

    # --- the autopilot's failsafes ---------------------------------------------------------
    def _autopilot_took_over(self) -> None:
        """The vehicle left OFFBOARD on its own: apply the rule of the module docstring."""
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
            self.guard.reset_to(self.pos)
            self._hold = tuple(self.pos)
            self.follower.set_path([self.position_map], keep_speed=False)
            self._last_plan = -math.inf
            self._go(State.PRESTREAM, "back inside the area, re-entering OFFBOARD")
        elif self.cmd.result(M.MAV_CMD_DO_REPOSITION) not in (None, M.MAV_RESULT_ACCEPTED):
            self._land(f"reposition refused ({self.cmd.result(M.MAV_CMD_DO_REPOSITION)}), landing in place")
        elif self.in_state_s() > RECOVER_TIMEOUT_S:
            self._land(f"not back inside within {RECOVER_TIMEOUT_S:.0f} s, landing in place")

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

    def _s_abort(self, now):
        if not self.armed and self.in_state_s() > 0.5:
            self._go(State.DONE, f"aborted, disarmed ({self._land_why})")

    def _s_done(self, now):
        pass

    def _s_link_lost(self, now):
        pass

    def _s_pilot(self, now):
        pass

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

    def close(self) -> None:
        for link in (self.link, self.scan_link):
            if link is not None:
                link.close()

    _STEPS: dict = {}                    # State -> its step method (filled below the class)

    def finalize_record(self) -> MissionRecord:
        if self.state == State.PILOT:
            self.record.outcome = f"a pilot took control ({self.record.pilot['mode_label']}) at " \
                f"{self.record.pilot['t_s']:.1f} s; " + ("still armed" if self.armed else "disarmed") + \
                f" at the end of the run; {self.link.withheld} messages withheld from it"
        elif self.state != State.DONE:
            self.record.outcome = f"still in {self.state.value} at the end of the run" + \
                (" (armed)" if self.armed else "")
        g = self.guard.counts if self.guard else None
        self.record.setpoints = dataclasses.asdict(g) if g else {}
        if self.builder:
            self.record.scans = {"inserted": self.builder.inserted, "dropped_band": self.builder.dropped_band,
                                 "dropped_stale": self.builder.dropped_stale,
                                 "ground_returns": self.builder.ground_returns}
        return self.record


Mission._STEPS.update({s: getattr(Mission, f"_s_{s.value}") for s in State})
