"""Small numeric helpers shared by the controllers (PX4's lib/mathlib), as kernels where the
per-tick laws call them."""
from __future__ import annotations

import math

import numpy as np

from froshe_flight.jit import kernel

_DBL_MIN = 2.2250738585072014e-308


def clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


clip_k = kernel("float64(float64, float64, float64)")(clip)    # the same clip, for kernels


def lpf_alpha(cutoff_hz: float, dt: float) -> float:
    """Gain of a first-order low-pass filter sampled every `dt` seconds."""
    rc = 1.0 / (2 * math.pi * cutoff_hz)
    return dt / (dt + rc)


lpf_alpha_k = kernel("float64(float64, float64)")(lpf_alpha)


@kernel("UniTuple(float64, 2)(float64, float64)")
def _dl_mul(x, y):
    """Dekker's exact product: x * y as the double-length z + zz (Veltkamp splits)."""
    t = x * 134217729.0
    hi = t - (t - x)
    lo = x - hi
    t = y * 134217729.0
    hi2 = t - (t - y)
    lo2 = y - hi2
    p = hi * hi2
    q = hi * lo2 + lo * hi2
    z = p + q
    return z, p - z + q + lo * lo2


@kernel("float64(float64, float64)")
def _norm2(a, b):
    """CPython's vector_norm for two finite values, |a| >= |b|, not both 0, a normal: the
    lossless scaling, double-length squares and the differential correction of math.hypot."""
    _, e = math.frexp(a)
    scale = math.ldexp(1.0, -e)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    for x in (a, b):
        x *= scale
        z, zz = _dl_mul(x, x)
        frac1 += zz
        s = csum + z                           # fast two-sum
        frac2 += csum - s + z
        csum = s
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    z, zz = _dl_mul(-h, h)
    frac1 += zz
    s = csum + z
    frac2 += csum - s + z
    csum = s
    x = csum - 1.0 + (frac1 + frac2)
    h += x / (2.0 * h)
    return h / scale


@kernel("float64(float64, float64)")
def hypot(x, y):
    """math.hypot(x, y) bit for bit (CPython's own algorithm; numba's libm hypot differs in
    the last bit for ~0.6 % of inputs)."""
    a = abs(x)
    b = abs(y)
    if a < b:
        a, b = b, a
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if a != a or b != b:
        return math.nan
    if a == 0.0:
        return 0.0
    if a < _DBL_MIN:                           # subnormal: scale up first, as CPython does
        return _DBL_MIN * _norm2(a / _DBL_MIN, b / _DBL_MIN)
    return _norm2(a, b)


@kernel("float64(float64[::1], float64[::1], int64, float64)")
def lpf2p_apply(coef, delay, j, x):
    """One sample through filter `j` of a bank: coef (b0, b1, b2, a1, a2, passthrough),
    delay[2j], delay[2j+1] its direct-form-II state (d1, d2)."""
    if coef[5] != 0.0:
        return x
    d1 = delay[2 * j]
    d2 = delay[2 * j + 1]
    d0 = x - d1 * coef[3] - d2 * coef[4]
    y = d0 * coef[0] + d1 * coef[1] + d2 * coef[2]
    delay[2 * j + 1] = d1
    delay[2 * j] = d0
    return y


def lpf2p_coefficients(sample_hz: float, cutoff_hz: float) -> np.ndarray:
    """Second-order Butterworth (bilinear, pre-warped) as PX4 math::LowPassFilter2p:
    (b0, b1, b2, a1, a2, passthrough); passthrough when the cutoff is off or above Nyquist."""
    passthrough = cutoff_hz <= 0.0 or cutoff_hz >= sample_hz / 2.0
    ohm = math.tan(math.pi * cutoff_hz / sample_hz) if not passthrough else 0.0
    c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / c
    a1 = 2.0 * (ohm * ohm - 1.0) / c
    a2 = (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c
    return np.array([b0, 2.0 * b0, b0, a1, a2, float(passthrough)])


class LowPassFilter2p:
    """Second-order Butterworth low-pass (PX4 math::LowPassFilter2p, direct form II):
    the filter PX4's vehicle_angular_velocity puts on the gyro derivative (IMU_DGYRO_CUTOFF)."""

    def __init__(self, sample_hz: float, cutoff_hz: float):
        self.coef = lpf2p_coefficients(sample_hz, cutoff_hz)
        self.passthrough = bool(self.coef[5])
        self.delay = np.zeros(2)

    def reset(self, value: float = 0.0) -> None:
        """Settle the filter at a constant input `value`."""
        c = self.coef
        self.delay[:] = value / (c[0] + c[1] + c[2]) if not self.passthrough else 0.0

    def apply(self, x: float) -> float:
        return lpf2p_apply(self.coef, self.delay, 0, x)


class SaturationFlags:
    """control_allocator_status's per-axis saturation, as lists of bools over `self.sat`
    (6 values: positive roll, pitch, yaw, then negative)."""

    @property
    def saturation_positive(self) -> list[bool]:
        """Per torque axis: more was asked than could be allocated."""
        return [bool(s) for s in self.sat[:3]]

    @property
    def saturation_negative(self) -> list[bool]:
        return [bool(s) for s in self.sat[3:]]
