"""The MAVLink dialect the emulated PX4 speaks: `development`, as px4_sitl_default is built.

development includes common with the same CRC extras, so clients on common (MAVSDK, the
mission computer) decode everything they know and skip the rest (CURRENT_MODE,
AVAILABLE_MODES, AVAILABLE_MODES_MONITOR). PROTOCOL_VERSION (id 300), which PX4's MAVLink
library still defines and PX4 sends on MAV_CMD_REQUEST_PROTOCOL_VERSION, is no longer in
pymavlink's XML: its definition is added here, so both ends can encode and decode it.
"""
from __future__ import annotations

import struct

from pymavlink.dialects.v20 import development as mavlink

MAVLINK_MSG_ID_PROTOCOL_VERSION = 300


class MAVLink_protocol_version_message(mavlink.MAVLink_message):
    """PROTOCOL_VERSION: version (x100), min / max versions, spec and library git hashes."""
    id = MAVLINK_MSG_ID_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash",
                  "library_version_hash"]
    ordered_fieldnames = fieldnames
    fieldtypes = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name: dict = {}
    native_format = bytearray(b"<HHHBB")
    orders = [0, 1, 2, 3, 4]
    lengths = [1, 1, 1, 8, 8]
    array_lengths = [0, 0, 0, 8, 8]
    crc_extra = 217            # x25 over the definition, as mavgen computes it
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(self, version: int, min_version: int, max_version: int,
                 spec_version_hash, library_version_hash):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = list(spec_version_hash)
        self.library_version_hash = list(library_version_hash)

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.version, self.min_version, self.max_version, *self.spec_version_hash,
            *self.library_version_hash), force_mavlink1=force_mavlink1)


mavlink.MAVLINK_MSG_ID_PROTOCOL_VERSION = MAVLINK_MSG_ID_PROTOCOL_VERSION
mavlink.MAVLink_protocol_version_message = MAVLink_protocol_version_message
mavlink.mavlink_map.setdefault(MAVLINK_MSG_ID_PROTOCOL_VERSION, MAVLink_protocol_version_message)

MAVLINK_MSG_ID_PLAY_TUNE_V2 = 400


class MAVLink_play_tune_v2_message(mavlink.MAVLink_message):
    """PLAY_TUNE_V2: a tune in the given TUNE_FORMAT (1: QBasic 1.1). PX4's tune_control takes
    it and MAVSDK's tune plugin sends it; pymavlink's XML no longer defines it."""
    id = MAVLINK_MSG_ID_PLAY_TUNE_V2
    msgname = "PLAY_TUNE_V2"
    fieldnames = ["target_system", "target_component", "format", "tune"]
    ordered_fieldnames = ["format", "target_system", "target_component", "tune"]
    fieldtypes = ["uint8_t", "uint8_t", "uint32_t", "char"]
    fielddisplays_by_name: dict = {}
    fieldenums_by_name: dict = {}
    fieldunits_by_name: dict = {}
    native_format = bytearray(b"<IBBc")
    orders = [1, 2, 0, 3]
    lengths = [1, 1, 1, 1]
    array_lengths = [0, 0, 0, 248]
    crc_extra = 110            # x25 over the definition, as mavgen computes it
    unpacker = struct.Struct("<IBB248s")
    instance_field = None
    instance_offset = -1

    def __init__(self, target_system: int, target_component: int, format: int, tune: bytes):
        mavlink.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.target_system, self.target_component, self.format = target_system, target_component, format
        self._tune_raw = tune
        self.tune = tune.split(b"\x00", 1)[0].decode("ascii", errors="replace")

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.format, self.target_system, self.target_component, self._tune_raw),
            force_mavlink1=force_mavlink1)


mavlink.MAVLINK_MSG_ID_PLAY_TUNE_V2 = MAVLINK_MSG_ID_PLAY_TUNE_V2
mavlink.MAVLink_play_tune_v2_message = MAVLink_play_tune_v2_message
mavlink.mavlink_map.setdefault(MAVLINK_MSG_ID_PLAY_TUNE_V2, MAVLink_play_tune_v2_message)
