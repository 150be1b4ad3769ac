"""OBSTACLE_DISTANCE encoding and decoding of a 360-degree scan (MAV_FRAME_BODY_FRD).

Several messages of 72 beams each, told apart by angle_offset; uint16 centimetres with
max_distance + 1 meaning "no return", as PX4's companion-LiDAR drivers send them. Shared by
the emulated autopilot (encode) and the mission side (decode), which sees only MAVLink; so is
the geometry of a body-fixed scan's beams at an attitude (the simulated LiDAR casts them, the
map places them).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from froshe_flight.mavlink.dialect import mavlink

UINT16_MAX = 65535
OBSTACLE_DISTANCE_BEAMS = 72          # distances[] per OBSTACLE_DISTANCE message


def obstacle_distance_messages(ranges: np.ndarray, time_usec: int, cfg) -> list:
    """OBSTACLE_DISTANCE messages covering all beams (72 per message, angle_offset per chunk)."""
    inc = 360.0 / len(ranges)
    max_cm = int(round(cfg.range_m * 100))
    cm = np.where(np.isfinite(ranges), np.round(ranges * 100), max_cm + 1)
    cm = np.clip(cm, int(cfg.min_range_m * 100), max_cm + 1).astype(int)
    msgs = []
    for k in range(0, len(ranges), OBSTACLE_DISTANCE_BEAMS):
        chunk = cm[k:k + OBSTACLE_DISTANCE_BEAMS].tolist()
        msgs.append(mavlink.MAVLink_obstacle_distance_message(
            time_usec, mavlink.MAV_DISTANCE_SENSOR_LASER, chunk, 0,
            int(cfg.min_range_m * 100), max_cm, inc, k * inc, mavlink.MAV_FRAME_BODY_FRD))
    return msgs


def ranges_from_messages(msgs) -> tuple[np.ndarray, np.ndarray, float]:
    """(angles_rad body FRD, ranges_m with inf for no return, max_range_m) of one scan, its
    messages taken as rows of one (messages, 72) array."""
    if not msgs:
        return np.array([]), np.array([]), 0.0
    d = np.array([m.distances for m in msgs], dtype=float)
    inc = np.array([m.increment_f if m.increment_f > 0 else float(m.increment) for m in msgs])
    offset = np.array([m.angle_offset for m in msgs], dtype=float)
    max_cm = np.array([m.max_distance for m in msgs], dtype=float)
    used = d != UINT16_MAX
    angles = np.radians((offset[:, None] + np.arange(d.shape[1]) * inc[:, None])[used])
    ranges = np.where(d > max_cm[:, None], np.inf, d / 100.0)[used]
    return angles, ranges, msgs[-1].max_distance / 100.0


@dataclass(frozen=True)
class Beams:
    """The beams of one scan in the world: bearing from the heading (`rel`, increasing with
    the beam index while |roll|, |pitch| < 90 deg), horizontal unit directions (ux north,
    uy east), horizontal share c = cos(elevation) and vertical share s = sin(elevation), up."""
    rel: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    c: np.ndarray
    s: np.ndarray


def beam_geometry(angles_body: np.ndarray, roll: float, pitch: float, yaw: float) -> Beams:
    """Each body beam (cos a, sin a, 0) turned by the attitude R = Rz(yaw) Ry(pitch) Rx(roll).

    The tilt's azimuth shift is taken as an offset to a (atan2 of the cross and dot products),
    so a level body gives back yaw + a and c = 1 exactly: level ranges do not change."""
    ca, sa = _body_trig(angles_body)
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    tx = cp * ca + sp * sr * sa                    # Ry(pitch) Rx(roll) (ca, sa, 0)
    ty = cr * sa
    tz = -sp * ca + cp * sr * sa                   # down positive
    shift = np.arctan2(ca * ty - sa * tx, ca * tx + sa * ty)
    rel = angles_body + shift
    psi = yaw + rel
    return Beams(rel, np.cos(psi), np.sin(psi), np.sqrt(1.0 - np.minimum(tz * tz, 1.0)), -tz)


_TRIG: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _body_trig(angles_body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of a scan's body angles, which a LiDAR keeps from scan to scan: computed
    once per set of angles (read only: a caller must not write into them)."""
    key = (angles_body.dtype.str, angles_body.tobytes())
    trig = _TRIG.get(key)
    if trig is None:
        if len(_TRIG) >= 16:
            _TRIG.clear()
        trig = _TRIG[key] = (np.cos(angles_body), np.sin(angles_body))
    return trig
