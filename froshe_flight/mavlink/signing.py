"""MAVLink 2 message signing as PX4 supports it (mavlink_sign_control, PX4 v1.18).

Off until a key is set with SETUP_SIGNING; from then on every link signs what it sends and
accepts unsigned (or wrongly signed, or MAVLink 1) frames only for HEARTBEAT and
RADIO_STATUS. The key and timestamp persist in the instance's state folder (PX4 keeps them
on the SD card), so signing survives a restart; an all-zero key with timestamp 0 — which,
once signing is on, must itself arrive signed — turns it off again. pymavlink does the
cryptography and the replay check.
"""
from __future__ import annotations

import os
import struct
from pathlib import Path

from froshe_flight.mavlink.dialect import mavlink

KEY_FILE = "mavlink-signing-key.bin"
_UNSIGNED_OK = frozenset({mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS})


def _accept_unsigned(mav, msg_id: int) -> bool:
    return msg_id in _UNSIGNED_OK


class Signing:
    """The vehicle's signing key, applied to each of its links."""

    def __init__(self, folder: Path | None, say):
        self.path = Path(folder) / KEY_FILE if folder is not None else None
        self.say = say
        self.key: bytes | None = None
        self.timestamp = 0
        self.links: list = []
        if self.path is not None and self.path.is_file():
            self._load()

    def _load(self) -> None:
        data = self.path.read_bytes()
        if len(data) != 40:
            self.say(mavlink.MAV_SEVERITY_WARNING, "Signing key file invalid: signing off")
            return
        key, (ts,) = data[:32], struct.unpack("<Q", data[32:])
        if any(key):
            self.key, self.timestamp = key, ts

    def attach(self, link) -> None:
        self.links.append(link)
        self._apply(link)

    def _apply(self, link) -> None:
        s = link.mav.signing
        s.secret_key = self.key
        s.sign_outgoing = self.key is not None
        s.allow_unsigned_callback = _accept_unsigned if self.key is not None else None
        s.timestamp = max(s.timestamp, self.timestamp)
        s.link_id = self.links.index(link) & 0xFF

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def setup(self, msg) -> None:
        """SETUP_SIGNING: a new key and initial timestamp, or all zero to turn signing off."""
        key = bytes(msg.secret_key)
        off = not any(key) and msg.initial_timestamp == 0
        self.key = None if off else key
        self.timestamp = 0 if off else int(msg.initial_timestamp)
        for link in self.links:
            self._apply(link)
        self.save()
        self.say(mavlink.MAV_SEVERITY_INFO, "Signing disabled" if off else "Signing key set")

    def save(self) -> None:
        if self.path is None:
            return
        if self.key is None:
            self.path.unlink(missing_ok=True)
            return
        ts = max([self.timestamp, *(link.mav.signing.timestamp for link in self.links)])
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_bytes(self.key + struct.pack("<Q", ts))
        os.chmod(tmp, 0o600)
        os.replace(tmp, self.path)
