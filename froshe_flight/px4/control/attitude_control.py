"""PX4 mc_att_control (AttitudeControl.cpp): quaternion attitude P control with yaw
de-prioritised; output body-rate setpoints."""
from __future__ import annotations

import math

from froshe_flight.frames import quat_conj, quat_mul
from froshe_flight.px4.params import Params

_DEG = math.pi / 180.0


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
        # PX4 setProportionalGain: the yaw weight scales the yaw error down, so the yaw gain
        # is divided by it to keep MC_YAW_P the gain on the yaw that remains
        yaw_p = pr["MC_YAW_P"] / w if w > 1e-4 else pr["MC_YAW_P"]
        # yaw-rate feed-forward about the NED down axis, expressed in the body frame: the
        # world z axis seen from the body, q.inversed().dcm_z() = the third row of R
        wz = _world_z_in_body(q)
        r0 = s * qe[1] * pr["MC_ROLL_P"] + wz[0] * yaw_rate_ff
        r1 = s * qe[2] * pr["MC_PITCH_P"] + wz[1] * yaw_rate_ff
        r2 = s * qe[3] * yaw_p + wz[2] * yaw_rate_ff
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


def _world_z_in_body(q):
    """Third row of the body->NED rotation: the NED z axis in body coordinates."""
    w, x, y, z = q
    return (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))
