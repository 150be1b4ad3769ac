"""MAVLink parameter protocol with PX4's bytewise int32 encoding, persisted per instance."""
from __future__ import annotations

import json
import os
import struct
from pathlib import Path

from froshe_flight.mavlink.dialect import mavlink

from froshe_flight.errors import ParamError
from froshe_flight.px4.params import Params


def encode(value, ptype: str) -> tuple[float, int]:
    """(param_value, param_type) as PX4 sends them: int32 bits carried in the float field."""
    if ptype == "int32":
        return struct.unpack("<f", struct.pack("<i", int(value)))[0], mavlink.MAV_PARAM_TYPE_INT32
    return float(value), mavlink.MAV_PARAM_TYPE_REAL32


def decode(value: float, mav_type: int, ptype: str) -> float:
    if mav_type in (mavlink.MAV_PARAM_TYPE_INT32, mavlink.MAV_PARAM_TYPE_UINT32,
                    mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_INT8,
                    mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_UINT16):
        return struct.unpack("<i", struct.pack("<f", value))[0]
    return int(round(value)) if ptype == "int32" and float(value).is_integer() else value


class ParamServer:
    def __init__(self, params: Params, store: Path | None, say):
        self.params = params
        self.store = store
        self.say = say
        self.names = sorted(params)
        self.defaults = dict(params)          # this vehicle's defaults (airframe included)
        self.load_errors: list[str] = []
        self.links: list = []                 # where an on-board change is announced
        if store is not None and store.is_file():
            self._load()

    def _load(self) -> None:
        """Restore saved values; a broken file or entry is reported and skipped, never fatal."""
        try:
            saved = json.loads(self.store.read_text())
            if not isinstance(saved, dict):
                raise ValueError("top level is not an object")
        except (OSError, ValueError) as exc:
            self.load_errors.append(f"{self.store}: unreadable parameter file ({exc}); defaults used")
            return
        for name, value in saved.items():
            try:
                self.params.set(name, value, str(self.store))
            except ParamError as exc:
                self.load_errors.append(str(exc))
        for err in self.load_errors:
            self.say(mavlink.MAV_SEVERITY_WARNING, err[-50:])

    def save(self) -> None:
        if self.store is None:
            return
        changed = {n: self.params[n] for n in self.names if self.params[n] != self.defaults[n]}
        self.store.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.store.with_suffix(".tmp")
        tmp.write_text(json.dumps(changed, indent=1, sort_keys=True))
        os.replace(tmp, self.store)

    def value_message(self, name: str):
        value, mtype = encode(self.params[name], self.params.definition(name).type)
        return mavlink.MAVLink_param_value_message(name.encode(), value, mtype, len(self.names),
                                                   self.names.index(name))

    def broadcast(self, name: str) -> None:
        """A change made on board (the shell's `param set`): PX4 sends the new PARAM_VALUE
        on every link, so ground stations keep their copy."""
        if self.links:
            msg = self.value_message(name)
            for link in self.links:
                link.send(msg)

    def handle(self, link, msg) -> None:
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            for name in self.names:
                link.send(self.value_message(name))
        elif t == "PARAM_REQUEST_READ":
            name = _name(msg.param_id)
            if msg.param_index >= 0:
                if msg.param_index < len(self.names):
                    link.send(self.value_message(self.names[msg.param_index]))
                else:
                    self._does_not_exist(link, msg, name, msg.param_index)
            elif name in self.params:
                link.send(self.value_message(name))
            else:
                self._does_not_exist(link, msg, name, -1)
        elif t == "PARAM_SET":
            name = _name(msg.param_id)
            if name not in self.params:
                self._does_not_exist(link, msg, name, -1)
                return
            try:
                value = decode(msg.param_value, msg.param_type, self.params.definition(name).type)
                self.params.set(name, value, "PARAM_SET")
                self.save()
            except ParamError as exc:
                self.say(mavlink.MAV_SEVERITY_WARNING, str(exc)[:50])
            link.send(self.value_message(name))   # the value now in force, changed or not


    @staticmethod
    def _does_not_exist(link, msg, name: str, index: int) -> None:
        """PX4 (mavlink_parameters.cpp) answers an unknown name or index with PARAM_ERROR, so a
        client need not wait for a timeout."""
        link.send(mavlink.MAVLink_param_error_message(
            msg.get_srcSystem(), msg.get_srcComponent(), name.encode()[:16], index,
            mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST))


def _name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\0", 1)[0]
