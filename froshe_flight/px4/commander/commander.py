"""PX4 commander behaviour: modes, arming, home and the commands (its checks, failsafes and land
detector are parts of their own).

Answers every command with the MAV_RESULT PX4 gives and queues STATUSTEXT events for the
MAVLink side. Time is the simulation clock; wall-time timeouts of PX4 (offboard proof of
life and loss) are multiplied by `timeout_scale` (the SITL speed factor), as PX4 PR #12010.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from froshe_flight.mavlink.dialect import mavlink
from froshe_flight.msg import Setpoint
from froshe_flight.px4.battery import Battery
from froshe_flight.px4.commander.answers import (ACCEPTED, CRITICAL, DENIED, EMERGENCY, INFO, TEMPORARILY_REJECTED,
                                                 UNSUPPORTED, WARNING)
from froshe_flight.px4.commander.arming_checks import NEEDS_POSITION, ArmingChecks
from froshe_flight.px4.commander.failsafe import Failsafes
from froshe_flight.px4.commander.land_detector import LandDetector
from froshe_flight.px4.flight_controller import FlightController
from froshe_flight.px4.geofence import Geofence
from froshe_flight.px4.manual_control import ManualControl
from froshe_flight.px4.modes import FLOWN_MODES, LandedState, MANUAL_INPUT_MODES, Px4Mode
from froshe_flight.px4.navigator import Navigator

FORCE_MAGIC = 21196
BATTERY_UNIT = mavlink.FAILURE_UNIT_SYSTEM_BATTERY


@dataclass
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float
    ned: tuple[float, float, float]
    yaw: float


class Commander(ArmingChecks, Failsafes, LandDetector):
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
        """DO_REPOSITION: PX4's commander switches to Hold and accepts; the navigator flies
        the point once armed, also straight from a take-off still climbing off the ground
        (MAVSDK's goto.py sends it a second after `takeoff`; a NaN altitude keeps the take-off's);
        disarmed, only the mode changes. Armed on the ground outside a take-off it is refused,
        so that Hold never flies a point along the ground (PX4 leaves that to its navigator)."""
        if not self.armed:
            return self.set_mode(Px4Mode.AUTO_LOITER)
        if self.fc.ekf.origin is None:
            return TEMPORARILY_REJECTED
        if self.landed and self.mode != Px4Mode.AUTO_TAKEOFF:
            return TEMPORARILY_REJECTED               # on the ground, a take-off comes first
        if self.landed and not math.isfinite(alt) and self.home is not None:
            alt = self.home.alt_m + (self.home.ned[2] - self.navigator.target[2])   # the take-off's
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
        self.update_battery()
        if self.home is None and not v.armed and v.ekf.status.converged:
            self._set_home_here()
            self.say(INFO, "Home position set")
        self._land_detector()
        if v.armed:
            self._failsafes()
            self._failsafe_delay()
        if v.armed:
            v.setpoint = self._setpoint()

    def update_battery(self) -> None:
        """The battery's drain over one position-control period (also run on its own when a
        script flies the vehicle, `froshe fly`)."""
        v = self.fc
        self.battery.failed = v.failures.state(BATTERY_UNIT) != 0     # injected: disconnected
        self.battery.update(v.esc_thrust_fractions() if v.armed else (), self.dt)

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
        nav.time_s = self.now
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
            if mode in NEEDS_POSITION and not st.converged:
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
