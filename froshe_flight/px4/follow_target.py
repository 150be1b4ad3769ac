"""Follow Target (AUTO_FOLLOW_TARGET) as PX4's FlightTaskAutoFollowTarget flies it, with its
TargetEstimator.

FOLLOW_TARGET gives the target's position (and velocity) at the receiver's time. The
estimator is a critically damped alpha-beta-gamma filter whose gains come from FLW_TGT_RS
(taken in [0.1, 1]); it fuses a position at most every 0.5 s and a velocity every 0.1 s, and
after 3 s without a message keeps the last position with velocity and acceleration zero.
The flight task smooths the estimate with a second-order reference (1 rad/s, damping
0.7071), takes the target's course once it moves at 1 m/s or more (north before that),
slews the follow angle (course + FLW_TGT_FA) at most at FLW_TGT_MAX_VEL / FLW_TGT_DST, and
sits FLW_TGT_DST away on that bearing at FLW_TGT_HT above home (ALT_M 0, and 1 with no
distance sensor) or the target (ALT_M 2), facing it. More than 3 m off the wanted height,
it corrects the height first, holding where it is. Below 1 m above home it climbs at
0.5 m/s. With no estimate yet it brakes and holds.
"""
from __future__ import annotations

import math

from froshe_flight.msg import NAN, Setpoint

POS_FUSION_S = 0.5
VEL_FUSION_S = 0.1
STALE_S = 3.0
ACC_LIMIT = 20.0
FILTER_OMEGA = 1.0
FILTER_ZETA = 0.7071
COURSE_MIN_SPEED = 1.0
ORBIT_ACC = 2.0                 # m/s^2 along the circle
ALT_ACCEPTANCE_M = 3.0
MIN_YAW_DISTANCE_M = 1.0
SAFETY_ALT_M = 1.0
EMERGENCY_ASCENT_M_S = 0.5


class TargetEstimator:
    def __init__(self):
        self.pos = [NAN] * 3
        self.vel = [NAN] * 3
        self.acc = [0.0] * 3
        self._t = None                 # the estimate's time
        self._last_pos_s = -math.inf
        self._last_vel_s = -math.inf
        self._last_msg_s = -math.inf

    @property
    def valid(self) -> bool:
        return all(math.isfinite(v) for v in (*self.pos, *self.vel))

    @property
    def stale(self) -> bool:
        return self._t is not None and self._t - self._last_msg_s > STALE_S

    def _predict(self, t: float) -> None:
        if self._t is None or not self.valid:
            self._t = t
            return
        dt = t - self._t
        if dt <= 0:
            return
        for i in range(3):
            self.pos[i] += self.vel[i] * dt + 0.5 * self.acc[i] * dt * dt
            self.vel[i] += self.acc[i] * dt
        self._t = t

    def measure(self, t: float, pos, vel, responsiveness: float) -> None:
        self._predict(t)
        self._last_msg_s = t
        beta = min(max(responsiveness, 0.1), 1.0)
        if not self.valid:                      # the first measurement starts the estimate
            if all(math.isfinite(v) for v in pos):
                self.pos = list(pos)
                self.vel = list(vel) if all(math.isfinite(v) for v in vel) else [0.0] * 3
                self.acc = [0.0] * 3
                self._last_pos_s = self._last_vel_s = t
            return
        if all(math.isfinite(v) for v in pos) and t - self._last_pos_s >= POS_FUSION_S:
            dt = max(t - self._last_pos_s, 1e-3)
            g, h, k = 1 - beta ** 3, 1.5 * (1 - beta) ** 2 * (1 + beta), 0.5 * (1 - beta) ** 3
            for i in range(3):
                e = pos[i] - self.pos[i]
                self.pos[i] += g * e
                self.vel[i] += h * e / dt
                self.acc[i] += 2 * k * e / (dt * dt)
            self._last_pos_s = t
        if all(math.isfinite(v) for v in vel) and t - self._last_vel_s >= VEL_FUSION_S:
            dt = max(t - self._last_vel_s, 1e-3)
            g, h = 1 - beta ** 2, (1 - beta) ** 2
            for i in range(3):
                e = vel[i] - self.vel[i]
                self.vel[i] += g * e
                self.acc[i] += h * e / dt
            self._last_vel_s = t
        self.acc = [min(max(a, -ACC_LIMIT), ACC_LIMIT) for a in self.acc]

    def update(self, t: float) -> None:
        self._predict(t)
        if self.stale:
            self.vel, self.acc = [0.0] * 3, [0.0] * 3


