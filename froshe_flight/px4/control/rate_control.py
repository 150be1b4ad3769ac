"""PX4 mc_rate_control (lib/rate_control/rate_control.cpp, MulticopterRateControl.cpp): body-rate
PID with feed-forward, the MC_*RATE_K gain on P, I and D, the D term on the gyro derivative
low-passed at IMU_DGYRO_CUTOFF (vehicle_angular_velocity), and integrators that shrink with
large errors and stop on the mixer's saturation; output: normalised torque for the allocation.

The law is a kernel over preallocated arrays; gains are cached in an array and re-read when a
parameter changes (PX4's parameter_update)."""
from __future__ import annotations

import math

import numpy as np

from froshe_flight.jit import kernel
from froshe_flight.px4.control.mathlib import SaturationFlags, lpf2p_apply, lpf2p_coefficients
from froshe_flight.px4.params import Params

# per axis: K, P, I, D, FF, integrator limit (PX4 names); the rows of RateController.gains
_GAINS = tuple((f"MC_{a}RATE_K", f"MC_{a}RATE_P", f"MC_{a}RATE_I", f"MC_{a}RATE_D",
                f"MC_{a}RATE_FF", lim)
               for a, lim in (("ROLL", "MC_RR_INT_LIM"), ("PITCH", "MC_PR_INT_LIM"),
                              ("YAW", "MC_YR_INT_LIM")))
_I_SHRINK = 1.0 / math.radians(400.0)          # PX4: I factor 1 - (error / 400 deg/s)^2


# rows of RateController.mem after the three gain rows (one per axis, as _GAINS): D filter
# coefficients and delay lines (mathlib.lpf2p_apply), integral (0:3) and rate_dot (3:6), last
# rates (+ whether there are any), the allocator's saturation (positive 0:3, negative 3:6,
# 0/1), the torque output
ROW_COEF, ROW_DELAY, ROW_STATE, ROW_PREV, ROW_SAT, ROW_TORQUE = range(3, 9)


@kernel("void(float64[:, ::1], float64[::1], float64, float64, float64, boolean, float64)")
def rate_pid(mem, rates_sp, r0, r1, r2, landed, dt):
    """One rate-control step on the body rates (r0, r1, r2), on and into the rows of `mem`."""
    rates = (r0, r1, r2)
    coef, delay, state = mem[ROW_COEF], mem[ROW_DELAY], mem[ROW_STATE]
    prev, sat = mem[ROW_PREV], mem[ROW_SAT]
    for i in range(3):
        k = mem[i, 0]
        rate = rates[i]
        if prev[3] != 0.0:                  # angular acceleration: filtered gyro derivative
            state[3 + i] = lpf2p_apply(coef, delay, i, (rate - prev[i]) / dt)
        err = rates_sp[i] - rate
        mem[ROW_TORQUE, i] = k * (mem[i, 1] * err - mem[i, 3] * state[3 + i]) + state[i] + \
            mem[i, 4] * rates_sp[i]
        if not landed:
            e = err
            if sat[i] != 0.0 and e > 0.0:
                e = 0.0                      # would push further into positive saturation
            if sat[3 + i] != 0.0 and e < 0.0:
                e = 0.0
            f = e * _I_SHRINK
            f = 1.0 - f * f
            x = state[i] + (f if f > 0.0 else 0.0) * k * mem[i, 2] * e * dt
            lim = mem[i, 5]
            if math.isfinite(x):
                state[i] = -lim if x < -lim else lim if x > lim else x
    prev[0] = r0
    prev[1] = r1
    prev[2] = r2
    prev[3] = 1.0


class RateController(SaturationFlags):
    """Body-rate PID + FF; integrators frozen in the direction the allocator saturates."""

    def __init__(self, params: Params, dt: float):
        self.params = params
        self.dt = dt
        self.mem = np.zeros((9, 6))         # everything a step reads and writes (see ROW_COEF ...)
        m = self.mem
        self.gains = m[:3]
        self.dgyro_coef, self.dgyro_delay, self._prev, self.sat = m[ROW_COEF], m[ROW_DELAY], \
            m[ROW_PREV, :4], m[ROW_SAT]
        self.integral, self.rate_dot = m[ROW_STATE, :3], m[ROW_STATE, 3:]
        self.torque = m[ROW_TORQUE, :3]        # the last output
        self._cutoff = None
        self._params_version = None
        self.reset()

    def reset(self) -> None:
        self.mem[ROW_DELAY:ROW_SAT + 1] = 0.0     # integral, rate_dot, last rates, saturation
        self._filters()

    def _filters(self) -> None:
        self._cutoff = self.params["IMU_DGYRO_CUTOFF"]
        self.dgyro_coef[:] = lpf2p_coefficients(1.0 / self.dt, self._cutoff)
        self.dgyro_delay[:] = 0.0           # three filters, (d1, d2) each

    def refresh(self) -> None:
        """Re-read the gains after a parameter change; a new D cutoff restarts the filters."""
        pr = self.params
        if pr.version == self._params_version:
            return
        self._params_version = pr.version
        for i, names in enumerate(_GAINS):
            for j, name in enumerate(names):
                self.gains[i, j] = pr[name]
        if pr["IMU_DGYRO_CUTOFF"] != self._cutoff:
            self._filters()

    def set_saturation(self, positive, negative) -> None:
        """PX4 setSaturationStatus, fed from the allocator's unallocated torque."""
        self.sat[:3] = positive
        self.sat[3:] = negative

    def update(self, rates_sp, rates, landed: bool) -> np.ndarray:
        self.refresh()
        rate_pid(self.mem, np.asarray(rates_sp, dtype=float), rates[0], rates[1], rates[2],
                 bool(landed), self.dt)
        return self.torque
