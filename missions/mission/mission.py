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
import math

import numpy as np
from pymavlink.dialects.v20 import common as M

from froshe_flight.frames import GeoOrigin
from missions.area import inner_or_self
from missions.guard import SetpointGuard
from missions.link import CommandSender, TimeSync
from missions.mapping import MapBuilder, OccupancyGrid
from missions.mission.authority import ControlGate, PilotAuthority
from missions.mission.before_flight import BeforeFlight
from missions.mission.config import LINK_LOST_S, RECOVER_INSET_M, MissionConfig, MissionRecord, mission_area
from missions.mission.exploring import Exploring
from missions.mission.failsafes import Failsafes
from missions.mission.landing import Landing
from missions.mission.returning import Returning
from missions.mission.states import WATCHED, State
from missions.mission.streaming import Streaming
from missions.mission.takeoff import Takeoff
from missions.mission.telemetry import Telemetry
from missions.planner import PathPlanner, TrajectoryFollower


class Mission(Telemetry, BeforeFlight, Takeoff, Streaming, Exploring, Returning, Failsafes, Landing, PilotAuthority):
    """One vehicle's mission: the core (state, the step, the record); each phase's states
    and what they share live in the part named after it (PX4's navigator keeps a file per
    mode the same way)."""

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

    def in_state_s(self) -> float:
        return self.link.now_s() - self._t_state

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
