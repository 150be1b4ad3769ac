"""Setpoints for the autonomous modes: take-off, hold, land, return, reposition, mission.

The navigator keeps each mode's logic (phases, acceptance, mission items) and hands its
waypoint triplet (previous, target, next) to a jerk-limited trajectory generator, as PX4's
navigator feeds FlightTaskAuto: position, velocity and acceleration feed-forward of every
auto setpoint come from PositionSmoothing under MPC_JERK_AUTO, MPC_ACC_HOR, MPC_XY_CRUISE,
MPC_Z_V_AUTO_*, MPC_ACC_UP/DOWN_MAX and the corner speed of the next waypoint; the heading
is slewed at MPC_YAWRAUTO_MAX (FlightTaskAuto::_limitYawRate).
"""
from __future__ import annotations

import enum
import math

from froshe_flight.frames import G_M_S2
from froshe_flight.px4.follow_target import FollowTarget
from froshe_flight.px4.mission import Mission
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.px4.motion_planning import Limits, PositionSmoothing, TrajectorySetpoint
from froshe_flight.px4.params import Params
from froshe_flight.msg import NAN, Setpoint

BRAKE_FACTOR = 1.3        # FlightTaskAuto: emergency braking beyond 1.3 x the speed limits
YAW_RATE_TAU_S = 0.2      # FlightTaskAuto: low-pass of the yaw-rate feed-forward


class RtlPhase(enum.Enum):
    CLIMB = "climb"
    RETURN = "return"
    DESCEND = "descend"
    LOITER = "loiter"
    LAND = "land"


def _interpolate(x: float, x0: float, x1: float, y0: float, y1: float) -> float:
    if x <= x0:
        return y0
    if x >= x1:
        return y1
    return y0 + (x - x0) / (x1 - x0) * (y1 - y0)


