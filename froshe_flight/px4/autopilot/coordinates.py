"""What a command's or setpoint's coordinates may be: the global frames PX4 takes, and a point that
can exist.
"""
from __future__ import annotations

from froshe_flight.mavlink.dialect import mavlink as M


INT32_MAX = 2 ** 31 - 1


_GLOBAL_FRAMES = (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                  M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, M.MAV_FRAME_GLOBAL,
                  M.MAV_FRAME_GLOBAL_RELATIVE_ALT)


def _on_earth(lat: float, lon: float, alt_m: float) -> bool:
    """A coordinate that can exist. PX4 checks only for NaN here; a home or target at
    latitude 1000 or 3000 km up cannot be flown to, nor carried by HOME_POSITION's fields."""
    return abs(lat) <= 90.0 and abs(lon) <= 180.0 and -1000.0 <= alt_m <= 50_000.0
