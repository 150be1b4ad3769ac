"""PX4 mc_pos_control (PositionControl.cpp, ControlMath.cpp): position P -> velocity PID ->
acceleration -> thrust vector + yaw, output as an attitude setpoint and collective thrust.

Setpoints go straight into the P/PID as PX4 flies offboard setpoints: there is no smoothing
here (the auto modes' trajectories come from the navigator). The velocity integrators use
PX4's anti-reset-windup: stop-on-saturation vertically, tracking ARW horizontally, and the
thrust vector keeps MPC_THR_XY_MARG of horizontal authority when vertical thrust saturates.
The hover thrust is MPC_THR_HOVER until the hover thrust estimator's estimate replaces it.

Parameters by PX4 name. Plain floats: this loop runs on every estimator output per vehicle
and numpy's call overhead would dominate.
"""
from __future__ import annotations

import math

from froshe_flight.frames import G_M_S2
from froshe_flight.px4.control.mathlib import clip, lpf_alpha
from froshe_flight.px4.params import Params
from froshe_flight.px4.topics import Setpoint


class PositionController:
    """Position/velocity loops; output: attitude setpoint quaternion and collective thrust."""

    def __init__(self, params: Params, dt: float):
        self.params = params
        self.dt = dt
        self.hover_thrust = params["MPC_THR_HOVER"]    # until the estimator's replaces it
        self.reset()

    def reset(self) -> None:
        self.vel_int = [0.0, 0.0, 0.0]
        self.vel_sp_total = [0.0, 0.0, 0.0]
        self.acc_sp = [0.0, 0.0, 0.0]
        self.thr_sp = [0.0, 0.0, 0.0]              # thrust vector, NED, normalised
        self.vel_dot = [0.0, 0.0, 0.0]
        self._v_prev = None
        self.yaw_sp = 0.0

    def update_hover_thrust(self, hover: float) -> None:
        """Take a new hover thrust, moving the vertical integrator so that the thrust output
        does not jump (PX4 PositionControl::updateHoverThrust)."""
        prev, self.hover_thrust = self.hover_thrust, hover
        a = self.acc_sp[2]
        self.vel_int[2] += (a - G_M_S2) * prev / hover + G_M_S2 - a

    def update(self, sp: Setpoint, pos, vel, yaw: float, landed: bool):
        """Returns (q_sp, collective thrust in [0, 1], yaw-rate feed-forward)."""
        pr, dt = self.params, self.dt
        hover = self.hover_thrust
        # --- position P: velocity setpoint = feed-forward + P on the position error
        p_part = [0.0, 0.0, 0.0]
        v_sp = [0.0, 0.0, 0.0]
        for i, kp in ((0, pr["MPC_XY_P"]), (1, pr["MPC_XY_P"]), (2, pr["MPC_Z_P"])):
            ff = sp.velocity[i]
            p = sp.position[i]
            if not math.isnan(p):
                p_part[i] = kp * (p - pos[i])
            v_sp[i] = (0.0 if math.isnan(ff) else ff) + p_part[i]
        v_sp[0], v_sp[1] = constrain_xy((p_part[0], p_part[1]),
                                        (v_sp[0] - p_part[0], v_sp[1] - p_part[1]),
                                        pr["MPC_XY_VEL_MAX"])
        v_sp[2] = clip(v_sp[2], -pr["MPC_Z_VEL_MAX_UP"], pr["MPC_Z_VEL_MAX_DN"])
        self.vel_sp_total = v_sp

        # --- velocity PID -> acceleration setpoint (D on the filtered velocity derivative)
        if self._v_prev is not None:
            a = lpf_alpha(pr["MPC_VELD_LP"], dt) if pr["MPC_VELD_LP"] > 0 else 1.0
            for i in range(3):
                self.vel_dot[i] += a * ((vel[i] - self._v_prev[i]) / dt - self.vel_dot[i])
        self._v_prev = tuple(vel)
        vi = self.vel_int
        vi[2] = clip(vi[2], -G_M_S2, G_M_S2)
        gains = ((pr["MPC_XY_VEL_P_ACC"], pr["MPC_XY_VEL_I_ACC"], pr["MPC_XY_VEL_D_ACC"]),) * 2 + \
                ((pr["MPC_Z_VEL_P_ACC"], pr["MPC_Z_VEL_I_ACC"], pr["MPC_Z_VEL_D_ACC"]),)
        err = [v_sp[i] - vel[i] for i in range(3)]
        acc = [0.0, 0.0, 0.0]
        for i, (kp, _, kd) in enumerate(gains):
            ff = sp.acceleration[i]
            acc[i] = kp * err[i] + vi[i] - kd * self.vel_dot[i] + (0.0 if math.isnan(ff) else ff)
        self.acc_sp = acc

        # --- acceleration -> thrust vector (PX4 _accelerationControl), tilt limited
        thr_min = max(pr["MPC_THR_MIN"] if not landed else 0.0, 1e-3)
        thr_max = pr["MPC_THR_MAX"]
        bz = limit_tilt(_normalized((-acc[0], -acc[1], G_M_S2)),
                        math.radians(pr["MPC_TILTMAX_AIR"]))
        thrust_ned_z = acc[2] * hover / G_M_S2 - hover
        collective = min(thrust_ned_z / bz[2], -thr_min)
        thr = [bz[0] * collective, bz[1] * collective, bz[2] * collective]

        # vertical anti-windup: stop integrating into a saturated vertical thrust
        if (thr[2] >= -thr_min and err[2] >= 0.0) or (thr[2] <= -thr_max and err[2] <= 0.0):
            err[2] = 0.0
        # vertical priority, keeping MPC_THR_XY_MARG of horizontal thrust
        xy = math.hypot(thr[0], thr[1])
        margin = min(xy, pr["MPC_THR_XY_MARG"])
        thr[2] = max(thr[2], -math.sqrt(max(thr_max * thr_max - margin * margin, 0.0)))
        xy_max_sq = thr_max * thr_max - thr[2] * thr[2]
        xy_max = math.sqrt(xy_max_sq) if xy_max_sq > 0.0 else 0.0
        if xy > xy_max:
            thr[0] *= xy_max / xy
            thr[1] *= xy_max / xy
        self.thr_sp = thr
        # horizontal tracking anti-reset-windup (Rundqwist 1990): the integrator is driven by
        # the part of the acceleration setpoint the saturated thrust could not produce
        scale = G_M_S2 / hover
        prod = (thr[0] * scale, thr[1] * scale)
        if acc[0] * acc[0] + acc[1] * acc[1] > prod[0] * prod[0] + prod[1] * prod[1]:
            arw = 2.0 / gains[0][0]
            err[0] -= arw * (acc[0] - prod[0])
            err[1] -= arw * (acc[1] - prod[1])
        if not landed:
            for i, (_, ki, _) in enumerate(gains):
                x = vi[i] + err[i] * ki * dt
                if math.isfinite(x):
                    vi[i] = x

        if not math.isnan(sp.yaw):
            self.yaw_sp = sp.yaw
        elif not math.isnan(sp.yaw_rate):
            self.yaw_sp += sp.yaw_rate * dt
        yaw_rate_ff = 0.0 if math.isnan(sp.yaw_rate) else sp.yaw_rate
        t = math.sqrt(thr[0] * thr[0] + thr[1] * thr[1] + thr[2] * thr[2])
        body_z = (-thr[0] / t, -thr[1] / t, -thr[2] / t)
        return attitude_from_thrust_dir(body_z, self.yaw_sp), t, yaw_rate_ff


