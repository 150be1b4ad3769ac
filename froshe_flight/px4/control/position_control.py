"""PX4 mc_pos_control (PositionControl.cpp, ControlMath.cpp): position P -> velocity PID ->
acceleration -> thrust vector + yaw, output as an attitude setpoint and collective thrust.

Setpoints go straight into the P/PID as PX4 flies offboard setpoints: there is no smoothing
here (the auto modes' trajectories come from the navigator). The velocity integrators use
PX4's anti-reset-windup: stop-on-saturation vertically, tracking ARW horizontally, and the
thrust vector keeps MPC_THR_XY_MARG of horizontal authority when vertical thrust saturates.
The hover thrust is MPC_THR_HOVER until the hover thrust estimator's estimate replaces it.

The law is one kernel per estimator output over preallocated arrays; gains are cached in an
array and re-read when a parameter changes (PX4's parameter_update).
"""
from __future__ import annotations

import math

import numpy as np

from froshe_flight.frames import G_M_S2
from froshe_flight.jit import kernel
from froshe_flight.px4.control.mathlib import clip_k, hypot, lpf_alpha
from froshe_flight.px4.params import Params
from froshe_flight.msg import Setpoint


# the entries of PositionController.gains
_XY_P, _Z_P, _XY_VEL_MAX, _Z_VEL_MAX_UP, _Z_VEL_MAX_DN, _VELD_ALPHA, _XY_VP, _XY_VI, _XY_VD, \
    _Z_VP, _Z_VI, _Z_VD, _THR_MIN, _THR_MAX, _TILT_MAX, _XY_MARG, _TWO = range(17)
# rows of PositionController.state
_VEL_INT, _VEL_SP, _ACC_SP, _THR_SP, _VEL_DOT, _V_PREV = range(6)
_V3 = "UniTuple(float64, 3)"


class PositionController:
    """Position/velocity loops; output: attitude setpoint quaternion and collective thrust."""

    def __init__(self, params: Params, dt: float):
        self.params = params
        self.dt = dt
        self.gains = np.zeros(17)
        self._params_version = None
        self.state = np.zeros((6, 3))
        self.vel_int, self.vel_sp_total, self.acc_sp, self.thr_sp, self.vel_dot, self._v_prev = \
            self.state                                 # views: thr_sp the NED thrust, normalised
        self.scalars = np.zeros(3)                     # hover thrust, yaw setpoint, have v_prev
        self.out = np.zeros(6)                         # q_sp (4), collective thrust, yaw-rate ff
        self.q_sp = self.out[:4]
        self.hover_thrust = params["MPC_THR_HOVER"]    # until the estimator's replaces it
        self.reset()

    @property
    def hover_thrust(self) -> float:
        return float(self.scalars[0])

    @hover_thrust.setter
    def hover_thrust(self, value: float) -> None:
        self.scalars[0] = value

    @property
    def yaw_sp(self) -> float:
        return float(self.scalars[1])

    @yaw_sp.setter
    def yaw_sp(self, value: float) -> None:
        self.scalars[1] = value

    def reset(self) -> None:
        self.state[:] = 0.0
        self.scalars[1:] = 0.0

    def refresh(self) -> None:
        """Re-read the gains after a parameter change (PX4's parameter_update)."""
        pr = self.params
        if pr.version == self._params_version:
            return
        self._params_version = pr.version
        g = self.gains
        g[_XY_P], g[_Z_P] = pr["MPC_XY_P"], pr["MPC_Z_P"]
        g[_XY_VEL_MAX] = pr["MPC_XY_VEL_MAX"]
        g[_Z_VEL_MAX_UP], g[_Z_VEL_MAX_DN] = pr["MPC_Z_VEL_MAX_UP"], pr["MPC_Z_VEL_MAX_DN"]
        g[_VELD_ALPHA] = lpf_alpha(pr["MPC_VELD_LP"], self.dt) if pr["MPC_VELD_LP"] > 0 else 1.0
        g[_XY_VP], g[_XY_VI], g[_XY_VD] = \
            pr["MPC_XY_VEL_P_ACC"], pr["MPC_XY_VEL_I_ACC"], pr["MPC_XY_VEL_D_ACC"]
        g[_Z_VP], g[_Z_VI], g[_Z_VD] = \
            pr["MPC_Z_VEL_P_ACC"], pr["MPC_Z_VEL_I_ACC"], pr["MPC_Z_VEL_D_ACC"]
        g[_THR_MIN], g[_THR_MAX] = pr["MPC_THR_MIN"], pr["MPC_THR_MAX"]
        g[_TILT_MAX] = math.radians(pr["MPC_TILTMAX_AIR"])
        g[_XY_MARG] = pr["MPC_THR_XY_MARG"]
        # the exponent of Python's x ** 2 (C pow) as data: a compiled constant 2 would become
        # x * x, which differs from pow in the last bit for ~0.1 % of inputs
        g[_TWO] = 2.0

    def update_hover_thrust(self, hover: float) -> None:
        """Take a new hover thrust, moving the vertical integrator so that the thrust output
        does not jump (PX4 PositionControl::updateHoverThrust)."""
        hover_thrust_update(self.state, self.scalars, hover)

    def update(self, sp: Setpoint, pos, vel, landed: bool):
        """Returns (q_sp, collective thrust in [0, 1], yaw-rate feed-forward)."""
        self.refresh()
        p, v, a = sp.position, sp.velocity, sp.acceleration
        out = self.out
        position_pid(p[0], p[1], p[2], v[0], v[1], v[2], a[0], a[1], a[2], sp.yaw, sp.yaw_rate,
                     pos[0], pos[1], pos[2], vel[0], vel[1], vel[2], bool(landed), self.dt,
                     self.gains, self.state, self.scalars, out)
        return self.q_sp, float(out[4]), float(out[5])


