"""Small numeric helpers shared by the controllers (PX4's lib/mathlib)."""
from __future__ import annotations

import math


def clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def lpf_alpha(cutoff_hz: float, dt: float) -> float:
    """Gain of a first-order low-pass filter sampled every `dt` seconds."""
    rc = 1.0 / (2 * math.pi * cutoff_hz)
    return dt / (dt + rc)


class LowPassFilter2p:
    """Second-order Butterworth low-pass (PX4 math::LowPassFilter2p, direct form II):
    the filter PX4's vehicle_angular_velocity puts on the gyro derivative (IMU_DGYRO_CUTOFF)."""

    def __init__(self, sample_hz: float, cutoff_hz: float):
        self.passthrough = cutoff_hz <= 0.0 or cutoff_hz >= sample_hz / 2.0
        ohm = math.tan(math.pi * cutoff_hz / sample_hz) if not self.passthrough else 0.0
        c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
        self.b0 = ohm * ohm / c
        self.b1 = 2.0 * self.b0
        self.b2 = self.b0
        self.a1 = 2.0 * (ohm * ohm - 1.0) / c
        self.a2 = (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c
        self.d1 = self.d2 = 0.0

    def reset(self, value: float = 0.0) -> None:
        """Settle the filter at a constant input `value`."""
        d = value / (self.b0 + self.b1 + self.b2) if not self.passthrough else 0.0
        self.d1 = self.d2 = d

    def apply(self, x: float) -> float:
        if self.passthrough:
            return x
        d0 = x - self.d1 * self.a1 - self.d2 * self.a2
        y = d0 * self.b0 + self.d1 * self.b1 + self.d2 * self.b2
        self.d2, self.d1 = self.d1, d0
        return y
