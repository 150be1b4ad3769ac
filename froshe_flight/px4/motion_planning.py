"""Jerk-limited trajectories for the autonomous modes, as PX4's motion_planning library plans
them (VelocitySmoothing, PositionSmoothing, TrajMath).

Each axis steers its velocity towards a set-point with a jerk-limited acceleration profile:
jerk +-J for T1, constant acceleration for T2, jerk -+J for T3 (acceleration back to zero),
planned afresh from the axis' own state every cycle. The axes are stretched to the slowest
one's duration so a move stays a straight line. The velocity set-point comes from the
distance left: the fastest speed from which the vehicle can still stop, or take the next
corner, within the acceleration and jerk limits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from froshe_flight.px4.control.mathlib import clip

EPS = 1.1920929e-07            # float32 epsilon: PX4's thresholds are stated in it


def _sign(x: float) -> int:
    return (x > 0) - (x < 0)


class JerkLimitedAxis:
    """One axis of a trajectory: state (j, a, v, x) and the T1/T2/T3 plan to a velocity."""

    def __init__(self, max_jerk: float = 0.0, max_accel: float = 0.0, max_vel: float = 0.0):
        self.max_jerk, self.max_accel, self.max_vel = max_jerk, max_accel, max_vel
        self.reset(0.0, 0.0, 0.0)

    def reset(self, accel: float, vel: float, pos: float) -> None:
        self.j, self.a, self.v, self.x = 0.0, accel, vel, pos
        self._start = (accel, vel, pos)
        self.t1 = self.t2 = self.t3 = 0.0
        self.direction = 0
        self._t = 0.0
        self._vel_sp = 0.0

    def set_state(self, accel: float | None = None, vel: float | None = None,
                  pos: float | None = None) -> None:
        """Overwrite parts of the state (PX4's forceSet*), e.g. after an estimator reset."""
        a0, v0, x0 = self._start
        if accel is not None:
            self.a = a0 = accel
        if vel is not None:
            self.v = v0 = vel
        if pos is not None:
            self.x = x0 = pos
        self._start = (a0, v0, x0)

    @property
    def total_time(self) -> float:
        return self.t1 + self.t2 + self.t3

    # --- planning --------------------------------------------------------------------------
    def plan(self, vel_sp: float) -> None:
        """Shortest jerk-limited profile from the current state to `vel_sp` (clamped)."""
        self._vel_sp = clip(vel_sp, -self.max_vel, self.max_vel)
        self._t = 0.0
        self._start = (self.a, self.v, self.x)
        self.direction = self._direction()
        if self.direction == 0:
            self.t1 = self.t2 = self.t3 = 0.0
            return
        j = self.direction * self.max_jerk
        dv = self._vel_sp - self.v
        self.t1 = self._t1_fastest(self.a, dv, j)
        self.t3 = max(self.a / j + self.t1, 0.0)
        peak = self.a + j * self.t1
        t2 = 0.0
        if abs(peak) > EPS:       # velocity still missing after the two jerk phases, at peak
            missing = dv - self.a * self.t1 - 0.5 * j * self.t1 ** 2 \
                - peak * self.t3 + 0.5 * j * self.t3 ** 2
            t2 = missing / peak
        self.t2 = max(t2, 0.0)

    def plan_for_duration(self, total: float) -> None:
        """Re-plan the same velocity change to last `total` seconds (time synchronisation)."""
        if self.direction == 0:
            return
        j = self.direction * self.max_jerk
        a0, dv = self.a, self._vel_sp - self.v
        # T3 = a0/j + T1 and T2 = total - T1 - T3 turn the velocity change into a quadratic in T1
        qa, qb = -j, j * total - a0
        disc = total * total * j * j + 2.0 * total * a0 * j - a0 * a0 - 4.0 * j * dv
        t1 = 0.0
        if disc >= 0.0:
            r = math.sqrt(disc)
            for cand in (max((-qb + r) / (2.0 * qa), 0.0), max((-qb - r) / (2.0 * qa), 0.0)):
                t3 = a0 / j + cand
                if t3 >= 0.0 and cand + t3 <= total:
                    t1 = cand
                    break
        self.t1 = self._limit_t1(a0, j, t1)
        self.t3 = max(a0 / j + self.t1, 0.0)
        self.t2 = max(total - self.t1 - self.t3, 0.0)

    def _direction(self) -> int:
        """Sign of the jerk that starts the move: towards the set-point from the velocity the
        axis would settle at if its acceleration were cancelled at full jerk now."""
        settle_v = self.v
        if abs(self.a) > EPS:
            settle_v = self.v + 0.5 * self.a * abs(self.a) / self.max_jerk
        d = _sign(self._vel_sp - settle_v)
        return d if d != 0 else _sign(self.a)

    def _t1_fastest(self, a0: float, dv: float, j: float) -> float:
        disc = 2.0 * a0 * a0 + 4.0 * j * dv
        if disc < 0.0:
            return 0.0
        r = 0.5 * math.sqrt(disc)
        t1 = 0.0
        for cand in ((-a0 + r) / j, (-a0 - r) / j):
            if cand >= 0.0 and a0 / j + cand >= 0.0:
                t1 = cand
                break
        return max(self._limit_t1(a0, j, t1), 0.0)

    def _limit_t1(self, a0: float, j: float, t1: float) -> float:
        """Shorten the jerk phase so the acceleration stops at +-max_accel."""
        peak = a0 + j * t1
        if peak > self.max_accel:
            return (self.max_accel - a0) / j
        if peak < -self.max_accel:
            return (-self.max_accel - a0) / j
        return t1

    # --- integration ---------------------------------------------------------------------
    def advance(self, dt: float, time_stretch: float = 1.0) -> None:
        """Move `dt * time_stretch` along the plan made by the last plan() call."""
        self._t += dt * time_stretch
        left = self._t
        a, v, x = self._start
        jerk = self.direction * self.max_jerk
        t = min(left, self.t1)
        a, v, x = _poly(jerk, a, v, x, t)
        left -= t
        for duration, jerk_phase in ((self.t2, 0.0), (self.t3, -jerk)):
            if left <= 0.0:
                break
            t = min(left, duration)
            a, v, x = _poly(jerk_phase, a, v, x, t)
            jerk = jerk_phase
            left -= t
        if left > 0.0:                                     # the set-point is reached: coast
            a, jerk = 0.0, 0.0
            x += v * left
        self.j, self.a, self.v, self.x = jerk, a, v, x


def _poly(j: float, a: float, v: float, x: float, t: float):
    return (a + j * t, v + a * t + 0.5 * j * t * t,
            x + v * t + 0.5 * a * t * t + j * t * t * t / 6.0)


def synchronise(axes) -> None:
    """Stretch every axis that would finish early to the slowest axis' duration."""
    longest = max(axes, key=lambda ax: ax.total_time)
    total = longest.total_time
    if total > EPS:
        for ax in axes:
            if ax is not longest and ax.total_time < total:
                ax.plan_for_duration(total)


# --- speed limits from distance and corners (PX4 TrajMath / TrajectoryConstraints) -------
def max_speed_from_distance(jerk: float, accel: float, distance: float, final_speed: float) -> float:
    """Fastest speed that still slows to `final_speed` within `distance` at `accel`, allowing
    2 accel / jerk for the acceleration to swing from +accel to -accel."""
    b = 4.0 * accel * accel / jerk
    c = -2.0 * accel * distance - final_speed * final_speed
    return 0.5 * (-b + math.sqrt(b * b - 4.0 * c))


def corner_speed(alpha: float, accel: float, radius: float) -> float:
    """Speed on the arc tangent to both legs of a corner of opening `alpha` (rad), whose
    tangent points lie `radius` from the corner, at lateral acceleration `accel`."""
    return math.sqrt(accel * radius * math.tan(alpha / 2.0))


def rest_to_rest_time(distance: float, jerk: float, accel: float, speed: float) -> float:
    """Minimum time of a jerk-limited move over `distance` starting and ending at rest
    (closed form: symmetric acceleration and braking phases, cruise if `speed` is reached)."""
    if distance <= 0.0:
        return 0.0

    def phase(v):                      # (time, distance) to reach v from rest
        t = v / accel + accel / jerk if v >= accel * accel / jerk else 2.0 * math.sqrt(v / jerk)
        return t, 0.5 * v * t

    k = accel * accel / jerk
    peak = 0.5 * (-k + math.sqrt(k * k + 4.0 * accel * distance))
    if peak < k:                                       # the acceleration never reaches accel
        peak = (0.5 * distance * math.sqrt(jerk)) ** (2.0 / 3.0)
    peak = min(peak, speed)
    t, d = phase(peak)
    return 2.0 * t + (distance - 2.0 * d) / peak


@dataclass
class Limits:
    """What the generator may do (PX4 names: MPC_JERK_AUTO, MPC_ACC_HOR, MPC_XY_VEL_MAX,
    the mode's cruise speed, NAV_ACC_RAD, NAV_MC_ALT_RAD, MPC_XY_TRAJ_P, MPC_XY_ERR_MAX,
    MPC_Z_ERR_MAX); the vertical axis' limits are set per cycle by the mode."""
    jerk: float
    accel_xy: float
    vel_xy: float
    cruise: float
    acceptance_m: float
    alt_acceptance_m: float
    corner_gain: float
    max_error_xy: float
    max_error_z: float


@dataclass
class TrajectorySetpoint:
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    acceleration: tuple[float, float, float]
    jerk: tuple[float, float, float]
    unsmoothed_velocity: tuple[float, float, float]


def _clamp_norm(vec: list, norm: float, index: slice, accuracy: float = 0.5) -> None:
    """Scale `vec` so the part `index` has at most `norm`; below `accuracy` only that part."""
    part = math.sqrt(sum(c * c for c in vec[index]))
    scale = norm / part if part > EPS else 1.0
    if scale < 1.0:
        idx = range(3)[index] if norm < accuracy and part < accuracy else range(3)
        for i in idx:
            vec[i] *= scale


class PositionSmoothing:
    """Smooth 3-D trajectory through a waypoint triplet (previous, target, next)."""

    def __init__(self, limits: Limits):
        self.limits = limits
        self.axes = [JerkLimitedAxis() for _ in range(3)]
        self._xy_speed_prev = 0.0
        self.set_limits(limits)

    def set_limits(self, limits: Limits) -> None:
        self.limits = limits
        for ax in self.axes:
            ax.max_jerk = limits.jerk
        for ax in self.axes[:2]:
            ax.max_accel, ax.max_vel = limits.accel_xy, limits.vel_xy

    def set_vertical(self, accel: float, vel: float) -> None:
        self.axes[2].max_accel, self.axes[2].max_vel = accel, vel

    def reset(self, accel, vel, pos) -> None:
        for ax, a, v, x in zip(self.axes, accel, vel, pos):
            ax.reset(a, v, x)

    @property
    def position(self):
        return tuple(ax.x for ax in self.axes)

    @property
    def velocity(self):
        return tuple(ax.v for ax in self.axes)

    @property
    def acceleration(self):
        return tuple(ax.a for ax in self.axes)

    # --- speed limits ----------------------------------------------------------------------
    def max_xy_speed(self, waypoints) -> float:
        """Cruise, or slower: stop at the end of the triplet, take its corner at the arc
        speed (MPC_XY_TRAJ_P * MPC_ACC_HOR lateral, NAV_ACC_RAD radius), both reachable
        from here within the acceleration and jerk limits."""
        pts = [self.position, waypoints[1], waypoints[2]]
        speed = 0.0
        for i in (1, 0):            # from the last leg back to here
            speed = self._start_speed(pts[i], pts[i + 1], pts[min(i + 2, 2)], speed)
        return speed

    def _start_speed(self, start, target, nxt, exit_speed: float) -> float:
        lim = self.limits
        tn = math.hypot(target[0] - nxt[0], target[1] - nxt[1])
        at_target = 0.0
        if tn > 0.001 and tn >= lim.acceptance_m:
            alpha = _angle_xy((target[0] - start[0], target[1] - start[1]),
                              (target[0] - nxt[0], target[1] - nxt[1]))
            alpha = clip(alpha, 0.0, math.pi - EPS)
            turn = corner_speed(alpha, lim.corner_gain * lim.accel_xy, lim.acceptance_m)
            at_target = min(turn, exit_speed, lim.cruise)
        d = math.hypot(start[0] - target[0], start[1] - target[1])
        return min(lim.cruise, max_speed_from_distance(lim.jerk, lim.accel_xy, d, at_target))

    def max_z_speed(self, waypoints) -> float:
        z = self.axes[2]
        start, target, nxt = self.position, waypoints[1], waypoints[2]
        arrive = 0.0
        if abs(target[2] - nxt[2]) > 0.001:         # the climb goes on past the target
            h1 = math.hypot(target[0] - start[0], target[1] - start[1])
            h2 = math.hypot(nxt[0] - target[0], nxt[1] - target[1])
            alpha = _angle_xy((h1, target[2] - start[2]), (-h2, target[2] - nxt[2]))
            alpha = clip(alpha, 0.0, math.pi - EPS)
            arrive = min(corner_speed(alpha, z.max_accel, self.limits.alt_acceptance_m), z.max_vel)
        d = abs(target[2] - start[2])
        return min(z.max_vel, max_speed_from_distance(z.max_jerk, z.max_accel, d, arrive))

    # --- the per-cycle update ---------------------------------------------------------------
    def _turning(self, target) -> bool:
        vx, vy = self.axes[0].v, self.axes[1].v
        px, py = self.axes[0].x, self.axes[1].x
        tx, ty = target[0] - px, target[1] - py
        v, d = math.hypot(vx, vy), math.hypot(tx, ty)
        cos_align = (vx * tx + vy * ty) / (v * d) if v > EPS and d > EPS else 0.0
        return v > 0.2 and cos_align < 0.98 and d > self.limits.acceptance_m

    def _crossing_point(self, waypoints):
        """Where to aim while turning: the point L1 = max(NAV_ACC_RAD, 5 m) ahead on the leg."""
        prev, target = waypoints[0], waypoints[1]
        if not self._turning(target):
            return target
        p = self.position
        leg = [target[i] - prev[i] for i in range(3)]
        length = math.sqrt(sum(c * c for c in leg))
        u = [c / length for c in leg] if length > EPS else [0.0, 0.0, 0.0]
        along = sum((p[i] - prev[i]) * u[i] for i in range(3))
        if along >= length:
            return target
        closest = [prev[i] + u[i] * along for i in range(3)]
        cross = math.sqrt(sum((closest[i] - p[i]) ** 2 for i in range(3)))
        l1 = max(self.limits.acceptance_m, 5.0)
        ahead = math.sqrt(l1 * l1 - cross * cross) if l1 > cross else 0.0
        return tuple(closest[i] + ahead * u[i] for i in range(3))

    def velocity_setpoint(self, waypoints, feedforward, single: bool) -> list:
        target = waypoints[1]
        xy_ok = math.isfinite(target[0]) and math.isfinite(target[1])
        z_ok = math.isfinite(target[2])
        out = list(feedforward)
        add = [math.nan] * 3
        p = self.position
        if xy_ok:
            aim = target if single else self._crossing_point(waypoints)
            xy = self.max_xy_speed(waypoints)
            if not single and self._turning(target):
                xy = min(self._xy_speed_prev, xy)           # hold the speed through a turn
            else:
                self._xy_speed_prev = xy
            if z_ok:
                d = [aim[i] - p[i] for i in range(3)]
                n = math.sqrt(sum(c * c for c in d))
                zs = self.max_z_speed(waypoints)
                u = [c / n for c in d] if n > EPS else [0.0, 0.0, 0.0]
                add = [c * math.hypot(xy, zs) for c in u]
                _clamp_norm(add, xy, slice(0, 2))
                _clamp_norm(add, zs, slice(2, 3))
            else:
                d = [aim[0] - p[0], aim[1] - p[1]]
                n = math.hypot(*d)
                add[:2] = [c / n * xy for c in d] if n > EPS else [0.0, 0.0]
        elif z_ok:
            add[2] = _sign(target[2] - p[2]) * self.max_z_speed(waypoints)
        for i in range(3):
            if math.isfinite(add[i]):
                out[i] = out[i] + add[i] if math.isfinite(out[i]) else add[i]
        return out

    def update(self, position, waypoints, feedforward=(math.nan,) * 3, dt: float = 0.02,
               stop: bool = False, single: bool = False) -> TrajectorySetpoint:
        """One cycle: a velocity set-point towards the triplet (zero if `stop`), then every
        axis moves dt along its jerk-limited plan to it, slowed while the vehicle lags."""
        vel_sp = [0.0, 0.0, 0.0] if stop else self.velocity_setpoint(waypoints, feedforward, single)
        unsmoothed = tuple(vel_sp)
        if not all(math.isfinite(c) for c in vel_sp):
            return self._setpoint(unsmoothed)
        lim, ax = self.limits, self.axes
        ex, ey = ax[0].x - position[0], ax[1].x - position[1]
        stretch_xy = 1.0
        if lim.max_error_xy > EPS and ex * ax[0].v + ey * ax[1].v >= 0.0:
            stretch_xy = 1.0 - clip(math.hypot(ex, ey) / lim.max_error_xy, 0.0, 1.0)
        ez = ax[2].x - position[2] if math.isfinite(position[2]) else 0.0
        stretch_z = 1.0
        if lim.max_error_z > EPS and ez * ax[2].v >= 0.0:
            stretch_z = 1.0 - clip(abs(ez) / lim.max_error_z, 0.0, 1.0)
        for a, v in zip(ax, vel_sp):
            a.plan(v)
        synchronise(ax)
        for a, s in zip(ax, (stretch_xy, stretch_xy, stretch_z)):
            a.advance(dt, s)
        return self._setpoint(unsmoothed)

    def _setpoint(self, unsmoothed) -> TrajectorySetpoint:
        return TrajectorySetpoint(self.position, self.velocity, self.acceleration,
                                  tuple(a.j for a in self.axes), unsmoothed)


def _angle_xy(u, v) -> float:
    nu, nv = math.hypot(*u), math.hypot(*v)
    if nu < EPS or nv < EPS:
        return math.acos(0.0)          # PX4: unit_or_zero gives a zero vector, acos(0)
    return math.acos(clip((u[0] * v[0] + u[1] * v[1]) / (nu * nv), -1.0, 1.0))
