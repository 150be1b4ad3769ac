"""PX4 commander behaviour: arming checks, modes, land detector, failsafes, geofence.

Answers every command with the MAV_RESULT PX4 gives and queues STATUSTEXT events for the
MAVLink side. Time is the simulation clock; wall-time timeouts of PX4 (offboard proof of
life and loss) are multiplied by `timeout_scale` (the SITL speed factor), as PX4 PR #12010.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from froshe_flight.mavlink.dialect import mavlink

from froshe_flight.px4.battery import Battery
from froshe_flight.msg import Setpoint
from froshe_flight.px4.geofence import Geofence
from froshe_flight.px4.manual_control import ManualControl
from froshe_flight.px4.modes import FLOWN_MODES, MANUAL_INPUT_MODES, LandedState, Px4Mode
from froshe_flight.px4.navigator import Navigator, RtlPhase
from froshe_flight.px4.flight_controller import FlightController

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FAILED = mavlink.MAV_RESULT_FAILED

INFO, WARNING, CRITICAL, EMERGENCY = (mavlink.MAV_SEVERITY_INFO, mavlink.MAV_SEVERITY_WARNING,
                                      mavlink.MAV_SEVERITY_CRITICAL, mavlink.MAV_SEVERITY_EMERGENCY)
FORCE_MAGIC = 21196

# COM_OBL_RC_ACT / GF_ACTION / battery action -> mode; without RC the manual fall-backs are Hold
_OBL_ACTION = {0: Px4Mode.AUTO_LOITER, 1: Px4Mode.AUTO_LOITER, 2: Px4Mode.AUTO_LOITER,
               3: Px4Mode.AUTO_RTL, 4: Px4Mode.AUTO_LAND, 5: Px4Mode.AUTO_LOITER}


# NAV_RCL_ACT / NAV_DLL_ACT (1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm) -> the action
# codes of _failsafe_action / _OBL_ACTION
_NAV_ACTION = {1: 1, 2: 3, 3: 4, 5: 6, 6: 7}
BATTERY_UNIT = mavlink.FAILURE_UNIT_SYSTEM_BATTERY
# modes PX4 flies on the position estimate (a Land descends on what is left of it)
_NEEDS_POSITION = {Px4Mode.POSCTL, Px4Mode.ORBIT, Px4Mode.AUTO_LOITER, Px4Mode.AUTO_MISSION, Px4Mode.AUTO_RTL,
                   Px4Mode.AUTO_TAKEOFF, Px4Mode.OFFBOARD}


@dataclass
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float
    ned: tuple[float, float, float]
    yaw: float


class Commander:
    def __init__(self, fc: FlightController, timeout_scale: float = 1.0):
        self.fc = fc
        self.params = fc.params
        self.timeout_scale = timeout_scale
        dt = fc.clock.dt_s * fc.rates.position_control
        self.dt = dt
        self.navigator = Navigator(self.params, dt)
        self.navigator.geo, self.navigator.say = self, self.say
        self.manual = ManualControl(self.params)
        self.manual_target = None                 # ALTCTL / STABILIZED / MANUAL / ACRO target
        self._manual_lost = False
        self.battery = Battery(self.params)
        self.geofence = Geofence()
        self.mode = Px4Mode.AUTO_LOITER
        self.home: Home | None = None
        self.failsafe = False
        self._intended: Px4Mode | None = None
        self.landed = True
        self.landed_state = LandedState.ON_GROUND
        self.statustexts: deque[tuple[int, str]] = deque(maxlen=64)
        self._landed_since = 0.0
        self._ground_since = 0.0
        self._armed_at = 0.0
        self._flew = False
        self._offboard_sp: Setpoint | None = None
        self._offboard_last = -math.inf
        self._battery_warned = 0
        self.invalid_setpoints = 0
        self._pending_takeoff: tuple | None = None       # NAV_TAKEOFF accepted while disarmed
        self._gcs_heard_s: float | None = None            # last GCS heartbeat (data link)
        self._gcs_lost = False
        # COM_FAIL_ACT_T: a failsafe's action waits in Hold; (mode, due time) while it does
        self._delayed: tuple[Px4Mode, float] | None = None
        self._start_delay_s = self._configured_delay_s = float(self.params["COM_FAIL_ACT_T"])

    # --- helpers ------------------------------------------------------------------------
    @property
    def now(self) -> float:
        return self.fc.clock.time_s

    @property
    def armed(self) -> bool:
        return self.fc.armed

    def say(self, severity: int, text: str) -> None:
        self.statustexts.append((severity, text[:50]))

    def _pos(self):
        return tuple(self.fc.ekf.p)

    def _yaw(self) -> float:
        return self.fc.ekf.euler[2]

    def height_above_home(self) -> float:
        return (self.home.ned[2] - self.fc.ekf.p[2]) if self.home else -self.fc.ekf.p[2]

    def global_position(self):
        """(lat_deg, lon_deg, alt_amsl_m) of the estimate, or None before the EKF origin."""
        origin = self.fc.ekf.origin
        return origin.to_geodetic(*self.fc.ekf.p) if origin else None

    def local_from_global(self, lat_deg: float, lon_deg: float, alt_m: float):
        origin = self.fc.ekf.origin
        return origin.to_ned(math.radians(lat_deg), math.radians(lon_deg), alt_m)

    # --- arming ------------------------------------------------------------------------
    def arming_failure(self) -> str | None:
        st = self.fc.ekf.status
        if not st.attitude_ok:
            return "Arming denied: attitude estimate not ready"
        gnss_ok = st.gps_checks_ok and st.gps_fusing
        if not gnss_ok and self.params["COM_ARM_WO_GPS"] == 0:
            return "Arming denied: GPS fix too low"
        if self.mode in _NEEDS_POSITION:
            # PX4's mode requirements: these modes fly on a position estimate and home
            if not st.converged:
                return "Arming denied: position estimate not converged"
            if self.home is None:
                return "Arming denied: home position not set"
        if self.battery.remaining < self.params["BAT_CRIT_THR"]:
            return "Arming denied: battery critically low"
        if self.params["NAV_DLL_ACT"] and not self.data_link_ok():
            return "Arming denied: no connection to the ground control station"
        if self.params["GF_ACTION"] and self.home is not None and self._fence_breach() is not None:
            return "Arming denied: vehicle outside geofence"
        if self.mode not in FLOWN_MODES or (self.mode in MANUAL_INPUT_MODES and
                                            not self.manual_available()):
            return "Arming denied: manual control lost"
        if self.mode == Px4Mode.AUTO_MISSION and not self.navigator.mission.valid:
            return "Arming denied: no valid mission"
        if self.mode == Px4Mode.OFFBOARD and not self.offboard_signal_ok():
            return "Arming denied: offboard signal lost"
        return None

    def gcs_heartbeat(self, now_s: float) -> None:
        if self._gcs_lost:
            self.say(INFO, "Data link regained")
        self._gcs_heard_s, self._gcs_lost = now_s, False

    def data_link_ok(self) -> bool:
        """A GCS heartbeat within COM_DL_LOSS_T (scaled with the SITL speed, as PX4)."""
        return self._gcs_heard_s is not None and \
            self.now - self._gcs_heard_s <= self.params["COM_DL_LOSS_T"] * self.timeout_scale

    @property
    def armable(self) -> bool:
        return not self.armed and self.arming_failure() is None

    def arm(self, force: bool = False) -> int:
        if self.armed:
            return ACCEPTED
        reason = None if force else self.arming_failure()
        if reason:
            self.say(CRITICAL, reason)
            return TEMPORARILY_REJECTED
        st = self.fc.ekf.status
        if not (st.gps_checks_ok and st.gps_fusing) and self.params["COM_ARM_WO_GPS"] == 1:
            self.say(WARNING, "Arming without GNSS")             # COM_ARM_WO_GPS 1: warn
        if self.fc.ekf.origin is not None:
            self._set_home_here()
        self.fc.arm()
        self._armed_at = self.now
        self._flew = False
        self.landed = True
        self.navigator.enter(self.mode, self._pos(), self._yaw(), self.home_ned())
        self.say(INFO, "Armed by external command")
        if self.mode == Px4Mode.AUTO_TAKEOFF:
            self.takeoff(*(self._pending_takeoff or (math.nan,)))
        self._pending_takeoff = None
        return ACCEPTED

    def disarm(self, force: bool = False, reason: str = "Disarmed by external command") -> int:
        if not self.armed:
            return ACCEPTED
        if not force and not self.landed:
            self.say(CRITICAL, "Disarming denied: not landed")
            return TEMPORARILY_REJECTED
        self.fc.disarm()
        self.failsafe = False
        self._delayed = None
        self.say(INFO, reason)
        if self.mode in (Px4Mode.AUTO_LAND, Px4Mode.AUTO_RTL, Px4Mode.AUTO_TAKEOFF):
            self._enter(Px4Mode.AUTO_LOITER)
        return ACCEPTED

    def terminate(self) -> int:
        if not self.armed:
            return DENIED                              # PX4: nothing to terminate
        self.fc.disarm()
        self.failsafe = True
        self.say(EMERGENCY, "Flight termination active")
        return ACCEPTED

    # --- home ---------------------------------------------------------------------------
    def _set_home_here(self) -> None:
        lat, lon, alt = self.global_position()
        self.home = Home(lat, lon, alt, self._pos(), self._yaw())

    def set_home(self, lat_deg: float, lon_deg: float, alt_m: float) -> int:
        if self.fc.ekf.origin is None:
            return TEMPORARILY_REJECTED
        self.home = Home(lat_deg, lon_deg, alt_m, self.local_from_global(lat_deg, lon_deg, alt_m),
                         self._yaw())
        return ACCEPTED

    def home_ned(self):
        return self.home.ned if self.home else self._pos()

    # --- modes --------------------------------------------------------------------------
    def manual_available(self) -> bool:
        """Stick input present, or not required (COM_RC_IN_MODE 4: no manual control)."""
        return self.params["COM_RC_IN_MODE"] == 4 or self.manual.present(self.now, self.timeout_scale)

    def offboard_signal_ok(self) -> bool:
        """Proof of life: a valid setpoint within the last 0.5 s (>= 2 Hz).

        PX4's commander makes offboard available as soon as a setpoint stream is present
        (Commander.cpp: `_offboard_available` only delays the true -> false edge, by
        COM_OF_LOSS_T); stock MAVSDK relies on it, switching right after its first setpoint.
        """
        return self.now - self._offboard_last <= 0.5 * self.timeout_scale

    def set_mode(self, mode: Px4Mode) -> int:
        if not self.armed:
            # PX4 (UserModeIntention): any mode may be chosen while disarmed; whether the
            # vehicle can fly it is an arming check
            if mode != self.mode:
                self.say(INFO, f"Mode: {mode.label}")
            self.mode = mode
            self._pending_takeoff = None
            return ACCEPTED
        if mode == Px4Mode.AUTO_MISSION and not self.navigator.mission.valid:
            self.say(CRITICAL, "Mission start denied! No valid mission")
            return TEMPORARILY_REJECTED
        if mode not in FLOWN_MODES:
            self.say(WARNING, f"Switching to {mode.label} is not supported")
            return UNSUPPORTED
        if mode in MANUAL_INPUT_MODES and not self.manual_available():
            self.say(CRITICAL, f"Switching to {mode.label} denied: no manual control")
            return TEMPORARILY_REJECTED
        if mode == Px4Mode.OFFBOARD and not self.offboard_signal_ok():
            self.say(CRITICAL, "Switching to Offboard is currently not available")
            return TEMPORARILY_REJECTED
        if mode in (Px4Mode.AUTO_RTL, Px4Mode.AUTO_LAND, Px4Mode.AUTO_TAKEOFF) and \
                self.home is None:
            self.say(CRITICAL, f"Switching to {mode.label} denied: no home position")
            return TEMPORARILY_REJECTED
        if mode == Px4Mode.AUTO_TAKEOFF:
            return self.takeoff(math.nan)
        if self.failsafe:                   # a user's mode change takes over from the failsafe
            self.say(INFO, "Failsafe: user took over")
            self.failsafe = False
            self._delayed = None
        self._enter(mode)
        return ACCEPTED

    def _enter(self, mode: Px4Mode, target=None) -> None:
        if mode != self.mode:
            self.say(INFO, f"Mode: {mode.label}")
        self.mode = mode
        last = None if self.landed else self.fc.setpoint     # on the ground: start at rest
        self.navigator.enter(mode, self._pos(), self._yaw(), self.home_ned(), target,
                             velocity=None if self.landed else self.fc.ekf.v, last=last)
        if mode in MANUAL_INPUT_MODES:
            self.manual.enter(self._pos(), self._yaw())

    def takeoff(self, alt_amsl: float, lat: float = math.nan, lon: float = math.nan,
                yaw: float = math.nan) -> int:
        if not self.armed:
            # PX4 switches to Takeoff and climbs once armed (MAVSDK: takeoff, then arm)
            self.set_mode(Px4Mode.AUTO_TAKEOFF)
            self._pending_takeoff = (alt_amsl, lat, lon, yaw)
            return ACCEPTED
        if self.home is None:
            return TEMPORARILY_REJECTED
        p = self._pos()
        # PX4 (takeoff.cpp): param7 is AMSL, NaN means home + MIS_TAKEOFF_ALT, and a request
        # below that is raised to it. Here only a request below home itself is raised (e.g.
        # MAVProxy's `takeoff 2`, 2 m AMSL); one between home and the minimum is flown as
        # asked, so recorded runs stay comparable (docs/design-notes.md)
        lowest = self.home.alt_m + self.params["MIS_TAKEOFF_ALT"]
        target = alt_amsl if math.isfinite(alt_amsl) else lowest
        if target < self.home.alt_m:
            self.say(CRITICAL, f"Using minimum takeoff altitude: {lowest - self.home.alt_m:.2f} m")
            target = lowest
        down = self.home.ned[2] - (target - self.home.alt_m)
        if down > p[2]:
            self.say(CRITICAL, "Already higher than takeoff altitude")
        n, e = p[0], p[1]
        if math.isfinite(lat) and math.isfinite(lon) and (lat, lon) != (0.0, 0.0):
            n, e, _ = self.local_from_global(lat, lon, self.home.alt_m)   # 0/0: here (PX4 #28792)
        self._enter(Px4Mode.AUTO_TAKEOFF, (n, e, min(down, p[2])))
        if math.isfinite(yaw):
            self.navigator.yaw = yaw
        return ACCEPTED

    def land(self) -> int:
        self._enter(Px4Mode.AUTO_LAND)
        return ACCEPTED

    def reposition(self, lat: float, lon: float, alt: float, yaw: float, speed: float) -> int:
        if not self.armed or self.landed:
            return TEMPORARILY_REJECTED
        if self.fc.ekf.origin is None:
            return TEMPORARILY_REJECTED
        p = self._pos()
        n, e = p[0], p[1]
        if math.isfinite(lat) and math.isfinite(lon):
            n, e, _ = self.local_from_global(lat, lon, alt if math.isfinite(alt) else 0.0)
        d = self.local_from_global(*self.global_position()[:2], alt)[2] if math.isfinite(alt) \
            else p[2]
        if speed > 0:
            self.navigator.cruise_m_s = speed
        if self.mode != Px4Mode.AUTO_LOITER:
            self._enter(Px4Mode.AUTO_LOITER)
        self.navigator.reposition((n, e, d), yaw)
        return ACCEPTED

    def change_speed(self, speed: float) -> int:
        if speed > 0:
            self.navigator.cruise_m_s = min(speed, self.params["MPC_XY_VEL_MAX"])
        elif speed == -2:
            self.navigator.cruise_m_s = None
        return ACCEPTED

    # --- offboard -----------------------------------------------------------------------
    def offboard_setpoint(self, sp: Setpoint) -> None:
        if not sp.is_valid():
            self.invalid_setpoints += 1
            if self.invalid_setpoints in (1, 10, 100) or self.invalid_setpoints % 1000 == 0:
                self.say(WARNING, f"Offboard: invalid setpoints ignored ({self.invalid_setpoints})")
            return
        self._offboard_last = self.now
        self._offboard_sp = sp

    # --- the periodic update (position-control rate) -------------------------------------
    def update(self) -> None:
        v = self.fc
        self.battery.failed = v.failures.state(BATTERY_UNIT) != 0     # injected: disconnected
        self.battery.update(v.esc_thrust_fractions() if v.armed else (), self.dt)
        if self.home is None and not v.armed and v.ekf.status.converged:
            self._set_home_here()
            self.say(INFO, "Home position set")
        self._land_detector()
        if v.armed:
            self._failsafes()
            self._failsafe_delay()
        if v.armed:
            v.setpoint = self._setpoint()

    def _setpoint(self) -> Setpoint:
        nav = self.navigator
        if self.mode == Px4Mode.OFFBOARD and self._offboard_sp is not None:
            return self._offboard_sp
        self.manual_target = None
        if self.mode == Px4Mode.POSCTL and self.params["COM_RC_IN_MODE"] != 4:
            return self.manual.position_setpoint(self._pos(), self._yaw(), self.dt)
        if self.mode in (Px4Mode.ALTCTL, Px4Mode.STABILIZED, Px4Mode.MANUAL):
            self.manual_target = self.manual.attitude_target(self.mode, self.fc.ekf.v, self.dt,
                                                              self.fc.hover_thrust)
            return Setpoint(position=tuple(self._pos()))           # unused: attitude flies
        if self.mode == Px4Mode.ACRO:
            self.manual_target = self.manual.rate_target()
            return Setpoint(position=tuple(self._pos()))           # unused: body rates fly
        nav.landed = self.landed
        sp = nav.update(self._pos(), self._yaw())
        if self.mode == Px4Mode.AUTO_TAKEOFF and nav.takeoff_done:
            # within NAV_MC_ALT_RAD: Hold keeps the take-off setpoint (PX4's loiter after
            # takeoff.cpp), so the vehicle ends its climb where it was sent
            self._enter(Px4Mode.AUTO_LOITER, nav.target)
            sp = self.navigator.update(self._pos())
        elif nav.request is not None:                   # the mission hands over: RTL, loiter
            self._enter(nav.request)
            sp = self.navigator.update(self._pos())
        return sp

    def orbit(self, radius_m: float, speed_m_s: float, yaw_behaviour: float, lat: float,
              lon: float, alt_amsl: float) -> int:
        """MAV_CMD_DO_ORBIT: circle a centre (default: here), as PX4's FlightTaskOrbit."""
        if not self.armed or self.landed or self.fc.ekf.origin is None or self.home is None:
            return TEMPORARILY_REJECTED if self.armed else self.set_mode(Px4Mode.ORBIT)
        pos = self._pos()
        center = self.local_from_global(lat, lon, self.home.alt_m)[:2] \
            if math.isfinite(lat) and math.isfinite(lon) else None
        down = self.home.ned[2] - (alt_amsl - self.home.alt_m) if math.isfinite(alt_amsl) else math.nan
        if self.mode != Px4Mode.ORBIT:
            self._enter(Px4Mode.ORBIT)
        self.navigator.start_orbit(pos, radius_m, speed_m_s, yaw_behaviour, center, down)
        return ACCEPTED

    def change_altitude(self, alt_amsl: float) -> int:
        """MAV_CMD_DO_CHANGE_ALTITUDE: Hold, at `alt_amsl` once armed and holding (PX4)."""
        result = self.set_mode(Px4Mode.AUTO_LOITER)
        if result == ACCEPTED and self.armed and math.isfinite(alt_amsl) and self.home:
            t = self.navigator.target
            self.navigator.reposition((t[0], t[1], self.home.ned[2] - (alt_amsl - self.home.alt_m)))
        return result

    # --- mission --------------------------------------------------------------------------
    def start_mission(self, first: float) -> int:
        """MAV_CMD_MISSION_START: mission mode (from item `first` if >= 0), arming if needed."""
        m = self.navigator.mission
        if not m.valid:
            self.say(CRITICAL, "Mission start denied! No valid mission")
            return DENIED
        if not math.isfinite(first) or first < -1 or first >= len(m.items):
            return DENIED
        if first >= 0:
            m.set_current(int(first))
        elif m.finished:
            m.set_current(0)
        result = self.set_mode(Px4Mode.AUTO_MISSION)
        if result == ACCEPTED and not self.armed:
            result = ACCEPTED if self.arm() == ACCEPTED else TEMPORARILY_REJECTED
        return result

    def set_mission_current(self, seq: int, reset_jumps: bool = False) -> bool:
        if not self.navigator.mission.set_current(seq, reset_jumps):
            return False
        if self.mode == Px4Mode.AUTO_MISSION and self.armed:
            self._enter(Px4Mode.AUTO_MISSION)             # fly to the new current item
        return True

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

    def _failsafes(self) -> None:
        p = self.params
        # offboard loss
        if self.mode == Px4Mode.OFFBOARD and \
                self.now - self._offboard_last > p["COM_OF_LOSS_T"] * self.timeout_scale:
            action = int(p["COM_OBL_RC_ACT"])
            self.say(CRITICAL, "Failsafe: offboard control lost")
            self._failsafe_action(action, _OBL_ACTION)
            self._offboard_sp = None
        # manual control loss (COM_RC_LOSS_T) in a mode flown from the sticks -> NAV_RCL_ACT
        lost = self.mode in MANUAL_INPUT_MODES and not self.manual_available()
        if lost and not self._manual_lost:
            self.say(CRITICAL, "Failsafe: manual control lost")
            action = int(p["NAV_RCL_ACT"])
            if action:
                self._failsafe_action(_NAV_ACTION.get(action, 1), _OBL_ACTION, delay=True)
        self._manual_lost = lost
        # data link loss: no GCS heartbeat for COM_DL_LOSS_T -> NAV_DLL_ACT (once per loss)
        # (PX4 ignores it while the user has the vehicle landing)
        if p["NAV_DLL_ACT"] and self._gcs_heard_s is not None and not self._gcs_lost and \
                not self.data_link_ok() and self.intended_mode != Px4Mode.AUTO_LAND:
            self._gcs_lost = True
            self.say(CRITICAL, "Failsafe: ground station connection lost")
            self._failsafe_action(_NAV_ACTION.get(int(p["NAV_DLL_ACT"]), 1),
                                  _OBL_ACTION, delay=True)
        # position loss: dead reckoning beyond EKF2_NOAID_TOUT in a mode that needs it
        if not self.landed and self.mode in _NEEDS_POSITION and \
                self.fc.ekf.aiding_lost_us > p["EKF2_NOAID_TOUT"]:
            self.say(CRITICAL, "Failsafe: no position estimate, landing")
            self._failsafe_action(4, _OBL_ACTION)
        # geofence
        if self.home is not None and not self.landed:
            self._geofence(p)
        # battery
        rem = self.battery.remaining
        level = 3 if rem < p["BAT_EMERGEN_THR"] else 2 if rem < p["BAT_CRIT_THR"] else \
            1 if rem < p["BAT_LOW_THR"] else 0
        if level > self._battery_warned:
            self._battery_warned = level
            self.say(CRITICAL if level > 1 else WARNING,
                     ("Low", "Critical", "Emergency")[level - 1] + " battery level!")
            act = int(p["COM_LOW_BAT_ACT"])
            if level >= 2 and act == 2:
                self._failsafe_action(4, _OBL_ACTION, delay=True)
            elif level == 2 and act == 3:
                self._failsafe_action(3, _OBL_ACTION, delay=True)
            elif level == 3 and act == 3:
                self._failsafe_action(4, _OBL_ACTION, delay=True)

    def _fence_breach(self) -> str | None:
        pos, h = self._pos(), self.home.ned
        return self.geofence.check(self.params, pos[0] - h[0], pos[1] - h[1], h[2] - pos[2],
                                   pos[0], pos[1])

    def _geofence(self, p) -> None:
        reason = self._fence_breach()
        if reason is None:
            self.geofence.breached = False
            return
        if self.geofence.breached:
            return
        self.geofence.breached = True
        self.geofence.breaches += 1
        self.say(CRITICAL, reason)
        action = int(p["GF_ACTION"])
        if action == 4:
            self.terminate()
        elif action >= 2:       # PX4: a fence Hold may be left by a mode switch at once, no delay
            self._failsafe_action({2: 5, 3: 3, 5: 4}[action], _OBL_ACTION, delay=action != 2)

    @property
    def intended_mode(self) -> Px4Mode:
        """The mode the user asked for (PX4's nav_state_user_intention): a failsafe flies
        another one without changing it."""
        return self._intended if self.failsafe and self._intended is not None else self.mode

    def selectable_modes(self) -> set[Px4Mode]:
        """Modes whose requirements are met now (PX4's can_set_nav_states_mask)."""
        st, out = self.fc.ekf.status, set()
        for mode in FLOWN_MODES:
            if mode in MANUAL_INPUT_MODES and not self.manual_available():
                continue
            if mode in _NEEDS_POSITION and not st.converged:
                continue
            if mode in (Px4Mode.AUTO_RTL, Px4Mode.AUTO_LAND, Px4Mode.AUTO_TAKEOFF) and \
                    self.home is None:
                continue
            if mode == Px4Mode.AUTO_MISSION and not self.navigator.mission.valid:
                continue
            if mode == Px4Mode.OFFBOARD and not self.offboard_signal_ok():
                continue
            out.add(mode)
        return out

    def _failsafe_action(self, action: int, table, delay: bool = False) -> None:
        """Fly the failsafe `action`. `delay`: a failsafe PX4 lets the user take over from
        (its ActionOptions' Auto takeover: link, RC and battery losses, fence Return/Land)
        holds for COM_FAIL_ACT_T first, unless already in a failsafe beyond Hold or Hold
        cannot fly; the offboard-loss and position-loss mode fall-backs act at once."""
        if action == 6:
            self.terminate()
            return
        if action == 7:
            self.disarm(force=True, reason="Failsafe: disarmed")
            return
        mode = table.get(action, Px4Mode.AUTO_LOITER)
        if not self.failsafe:
            self._intended = self.mode
        beyond_hold = self.failsafe and self.mode != Px4Mode.AUTO_LOITER
        hold_flies = self.fc.ekf.status.converged
        if delay and mode != Px4Mode.AUTO_LOITER and self.params["COM_FAIL_ACT_T"] > 0.1 and \
                not beyond_hold and hold_flies and self._delayed is None:
            wait = self._start_delay_s
            self._delayed = (mode, self.now + wait)
            self.failsafe = True
            self.say(CRITICAL, f"Failsafe activated: entering Hold for {int(wait + 0.5)} seconds")
            self._enter(Px4Mode.AUTO_LOITER)
            return
        self._delayed = None
        self.failsafe = True
        self._enter(mode)

    def _failsafe_delay(self) -> None:
        """Run out a COM_FAIL_ACT_T Hold, then fly its action. As PX4's framework, the delay
        a next failsafe gets shrinks while one runs and grows back at a quarter of the rate
        (so a toggling condition still reaches its action)."""
        configured = float(self.params["COM_FAIL_ACT_T"])
        if configured != self._configured_delay_s:         # PX4 updateParams: refill the pot
            self._configured_delay_s = self._start_delay_s = configured
        if self._delayed is None:
            self._start_delay_s = min(configured, self._start_delay_s + self.dt / 4)
            return
        self._start_delay_s = max(0.0, self._start_delay_s - self.dt)
        mode, due = self._delayed
        if self.now + 1e-9 >= due:
            self._delayed = None
            self._enter(mode)
