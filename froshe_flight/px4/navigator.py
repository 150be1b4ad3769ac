"""Setpoints for the autonomous modes: take-off, hold, land, return, reposition, mission.

A carrot moves towards each target at the mode's speed (MPC_XY_CRUISE, MPC_Z_V_AUTO_*,
MPC_TKO_SPEED, MPC_LAND_SPEED) and the position controller follows it with the carrot's
velocity as feed-forward, the way PX4's navigator feeds mc_pos_control.
"""
from __future__ import annotations

import enum
import math

from froshe_flight.px4.mission import Mission
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.px4.params import Params
from froshe_flight.px4.topics import NAN, Setpoint


class RtlPhase(enum.Enum):
    CLIMB = "climb"
    RETURN = "return"
    DESCEND = "descend"
    LOITER = "loiter"
    LAND = "land"


class Navigator:
    def __init__(self, params: Params, dt: float):
        self.params = params
        self.dt = dt
        self.mode: Px4Mode | None = None
        self.carrot = [0.0, 0.0, 0.0]
        self.target = [0.0, 0.0, 0.0]
        self.yaw = 0.0
        self.cruise_m_s: float | None = None       # DO_CHANGE_SPEED override
        self.rtl_phase = RtlPhase.CLIMB
        self._phase_t = 0.0
        self.takeoff_done = False
        self.mission = Mission(params)
        self.request: Px4Mode | None = None       # a mode change the mission asks for
        self.landed = True                        # the commander's land detector
        self.geo = None                           # the commander: local_from_global, home ...
        self.say = lambda severity, text: None
        self._step = None
        self._climb: list | None = None
        self._held_s = 0.0

    def enter(self, mode: Px4Mode, pos, yaw: float, home_ned, target=None) -> None:
        """Start `mode` from the current estimate; `target` (n, e, d) for take-off/reposition."""
        self.mode = mode
        self.home = tuple(home_ned)
        self.carrot = list(pos)
        self.yaw = yaw if math.isfinite(yaw) else 0.0
        self.target = list(target) if target is not None else list(pos)
        self.takeoff_done = False
        self._step, self._climb, self.request = None, None, None
        if mode == Px4Mode.AUTO_RTL:
            self.rtl_phase = RtlPhase.CLIMB
            up = max(self.params["RTL_RETURN_ALT"], self.home[2] - pos[2])
            self.target = [pos[0], pos[1], self.home[2] - up]
        self._phase_t = 0.0

    def reposition(self, target, yaw: float | None = None) -> None:
        self.target = list(target)
        if yaw is not None and math.isfinite(yaw):
            self.yaw = yaw

    def _speed_xy(self) -> float:
        return self.cruise_m_s if self.cruise_m_s else self.params["MPC_XY_CRUISE"]

    def _advance(self, v_xy: float, v_up: float, v_down: float):
        """Move the carrot towards the target; returns its velocity (feed-forward)."""
        c, t, dt = self.carrot, self.target, self.dt
        dn, de = t[0] - c[0], t[1] - c[1]
        dist = math.hypot(dn, de)
        step = v_xy * dt
        vel = [0.0, 0.0, 0.0]
        if dist > step:
            c[0] += dn / dist * step
            c[1] += de / dist * step
            vel[0], vel[1] = dn / dist * v_xy, de / dist * v_xy
        else:
            c[0], c[1] = t[0], t[1]
        dd = t[2] - c[2]
        vz = v_down if dd > 0 else v_up
        if abs(dd) > vz * dt:
            c[2] += math.copysign(vz * dt, dd)
            vel[2] = math.copysign(vz, dd)
        else:
            c[2] = t[2]
        return vel

    def _reached(self, pos, horizontal: bool = True, acceptance_m: float | None = None) -> bool:
        p = self.params
        ok_z = abs(pos[2] - self.target[2]) < p["NAV_MC_ALT_RAD"]
        radius = p["NAV_ACC_RAD"] if acceptance_m is None else acceptance_m
        ok_xy = math.hypot(pos[0] - self.target[0], pos[1] - self.target[1]) < radius
        return ok_z and (ok_xy or not horizontal) and self.carrot == self.target

    def update(self, pos, yaw: float = NAN) -> Setpoint:
        p, mode = self.params, self.mode
        if mode == Px4Mode.AUTO_MISSION:
            return self._mission(pos, yaw)
        if mode == Px4Mode.ORBIT:
            return self._orbit(pos)
        if mode == Px4Mode.AUTO_TAKEOFF:
            vel = self._advance(self._speed_xy(), p["MPC_TKO_SPEED"], p["MPC_Z_V_AUTO_DN"])
            # PX4 (mission_block.cpp): the take-off is reached once the vehicle is within
            # NAV_MC_ALT_RAD of its altitude, wherever the smoothed setpoint is
            self.takeoff_done = abs(pos[2] - self.target[2]) < p["NAV_MC_ALT_RAD"]
        elif mode == Px4Mode.AUTO_LAND:
            return self._land_setpoint()
        elif mode == Px4Mode.AUTO_RTL:
            return self._rtl(pos)
        else:                                     # LOITER, POSCTL: hold / reposition
            vel = self._advance(self._speed_xy(), p["MPC_Z_V_AUTO_UP"], p["MPC_Z_V_AUTO_DN"])
        return Setpoint(position=tuple(self.carrot), velocity=tuple(vel), yaw=self.yaw)

    def _land_setpoint(self) -> Setpoint:
        return Setpoint(position=(self.carrot[0], self.carrot[1], NAN),
                        velocity=(0.0, 0.0, self.params["MPC_LAND_SPEED"]), yaw=self.yaw)

    def _rtl(self, pos) -> Setpoint:
        p = self.params
        phase = self.rtl_phase
        if phase == RtlPhase.LAND:
            return self._land_setpoint()
        vel = self._advance(self._speed_xy(), p["MPC_Z_V_AUTO_UP"], p["MPC_Z_V_AUTO_DN"])
        if self._reached(pos):
            if phase == RtlPhase.CLIMB:
                self.rtl_phase = RtlPhase.RETURN
                self.target = [self.home[0], self.home[1], self.target[2]]
            elif phase == RtlPhase.RETURN:
                self.rtl_phase = RtlPhase.DESCEND
                down = self.home[2] - min(p["RTL_DESCEND_ALT"], self.home[2] - self.target[2])
                self.target = [self.home[0], self.home[1], down]
            elif phase == RtlPhase.DESCEND:
                self.rtl_phase = RtlPhase.LOITER
                self._phase_t = 0.0
            elif phase == RtlPhase.LOITER:
                self._phase_t += self.dt
                delay = p["RTL_LAND_DELAY"]            # < 0: loiter over home, never land
                if delay >= 0 and self._phase_t >= delay:
                    self.rtl_phase = RtlPhase.LAND
        return Setpoint(position=tuple(self.carrot), velocity=tuple(vel), yaw=self.yaw)

    # --- AUTO.MISSION ----------------------------------------------------------------------
    def _do_item(self, it) -> None:
        if it.command == 178:                                   # MAV_CMD_DO_CHANGE_SPEED
            self.cruise_m_s = it.param2 if it.param2 > 0 else None

    def _hold(self) -> Setpoint:
        return Setpoint(position=tuple(self.carrot), velocity=(0.0, 0.0, 0.0), yaw=self.yaw)

    def _mission(self, pos, yaw: float) -> Setpoint:
        p, m = self.params, self.mission
        if self._step is None:
            it = m.next_position_item(self._do_item)
            if it is None:
                m.finished = True
                self.request = Px4Mode.AUTO_LOITER
                self.say(6, "Mission finished, loitering")
                return self._hold()
            if it.command == 20:                                # NAV_RETURN_TO_LAUNCH
                m.item_reached()
                self.request = Px4Mode.AUTO_RTL
                return self._hold()
            geo = self.geo
            here = geo.global_position() or (0.0, 0.0, 0.0)
            self._step = m.step_for(it, geo.local_from_global, geo.home.alt_m, pos, here[:2])
            self._held_s = 0.0
            if math.isfinite(self._step.yaw):
                self.yaw = self._step.yaw
            if self.landed:                                     # climb before flying off
                up = max(p["MIS_TAKEOFF_ALT"], self.home[2] - self._step.target[2])
                self._climb = [pos[0], pos[1], self.home[2] - up]
            self.target = list(self._climb or self._step.target)
        step = self._step
        if self._climb is not None:
            vel = self._advance(self._speed_xy(), p["MPC_TKO_SPEED"], p["MPC_Z_V_AUTO_DN"])
            if self._reached(pos, horizontal=False):
                self._climb = None
                self.target = list(step.target)
            return Setpoint(position=tuple(self.carrot), velocity=tuple(vel), yaw=self.yaw)
        vel = self._advance(self._speed_xy(), p["MPC_Z_V_AUTO_UP"], p["MPC_Z_V_AUTO_DN"])
        over = self.carrot == self.target and math.hypot(
            pos[0] - self.target[0], pos[1] - self.target[1]) < step.acceptance_m
        if step.land and (over or self._held_s < 0):
            self._held_s = -1.0                                 # descending: stay descending
            return self._land_setpoint()
        yaw_ok = not math.isfinite(step.yaw) or not math.isfinite(yaw) or \
            abs(math.remainder(yaw - step.yaw, 2 * math.pi)) < math.radians(p["MIS_YAW_ERR"])
        if not step.forever and yaw_ok and self._reached(pos, acceptance_m=step.acceptance_m):
            self._held_s += self.dt
            if self._held_s >= step.hold_s:
                m.item_reached()
                self._step = None
        return Setpoint(position=tuple(self.carrot), velocity=tuple(vel), yaw=self.yaw)

    def mission_landed(self) -> None:
        """The land detector saw touchdown during a mission's NAV_LAND: that item is done."""
        if self.mode == Px4Mode.AUTO_MISSION and self._step is not None and self._step.land:
            self.mission.item_reached()
            self.mission.finished = True
            self._step = None

    # --- ORBIT (PX4's FlightTaskOrbit) -------------------------------------------------------
    ORBIT_RADIUS_MIN_M = 1.0

    def start_orbit(self, pos, radius_m: float, speed_m_s: float, yaw_behaviour: float,
                    center_ne, down_m: float) -> None:
        """DO_ORBIT's parameters over the defaults an orbit starts with (1 m, 1 m/s, the centre
        1 m south of here): radius sign = direction (+ clockwise); speed kept so v^2 / r
        stays below MPC_ACC_HOR and |v| below MPC_XY_VEL_MAX."""
        p = self.params
        if self.mode != Px4Mode.ORBIT or not hasattr(self, "_orbit_r"):
            self._orbit_r, self._orbit_v = self.ORBIT_RADIUS_MIN_M, 1.0
            self._orbit_c = (pos[0] - self.ORBIT_RADIUS_MIN_M, pos[1])
            self._orbit_yaw, self._orbit_z = 0, pos[2]
        clockwise = self._orbit_v > 0
        v = abs(self._orbit_v)
        if math.isfinite(radius_m):
            clockwise = radius_m > 0
            self._orbit_r = min(max(abs(radius_m), self.ORBIT_RADIUS_MIN_M), p["MC_ORBIT_RAD_MAX"])
        a = p["MPC_ACC_HOR"]
        if v * v >= a * self._orbit_r:
            v = math.sqrt(a * self._orbit_r) * 0.999
        if math.isfinite(speed_m_s) and abs(speed_m_s) < p["MPC_XY_VEL_MAX"] and \
                speed_m_s * speed_m_s < a * self._orbit_r:
            v = abs(speed_m_s)
        self._orbit_v = v if clockwise else -v
        if math.isfinite(yaw_behaviour):
            self._orbit_yaw = int(yaw_behaviour)
        if center_ne is not None:
            self._orbit_c = tuple(center_ne)
        if math.isfinite(down_m):
            self._orbit_z = down_m
        self._orbit_approach, self._orbit_target = True, None
        self._orbit_initial_yaw = self.yaw

    def _orbit(self, pos) -> Setpoint:
        p = self.params
        cn, ce = pos[0] - self._orbit_c[0], pos[1] - self._orbit_c[1]
        d = math.hypot(cn, ce)
        un, ue = (cn / d, ce / d) if d > 1e-6 else (1.0, 0.0)
        r, v = self._orbit_r, self._orbit_v
        if self._orbit_approach:                      # perpendicular approach at cruise speed
            if self._orbit_target is None:
                self._orbit_target = [pos[0] + (r - d) * un, pos[1] + (r - d) * ue, self._orbit_z]
                self.target = list(self._orbit_target)
            vel = self._advance(p["MPC_XY_CRUISE"], p["MPC_Z_V_AUTO_UP"], p["MPC_Z_V_AUTO_DN"])
            self.yaw = math.atan2(-ue, -un)
            if self.carrot == self.target and abs(r - d) < 0.3:
                self._orbit_approach = False
            return Setpoint(position=tuple(self.carrot), velocity=tuple(vel), yaw=self.yaw)
        vn, ve = -ue * v + (r - d) * un, un * v + (r - d) * ue
        acc = (-un * v * v / r, -ue * v * v / r, NAN)
        behaviour = self._orbit_yaw
        yaw_rate = v / r
        if behaviour == 1:                            # hold initial heading
            yaw, yaw_rate = self._orbit_initial_yaw, NAN
        elif behaviour == 2:                          # uncontrolled
            yaw, yaw_rate = NAN, NAN
        elif behaviour == 3:                          # front tangent to the circle
            s = 1.0 if v > 0 else -1.0
            yaw = math.atan2(s * cn, -s * ce)
        else:                                         # 0 (and RC-controlled): front to centre
            yaw = math.atan2(-ce, -cn)
        if math.isfinite(yaw):
            self.yaw = yaw
        self.carrot = [pos[0], pos[1], self._orbit_z]
        return Setpoint(position=(NAN, NAN, self._orbit_z), velocity=(vn, ve, 0.0),
                        acceleration=acc, yaw=yaw, yaw_rate=yaw_rate)
