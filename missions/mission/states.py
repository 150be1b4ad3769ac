"""The mission's states by name, and the PX4 modes it commands and reads (HEARTBEAT custom_mode).
"""
from __future__ import annotations

import enum

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

OFFBOARD_MODE = 6 << 16
TAKEOFF_MODE = (4 << 16) | (2 << 24)
HOLD_MODE = (4 << 16) | (3 << 24)
RTL_MODE = (4 << 16) | (5 << 24)
LAND_MODE = (4 << 16) | (6 << 24)
MODE_LABELS = {OFFBOARD_MODE: "OFFBOARD", TAKEOFF_MODE: "AUTO.TAKEOFF", HOLD_MODE: "AUTO.LOITER",
               RTL_MODE: "AUTO.RTL", LAND_MODE: "AUTO.LAND"}


def mode_label(custom_mode: int | None) -> str:
    """PX4's name of a HEARTBEAT's custom_mode (the sub-mode's for AUTO)."""
    return "-" if custom_mode is None else MODE_LABELS.get(custom_mode) or \
        mavutil.interpret_px4_mode(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)


class State(enum.Enum):
    CONNECT = "connect"
    WAIT_HEALTH = "wait_health"
    UPLOAD_FENCE = "upload_fence"
    ARM = "arm"
    TAKEOFF = "takeoff"
    PRESTREAM = "prestream"
    OFFBOARD = "offboard"
    EXPLORE = "explore"
    RETURN = "return"
    RECOVER = "recover"
    LAND = "land"
    DONE = "done"
    ABORT = "abort"
    LINK_LOST = "link_lost"
    PILOT = "pilot"


# states in which the vehicle flies as the mission commanded: any other mode is not ours
WATCHED = (State.TAKEOFF, State.PRESTREAM, State.OFFBOARD, State.EXPLORE, State.RETURN,
           State.RECOVER, State.LAND, State.ABORT)