def _normalized(v):
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (v[0] / n, v[1] / n, v[2] / n)


def limit_tilt(bz, tilt_max: float):
    """Body z axis (NED, unit) tilted no more than `tilt_max` from straight down
    (ControlMath::limitTilt)."""
    if math.acos(clip(bz[2], -1.0, 1.0)) <= tilt_max:
        return bz
    h = math.hypot(bz[0], bz[1])
    rx, ry = (bz[0] / h, bz[1] / h) if h > 1e-7 else (1.0, 0.0)
    s = math.sin(tilt_max)
    return (rx * s, ry * s, math.cos(tilt_max))


def constrain_xy(v0, v1, vmax: float):
    """v0 + v1 limited to `vmax`, giving v0 priority (ControlMath::constrainXY)."""
    sx, sy = v0[0] + v1[0], v0[1] + v1[1]
    if math.hypot(sx, sy) <= vmax:
        return sx, sy
    n0 = math.hypot(v0[0], v0[1])
    if n0 >= vmax or math.hypot(v1[0] - v0[0], v1[1] - v0[1]) < 0.001:
        return v0[0] / n0 * vmax, v0[1] / n0 * vmax
    n1 = math.hypot(v1[0], v1[1])
    if n0 < 0.001:
        return v1[0] / n1 * vmax, v1[1] / n1 * vmax
    u = (v1[0] / n1, v1[1] / n1)                  # |v0 + s u| = vmax, s >= 0
    m = u[0] * v0[0] + u[1] * v0[1]
    c = n0 * n0 - vmax * vmax
    s = -m + math.sqrt(m * m - c)
    return v0[0] + u[0] * s, v0[1] + u[1] * s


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