class Navigator:
    def __init__(self, params: Params, dt: float):
        self.params = params
        self.dt = dt
        self.mode: Px4Mode | None = None
        self.target = [0.0, 0.0, 0.0]
        self.previous = (0.0, 0.0, 0.0)           # the triplet's previous waypoint
        self.next: tuple | None = None            # ... and its next (None: stop at target)
        self.acceptance_m: float | None = None    # the target's acceptance radius
        self.yaw = 0.0
        self.cruise_m_s: float | None = None       # DO_CHANGE_SPEED override
        self.rtl_phase = RtlPhase.CLIMB
        self._phase_t = 0.0
        self.takeoff_done = False
        self.mission = Mission(params)
        self.follow = FollowTarget(params, dt)
        self.time_s = 0.0                         # the commander's clock, for Follow Target
        self.request: Px4Mode | None = None       # a mode change the mission asks for
        self.landed = True                        # the commander's land detector
        self.geo = None                           # the commander: local_from_global, home ...
        self.say = lambda severity, text: None
        self._step = None
        self._climb: list | None = None
        self._held_s = 0.0
        self.home = (0.0, 0.0, 0.0)
        self.traj = PositionSmoothing(self._limits())
        self._unsmoothed_z = 0.0                  # last unsmoothed vertical velocity (up < 0)
        self._braking = False
        self._yaw_sp_prev = NAN
        self._yaw_rate_ff = 0.0
        self.last: TrajectorySetpoint | None = None

    def enter(self, mode: Px4Mode, pos, yaw: float, home_ned, target=None, velocity=None,
              last: Setpoint | None = None) -> None:
        """Start `mode` from the current estimate; `target` (n, e, d) for take-off/reposition.

        The trajectory starts from the last setpoint flown (`last`; its NaN parts from the
        estimate `pos`/`velocity`, acceleration 0), as FlightTaskAuto::activate."""
        self.mode = mode
        self.home = tuple(home_ned)
        self.yaw = yaw if math.isfinite(yaw) else 0.0
        self.target = list(target) if target is not None else list(pos)
        self.previous, self.next, self.acceptance_m = tuple(pos), None, None
        self.takeoff_done = False
        self._step, self._climb, self.request = None, None, None
        if mode == Px4Mode.AUTO_RTL:
            self.rtl_phase = RtlPhase.CLIMB
            up = max(self.params["RTL_RETURN_ALT"], self.home[2] - pos[2])
            self.target = [pos[0], pos[1], self.home[2] - up]
        self._phase_t = 0.0
        vel = tuple(velocity) if velocity is not None else (0.0, 0.0, 0.0)
        sp_p, sp_v, sp_a = (last.position, last.velocity, last.acceleration) if last else \
            ((NAN,) * 3, (NAN,) * 3, (NAN,) * 3)
        pick = lambda v, fallback: v if math.isfinite(v) else fallback
        self.traj.reset([pick(a, 0.0) for a in sp_a], [pick(v, f) for v, f in zip(sp_v, vel)],
                        [pick(p, f) for p, f in zip(sp_p, pos)])
        self._braking = False
        self._yaw_sp_prev = last.yaw if last is not None and math.isfinite(last.yaw) else yaw
        self._yaw_rate_ff = 0.0
        self._update_limits(pos, takeoff=False)
        if mode == Px4Mode.AUTO_FOLLOW_TARGET:
            self.follow.activate(pos, self.yaw, self.home[2])

    def reposition(self, target, yaw: float | None = None) -> None:
        """A new Hold target: PX4 flies it from here (previous = the trajectory's position)."""
        self.previous = self.traj.position
        self.target = list(target)
        self.next = None
        if yaw is not None and math.isfinite(yaw):
            self.yaw = yaw

    def _set_target(self, target, nxt=None, acceptance_m: float | None = None) -> None:
        """Fly on to `target`: the target flown so far becomes the triplet's previous."""
        self.previous = tuple(self.target)
        self.target = list(target)
        self.next = tuple(nxt) if nxt is not None else None
        self.acceptance_m = acceptance_m

    def _speed_xy(self) -> float:
        return self.cruise_m_s if self.cruise_m_s else self.params["MPC_XY_CRUISE"]

    # --- the trajectory generator -------------------------------------------------------------
    def _limits(self) -> Limits:
        p = self.params
        acceptance = p["NAV_ACC_RAD"] if self.acceptance_m is None else self.acceptance_m
        return Limits(jerk=p["MPC_JERK_AUTO"], accel_xy=p["MPC_ACC_HOR"],
                      vel_xy=p["MPC_XY_VEL_MAX"], cruise=min(self._speed_xy(), p["MPC_XY_VEL_MAX"]),
                      acceptance_m=acceptance, alt_acceptance_m=p["NAV_MC_ALT_RAD"],
                      corner_gain=p["MPC_XY_TRAJ_P"], max_error_xy=p["MPC_XY_ERR_MAX"],
                      max_error_z=p["MPC_Z_ERR_MAX"])

    def _update_limits(self, pos, takeoff: bool) -> None:
        """FlightTaskAuto::_updateTrajConstraints: horizontal limits, and the vertical ones of
        the way the last set-point pointed (up / down), the take-off ramp near the ground."""
        p, traj = self.params, self.traj
        traj.set_limits(self._limits())
        if self._braking:                     # 1 g in 1 s on every axis to stop
            for ax in traj.axes:
                ax.max_accel, ax.max_jerk = G_M_S2, G_M_S2
            traj.axes[2].max_vel = max(p["MPC_Z_V_AUTO_UP"], p["MPC_Z_V_AUTO_DN"])
        elif self._unsmoothed_z < 0.0:        # climbing
            accel, vel = p["MPC_ACC_UP_MAX"], p["MPC_Z_V_AUTO_UP"]
            if takeoff and self.home[2] - pos[2] < p["MPC_LAND_ALT1"]:
                vel = p["MPC_TKO_SPEED"]
                if p["MPC_TKO_RAMP_T"] > 0:
                    accel = min(accel, p["MPC_TKO_SPEED"] / p["MPC_TKO_RAMP_T"])
                traj.axes[2].set_state(pos=pos[2])   # climb from where the vehicle is
            traj.set_vertical(accel, vel)
        else:
            traj.set_vertical(p["MPC_ACC_DOWN_MAX"], p["MPC_Z_V_AUTO_DN"])

    def _check_braking(self) -> None:
        p, (vn, ve, vd) = self.params, self.traj.velocity
        if not self._braking:
            self._braking = vd > BRAKE_FACTOR * p["MPC_Z_VEL_MAX_DN"] or \
                vd < -BRAKE_FACTOR * p["MPC_Z_VEL_MAX_UP"] or \
                math.hypot(vn, ve) > BRAKE_FACTOR * p["MPC_XY_VEL_MAX"]
        elif abs(vd) < 0.01 and math.hypot(vn, ve) <= 0.01:
            self._braking = False

    def _fly(self, pos, target=None, feedforward=(NAN, NAN, NAN), takeoff: bool = False,
             single: bool = False, stop: bool = False) -> TrajectorySetpoint:
        """One generator cycle towards `target` (default: the mode's), after the triplet."""
        target = tuple(self.target) if target is None else tuple(target)
        nxt = self.next if self.next is not None else target
        self._check_braking()
        self._update_limits(pos, takeoff)
        out = self.traj.update(pos, (self.previous, target, nxt), feedforward, self.dt,
                               stop=stop or self._braking, single=single)
        self._unsmoothed_z = out.unsmoothed_velocity[2]
        self.last = out
        return out

    def _limited_yaw(self, yaw: float):
        """(yaw, yaw-rate feed-forward) slewed at MPC_YAWRAUTO_MAX from the last setpoint."""
        prev = self._yaw_sp_prev
        if not (math.isfinite(yaw) and math.isfinite(prev)):
            self._yaw_sp_prev = yaw
            return yaw, NAN
        step = math.radians(self.params["MPC_YAWRAUTO_MAX"]) * self.dt
        d = max(-step, min(step, math.remainder(yaw - prev, 2 * math.pi)))
        out = math.remainder(prev + d, 2 * math.pi)
        alpha = self.dt / (self.dt + YAW_RATE_TAU_S)
        self._yaw_rate_ff += alpha * (d / self.dt - self._yaw_rate_ff)
        self._yaw_sp_prev = out
        return out, self._yaw_rate_ff

    def _setpoint(self, out: TrajectorySetpoint, free_z: bool = False) -> Setpoint:
        yaw, yaw_rate = self._limited_yaw(self.yaw)
        pos = out.position if not free_z else (out.position[0], out.position[1], NAN)
        return Setpoint(position=tuple(pos), velocity=tuple(out.velocity),
                        acceleration=tuple(out.acceleration), yaw=yaw, yaw_rate=yaw_rate)

    def _reached(self, pos, horizontal: bool = True, acceptance_m: float | None = None) -> bool:
        """Within NAV_MC_ALT_RAD of the target's altitude (and the acceptance radius of its
        position), wherever the trajectory is: PX4's mission_block acceptance."""
        p = self.params
        ok_z = abs(pos[2] - self.target[2]) < p["NAV_MC_ALT_RAD"]
        radius = p["NAV_ACC_RAD"] if acceptance_m is None else acceptance_m
        ok_xy = math.hypot(pos[0] - self.target[0], pos[1] - self.target[1]) < radius
        return ok_z and (ok_xy or not horizontal)

    def update(self, pos, yaw: float = NAN) -> Setpoint:
        p, mode = self.params, self.mode
        if mode == Px4Mode.AUTO_MISSION:
            return self._mission(pos, yaw)
        if mode == Px4Mode.ORBIT:
            return self._orbit(pos)
        if mode == Px4Mode.AUTO_FOLLOW_TARGET:
            return self.follow.update(pos, self.time_s)
        if mode == Px4Mode.AUTO_TAKEOFF:
            out = self._fly(pos, takeoff=True)
            # PX4 (mission_block.cpp): the take-off is reached once the vehicle is within
            # NAV_MC_ALT_RAD of its altitude, wherever the smoothed setpoint is
            self.takeoff_done = abs(pos[2] - self.target[2]) < p["NAV_MC_ALT_RAD"]
            return self._setpoint(out)
        if mode == Px4Mode.AUTO_LAND:
            return self._land_setpoint(pos)
        if mode == Px4Mode.AUTO_RTL:
            return self._rtl(pos)
        return self._setpoint(self._fly(pos))      # LOITER, POSCTL: hold / reposition

    def _land_setpoint(self, pos) -> Setpoint:
        """FlightTaskAuto land: hold the land position, descend at MPC_Z_VEL_MAX_DN above
        MPC_LAND_ALT1 down to MPC_LAND_SPEED below MPC_LAND_ALT2 (height above home: no
        distance sensor, so no MPC_LAND_CRWL), the vertical speed smoothed like any other.
        The height is left to the velocity loop (NaN): it winds down to touchdown."""
        p = self.params
        height = self.home[2] - pos[2]
        speed = _interpolate(height, p["MPC_LAND_ALT2"], max(p["MPC_LAND_ALT1"], p["MPC_LAND_ALT2"]),
                             p["MPC_LAND_SPEED"], p["MPC_Z_VEL_MAX_DN"])
        out = self._fly(pos, target=(self.target[0], self.target[1], NAN),
                        feedforward=(NAN, NAN, speed), single=True)
        return self._setpoint(out, free_z=True)

    def _rtl(self, pos) -> Setpoint:
        p = self.params
        phase = self.rtl_phase
        if phase == RtlPhase.LAND:
            return self._land_setpoint(pos)
        out = self._fly(pos)
        if self._reached(pos):
            if phase == RtlPhase.CLIMB:
                self.rtl_phase = RtlPhase.RETURN
                self._set_target([self.home[0], self.home[1], self.target[2]])
            elif phase == RtlPhase.RETURN:
                self.rtl_phase = RtlPhase.DESCEND
                down = self.home[2] - min(p["RTL_DESCEND_ALT"], self.home[2] - self.target[2])
                self._set_target([self.home[0], self.home[1], down])
            elif phase == RtlPhase.DESCEND:
                self.rtl_phase = RtlPhase.LOITER
                self._phase_t = 0.0
            elif phase == RtlPhase.LOITER:
                self._phase_t += self.dt
                delay = p["RTL_LAND_DELAY"]            # < 0: loiter over home, never land
                if delay >= 0 and self._phase_t >= delay:
                    self.rtl_phase = RtlPhase.LAND
                    self.target = [self.home[0], self.home[1], self.target[2]]
        return self._setpoint(out)

    # --- AUTO.MISSION ----------------------------------------------------------------------
    def _do_item(self, it) -> None:
        if it.command == 178:                                   # MAV_CMD_DO_CHANGE_SPEED
            self.cruise_m_s = it.param2 if it.param2 > 0 else None

    def _hold(self, pos) -> Setpoint:
        return self._setpoint(self._fly(pos, stop=True))

    def _next_target(self, step, pos):
        """The triplet's next: the following position item, when this one is flown through
        (no hold, no landing, not unlimited), as PX4's mission sets it."""
        if step.hold_s > 0 or step.land or step.forever:
            return None
        it = self.mission.peek_next_position()
        if it is None or it.command == 21:                      # NAV_LAND: stops there
            return None
        geo = self.geo
        here = geo.global_position() or (0.0, 0.0, 0.0)
        return self.mission.step_for(it, geo.local_from_global, geo.home.alt_m, pos,
                                     here[:2]).target

    def _mission(self, pos, yaw: float) -> Setpoint:
        p, m = self.params, self.mission
        if self._step is None:
            it = m.next_position_item(self._do_item)
            if it is None:
                m.finished = True
                self.request = Px4Mode.AUTO_LOITER
                self.say(6, "Mission finished, loitering")
                return self._hold(pos)
            if it.command == 20:                                # NAV_RETURN_TO_LAUNCH
                m.item_reached()
                self.request = Px4Mode.AUTO_RTL
                return self._hold(pos)
            geo = self.geo
            here = geo.global_position() or (0.0, 0.0, 0.0)
            self._step = m.step_for(it, geo.local_from_global, geo.home.alt_m, pos, here[:2])
            self._held_s = 0.0
            if math.isfinite(self._step.yaw):
                self.yaw = self._step.yaw
            if self.landed:                                     # climb before flying off
                up = max(p["MIS_TAKEOFF_ALT"], self.home[2] - self._step.target[2])
                self._climb = [pos[0], pos[1], self.home[2] - up]
            if self._climb is not None:
                self._set_target(self._climb)
            else:
                self._set_target(self._step.target, self._next_target(self._step, pos),
                                 self._step.acceptance_m)
        step = self._step
        if self._climb is not None:
            out = self._fly(pos, takeoff=True)
            if self._reached(pos, horizontal=False):
                self._climb = None
                self._set_target(step.target, self._next_target(step, pos), step.acceptance_m)
            return self._setpoint(out)
        over = math.hypot(pos[0] - self.target[0], pos[1] - self.target[1]) < step.acceptance_m
        if step.land and (over or self._held_s < 0):
            self._held_s = -1.0                                 # descending: stay descending
            return self._land_setpoint(pos)
        out = self._fly(pos)
        yaw_ok = not math.isfinite(step.yaw) or not math.isfinite(yaw) or \
            abs(math.remainder(yaw - step.yaw, 2 * math.pi)) < math.radians(p["MIS_YAW_ERR"])
        if not step.forever and yaw_ok and self._reached(pos, acceptance_m=step.acceptance_m):
            self._held_s += self.dt
            if self._held_s >= step.hold_s:
                m.item_reached()
                self._step = None
        return self._setpoint(out)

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
        cn, ce = pos[0] - self._orbit_c[0], pos[1] - self._orbit_c[1]
        d = math.hypot(cn, ce)
        un, ue = (cn / d, ce / d) if d > 1e-6 else (1.0, 0.0)
        r, v = self._orbit_r, self._orbit_v
        if self._orbit_approach:                      # perpendicular approach at cruise speed
            if self._orbit_target is None:
                self._orbit_target = [pos[0] + (r - d) * un, pos[1] + (r - d) * ue, self._orbit_z]
                self.previous, self.target, self.next = tuple(pos), list(self._orbit_target), None
            out = self._fly(pos, single=True)
            self.yaw = math.atan2(-ue, -un)
            close = math.dist(out.position, self._orbit_target) < 0.3
            if close and abs(r - d) < 0.3:
                self._orbit_approach = False
            return self._setpoint(out)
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
        # the trajectory follows the circle, so leaving the orbit starts from its motion
        self.traj.reset(acc[:2] + (0.0,), (vn, ve, 0.0), (pos[0], pos[1], self._orbit_z))
        return Setpoint(position=(NAN, NAN, self._orbit_z), velocity=(vn, ve, 0.0),
                        acceleration=acc, yaw=yaw, yaw_rate=yaw_rate)
