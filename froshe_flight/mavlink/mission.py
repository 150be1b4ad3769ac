"""MAVLink mission protocol (upload, download, clear) for missions, fences and rally points.

Fences are validated before they are accepted; items are kept as MISSION_ITEM_INT so a
download returns what was uploaded. Missions and rally points persist in the instance's
state folder, as PX4's dataman keeps them on the SD card.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

from froshe_flight.mavlink.dialect import mavlink

M = mavlink
RETRY_S = 0.25          # re-request a missing item after this long (simulated time)
MAX_RETRIES = 5


@dataclass
class _Upload:
    link: object
    mission_type: int
    count: int
    sysid: int
    compid: int
    items: list = field(default_factory=list)
    last_request: float = 0.0
    retries: int = 0


def _as_int_item(msg, sysid, compid):
    """MISSION_ITEM (float lat/lon) -> MISSION_ITEM_INT, so storage has one form."""
    if msg.get_type() == "MISSION_ITEM_INT":
        return msg
    return M.MAVLink_mission_item_int_message(
        sysid, compid, msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
        msg.param1, msg.param2, msg.param3, msg.param4, int(round(msg.x * 1e7)),
        int(round(msg.y * 1e7)), msg.z, msg.mission_type)


_FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3",
           "param4", "x", "y", "z", "mission_type")
_PERSISTED = (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_RALLY)


class MissionServer:
    def __init__(self, sysid: int, compid: int, validate_fence, on_mission=None,
                 store: Path | None = None):
        self.sysid, self.compid = sysid, compid
        self.validate_fence = validate_fence        # items -> error text or None (and applies)
        self.on_mission = on_mission or (lambda items: None)
        self.stored: dict[int, list] = {M.MAV_MISSION_TYPE_MISSION: [],
                                        M.MAV_MISSION_TYPE_FENCE: [], M.MAV_MISSION_TYPE_RALLY: []}
        self.upload: _Upload | None = None
        self.store = Path(store) if store is not None else None
        self.load_error: str | None = None
        if self.store is not None and self.store.is_file():
            self._load()

    def _load(self) -> None:
        """Saved missions back; a broken file is reported and ignored, never fatal."""
        try:
            saved = json.loads(self.store.read_text())
            for mtype in _PERSISTED:
                items = [M.MAVLink_mission_item_int_message(
                    self.sysid, self.compid, *(_number(d[f], f) for f in _FIELDS))
                    for d in saved.get(str(mtype), [])]
                self.stored[mtype] = items
        except (OSError, ValueError, TypeError, KeyError, AttributeError, RecursionError) as exc:
            self.load_error = f"{self.store}: unreadable mission store ({type(exc).__name__}); empty"
            for mtype in _PERSISTED:
                self.stored[mtype] = []

    def save(self) -> None:
        if self.store is None:
            return
        data = {str(t): [{f: getattr(it, f) for f in _FIELDS} for it in self.stored[t]]
                for t in _PERSISTED}
        self.store.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.store.with_suffix(".tmp")
        tmp.write_text(json.dumps(data))
        os.replace(tmp, self.store)

    def _ack(self, link, sysid, compid, mission_type, result) -> None:
        link.send(M.MAVLink_mission_ack_message(sysid, compid, result, mission_type))

    def _request(self, up: _Upload, now: float) -> None:
        up.last_request = now
        up.link.send(M.MAVLink_mission_request_int_message(up.sysid, up.compid, len(up.items),
                                                           up.mission_type))

    def handle(self, link, msg, now: float) -> None:
        t = msg.get_type()
        mtype = getattr(msg, "mission_type", 0)
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if mtype not in self.stored:
            self._ack(link, *src, mtype, M.MAV_MISSION_UNSUPPORTED)
            return
        if t == "MISSION_COUNT":
            if msg.count == 0:
                self._apply(link, src, mtype, [])
                return
            self.upload = _Upload(link, mtype, msg.count, *src)
            self._request(self.upload, now)
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            up = self.upload
            if up is None or up.mission_type != mtype:
                return
            if msg.seq != len(up.items):
                return                                # duplicate or out of order: re-requested
            up.items.append(_as_int_item(msg, *src))
            up.retries = 0
            if len(up.items) == up.count:
                self.upload = None
                self._apply(link, src, mtype, up.items)
            else:
                self._request(up, now)
        elif t == "MISSION_REQUEST_LIST":
            link.send(M.MAVLink_mission_count_message(*src, len(self.stored[mtype]), mtype))
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self.stored[mtype]
            if msg.seq >= len(items):
                self._ack(link, *src, mtype, M.MAV_MISSION_INVALID_SEQUENCE)
                return
            it = items[msg.seq]
            out = M.MAVLink_mission_item_int_message(
                src[0], src[1], it.seq, it.frame, it.command, it.current, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, mtype)
            link.send(out)
        elif t == "MISSION_CLEAR_ALL":
            self._apply(link, src, mtype, [])

    def _apply(self, link, src, mtype, items) -> None:
        if mtype == M.MAV_MISSION_TYPE_FENCE:
            error = self.validate_fence(items)
            if error is not None:
                self._ack(link, *src, mtype, M.MAV_MISSION_ERROR)
                return
        self.stored[mtype] = list(items)
        self._ack(link, *src, mtype, M.MAV_MISSION_ACCEPTED)
        if mtype == M.MAV_MISSION_TYPE_MISSION:
            self.on_mission(self.stored[mtype])
        if mtype in _PERSISTED:
            self.save()

    def tick(self, now: float, scale: float = 1.0) -> None:
        """Re-request a missing item; give up after MAX_RETRIES with MAV_MISSION_ERROR."""
        up = self.upload
        if up is None or now - up.last_request < RETRY_S * scale:
            return
        up.retries += 1
        if up.retries > MAX_RETRIES:
            self._ack(up.link, up.sysid, up.compid, up.mission_type, M.MAV_MISSION_OPERATION_CANCELLED)
            self.upload = None
        else:
            self._request(up, now)


def _number(value, name: str):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}: not a number")
    if name.startswith("param") or name == "z":
        return float(value)
    if not math.isfinite(value) or value != int(value):
        raise ValueError(f"{name}: not an integer")
    return int(value)
