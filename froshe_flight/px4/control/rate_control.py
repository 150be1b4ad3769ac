"""PX4 mc_rate_control (lib/rate_control/rate_control.cpp, MulticopterRateControl.cpp): body-rate
PID with feed-forward, the MC_*RATE_K gain on P, I and D, the D term on the gyro derivative
low-passed at IMU_DGYRO_CUTOFF (vehicle_angular_velocity), and integrators that shrink with
large errors and stop on the mixer's saturation; output: normalised torque for the allocation."""
from __future__ import annotations

import math

from froshe_flight.px4.control.mathlib import LowPassFilter2p
from froshe_flight.px4.params import Params

# per axis: K, P, I, D, FF, integrator limit (PX4 names)
_GAINS = tuple((f"MC_{a}RATE_K", f"MC_{a}RATE_P", f"MC_{a}RATE_I", f"MC_{a}RATE_D",
                f"MC_{a}RATE_FF", lim)
               for a, lim in (("ROLL", "MC_RR_INT_LIM"), ("PITCH", "MC_PR_INT_LIM"),
                              ("YAW", "MC_YR_INT_LIM")))
_I_SHRINK = 1.0 / math.radians(400.0)          # PX4: I factor 1 - (error / 400 deg/s)^2


class RateController:
    """Body-rate PID + FF; integrators frozen in the direction the allocator saturates."""

    def __init__(self, params: Params, dt: float):
        self.params = params
        self.dt = dt
        self._cutoff = None
        self.reset()

    def reset(self) -> None:
        self.integral = [0.0, 0.0, 0.0]
        self.rate_dot = [0.0, 0.0, 0.0]
        self.saturation_positive = [False, False, False]    # from control_allocator_status
        self.saturation_negative = [False, False, False]
        self._prev = None
        self._filters()

    def _filters(self) -> None:
        self._cutoff = self.params["IMU_DGYRO_CUTOFF"]
        self._dgyro = [LowPassFilter2p(1.0 / self.dt, self._cutoff) for _ in range(3)]

    def set_saturation(self, positive, negative) -> None:
        """PX4 setSaturationStatus, fed from the allocator's unallocated torque."""
        self.saturation_positive = list(positive)
        self.saturation_negative = list(negative)

    def update(self, rates_sp, rates, landed: bool):
        pr, dt = self.params, self.dt
        if pr["IMU_DGYRO_CUTOFF"] != self._cutoff:
            self._filters()
        prev, rd, integ = self._prev, self.rate_dot, self.integral
        out = [0.0, 0.0, 0.0]
        for i in range(3):
            kk, kp, ki, kd, kff, klim = _GAINS[i]
            k = pr[kk]
            rate = rates[i]
            if prev is not None:            # angular acceleration: filtered gyro derivative
                rd[i] = self._dgyro[i].apply((rate - prev[i]) / dt)
            err = rates_sp[i] - rate
            out[i] = k * (pr[kp] * err - pr[kd] * rd[i]) + integ[i] + pr[kff] * rates_sp[i]
            if not landed:
                e = err
                if self.saturation_positive[i] and e > 0.0:
                    e = 0.0                  # would push further into positive saturation
                if self.saturation_negative[i] and e < 0.0:
                    e = 0.0
                f = e * _I_SHRINK
                f = 1.0 - f * f
                x = integ[i] + (f if f > 0.0 else 0.0) * k * pr[ki] * e * dt
                lim = pr[klim]
                if math.isfinite(x):
                    integ[i] = -lim if x < -lim else lim if x > lim else x
        self._prev = rates
        return out
