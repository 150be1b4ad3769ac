"""AUTO.MISSION: the uploaded mission flown item by item, as PX4's navigator does it
(navigator/mission.cpp, mission_block.cpp).

Items are MISSION_ITEM_INT as uploaded. A position item is reached inside its acceptance
radius (param2 if > 0, else NAV_ACC_RAD), within NAV_MC_ALT_RAD in height and, with a yaw
(param4), within MIS_YAW_ERR of it; then its hold time (param1) runs. DO_CHANGE_SPEED and
DO_JUMP act at once. NAV_RETURN_TO_LAUNCH hands over to RTL, NAV_LAND lands and completes
the mission on touchdown; after the last item the vehicle loiters. A mission started on the
ground climbs first (to the first item's height, at least MIS_TAKEOFF_ALT).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from froshe_flight.mavlink.dialect import mavlink

M = mavlink
_NAV_POSITION = {M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND,
                 M.MAV_CMD_NAV_LOITER_TIME, M.MAV_CMD_NAV_LOITER_UNLIM}
SUPPORTED = _NAV_POSITION | {M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_DO_CHANGE_SPEED,
                             M.MAV_CMD_DO_JUMP}
_FIRST_DO_COMMAND = 176      # DO_* and later commands we do not act on are passed over
_RELATIVE_FRAMES = {M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
_GLOBAL_FRAMES = _RELATIVE_FRAMES | {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT}


@dataclass
class Step:
    """What the navigator flies now: a target (local NED), the item's yaw, and how it ends."""
    target: tuple[float, float, float]
    yaw: float
    acceptance_m: float
    hold_s: float
    land: bool = False                   # land at the target once over it
    forever: bool = False                # NAV_LOITER_UNLIM: never reached


class Mission:
    """The mission items and the index of the one being flown (PX4's mission_result)."""

    def __init__(self, params):
        self.params = params
        self.items: list = []
        self.current = 0
        self.reached = -1                # last item reached, for MISSION_ITEM_REACHED
        self.finished = False
        self.jumps: dict[int, int] = {}  # DO_JUMP seq -> jumps taken

    def set_items(self, items: list) -> None:
        self.items = list(items)
        self.current, self.reached, self.finished, self.jumps = 0, -1, False, {}

    @property
    def valid(self) -> bool:
        """PX4's feasibility in brief: items we can fly, in a global frame, one position item."""
        if not any(it.command in _NAV_POSITION for it in self.items):
            return False
        return all((it.command in SUPPORTED or it.command >= _FIRST_DO_COMMAND)
                   and (it.command not in _NAV_POSITION or it.frame in _GLOBAL_FRAMES)
                   for it in self.items)

    def set_current(self, seq: int, reset_jumps: bool = False) -> bool:
        if not 0 <= seq < len(self.items):
            return False
        self.current, self.finished = seq, False
        if reset_jumps:
            self.jumps = {}
        return True

    # --- the navigator's side ----------------------------------------------------------
    def next_position_item(self, on_do):
        """Skip to the next position (or RTL) item from `current`, applying DO items with
        `on_do(item)`; returns that item or None at the end of the mission."""
        guard = 0
        while self.current < len(self.items):
            it = self.items[self.current]
            if it.command in _NAV_POSITION or it.command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                return it
            guard += 1
            if guard > 10 * len(self.items) + 10:
                return None                           # a jump loop without a position item
            if it.command == M.MAV_CMD_DO_JUMP:
                taken = self.jumps.get(it.seq, 0)
                target, repeat = int(it.param1), int(it.param2)
                if taken < repeat and 0 <= target < len(self.items):
                    self.jumps[it.seq] = taken + 1
                    self.reached = it.seq
                    self.current = target
                    continue
            else:
                on_do(it)
            self.reached = it.seq
            self.current += 1
        return None

    def peek_next_position(self):
        """The position item after the current one, if the mission flies straight on to it
        (no DO_JUMP between, which is only known when taken): PX4's triplet 'next'."""
        for it in self.items[self.current + 1:]:
            if it.command in _NAV_POSITION:
                return it
            if it.command in (M.MAV_CMD_DO_JUMP, M.MAV_CMD_NAV_RETURN_TO_LAUNCH):
                return None
        return None

    def item_reached(self) -> None:
        self.reached = self.current
        self.current += 1
        if self.current >= len(self.items):
            self.finished = True

    def step_for(self, it, to_local, home_alt_m: float, pos, here_latlon) -> Step:
        """The navigator's target for position item `it` (`to_local(lat, lon, alt_amsl)`)."""
        p = self.params
        alt = it.z + (home_alt_m if it.frame in _RELATIVE_FRAMES else 0.0)
        here = (it.x == 0 and it.y == 0) or it.command == M.MAV_CMD_NAV_TAKEOFF
        lat, lon = here_latlon if here else (it.x * 1e-7, it.y * 1e-7)   # 0/0: here (PX4 #28792)
        n, e, d = to_local(lat, lon, alt if math.isfinite(alt) else home_alt_m)
        if here:
            n, e = pos[0], pos[1]
        if not math.isfinite(alt):
            d = pos[2]
        acceptance = it.param2 if it.command == M.MAV_CMD_NAV_WAYPOINT and it.param2 > 0 \
            else p["NAV_ACC_RAD"]
        yaw = math.radians(it.param4) if it.command == M.MAV_CMD_NAV_WAYPOINT and \
            math.isfinite(it.param4) else math.nan
        hold = it.param1 if it.command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME) \
            and math.isfinite(it.param1) and it.param1 > 0 else 0.0
        return Step((n, e, d), yaw, acceptance, hold, land=it.command == M.MAV_CMD_NAV_LAND,
                    forever=it.command == M.MAV_CMD_NAV_LOITER_UNLIM)