@kernel("void(float64[:, ::1], float64[::1], float64)")
def hover_thrust_update(state, scalars, hover):
    """PositionControl::updateHoverThrust on the state rows and scalars (hover thrust first)."""
    prev = scalars[0]
    scalars[0] = hover
    a = state[_ACC_SP, 2]
    state[_VEL_INT, 2] += (a - G_M_S2) * prev / hover + G_M_S2 - a


@kernel("float64(float64, float64)")
def _min(a, b):
    """Python's min(a, b), NaN included: a unless b < a."""
    return b if b < a else a


@kernel("float64(float64, float64)")
def _max(a, b):
    """Python's max(a, b): a unless b > a."""
    return b if b > a else a


@kernel(f"{_V3}({_V3})")
def _normalized(v):
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return (v[0] / n, v[1] / n, v[2] / n)


@kernel(f"{_V3}({_V3}, float64)")
def limit_tilt(bz, tilt_max):
    """Body z axis (NED, unit) tilted no more than `tilt_max` from straight down
    (ControlMath::limitTilt)."""
    if math.acos(clip_k(bz[2], -1.0, 1.0)) <= tilt_max:
        return bz
    h = hypot(bz[0], bz[1])
    rx, ry = (bz[0] / h, bz[1] / h) if h > 1e-7 else (1.0, 0.0)
    s = math.sin(tilt_max)
    return (rx * s, ry * s, math.cos(tilt_max))


@kernel("UniTuple(float64, 2)(float64, float64, float64, float64, float64)")
def constrain_xy(v0x, v0y, v1x, v1y, vmax):
    """v0 + v1 limited to `vmax`, giving v0 priority (ControlMath::constrainXY)."""
    sx, sy = v0x + v1x, v0y + v1y
    if hypot(sx, sy) <= vmax:
        return sx, sy
    n0 = hypot(v0x, v0y)
    if n0 >= vmax or hypot(v1x - v0x, v1y - v0y) < 0.001:
        return v0x / n0 * vmax, v0y / n0 * vmax
    n1 = hypot(v1x, v1y)
    if n0 < 0.001:
        return v1x / n1 * vmax, v1y / n1 * vmax
    ux, uy = v1x / n1, v1y / n1                   # |v0 + s u| = vmax, s >= 0
    m = ux * v0x + uy * v0y
    c = n0 * n0 - vmax * vmax
    s = -m + math.sqrt(m * m - c)
    return v0x + ux * s, v0y + uy * s


