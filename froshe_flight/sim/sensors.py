"""Sensors sampled from JSBSim truth with seeded noise and bias, each at its own rate.

They publish the flight software's sensor topics (`froshe_flight.msg`), as PX4 SITL's simulator
bridge does.
"""
from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from froshe_flight.frames import quat_to_dcm, rotate_transposed
from froshe_flight.jit import kernel
from froshe_flight.msg import BaroSample, GpsFix
from froshe_flight.sim.dynamics import JSBSimDynamics
from froshe_flight.sim.magnetic_field import WorldMagneticModel

_BLOCK = 4096


class Imu:
    """Accelerometer + gyro: white noise, turn-on bias and bias random walk (FRD)."""

    def __init__(self, cfg: dict, rate_hz: float, rng: np.random.Generator):
        self.rng = rng
        dt = 1.0 / rate_hz
        # gyro bias, accel bias (walked in place), then the walk and noise scales
        self._state = np.array(
            rng.normal(0.0, cfg["gyro_bias_rad_s"], 3).tolist()
            + rng.normal(0.0, cfg["accel_bias_m_s2"], 3).tolist()
            + [cfg["gyro_bias_walk_rad_s2"] * math.sqrt(dt),
               cfg["accel_bias_walk_m_s3"] * math.sqrt(dt),
               cfg["gyro_noise_rad_s"], cfg["accel_noise_m_s2"]])
        self._noise = np.zeros((_BLOCK, 12))      # drawn at the first sample
        self._i = _BLOCK
        self._out = np.zeros(6)

    @property
    def gyro_bias(self) -> list[float]:
        return self._state[0:3].tolist()

    @property
    def accel_bias(self) -> list[float]:
        return self._state[3:6].tolist()

    def sample(self, dyn: JSBSimDynamics) -> np.ndarray:
        """[gyro_rad_s, accel_m_s2] in body FRD (one buffer, overwritten by the next sample)."""
        i = self._i
        if i == _BLOCK:
            self._noise = self.rng.standard_normal((_BLOCK, 12))
            i = 0
        self._i = i + 1
        out = self._out
        _imu_sample(self._noise, i, self._state, *dyn.imu_truth(), out)
        return out


@kernel("void(float64[:, ::1], int64, float64[::1], float64, float64, float64, float64, "
        "float64, float64, float64[::1])")
def _imu_sample(noise, i, state, p, q, r, fx, fy, fz, out):
    """Walk the biases by noise row i's [6:12], then truth + bias + white noise [0:6]."""
    n = noise[i]
    gw, aw, gs, as_ = state[6], state[7], state[8], state[9]
    for j in range(3):
        state[j] += gw * n[6 + j]
        state[3 + j] += aw * n[9 + j]
    out[0] = p + state[0] + gs * n[0]
    out[1] = q + state[1] + gs * n[1]
    out[2] = r + state[2] + gs * n[2]
    out[3] = fx + state[3] + as_ * n[3]
    out[4] = fy + state[4] + as_ * n[4]
    out[5] = fz + state[5] + as_ * n[5]


