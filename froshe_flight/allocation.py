"""Control allocation from rotor geometry, with PX4's sequential desaturation.

The effectiveness matrix comes from each rotor's position, thrust axis and spin (see
`airframe.py`), is pseudo-inverted once, and normalised as PX4's ControlAllocator does
(`normalizeControlAllocationMatrix`), so the MC_*RATE gains mean the same on every airframe.
Saturation is resolved in PX4's order: thrust and roll/pitch first, yaw gives way.
"""
from __future__ import annotations

import math

import numpy as np

from froshe_flight.airframe import Airframe


def effectiveness_matrix(airframe: Airframe) -> np.ndarray:
    """4 x n: rows roll, pitch, yaw torque and collective thrust per unit rotor thrust.

    Torque rows in N*m per N of rotor thrust (r x axis + spin * km about the axis, FRD);
    thrust row in N per N, positive up.
    """
    cols = []
    for rotor in airframe.rotors:
        r = np.array(rotor.position_frd_m)
        a = np.array(rotor.axis_frd)
        moment = np.cross(r, a) - rotor.spin * airframe.km_m * a
        cols.append([moment[0], moment[1], moment[2], -a[2]])
    return np.array(cols).T


class ControlAllocator:
    """Normalised torque (roll, pitch, yaw in [-1, 1]) + collective thrust [0, 1] -> rotor thrusts."""

    def __init__(self, airframe: Airframe):
        self.airframe = airframe
        self.n = len(airframe.rotors)
        self.effectiveness = effectiveness_matrix(airframe)
        mix = np.linalg.pinv(self.effectiveness)                # n x 4
        half = self.n / 2.0
        # PX4 normalisation: roll/pitch scaled together, yaw and thrust to unit entries
        rp_scale = math.sqrt(max(np.sum(mix[:, 0] ** 2), np.sum(mix[:, 1] ** 2)) / half)
        mix[:, 0] /= rp_scale
        mix[:, 1] /= rp_scale
        mix[:, 2] /= math.sqrt(np.sum(mix[:, 2] ** 2) / self.n)
        mix[:, 3] /= np.max(np.abs(mix[:, 3]))
        self.mix = mix
        self._roll = mix[:, 0].tolist()
        self._pitch = mix[:, 1].tolist()
        self._yaw = mix[:, 2].tolist()
        self._thrust = mix[:, 3].tolist()
        self.saturated = False

    def allocate(self, roll: float, pitch: float, yaw: float, thrust: float) -> list[float]:
        """Normalised rotor thrusts in [0, 1] (fraction of each rotor's maximum thrust)."""
        r, p, y, t = self._roll, self._pitch, self._yaw, self._thrust
        u = [r[i] * roll + p[i] * pitch + t[i] * thrust + y[i] * yaw for i in range(self.n)]
        self.saturated = False
        if min(u) >= 0.0 and max(u) <= 1.0:
            return u                          # the common case: nothing saturates
        u = [r[i] * roll + p[i] * pitch + t[i] * thrust for i in range(self.n)]
        _desaturate(u, t, 0.0, 1.0)
        for i in range(self.n):
            u[i] += y[i] * yaw
        _desaturate(u, y, 0.0, 1.0)
        _desaturate(u, t, 0.0, 1.15)      # PX4: a little thrust may give way to keep some yaw
        for i in range(self.n):
            if u[i] < 0.0:
                u[i] = 0.0
                self.saturated = True
            elif u[i] > 1.0:
                u[i] = 1.0
                self.saturated = True
        return u

    def wrench(self, u) -> np.ndarray:
        """Physical (roll, pitch, yaw torque N*m, thrust N) produced by rotor thrust fractions."""
        return self.effectiveness @ (np.asarray(u) * self.airframe.max_thrust_per_rotor_n)


def _gain(u, d, lo, hi) -> float:
    k_min = k_max = 0.0
    for ui, di in zip(u, d):
        if abs(di) < 1e-6:
            continue
        if ui < lo:
            k = (lo - ui) / di
            k_min, k_max = min(k_min, k), max(k_max, k)
        if ui > hi:
            k = (hi - ui) / di
            k_min, k_max = min(k_min, k), max(k_max, k)
    return k_min + k_max


def _desaturate(u, d, lo, hi) -> None:
    """Move u along d until it fits [lo, hi] as well as it can (PX4 desaturateActuators)."""
    k = _gain(u, d, lo, hi)
    if k:
        for i in range(len(u)):
            u[i] += k * d[i]
        k = _gain(u, d, lo, hi)
        if k:
            for i in range(len(u)):
                u[i] += 0.5 * k * d[i]
