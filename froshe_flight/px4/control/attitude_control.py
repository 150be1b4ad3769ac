"""PX4 mc_att_control (AttitudeControl.cpp): quaternion attitude P control with yaw
de-prioritised; output body-rate setpoints. The law is a kernel; gains are cached in an array
and re-read when a parameter changes."""
from __future__ import annotations

import math

import numpy as np

from froshe_flight.frames import quat_conj, quat_mul
from froshe_flight.jit import kernel
from froshe_flight.px4.params import Params

_DEG = math.pi / 180.0
_Q = "UniTuple(float64, 4)"
_qmul = kernel(f"{_Q}({_Q}, {_Q})")(quat_mul)
_qconj = kernel(f"{_Q}({_Q})")(quat_conj)
# the rows of AttitudeController.gains
_GAINS = ("MC_YAW_WEIGHT", "MC_YAW_P", "MC_ROLL_P", "MC_PITCH_P", "MC_ROLLRATE_MAX",
          "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")


@kernel(f"{_Q}(UniTuple(float64, 3), UniTuple(float64, 3))")
def _quat_between(a, b):
    """Shortest rotation taking unit vector a to unit vector b."""
    cx, cy, cz = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    d = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    if d < -0.99999:
        return (0.0, 1.0, 0.0, 0.0)
    w = d + math.sqrt(d * d + cx * cx + cy * cy + cz * cz)
    n = math.sqrt(w * w + cx * cx + cy * cy + cz * cz)
    return (w / n, cx / n, cy / n, cz / n)


@kernel("void(float64, float64, float64, float64, float64, float64, float64, float64, float64, "
        "float64[::1], float64[::1])")
def attitude_p(w, x, y, z, sw, sx, sy, sz_, yaw_rate_ff, gains, out):
    """Body-rate setpoint into `out` for attitude q = (w, x, y, z) and setpoint (sw .. sz_);
    gains as _GAINS with the rate limits in rad/s."""
    q = (w, x, y, z)
    q_sp = (sw, sx, sy, sz_)
    ez = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))      # body z, NED
    ezd = (2 * (sx * sz_ + sw * sy), 2 * (sy * sz_ - sw * sx), 1 - 2 * (sx * sx + sy * sy))
    q_red = _qmul(_quat_between(ez, ezd), q)               # tilt-only setpoint
    q_mix = _qmul(_qconj(q_red), q_sp)                     # remaining rotation: yaw only
    if q_mix[0] >= 0:
        mw, mz = q_mix[0], q_mix[3]
    else:
        mw, mz = -q_mix[0], -q_mix[3]
    yw = gains[0]
    mw = 1.0 if mw > 1.0 else mw
    mz = -1.0 if mz < -1.0 else 1.0 if mz > 1.0 else mz
    cw, sz = math.cos(yw * math.acos(mw)), math.sin(yw * math.asin(mz))
    rw, rx, ry, rz = q_red                                 # q_red (x) (cw, 0, 0, sz)
    qd = (rw * cw - rz * sz, rx * cw + ry * sz, ry * cw - rx * sz, rz * cw + rw * sz)
    qe = _qmul(_qconj(q), qd)
    s = 2.0 if qe[0] >= 0 else -2.0
    # PX4 setProportionalGain: the yaw weight scales the yaw error down, so the yaw gain
    # is divided by it to keep MC_YAW_P the gain on the yaw that remains
    yaw_p = gains[1] / yw if yw > 1e-4 else gains[1]
    # yaw-rate feed-forward about the NED down axis, expressed in the body frame: the
    # world z axis seen from the body, q.inversed().dcm_z() = the third row of R
    wz0, wz1, wz2 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    r = (s * qe[1] * gains[2] + wz0 * yaw_rate_ff,
         s * qe[2] * gains[3] + wz1 * yaw_rate_ff,
         s * qe[3] * yaw_p + wz2 * yaw_rate_ff)
    for i in range(3):
        m = gains[4 + i]
        out[i] = -m if r[i] < -m else m if r[i] > m else r[i]


class AttitudeController:
    """Quaternion attitude P control with yaw de-prioritised (PX4 AttitudeControl::update)."""

    def __init__(self, params: Params):
        self.params = params
        self.gains = np.zeros(len(_GAINS))
        self._params_version = None

    def refresh(self) -> None:
        """Re-read the gains after a parameter change (PX4's parameter_update)."""
        pr = self.params
        if pr.version != self._params_version:
            self._params_version = pr.version
            self.gains[:] = [pr[n] for n in _GAINS]
            self.gains[4:] *= _DEG

    def update(self, q, q_sp, yaw_rate_ff: float = 0.0, out=None) -> np.ndarray:
        """Body-rate setpoint (rad/s), written into `out` when given."""
        self.refresh()
        out = np.zeros(3) if out is None else out
        attitude_p(q[0], q[1], q[2], q[3], q_sp[0], q_sp[1], q_sp[2], q_sp[3], yaw_rate_ff,
                   self.gains, out)
        return out
