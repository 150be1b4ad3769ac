"""PX4 mc_hover_thrust_estimator (zero_order_hover_thrust_ekf.cpp, MulticopterHoverThrustEstimator.cpp):
a one-state Kalman filter on the hover thrust, fed the vertical acceleration and the vertical
component of the allocated thrust; the position controller flies on its estimate once valid.

Model: a_up = g * T_up / T_hover - g. The measurement noise is learnt online from the
residual; a persistent innovation bias bumps the state variance so a changed hover thrust
(payload, battery) is re-learnt. The step is a kernel over a state array; parameters are
cached and re-read when one changes.
"""
from __future__ import annotations

import math

import numpy as np

from froshe_flight.frames import G_M_S2
from froshe_flight.jit import kernel
from froshe_flight.px4.control.mathlib import clip, clip_k
from froshe_flight.px4.params import Params

_NOISE_LEARNING_TAU_S = 2.0        # PX4's _noise_learning_time_constant
_LPF_TAU_S = 1.0                   # PX4's _lpf_time_constant
_VALID_VAR = 0.001                 # valid once the variance is below this ...
_VALID_HOLD_S = 2.0                # ... for 2 s (PX4's valid hysteresis)

# entries of HoverThrustEstimator.state (valid_since NaN: not valid-looking yet)
_HOVER, _VAR, _ACC_VAR, _INNOV, _INNOV_VAR, _RATIO, _RES_LPF, _RATIO_LPF, _DT, _VALID, \
    _VALID_SINCE = range(11)
# entries of HoverThrustEstimator.gains
_Q, _VZ_THR, _VXY_THR, _GATE, _LO, _HI = range(6)


@kernel("boolean(float64[::1], float64[::1], float64, float64, float64, float64, float64, float64)")
def hte_update(s, g, dt, acc_up, thrust_up, speed_xy, speed_z, time_s):
    """One estimator step: predict over `dt`, fuse the measured upward acceleration `acc_up`
    (m/s^2) against the allocated upward thrust `thrust_up` (normalised); returns whether
    the estimate is valid."""
    q = g[_Q]
    s[_VAR] += q * dt * dt
    s[_DT] = dt
    # fast climbs / descents and fast forward flight: drag and prop wash bias the model
    a = abs(speed_z) - g[_VZ_THR] + 1.0
    b = speed_xy - g[_VXY_THR] + 1.0
    a = 1.0 if 1.0 > a else a                  # Python's max(x, 1.0): x unless 1.0 > x
    b = 1.0 if 1.0 > b else b
    scale = b if b > a else a
    th = s[_HOVER]
    h = -G_M_S2 * thrust_up / (th * th)
    r = s[_ACC_VAR] * scale * scale
    innov_var = h * s[_VAR] * h + r
    innov_var = r if r > innov_var else innov_var
    innov = acc_up - (G_M_S2 * thrust_up / th - G_M_S2)
    k = s[_VAR] * h / innov_var
    gate = g[_GATE]
    ratio = innov * innov / (gate * gate * innov_var)
    residual = innov
    if ratio < 1.0:
        s[_HOVER] = clip_k(th + k * innov, g[_LO], g[_HI])
        v = (1.0 - k * h) * s[_VAR]
        v = 1e-10 if 1e-10 > v else v
        s[_VAR] = 1.0 if 1.0 < v else v
        residual = acc_up - (G_M_S2 * thrust_up / s[_HOVER] - G_M_S2)
    elif abs(s[_RATIO_LPF]) > 0.2:             # rejected for a while: re-learn
        s[_VAR] += 1e3 * q * dt
    a = dt / (_LPF_TAU_S + dt)
    s[_RES_LPF] += a * (residual - s[_RES_LPF])
    signed = math.copysign(1.0 if 1.0 < ratio else ratio, innov)
    s[_RATIO_LPF] += a * (signed - s[_RATIO_LPF])
    a = dt / (_NOISE_LEARNING_TAU_S + dt)
    res = residual - s[_RES_LPF]
    v = (1.0 - a) * s[_ACC_VAR] + a * (res * res + h * s[_VAR] * h)
    v = 1.0 if 1.0 > v else v
    s[_ACC_VAR] = 400.0 if 400.0 < v else v
    s[_INNOV], s[_INNOV_VAR], s[_RATIO] = innov, innov_var, ratio
    ok = s[_VAR] < _VALID_VAR and (s[_VALID] != 0.0 or ratio < 1.0)
    if not ok:
        s[_VALID_SINCE] = math.nan
        s[_VALID] = 0.0
    else:
        if math.isnan(s[_VALID_SINCE]):
            s[_VALID_SINCE] = time_s
        if s[_VALID] == 0.0 and time_s - s[_VALID_SINCE] >= _VALID_HOLD_S:
            s[_VALID] = 1.0
    return s[_VALID] != 0.0


def _field(i: int, doc: str):
    return property(lambda self: float(self.state[i]), doc=doc)


class HoverThrustEstimator:
    """Hover thrust estimate (normalised collective thrust) and whether it is valid."""

    hover_thrust = _field(_HOVER, "the estimate, normalised collective thrust")
    var = _field(_VAR, "its variance")
    acc_var = _field(_ACC_VAR, "the learnt acceleration noise variance, (m/s^2)^2")
    innov = _field(_INNOV, "the last innovation, m/s^2")
    innov_var = _field(_INNOV_VAR, "its variance")
    test_ratio = _field(_RATIO, "the last innovation test ratio")

    def __init__(self, params: Params):
        self.params = params
        self.state = np.zeros(11)
        self.gains = np.zeros(6)
        self._params_version = None
        self.reset()

    @property
    def valid(self) -> bool:
        return self.state[_VALID] != 0.0

    def refresh(self) -> None:
        """Re-read the parameters after a change (PX4's parameter_update)."""
        pr = self.params
        if pr.version == self._params_version:
            return
        self._params_version = pr.version
        ref = pr["MPC_THR_HOVER"]
        self.gains[:] = (pr["HTE_HT_NOISE"] ** 2, pr["HTE_VZ_THR"], pr["HTE_VXY_THR"],
                         pr["HTE_ACC_GATE"], min(max(ref - pr["HTE_THR_RANGE"], 0.0), 0.8),
                         min(max(ref + pr["HTE_THR_RANGE"], 0.2), 0.9))

    def reset(self) -> None:
        """Back to MPC_THR_HOVER with HTE_HT_ERR_INIT uncertainty (PX4 does this disarmed)."""
        pr = self.params
        s = self.state
        s[:] = 0.0
        s[_HOVER] = clip(pr["MPC_THR_HOVER"], 0.1, 0.9)
        s[_VAR] = pr["HTE_HT_ERR_INIT"] ** 2
        s[_ACC_VAR] = 5.0
        s[_DT] = 0.02
        s[_VALID_SINCE] = math.nan

    def update(self, dt: float, acc_up: float, thrust_up: float, speed_xy: float,
               speed_z: float, time_s: float) -> None:
        """One estimator step: predict over `dt`, fuse the measured upward acceleration
        `acc_up` (m/s^2) against the allocated upward thrust `thrust_up` (normalised)."""
        self.refresh()
        hte_update(self.state, self.gains, dt, acc_up, thrust_up, speed_xy, speed_z, time_s)

    def invalidate(self) -> None:
        """Not armed and in the air: no estimate to fly on."""
        self.state[_VALID] = 0.0
        self.state[_VALID_SINCE] = math.nan
