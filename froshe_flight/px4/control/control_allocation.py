"""Control allocation from PX4's rotor geometry parameters, with its sequential desaturation.

The effectiveness matrix comes from CA_ROTOR_COUNT and each rotor's CA_ROTORn_PX/PY/PZ
(position, m, FRD), AX/AY/AZ (thrust axis), KM (moment ratio, + for CCW) and CT (thrust
coefficient), as PX4's ActuatorEffectivenessRotors builds it; it is pseudo-inverted and
normalised as PX4's ControlAllocator does (`normalizeControlAllocationMatrix`), so the MC_*RATE
gains mean the same on every airframe. A change of any CA_* parameter (from a GCS, say)
rebuilds the mixer at the next allocation, as PX4 does on parameter_update. Saturation is
resolved in PX4's order: thrust and roll/pitch first, yaw gives way. What could not be
allocated is reported per axis as PX4's control_allocator_status does (unallocated torque and
thrust, and from it the positive/negative saturation of each torque axis the rate controller's
integrators stop on).
"""
from __future__ import annotations

import math

import numpy as np

from froshe_flight.px4.params import Params

MAX_ROTORS = 8                                  # PX4's max_num_mc_motors
_NONE = [False, False, False]
_ROTOR_FIELDS = ("PX", "PY", "PZ", "AX", "AY", "AZ", "KM", "CT")


def rotor_geometry(params: Params) -> tuple[tuple[float, ...], ...]:
    """(px, py, pz, ax, ay, az, km, ct) of each configured rotor."""
    n = int(params["CA_ROTOR_COUNT"])
    return tuple(tuple(params[f"CA_ROTOR{i}_{f}"] for f in _ROTOR_FIELDS) for i in range(n))


def effectiveness_matrix(geometry) -> np.ndarray:
    """4 x n: rows roll, pitch, yaw torque and collective thrust per unit rotor command.

    Torque rows in N*m per N of rotor thrust (r x axis - km * axis, FRD) scaled by each
    rotor's CT relative to the strongest; thrust row positive up.
    """
    ct_max = max((g[7] for g in geometry), default=1.0) or 1.0
    cols = []
    for px, py, pz, ax, ay, az, km, ct in geometry:
        r = np.array((px, py, pz))
        a = np.array((ax, ay, az))
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        if norm > 0.0 and abs(norm - 1.0) > 1e-9:
            a = a / norm                        # PX4: only the axis direction counts
        scale = ct / ct_max
        moment = (np.cross(r, a) - km * a) * scale
        cols.append([moment[0], moment[1], moment[2], -a[2] * scale])
    return np.array(cols, dtype=float).reshape(-1, 4).T


