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

from froshe_flight.jit import kernel
from froshe_flight.px4.params import Params
from froshe_flight.px4.control.mathlib import SaturationFlags

MAX_ROTORS = 8                                  # PX4's max_num_mc_motors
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


class ControlAllocator(SaturationFlags):
    """Normalised torque (roll, pitch, yaw in [-1, 1]) + collective thrust [0, 1] -> rotor thrusts."""

    def __init__(self, params: Params, failures=None):
        self.params = params
        self.failures = failures              # FailureInjector: motors reported failed
        self.saturated = False
        self.status = np.zeros(10)            # control_allocator_status, the two views below
        self.unallocated = self.status[:4]    # setpoint - allocated: roll, pitch, yaw, thrust
        self.sat = self.status[4:]            # positive (0:3) / negative (3:6) saturation, 0/1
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
        # 8 x n: the mixer's rows (roll, pitch, yaw, thrust), then the allocated control's
        self.rows = np.ascontiguousarray(np.vstack((mix.T, allocated)))
        # full rank: whatever fits in [0, 1] is allocated exactly (nothing to report)
        self.exact = bool(self.n) and bool(np.allclose(allocated @ mix, np.eye(4), atol=1e-9))
        self.u = np.zeros(self.n)             # the last allocation
        self._params_version = self.params.version

    def refresh(self) -> None:
        """Rebuild when a CA_* parameter changed (checked only after some parameter did) or
        a motor failure is reported with CA_FAILURE_MODE 1."""
        f = self.failures
        if self.params.version == self._params_version and (
                f is None or f.version == self._failures_version):
            return
        self._params_version = self.params.version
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
        self.refresh()
        self.saturated = allocate_rotors(self.rows, self.exact, roll, pitch, yaw, thrust, self.u,
                                         self.status)
        return self.u.tolist()

    def wrench(self, u) -> np.ndarray:
        """Physical (roll, pitch, yaw torque N*m, thrust N) produced by rotor thrust fractions
        (CT is the thrust at full command, PX4's Thrust = CT * u^2 with u^2 the fraction)."""
        ct_max = max((g[7] for g in self.geometry), default=0.0)
        return self.effectiveness @ (np.asarray(u) * ct_max)


@kernel("float64(float64[::1], float64[:, ::1], int64, float64, float64)")
def _gain(u, rows, d, lo, hi):
    """Step along mixer row `d` that brings the most saturated rotors back into [lo, hi]."""
    k_min = k_max = 0.0
    for i in range(u.shape[0]):
        di = rows[d, i]
        if abs(di) < 1e-6:
            continue
        ui = u[i]
        if ui < lo:
            k = (lo - ui) / di
            k_min = k if k < k_min else k_min
            k_max = k if k > k_max else k_max
        if ui > hi:
            k = (hi - ui) / di
            k_min = k if k < k_min else k_min
            k_max = k if k > k_max else k_max
    return k_min + k_max


@kernel("void(float64[::1], float64[:, ::1], int64, float64, float64)")
def _desaturate(u, rows, d, lo, hi):
    """Move u along mixer row d until it fits [lo, hi] as well as it can (PX4
    desaturateActuators)."""
    k = _gain(u, rows, d, lo, hi)
    if k != 0.0:
        for i in range(u.shape[0]):
            u[i] += k * rows[d, i]
        k = _gain(u, rows, d, lo, hi)
        if k != 0.0:
            for i in range(u.shape[0]):
                u[i] += 0.5 * k * rows[d, i]


@kernel("void(float64[:, ::1], float64, float64, float64, float64, float64[::1], float64[::1])")
def _status(rows, roll, pitch, yaw, thrust, u, status):
    """PX4 control_allocator_status: unallocated = setpoint - B u; a torque axis counts as
    saturated (in the sign of what is missing) unless the whole torque was achieved."""
    setpoint = (roll, pitch, yaw, thrust)
    un = status                               # unallocated 0:4, saturation 4:10
    for j in range(4):
        x = setpoint[j]
        for i in range(u.shape[0]):
            x -= rows[4 + j, i] * u[i]
        un[j] = x
    achieved = un[0] * un[0] + un[1] * un[1] + un[2] * un[2] < 1e-6
    for j in range(3):
        status[4 + j] = 1.0 if not achieved and un[j] > 1e-7 else 0.0
        status[7 + j] = 1.0 if not achieved and un[j] < -1e-7 else 0.0


@kernel("boolean(float64[:, ::1], boolean, float64, float64, float64, float64, float64[::1], "
        "float64[::1])")
def allocate_rotors(rows, exact, roll, pitch, yaw, thrust, u, status):
    """Rotor thrusts into u (rows: ControlAllocator.rows); unallocated control and saturation
    into status (ControlAllocator.status). Returns whether a rotor was clipped."""
    n = u.shape[0]
    for i in range(n):
        u[i] = rows[0, i] * roll + rows[1, i] * pitch + rows[3, i] * thrust + rows[2, i] * yaw
    lo = hi = u[0] if n else 0.0              # Python's min()/max() order (NaN included)
    for i in range(1, n):
        lo = u[i] if u[i] < lo else lo
        hi = u[i] if u[i] > hi else hi
    if lo >= 0.0 and hi <= 1.0:               # the common case: nothing saturates
        if not exact:
            _status(rows, roll, pitch, yaw, thrust, u, status)
        else:
            for j in range(10):
                status[j] = 0.0
        return False
    for i in range(n):
        u[i] = rows[0, i] * roll + rows[1, i] * pitch + rows[3, i] * thrust
    _desaturate(u, rows, 3, 0.0, 1.0)
    for i in range(n):
        u[i] += rows[2, i] * yaw
    _desaturate(u, rows, 2, 0.0, 1.0)
    _desaturate(u, rows, 3, 0.0, 1.15)        # PX4: a little thrust may give way to keep some yaw
    saturated = False
    for i in range(n):
        if u[i] < 0.0:
            u[i] = 0.0
            saturated = True
        elif u[i] > 1.0:
            u[i] = 1.0
            saturated = True
    _status(rows, roll, pitch, yaw, thrust, u, status)
    return saturated
