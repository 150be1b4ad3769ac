"""Frame and unit conversions (NED/FRD, geodetic, quaternions): small pure functions.

Quaternions are (w, x, y, z) tuples rotating body FRD vectors into NED (Hamilton product),
as in PX4. Plain floats: these run every physics tick, where numpy call overhead dominates.
Compiled kernels take the same laws over float64 arrays (`quat_to_dcm_into`).
"""
from __future__ import annotations

import math

from froshe_flight.jit import kernel

FT_M = 0.3048
LBF_N = 4.4482216152605
G_M_S2 = 9.80665
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3


def _radii(lat_rad: float) -> tuple[float, float]:
    """Meridian and prime-vertical radii of curvature at a latitude (WGS84)."""
    s = math.sin(lat_rad)
    w = 1.0 - WGS84_E2 * s * s
    return WGS84_A_M * (1.0 - WGS84_E2) / w ** 1.5, WGS84_A_M / math.sqrt(w)


class GeoOrigin:
    """A local tangent plane (NED) around a geodetic origin; exact to mm over a few km."""

    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float):
        self.lat_deg, self.lon_deg, self.alt_m = lat_deg, lon_deg, alt_m
        self._lat0 = math.radians(lat_deg)
        self._lon0 = math.radians(lon_deg)
        rm, rn = _radii(self._lat0)
        self._m_per_rad_n = rm + alt_m
        self._m_per_rad_e = (rn + alt_m) * math.cos(self._lat0)

    def to_ned(self, lat_rad: float, lon_rad: float, alt_m: float) -> tuple[float, float, float]:
        return ((lat_rad - self._lat0) * self._m_per_rad_n,
                (lon_rad - self._lon0) * self._m_per_rad_e,
                self.alt_m - alt_m)

    def to_geodetic(self, n: float, e: float, d: float) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m) of a local NED point."""
        return (math.degrees(self._lat0 + n / self._m_per_rad_n),
                math.degrees(self._lon0 + e / self._m_per_rad_e),
                self.alt_m - d)


def quat_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def euler_from_quat(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def quat_conj(q):
    return (q[0], -q[1], -q[2], -q[3])


def quat_normalize(q):
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_from_rotvec(rx: float, ry: float, rz: float):
    """Quaternion of a rotation vector (axis * angle), exact for any angle."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-9:
        return quat_normalize((1.0, rx / 2, ry / 2, rz / 2))
    s = math.sin(angle / 2) / angle
    return (math.cos(angle / 2), rx * s, ry * s, rz * s)


def quat_to_dcm(q):
    """Rotation matrix body->NED as three row tuples."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


@kernel("void(float64[::1], float64[::1])")
def quat_to_dcm_into(q, r):
    """quat_to_dcm for compiled callers: q (4) -> r (9), the three rows one after another."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r[0] = 1 - 2 * (y * y + z * z)
    r[1] = 2 * (x * y - w * z)
    r[2] = 2 * (x * z + w * y)
    r[3] = 2 * (x * y + w * z)
    r[4] = 1 - 2 * (x * x + z * z)
    r[5] = 2 * (y * z - w * x)
    r[6] = 2 * (x * z - w * y)
    r[7] = 2 * (y * z + w * x)
    r[8] = 1 - 2 * (x * x + y * y)


def rotate(r, v):
    """r (rows) @ v for 3-vectors held as tuples."""
    return (r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2])


def rotate_transposed(r, v):
    """r.T @ v: NED vector into the body frame."""
    return (r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
            r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
            r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2])


def wrap_pi(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