class FollowTarget:
    def __init__(self, params, dt: float):
        self.params = params
        self.dt = dt
        self.estimator = TargetEstimator()
        self._filtered: tuple[list, list] | None = None
        self._course = 0.0
        self._angle = 0.0
        self._angle_rate = 0.0
        self._yaw = 0.0
        self._home_z = 0.0
        self._hold_xy = (NAN, NAN)

    def measure(self, t: float, pos, vel) -> None:
        """A FOLLOW_TARGET, already in local NED (the receiver's time)."""
        self.estimator.measure(t, pos, vel, self.params["FLW_TGT_RS"])

    def activate(self, pos, yaw: float, home_z: float) -> None:
        self._filtered = None
        self._course = 0.0
        self._angle, self._angle_rate = 0.0, 0.0       # the orbit generator starts north
        self._yaw = yaw
        self._home_z = home_z
        self._hold_xy = (pos[0], pos[1])

    def _filter(self) -> tuple[list, list]:
        est = self.estimator
        if self._filtered is None:
            self._filtered = (list(est.pos), list(est.vel))
            return self._filtered
        p, v = self._filtered
        w, z, dt = FILTER_OMEGA, FILTER_ZETA, self.dt
        for i in range(3):
            a = w * w * (est.pos[i] - p[i]) + 2 * z * w * (est.vel[i] - v[i])
            v[i] += a * dt
            p[i] += v[i] * dt
        return p, v

    def _slew_angle(self, goal: float, distance: float) -> None:
        max_rate = self.params["FLW_TGT_MAX_VEL"] / max(distance, 1e-3)
        max_acc = ORBIT_ACC / max(distance, 1e-3)
        # unwrap the goal to the nearest turn from the present angle
        goal = self._angle + (goal - self._angle + math.pi) % (2 * math.pi) - math.pi
        error = goal - self._angle
        # the rate that still stops at the goal, within the rate and acceleration limits
        wanted = math.copysign(min(max_rate, math.sqrt(2 * max_acc * abs(error))), error)
        step = max_acc * self.dt
        self._angle_rate += min(max(wanted - self._angle_rate, -step), step)
        self._angle += self._angle_rate * self.dt

    def update(self, pos, t: float) -> Setpoint:
        est = self.estimator
        est.update(t)
        p = self.params
        if pos[2] > self._home_z - SAFETY_ALT_M:           # below 1 m above home: climb
            return Setpoint(position=(NAN, NAN, NAN), velocity=(0.0, 0.0, -EMERGENCY_ASCENT_M_S),
                            yaw=self._yaw)
        if not est.valid:
            return Setpoint(position=(NAN, NAN, NAN), velocity=(0.0, 0.0, 0.0), yaw=self._yaw)
        tp, tv = self._filter()
        speed = math.hypot(tv[0], tv[1])
        if speed >= COURSE_MIN_SPEED and math.hypot(est.vel[0], est.vel[1]) >= COURSE_MIN_SPEED:
            self._course = math.atan2(tv[1], tv[0])
        distance = p["FLW_TGT_DST"]
        follow = math.radians(p["FLW_TGT_FA"])
        follow = (follow + math.pi) % (2 * math.pi) - math.pi
        self._slew_angle(self._course + follow, distance)
        c, s = math.cos(self._angle), math.sin(self._angle)
        want = (tp[0] + distance * c, tp[1] + distance * s)
        height = p["FLW_TGT_HT"]
        z = (tp[2] if int(p["FLW_TGT_ALT_M"]) == 2 else self._home_z) - height
        dn, de = tp[0] - pos[0], tp[1] - pos[1]
        if math.hypot(dn, de) > MIN_YAW_DISTANCE_M:
            self._yaw = math.atan2(de, dn)
        if abs(z - pos[2]) < ALT_ACCEPTANCE_M:
            self._hold_xy = (pos[0], pos[1])
            tangential = (-s * self._angle_rate * distance, c * self._angle_rate * distance)
            return Setpoint(position=(*want, z),
                            velocity=(tangential[0] + tv[0], tangential[1] + tv[1],
                                      tv[2] if int(p["FLW_TGT_ALT_M"]) == 2 else 0.0),
                            yaw=self._yaw)
        return Setpoint(position=(*self._hold_xy, z), velocity=(0.0, 0.0, 0.0), yaw=self._yaw)