@kernel("UniTuple(float64, 4)(float64, float64, float64, float64, float64, float64, float64, "
        "float64, float64)")
def quat_from_dcm(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    tr = r00 + r11 + r22
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        return (0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s)
    if r00 > r11 and r00 > r22:
        s = math.sqrt(1.0 + r00 - r11 - r22) * 2
        return ((r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s)
    if r11 > r22:
        s = math.sqrt(1.0 + r11 - r00 - r22) * 2
        return ((r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s)
    s = math.sqrt(1.0 + r22 - r00 - r11) * 2
    return ((r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s)


@kernel(f"UniTuple(float64, 4)({_V3}, float64, float64)")
def attitude_from_thrust_dir(bz, yaw, two):
    """Quaternion whose body z axis (NED) is `bz` with heading `yaw` (PX4 bodyzToAttitude);
    `two` = 2.0, the exponent of the norm's squares (see PositionController.refresh)."""
    yc = (-math.sin(yaw), math.cos(yaw), 0.0)
    bx = (yc[1] * bz[2] - yc[2] * bz[1], yc[2] * bz[0] - yc[0] * bz[2], yc[0] * bz[1] - yc[1] * bz[0])
    n = math.sqrt(bx[0] ** two + bx[1] ** two + bx[2] ** two)
    bx = (bx[0] / n, bx[1] / n, bx[2] / n)
    by = (bz[1] * bx[2] - bz[2] * bx[1], bz[2] * bx[0] - bz[0] * bx[2], bz[0] * bx[1] - bz[1] * bx[0])
    return quat_from_dcm(bx[0], by[0], bz[0], bx[1], by[1], bz[1], bx[2], by[2], bz[2])


@kernel("void(float64, float64, float64, float64, float64, float64, float64, float64, float64, "
        "float64, float64, float64, float64, float64, float64, float64, float64, boolean, "
        "float64, float64[::1], float64[:, ::1], float64[::1], float64[::1])")
def position_pid(px, py, pz, vx, vy, vz, ax, ay, az, sp_yaw, sp_yaw_rate, p0, p1, p2,
                 v0, v1, v2, landed, dt, g, state, scalars, out):
    """One mc_pos_control step for setpoint (position, velocity, acceleration, yaw,
    yaw rate; NaN = not controlled) at estimate (p, v): state rows and scalars updated,
    out = (q_sp, collective thrust, yaw-rate feed-forward)."""
    hover = scalars[0]
    pos_sp = (px, py, pz)
    vel_ff = (vx, vy, vz)
    acc_ff = (ax, ay, az)
    pos = (p0, p1, p2)
    vel = (v0, v1, v2)
    # --- position P: velocity setpoint = feed-forward + P on the position error
    kps = (g[_XY_P], g[_XY_P], g[_Z_P])
    p_part = np.zeros(3)
    v_sp = state[_VEL_SP]
    for i in range(3):
        ff = vel_ff[i]
        p = pos_sp[i]
        if not math.isnan(p):
            p_part[i] = kps[i] * (p - pos[i])
        v_sp[i] = (0.0 if math.isnan(ff) else ff) + p_part[i]
    v_sp[0], v_sp[1] = constrain_xy(p_part[0], p_part[1], v_sp[0] - p_part[0],
                                    v_sp[1] - p_part[1], g[_XY_VEL_MAX])
    v_sp[2] = clip_k(v_sp[2], -g[_Z_VEL_MAX_UP], g[_Z_VEL_MAX_DN])

    # --- velocity PID -> acceleration setpoint (D on the filtered velocity derivative)
    vel_dot, v_prev, vi = state[_VEL_DOT], state[_V_PREV], state[_VEL_INT]
    if scalars[2] != 0.0:
        a = g[_VELD_ALPHA]
        for i in range(3):
            vel_dot[i] += a * ((vel[i] - v_prev[i]) / dt - vel_dot[i])
    for i in range(3):
        v_prev[i] = vel[i]
    scalars[2] = 1.0
    vi[2] = clip_k(vi[2], -G_M_S2, G_M_S2)
    kp = (g[_XY_VP], g[_XY_VP], g[_Z_VP])
    ki = (g[_XY_VI], g[_XY_VI], g[_Z_VI])
    kd = (g[_XY_VD], g[_XY_VD], g[_Z_VD])
    err = np.zeros(3)
    acc = state[_ACC_SP]
    for i in range(3):
        err[i] = v_sp[i] - vel[i]
    for i in range(3):
        ff = acc_ff[i]
        acc[i] = kp[i] * err[i] + vi[i] - kd[i] * vel_dot[i] + (0.0 if math.isnan(ff) else ff)

    # --- acceleration -> thrust vector (PX4 _accelerationControl), tilt limited
    thr_min = _max(g[_THR_MIN] if not landed else 0.0, 1e-3)
    thr_max = g[_THR_MAX]
    bz = limit_tilt(_normalized((-acc[0], -acc[1], G_M_S2)), g[_TILT_MAX])
    thrust_ned_z = acc[2] * hover / G_M_S2 - hover
    collective = _min(thrust_ned_z / bz[2], -thr_min)
    thr = state[_THR_SP]
    thr[0], thr[1], thr[2] = bz[0] * collective, bz[1] * collective, bz[2] * collective

    # vertical anti-windup: stop integrating into a saturated vertical thrust
    if (thr[2] >= -thr_min and err[2] >= 0.0) or (thr[2] <= -thr_max and err[2] <= 0.0):
        err[2] = 0.0
    # vertical priority, keeping MPC_THR_XY_MARG of horizontal thrust
    xy = hypot(thr[0], thr[1])
    margin = _min(xy, g[_XY_MARG])
    thr[2] = _max(thr[2], -math.sqrt(_max(thr_max * thr_max - margin * margin, 0.0)))
    xy_max_sq = thr_max * thr_max - thr[2] * thr[2]
    xy_max = math.sqrt(xy_max_sq) if xy_max_sq > 0.0 else 0.0
    if xy > xy_max:
        thr[0] *= xy_max / xy
        thr[1] *= xy_max / xy
    # horizontal tracking anti-reset-windup (Rundqwist 1990): the integrator is driven by
    # the part of the acceleration setpoint the saturated thrust could not produce
    scale = G_M_S2 / hover
    prod0, prod1 = thr[0] * scale, thr[1] * scale
    if acc[0] * acc[0] + acc[1] * acc[1] > prod0 * prod0 + prod1 * prod1:
        arw = 2.0 / kp[0]
        err[0] -= arw * (acc[0] - prod0)
        err[1] -= arw * (acc[1] - prod1)
    if not landed:
        for i in range(3):
            x = vi[i] + err[i] * ki[i] * dt
            if math.isfinite(x):
                vi[i] = x

    if not math.isnan(sp_yaw):
        scalars[1] = sp_yaw
    elif not math.isnan(sp_yaw_rate):
        scalars[1] += sp_yaw_rate * dt
    out[5] = 0.0 if math.isnan(sp_yaw_rate) else sp_yaw_rate
    t = math.sqrt(thr[0] * thr[0] + thr[1] * thr[1] + thr[2] * thr[2])
    q = attitude_from_thrust_dir((-thr[0] / t, -thr[1] / t, -thr[2] / t), scalars[1], g[_TWO])
    for i in range(4):
        out[i] = q[i]
    out[4] = t
