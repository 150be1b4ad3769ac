"""PX4 flight modes and their HEARTBEAT encoding (custom_mode = main << 16 | sub << 24)."""
from __future__ import annotations

import enum

from froshe_flight.mavlink.dialect import mavlink


class Px4Mode(enum.Enum):
    """(main, sub) per px4_custom_mode.h; only the modes a multirotor offers here."""
    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    ORBIT = (3, 1)              # PX4 reports NAVIGATION_STATE_ORBIT as POSCTL / POSCTL_ORBIT
    AUTO_READY = (4, 1)
    AUTO_TAKEOFF = (4, 2)
    AUTO_LOITER = (4, 3)
    AUTO_MISSION = (4, 4)
    AUTO_RTL = (4, 5)
    AUTO_LAND = (4, 6)
    AUTO_FOLLOW_TARGET = (4, 8)
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def main(self) -> int:
        return self.value[0]

    @property
    def sub(self) -> int:
        return self.value[1]

    @property
    def custom_mode(self) -> int:
        return (self.main << 16) | (self.sub << 24)

    @property
    def is_auto(self) -> bool:
        return self.main == 4

    @property
    def label(self) -> str:
        return self.name.replace("_", ".", 1) if self.is_auto else self.name

    @classmethod
    def from_main_sub(cls, main: int, sub: int) -> "Px4Mode | None":
        if main == 4 and sub == 0:
            sub = 3                         # PX4: AUTO with no sub mode means Loiter
        for mode in cls:
            if mode.value == (main, 0 if main != 4 else sub):
                return mode               # (ORBIT is entered with DO_ORBIT, not a mode change)
        return None


#: PX4's vehicle_status nav_state of each mode (what CURRENT_MODE / AVAILABLE_MODES index)
NAV_STATE = {Px4Mode.MANUAL: 0, Px4Mode.ALTCTL: 1, Px4Mode.POSCTL: 2, Px4Mode.AUTO_MISSION: 3,
             Px4Mode.AUTO_LOITER: 4, Px4Mode.AUTO_RTL: 5, Px4Mode.ACRO: 10, Px4Mode.OFFBOARD: 14,
             Px4Mode.STABILIZED: 15, Px4Mode.AUTO_TAKEOFF: 17, Px4Mode.AUTO_LAND: 18,
             Px4Mode.AUTO_FOLLOW_TARGET: 19, Px4Mode.ORBIT: 21}
#: lib/modes/ui.hpp nav_state_names, for the modes above
MODE_NAMES = {Px4Mode.MANUAL: "Manual", Px4Mode.ALTCTL: "Altitude", Px4Mode.POSCTL: "Position",
              Px4Mode.AUTO_MISSION: "Mission", Px4Mode.AUTO_LOITER: "Hold",
              Px4Mode.AUTO_RTL: "Return", Px4Mode.ACRO: "Acro", Px4Mode.OFFBOARD: "Offboard",
              Px4Mode.STABILIZED: "Stabilized", Px4Mode.AUTO_TAKEOFF: "Takeoff",
              Px4Mode.AUTO_LAND: "Land", Px4Mode.AUTO_FOLLOW_TARGET: "Follow Target",
              Px4Mode.ORBIT: "Orbit"}
#: lib/modes/standard_modes.hpp for a multicopter (others are MAV_STANDARD_MODE_NON_STANDARD)
STANDARD_MODE = {Px4Mode.AUTO_RTL: mavlink.MAV_STANDARD_MODE_SAFE_RECOVERY,
                 Px4Mode.AUTO_MISSION: mavlink.MAV_STANDARD_MODE_MISSION,
                 Px4Mode.AUTO_LAND: mavlink.MAV_STANDARD_MODE_LAND,
                 Px4Mode.AUTO_TAKEOFF: mavlink.MAV_STANDARD_MODE_TAKEOFF,
                 Px4Mode.ALTCTL: mavlink.MAV_STANDARD_MODE_ALTITUDE_HOLD,
                 Px4Mode.POSCTL: mavlink.MAV_STANDARD_MODE_POSITION_HOLD,
                 Px4Mode.ORBIT: mavlink.MAV_STANDARD_MODE_ORBIT}

#: Modes flown from sticks (MANUAL_CONTROL); they need manual control input to arm and fly.
MANUAL_INPUT_MODES = {Px4Mode.POSCTL, Px4Mode.ALTCTL, Px4Mode.STABILIZED, Px4Mode.MANUAL,
                      Px4Mode.ACRO}
#: Modes this autopilot flies (others are refused with MAV_RESULT_UNSUPPORTED).
FLOWN_MODES = {Px4Mode.POSCTL, Px4Mode.ALTCTL, Px4Mode.STABILIZED, Px4Mode.MANUAL,
               Px4Mode.ACRO, Px4Mode.AUTO_TAKEOFF,
               Px4Mode.AUTO_LOITER, Px4Mode.AUTO_RTL, Px4Mode.AUTO_LAND, Px4Mode.AUTO_MISSION,
               Px4Mode.OFFBOARD, Px4Mode.ORBIT, Px4Mode.AUTO_FOLLOW_TARGET}
#: Modes PX4 never arms in (mode_req_prevent_arming): switch to another mode first.
PREVENTS_ARMING = {Px4Mode.AUTO_FOLLOW_TARGET}


class LandedState(enum.IntEnum):
    UNDEFINED = mavlink.MAV_LANDED_STATE_UNDEFINED
    ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
    IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
    TAKEOFF = mavlink.MAV_LANDED_STATE_TAKEOFF
    LANDING = mavlink.MAV_LANDED_STATE_LANDING


def base_mode(mode: Px4Mode, armed: bool) -> int:
    """HEARTBEAT base_mode as PX4 fills it (HEARTBEAT.hpp)."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if mode in (Px4Mode.MANUAL, Px4Mode.ACRO, Px4Mode.STABILIZED, Px4Mode.ALTCTL,
                Px4Mode.POSCTL, Px4Mode.ORBIT):
        flags |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if mode != Px4Mode.ACRO:              # a multicopter's Manual is stabilized (PX4)
        flags |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode.is_auto or mode == Px4Mode.OFFBOARD:
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    return flags
