"""PX4 mc_hover_thrust_estimator (zero_order_hover_thrust_ekf.cpp, MulticopterHoverThrustEstimator.cpp):
a one-state Kalman filter on the hover thrust, fed the vertical acceleration and the vertical
component of the allocated thrust; the position controller flies on its estimate once valid.

Model: a_up = g * T_up / T_hover - g. The measurement noise is learnt online from the
residual; a persistent innovation bias bumps the state variance so a changed hover thrust
(payload, battery) is re-learnt.
"""
from __future__ import annotations

import math

from froshe_flight.frames import G_M_S2
from froshe_flight.px4.control.mathlib import clip
from froshe_flight.px4.params import Params

_NOISE_LEARNING_TAU_S = 2.0        # PX4's _noise_learning_time_constant
_LPF_TAU_S = 1.0                   # PX4's _lpf_time_constant
_VALID_VAR = 0.001                 # valid once the variance is below this ...
_VALID_HOLD_S = 2.0                # ... for 2 s (PX4's valid hysteresis)


class HoverThrustEstimator:
    """Hover thrust estimate (normalised collective thrust) and whether it is valid."""

    def __init__(self, params: Params):
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Back to MPC_THR_HOVER with HTE_HT_ERR_INIT uncertainty (PX4 does this disarmed)."""
        pr = self.params
        self.hover_thrust = clip(pr["MPC_THR_HOVER"], 0.1, 0.9)
        self.var = pr["HTE_HT_ERR_INIT"] ** 2
        self.acc_var = 5.0
        self.innov = self.innov_var = self.test_ratio = 0.0
        self._residual_lpf = 0.0
        self._ratio_lpf = 0.0
        self._dt = 0.02
        self.valid = False
        self._valid_since: float | None = None

    def update(self, dt: float, acc_up: float, thrust_up: float, speed_xy: float,
               speed_z: float, time_s: float) -> None:
        """One estimator step: predict over `dt`, fuse the measured upward acceleration
        `acc_up` (m/s^2) against the allocated upward thrust `thrust_up` (normalised)."""
        pr = self.params
        q = pr["HTE_HT_NOISE"] ** 2
        self.var += q * dt * dt
        self._dt = dt
        # fast climbs / descents and fast forward flight: drag and prop wash bias the model
        scale = max(max(abs(speed_z) - pr["HTE_VZ_THR"] + 1.0, 1.0),
                    max(speed_xy - pr["HTE_VXY_THR"] + 1.0, 1.0))
        th = self.hover_thrust
        h = -G_M_S2 * thrust_up / (th * th)
        r = self.acc_var * scale * scale
        innov_var = max(h * self.var * h + r, r)
        innov = acc_up - (G_M_S2 * thrust_up / th - G_M_S2)
        k = self.var * h / innov_var
        gate = pr["HTE_ACC_GATE"]
        ratio = innov * innov / (gate * gate * innov_var)
        residual = innov
        if ratio < 1.0:
            ref = pr["MPC_THR_HOVER"]
            lo = min(max(ref - pr["HTE_THR_RANGE"], 0.0), 0.8)
            hi = min(max(ref + pr["HTE_THR_RANGE"], 0.2), 0.9)
            self.hover_thrust = clip(th + k * innov, lo, hi)
            self.var = min(max((1.0 - k * h) * self.var, 1e-10), 1.0)
            residual = acc_up - (G_M_S2 * thrust_up / self.hover_thrust - G_M_S2)
        elif abs(self._ratio_lpf) > 0.2:       # rejected for a while: re-learn
            self.var += 1e3 * q * dt
        a = dt / (_LPF_TAU_S + dt)
        self._residual_lpf += a * (residual - self._residual_lpf)
        signed = math.copysign(min(ratio, 1.0), innov)
        self._ratio_lpf += a * (signed - self._ratio_lpf)
        a = dt / (_NOISE_LEARNING_TAU_S + dt)
        res = residual - self._residual_lpf
        self.acc_var = min(max((1.0 - a) * self.acc_var + a * (res * res + h * self.var * h), 1.0),
                           400.0)
        self.innov, self.innov_var, self.test_ratio = innov, innov_var, ratio
        ok = self.var < _VALID_VAR and (self.valid or ratio < 1.0)
        if not ok:
            self._valid_since = None
            self.valid = False
        else:
            if self._valid_since is None:
                self._valid_since = time_s
            self.valid = self.valid or time_s - self._valid_since >= _VALID_HOLD_S

    def invalidate(self) -> None:
        """Not armed and in the air: no estimate to fly on."""
        self.valid = False
        self._valid_since = None