class ControlAllocator:
    """Normalised torque (roll, pitch, yaw in [-1, 1]) + collective thrust [0, 1] -> rotor thrusts."""

    def __init__(self, params: Params, failures=None):
        self.params = params
        self.failures = failures              # FailureInjector: motors reported failed
        self.saturated = False
        self.unallocated = [0.0, 0.0, 0.0, 0.0]     # setpoint - allocated: roll, pitch, yaw, thrust
        self.saturation_positive = [False, False, False]
        self.saturation_negative = [False, False, False]
        self._failed: tuple[int, ...] = ()
        self._failures_version = failures.version if failures is not None else 0
        self._build(rotor_geometry(params))

    def _build(self, geometry) -> None:
        self.geometry = geometry
        self.n = len(geometry)
        self.effectiveness = effectiveness_matrix(geometry)
        usable = self.effectiveness.copy()
        for i in self._failed:                # CA_FAILURE_MODE 1: the failed rotor is gone
            if i < self.n:
                usable[:, i] = 0.0
        mix = np.linalg.pinv(usable) if self.n else np.zeros((0, 4))               # n x 4
        half = self.n / 2.0
        scales = [1.0, 1.0, 1.0, 1.0]
        if self.n:
            # PX4 normalisation: roll/pitch scaled together, yaw and thrust to unit entries
            rp_scale = math.sqrt(max(np.sum(mix[:, 0] ** 2), np.sum(mix[:, 1] ** 2)) / half)
            yaw_scale = math.sqrt(np.sum(mix[:, 2] ** 2) / self.n)
            thrust_scale = np.max(np.abs(mix[:, 3]))
            for col, k in ((0, rp_scale), (1, rp_scale), (2, yaw_scale), (3, thrust_scale)):
                if k > 0.0:
                    mix[:, col] /= k
                    scales[col] = k
        self.mix = mix
        # allocated control in the normalised units of the setpoint: diag(scale) * B * u
        allocated = np.diag(scales) @ usable
        self._allocated = allocated.tolist()
        # full rank: whatever fits in [0, 1] is allocated exactly (nothing to report)
        self._exact = bool(self.n) and np.allclose(allocated @ mix, np.eye(4), atol=1e-9)
        self._roll = mix[:, 0].tolist()
        self._pitch = mix[:, 1].tolist()
        self._yaw = mix[:, 2].tolist()
        self._thrust = mix[:, 3].tolist()
        self._params_version = self.params.version

    def _refresh(self) -> None:
        """Rebuild when a CA_* parameter changed (checked only after some parameter did) or
        a motor failure is reported with CA_FAILURE_MODE 1."""
        self._params_version = self.params.version
        f = self.failures
        if f is not None:
            self._failures_version = f.version
        failed = tuple(f.motors_off(self.n)) if f is not None and \
            self.params["CA_FAILURE_MODE"] == 1 else ()
        geometry = rotor_geometry(self.params)
        if geometry != self.geometry or failed != self._failed:
            self._failed = failed
            self._build(geometry)

    def allocate(self, roll: float, pitch: float, yaw: float, thrust: float) -> list[float]:
        """Normalised rotor thrusts in [0, 1] (fraction of each rotor's maximum thrust)."""
        if self.params.version != self._params_version or (
                self.failures is not None and self.failures.version != self._failures_version):
            self._refresh()
        r, p, y, t = self._roll, self._pitch, self._yaw, self._thrust
        u = [r[i] * roll + p[i] * pitch + t[i] * thrust + y[i] * yaw for i in range(self.n)]
        self.saturated = False
        if min(u) >= 0.0 and max(u) <= 1.0:   # the common case: nothing saturates
            if not self._exact:
                self._status((roll, pitch, yaw, thrust), u)
            elif self.saturation_positive != _NONE or self.saturation_negative != _NONE or \
                    any(self.unallocated):
                self.unallocated = [0.0, 0.0, 0.0, 0.0]
                self.saturation_positive = [False, False, False]
                self.saturation_negative = [False, False, False]
            return u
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
        self._status((roll, pitch, yaw, thrust), u)
        return u

    def _status(self, setpoint, u) -> None:
        """PX4 control_allocator_status: unallocated = setpoint - B u; a torque axis counts as
        saturated (in the sign of what is missing) unless the whole torque was achieved."""
        un = self.unallocated
        for j in range(4):
            row, x = self._allocated[j], setpoint[j]
            for i in range(self.n):
                x -= row[i] * u[i]
            un[j] = x
        achieved = un[0] * un[0] + un[1] * un[1] + un[2] * un[2] < 1e-6
        for j in range(3):
            self.saturation_positive[j] = not achieved and un[j] > 1e-7
            self.saturation_negative[j] = not achieved and un[j] < -1e-7

    def wrench(self, u) -> np.ndarray:
        """Physical (roll, pitch, yaw torque N*m, thrust N) produced by rotor thrust fractions
        (CT is the thrust at full command, PX4's Thrust = CT * u^2 with u^2 the fraction)."""
        ct_max = max((g[7] for g in self.geometry), default=0.0)
        return self.effectiveness @ (np.asarray(u) * ct_max)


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
