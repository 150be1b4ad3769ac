"""PX4-style cascade: position P -> velocity PID -> acceleration -> thrust vector + yaw ->
quaternion attitude P -> body-rate PID (the allocator then mixes to rotors).

Follows PX4's mc_pos_control (PositionControl.cpp), mc_att_control (AttitudeControl.cpp)
and mc_rate_control (RateControl.cpp), with their parameters by PX4 name. Plain floats:
these loops run at 50-250 Hz per vehicle and numpy's call overhead would dominate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from froshe_flight.frames import G_M_S2, quat_conj, quat_mul
from froshe_flight.params import Params

NAN = float("nan")
_DEG = math.pi / 180.0


@dataclass
class Setpoint:
    """A trajectory setpoint in local NED; NaN components are not controlled (PX4 semantics).

    Position components with a finite value are held with P control and the velocity is a
    feed-forward; without position, velocity is the setpoint. Acceleration is feed-forward.
    """
    position: tuple[float, float, float] = (NAN, NAN, NAN)
    velocity: tuple[float, float, float] = (NAN, NAN, NAN)
    acceleration: tuple[float, float, float] = (NAN, NAN, NAN)
    yaw: float = NAN
    yaw_rate: float = NAN

    def is_valid(self) -> bool:
        """Each axis needs a position or a velocity; nothing may be infinite."""
        values = (*self.position, *self.velocity, *self.acceleration, self.yaw, self.yaw_rate)
        if any(math.isinf(v) for v in values):
            return False
        return all(not (math.isnan(p) and math.isnan(v))
                   for p, v in zip(self.position, self.velocity))


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _lpf_alpha(cutoff_hz: float, dt: float) -> float:
    rc = 1.0 / (2 * math.pi * cutoff_hz)
    return dt / (dt + rc)


class PositionController:
    """Position/velocity loops; output: attitude setpoint quaternion and collective thrust."""

    def __init__(self, params: Params, dt: float):
        self.params = params
        self.dt = dt
        self._veld_alpha = _lpf_alpha(5.0, dt)          # PX4 MPC_VELD_LP = 5 Hz
        self.reset()

    def reset(self) -> None:
        self.vel_int = [0.0, 0.0, 0.0]
        self.vel_sp = None                # smoothed position-feedback part of the velocity sp
        self.vel_sp_total = [0.0, 0.0, 0.0]
        self.vel_dot = [0.0, 0.0, 0.0]
        self._v_prev = None
        self.yaw_sp = 0.0

    def update(self, sp: Setpoint, pos, vel, yaw: float, landed: bool):
        """Returns (q_sp, collective thrust in [0, 1], yaw-rate feed-forward)."""
        pr, dt = self.params, self.dt
        hover = pr["MPC_THR_HOVER"]
        # velocity setpoint = feed-forward + P on position error (PX4's per-axis semantics).
        # The P part approaches on a profile that can stop at MPC_ACC_HOR and is slewed at the
        # acceleration limits (PX4's position smoothing); feed-forwards pass through untouched.
        ff = [0.0 if math.isnan(x) else x for x in sp.velocity]
        fb = [0.0, 0.0, 0.0]
        for i, kp in ((0, pr["MPC_XY_P"]), (1, pr["MPC_XY_P"]), (2, pr["MPC_Z_P"])):
            p = sp.position[i]
            if not math.isnan(p):
                fb[i] = kp * (p - pos[i])
        dist = math.hypot(fb[0], fb[1]) / pr["MPC_XY_P"] if pr["MPC_XY_P"] > 0 else 0.0
        v_max = min(pr["MPC_XY_VEL_MAX"], math.sqrt(2.0 * pr["MPC_ACC_HOR"] * dist))
        vxy = math.hypot(fb[0], fb[1])
        if vxy > v_max:
            fb[0] *= v_max / vxy
            fb[1] *= v_max / vxy
        if self.vel_sp is None:                          # start from the current motion
            self.vel_sp = [vel[0] - ff[0], vel[1] - ff[1], vel[2] - ff[2]]
        prev = self.vel_sp
        dvx, dvy = fb[0] - prev[0], fb[1] - prev[1]
        dmax = pr["MPC_ACC_HOR"] * dt
        dn = math.hypot(dvx, dvy)
        if dn > dmax:
            dvx, dvy = dvx * dmax / dn, dvy * dmax / dn
        dvz = _clip(fb[2] - prev[2], -pr["MPC_ACC_UP_MAX"] * dt, pr["MPC_ACC_DOWN_MAX"] * dt)
        self.vel_sp = fb = [prev[0] + dvx, prev[1] + dvy, prev[2] + dvz]
        slew_acc = (dvx / dt, dvy / dt, dvz / dt)       # feed-forward of the smoothed part
        v_sp = [ff[0] + fb[0], ff[1] + fb[1], ff[2] + fb[2]]
        vxy = math.hypot(v_sp[0], v_sp[1])
        if vxy > pr["MPC_XY_VEL_MAX"]:
            v_sp[0] *= pr["MPC_XY_VEL_MAX"] / vxy
            v_sp[1] *= pr["MPC_XY_VEL_MAX"] / vxy
        v_sp[2] = _clip(v_sp[2], -pr["MPC_Z_VEL_MAX_UP"], pr["MPC_Z_VEL_MAX_DN"])
        self.vel_sp_total = v_sp

        # velocity PID -> acceleration setpoint (derivative on the filtered measurement)
        if self._v_prev is not None:
            a = self._veld_alpha
            for i in range(3):
                self.vel_dot[i] += a * ((vel[i] - self._v_prev[i]) / dt - self.vel_dot[i])
        self._v_prev = tuple(vel)
        gains = ((pr["MPC_XY_VEL_P_ACC"], pr["MPC_XY_VEL_I_ACC"], pr["MPC_XY_VEL_D_ACC"]),) * 2 + \
                ((pr["MPC_Z_VEL_P_ACC"], pr["MPC_Z_VEL_I_ACC"], pr["MPC_Z_VEL_D_ACC"]),)
        acc = [0.0, 0.0, 0.0]
        for i, (kp, ki, kd) in enumerate(gains):
            err = v_sp[i] - vel[i]
            if not landed:
                lim = 3.0 if i < 2 else G_M_S2 * 0.5
                self.vel_int[i] = _clip(self.vel_int[i] + ki * err * dt, -lim, lim)
            ff = sp.acceleration[i]
            acc[i] = (kp * err + self.vel_int[i] - kd * self.vel_dot[i] + slew_acc[i]
                      + (0.0 if math.isnan(ff) else ff))

        # acceleration -> thrust vector (PX4 _accelerationControl), tilt limited
        bz = [-acc[0], -acc[1], G_M_S2]
        n = math.sqrt(bz[0] ** 2 + bz[1] ** 2 + bz[2] ** 2)
        bz = [bz[0] / n, bz[1] / n, bz[2] / n]
        tilt_max = math.radians(pr["MPC_TILTMAX_AIR"])
        tilt = math.acos(_clip(bz[2], -1.0, 1.0))
        if tilt > tilt_max:
            h = math.hypot(bz[0], bz[1])
            s = math.sin(tilt_max) / h
            bz = [bz[0] * s, bz[1] * s, math.cos(tilt_max)]
        thrust = (hover - acc[2] * hover / G_M_S2) / bz[2]
        thrust = _clip(thrust, pr["MPC_THR_MIN"] if not landed else 0.0, pr["MPC_THR_MAX"])
        if not math.isnan(sp.yaw):
            self.yaw_sp = sp.yaw
        elif not math.isnan(sp.yaw_rate):
            self.yaw_sp += sp.yaw_rate * dt
        else:
            pass                                           # keep the last yaw setpoint
        yaw_rate_ff = 0.0 if math.isnan(sp.yaw_rate) else sp.yaw_rate
        return attitude_from_thrust_dir(bz, self.yaw_sp), thrust, yaw_rate_ff


def attitude_from_thrust_dir(bz, yaw: float):
    """Quaternion whose body z axis (NED) is `bz` with heading `yaw` (PX4 bodyzToAttitude)."""
    yc = (-math.sin(yaw), math.cos(yaw), 0.0)
    bx = (yc[1] * bz[2] - yc[2] * bz[1], yc[2] * bz[0] - yc[0] * bz[2], yc[0] * bz[1] - yc[1] * bz[0])
    n = math.sqrt(bx[0] ** 2 + bx[1] ** 2 + bx[2] ** 2)
    bx = (bx[0] / n, bx[1] / n, bx[2] / n)
    by = (bz[1] * bx[2] - bz[2] * bx[1], bz[2] * bx[0] - bz[0] * bx[2], bz[0] * bx[1] - bz[1] * bx[0])
    return quat_from_dcm(((bx[0], by[0], bz[0]), (bx[1], by[1], bz[1]), (bx[2], by[2], bz[2])))


def quat_from_dcm(r):
    tr = r[0][0] + r[1][1] + r[2][2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return (0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s)
    if r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = math.sqrt(1.0 + r[0][0] - r[1][1] - r[2][2]) * 2
        return ((r[2][1] - r[1][2]) / s, 0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s)
    if r[1][1] > r[2][2]:
        s = math.sqrt(1.0 + r[1][1] - r[0][0] - r[2][2]) * 2
        return ((r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s)
    s = math.sqrt(1.0 + r[2][2] - r[0][0] - r[1][1]) * 2
    return ((r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s)


def _quat_between(a, b):
    """Shortest rotation taking unit vector a to unit vector b."""
    cx, cy, cz = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    if d < -0.99999:
        return (0.0, 1.0, 0.0, 0.0)
    w = d + math.sqrt(d * d + cx * cx + cy * cy + cz * cz)
    n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
    return (w / n, cx / n, cy / n, cz / n)


class AttitudeController:
    """Quaternion attitude P control with yaw de-prioritised (PX4 AttitudeControl::update)."""

    def __init__(self, params: Params):
        self.params = params

    def update(self, q, q_sp, yaw_rate_ff: float = 0.0):
        pr = self.params
        ez, ezd = _body_z(q), _body_z(q_sp)
        q_red = quat_mul(_quat_between(ez, ezd), q)          # tilt-only setpoint
        q_mix = quat_mul(quat_conj(q_red), q_sp)              # remaining rotation: yaw only
        mw, mz = (q_mix[0], q_mix[3]) if q_mix[0] >= 0 else (-q_mix[0], -q_mix[3])
        w = pr["MC_YAW_WEIGHT"]
        mw = 1.0 if mw > 1.0 else mw
        mz = -1.0 if mz < -1.0 else 1.0 if mz > 1.0 else mz
        cw, sz = math.cos(w * math.acos(mw)), math.sin(w * math.asin(mz))
        rw, rx, ry, rz = q_red                                # q_red (x) (cw, 0, 0, sz)
        qd = (rw * cw - rz * sz, rx * cw + ry * sz, ry * cw - rx * sz, rz * cw + rw * sz)
        qe = quat_mul(quat_conj(q), qd)
        s = 2.0 if qe[0] >= 0 else -2.0
        # yaw-rate feed-forward about the NED down axis, expressed in the body frame (= ez)
        r0 = s * qe[1] * pr["MC_ROLL_P"] + ez[0] * yaw_rate_ff
        r1 = s * qe[2] * pr["MC_PITCH_P"] + ez[1] * yaw_rate_ff
        r2 = s * qe[3] * pr["MC_YAW_P"] + ez[2] * yaw_rate_ff
        m0 = pr["MC_ROLLRATE_MAX"] * _DEG
        m1 = pr["MC_PITCHRATE_MAX"] * _DEG
        m2 = pr["MC_YAWRATE_MAX"] * _DEG
        return [-m0 if r0 < -m0 else m0 if r0 > m0 else r0,
                -m1 if r1 < -m1 else m1 if r1 > m1 else r1,
                -m2 if r2 < -m2 else m2 if r2 > m2 else r2]


def _body_z(q):
    """Third column of the body->NED rotation: the body z axis in NED."""
    w, x, y, z = q
    return (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))


class RateController:
    """Body-rate PID with PX4's integrator shaping; output normalised torque in [-1, 1]."""

    def __init__(self, params: Params, dt: float):
        self.params = params
        self.dt = dt
        self._alpha = _lpf_alpha(30.0, dt)           # PX4 IMU_DGYRO_CUTOFF = 30 Hz
        self.reset()

    def reset(self) -> None:
        self.integral = [0.0, 0.0, 0.0]
        self.rate_dot = [0.0, 0.0, 0.0]
        self._prev = None

    _AXES = (("MC_ROLLRATE_P", "MC_ROLLRATE_I", "MC_ROLLRATE_D", "MC_RR_INT_LIM"),
             ("MC_PITCHRATE_P", "MC_PITCHRATE_I", "MC_PITCHRATE_D", "MC_PR_INT_LIM"),
             ("MC_YAWRATE_P", "MC_YAWRATE_I", "MC_YAWRATE_D", "MC_YR_INT_LIM"))
    _I_SHRINK = 1.0 / math.radians(400.0)

    def update(self, rates_sp, rates, landed: bool):
        pr, dt = self.params, self.dt
        prev, rd, integ = self._prev, self.rate_dot, self.integral
        a = self._alpha
        out = [0.0, 0.0, 0.0]
        for i in range(3):
            kp, ki, kd, lim = self._AXES[i]
            rate = rates[i]
            if prev is not None:
                rd[i] += a * ((rate - prev[i]) / dt - rd[i])
            err = rates_sp[i] - rate
            if not landed:
                shrink = err * self._I_SHRINK
                shrink = 1.0 - shrink * shrink
                x = integ[i] + (shrink if shrink > 0.0 else 0.0) * pr[ki] * err * dt
                lim = pr[lim]
                integ[i] = -lim if x < -lim else lim if x > lim else x
            x = pr[kp] * err + integ[i] - pr[kd] * rd[i]
            out[i] = -1.0 if x < -1.0 else 1.0 if x > 1.0 else x
        self._prev = rates
        return out