class Gps:
    """GNSS receiver: position and velocity with a first-order Gauss-Markov error (as PX4's
    gz_bridge and sensor_gps_sim add) plus white noise, read `delay_s` after the instant it
    describes; can be cut for outage tests.

    The world calls `measure` on every physics tick; a fix is taken `delay_s` before each
    output instant on the receiver's rate and handed out by `sample` when that instant comes.
    """

    def __init__(self, cfg: dict, rate_hz: float, tick_us: int, rng: np.random.Generator):
        self.cfg = cfg
        self.rng = rng
        self.enabled = True
        self.period_us = round(1e6 / rate_hz)
        self.delay_us = round(cfg["delay_s"] * 1e6 / tick_us) * tick_us
        dt = self.period_us * 1e-6
        self._a_pos = math.exp(-dt / cfg["bias_tau_s"]) if cfg["bias_tau_s"] > 0 else 0.0
        self._a_vel = math.exp(-dt / cfg["vel_bias_tau_s"]) if cfg["vel_bias_tau_s"] > 0 else 0.0
        self._pos_sigma = (cfg["bias_h_sigma_m"], cfg["bias_h_sigma_m"], cfg["bias_v_sigma_m"])
        self._vel_sigma = (cfg["vel_bias_sigma_m_s"], cfg["vel_bias_sigma_m_s"],
                           cfg["vel_bias_sigma_d_m_s"])
        # the error starts in its stationary distribution: the receiver has been on a while
        self.pos_bias = [s * w for s, w in zip(self._pos_sigma, rng.standard_normal(3).tolist())]
        self.vel_bias = [s * w for s, w in zip(self._vel_sigma, rng.standard_normal(3).tolist())]
        self._pending: deque[tuple[int, GpsFix]] = deque()

    def measure(self, dyn: JSBSimDynamics, time_us: int) -> None:
        """Take the fix that will be read `delay_s` from now, if one falls due."""
        if not self.enabled:
            self._pending.clear()
            return
        if (time_us + self.delay_us) % self.period_us == 0:
            self._pending.append((time_us + self.delay_us, self._fix(dyn, time_us)))

    def sample(self, time_us: int) -> GpsFix | None:
        """The newest fix the receiver has output by `time_us` (stamped with that time)."""
        fix = None
        pending = self._pending
        while pending and pending[0][0] <= time_us:
            fix = pending.popleft()[1]
        return None if fix is None else dataclasses.replace(fix, time_us=time_us)

    def _fix(self, dyn: JSBSimDynamics, time_us: int) -> GpsFix:
        c = self.cfg
        lat, lon, alt = dyn.geodetic_rad()
        vn, ve, vd = dyn.velocity_ned_m_s()
        n = self.rng.standard_normal(12).tolist()
        pb, vb, ap, av = self.pos_bias, self.vel_bias, self._a_pos, self._a_vel
        kp, kv = math.sqrt(1.0 - ap * ap), math.sqrt(1.0 - av * av)
        for i in range(3):
            pb[i] = ap * pb[i] + kp * self._pos_sigma[i] * n[6 + i]
            vb[i] = av * vb[i] + kv * self._vel_sigma[i] * n[9 + i]
        r_earth = 6378137.0
        dn = pb[0] + n[0] * c["position_noise_h_m"]
        de = pb[1] + n[1] * c["position_noise_h_m"]
        dd = pb[2] + n[2] * c["position_noise_v_m"]
        sv = c["velocity_noise_m_s"]
        return GpsFix(time_us, math.degrees(lat + dn / r_earth),
                      math.degrees(lon + de / (r_earth * math.cos(lat))), alt - dd,
                      (vn + vb[0] + sv * n[3], ve + vb[1] + sv * n[4], vd + vb[2] + sv * n[5]),
                      c["eph_m"], c["epv_m"], max(sv, 0.1), int(c["fix_type"]),
                      int(c["satellites"]))


def pressure_pa(alt_m: float) -> float:
    """ISA troposphere pressure at a geopotential altitude."""
    return 101325.0 * (1.0 - 2.25577e-5 * alt_m) ** 5.25588


def pressure_altitude_m(p_pa: float) -> float:
    return (1.0 - (p_pa / 101325.0) ** (1.0 / 5.25588)) / 2.25577e-5


class Barometer:
    def __init__(self, cfg: dict, rate_hz: float, rng: np.random.Generator):
        self.noise_pa = cfg["noise_pa"]
        self.drift = cfg["drift_m_s"] * math.sqrt(1.0 / rate_hz)
        self.offset_m = 0.0
        self.rng = rng

    def sample(self, dyn: JSBSimDynamics) -> BaroSample:
        alt = dyn.geodetic_rad()[2]
        n, w = self.rng.standard_normal(2).tolist()
        self.offset_m += self.drift * w
        p = pressure_pa(alt + self.offset_m) + self.noise_pa * n
        return BaroSample(p, pressure_altitude_m(p), 15.0 - 6.5e-3 * alt)


class Magnetometer:
    """The World Magnetic Model's field at the vehicle's position, in body axes, with noise."""

    def __init__(self, cfg: dict, rng: np.random.Generator):
        self.noise = cfg["noise_gauss"]
        self.model = WorldMagneticModel(cfg["wmm_decimal_year"])
        self.rng = rng

    def field_ned(self, dyn: JSBSimDynamics) -> tuple[float, float, float]:
        lat, lon, alt = dyn.geodetic_rad()
        return self.model.field_ned_gauss(math.degrees(lat), math.degrees(lon), alt)

    def sample(self, dyn: JSBSimDynamics) -> tuple[float, float, float]:
        """Earth field in body FRD, gauss."""
        b = rotate_transposed(quat_to_dcm(dyn.quaternion()), self.field_ned(dyn))
        n = self.rng.standard_normal(3).tolist()
        s = self.noise
        return (b[0] + s * n[0], b[1] + s * n[1], b[2] + s * n[2])
