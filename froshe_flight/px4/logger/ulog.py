"""A streaming ULog writer (PX4's file format, docs.px4.io "ULog File Format", version 1).

pyulog, PX4's own parser, reads these files (the tests check it) but writes only whole logs
from memory; PX4's logger streams, so that a crash loses at most the unflushed tail. This
writer does the same: the definitions first (flags, info, parameters, formats), then
subscriptions, data, logged strings and a sync marker that also flushes the file.
"""
from __future__ import annotations

import struct
from pathlib import Path

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC_MAGIC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))

#: ULog field types -> struct codes (little endian, no alignment: ULog records are packed)
CODES = {"int8_t": "b", "uint8_t": "B", "int16_t": "h", "uint16_t": "H", "int32_t": "i",
         "uint32_t": "I", "int64_t": "q", "uint64_t": "Q", "float": "f", "double": "d",
         "bool": "?", "char": "c"}


def struct_for(fields: list[tuple[str, str]]) -> struct.Struct:
    """The packed record of `fields` [(type, name)], a type like "float[3]" an array."""
    codes = []
    for ctype, _ in fields:
        base, _, n = ctype.partition("[")
        codes.append(f"{int(n[:-1]) if n else 1}{CODES[base]}")
    return struct.Struct("<" + "".join(codes))


def format_string(name: str, fields: list[tuple[str, str]]) -> str:
    return f"{name}:" + "".join(f"{ctype} {fname};" for ctype, fname in fields)


class ULogWriter:
    """One .ulg file. Definitions are written by `define`; `start` ends them (ULog puts every
    format and parameter before the first subscription)."""

    def __init__(self, path: Path, timestamp_us: int):
        self.path = Path(path)
        self.start_us = timestamp_us
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._file.write(MAGIC + bytes((VERSION,)) + struct.pack("<Q", timestamp_us))
        # flag bits: compat bit 0 = default parameters present, no incompat flags, no appended data
        self._message(b"B", bytes((1,)) + bytes(7) + bytes(8) + struct.pack("<3Q", 0, 0, 0))
        self._msg_ids: dict[str, int] = {}

    @property
    def bytes_written(self) -> int:
        return self._file.tell()

    def _message(self, kind: bytes, payload: bytes) -> None:
        if len(payload) > 0xFFFF:
            raise ValueError(f"ULog message of {len(payload)} bytes does not fit")
        self._file.write(struct.pack("<HB", len(payload), kind[0]) + payload)

    @staticmethod
    def _keyed(key: str, value: bytes) -> bytes:
        k = key.encode()
        return bytes((len(k),)) + k + value

    def info(self, key: str, value, ctype: str | None = None) -> None:
        """An 'I' message: str values as char[len], int as uint32_t (negative: int32_t) unless
        `ctype` names the type."""
        if ctype is not None:
            self._message(b"I", self._keyed(f"{ctype} {key}", struct.pack("<" + CODES[ctype], value)))
        elif isinstance(value, str):
            raw = value.encode()
            self._message(b"I", self._keyed(f"char[{len(raw)}] {key}", raw))
        elif isinstance(value, int) and value < 0:
            self._message(b"I", self._keyed(f"int32_t {key}", struct.pack("<i", value)))
        else:
            self._message(b"I", self._keyed(f"uint32_t {key}", struct.pack("<I", value)))

    def parameter(self, name: str, value, is_int: bool) -> None:
        if is_int:
            self._message(b"P", self._keyed(f"int32_t {name}", struct.pack("<i", int(value))))
        else:
            self._message(b"P", self._keyed(f"float {name}", struct.pack("<f", float(value))))

    def default_parameter(self, name: str, value, is_int: bool) -> None:
        """A 'Q' message: the system default (bit 0) of a parameter whose value differs."""
        key = f"int32_t {name}" if is_int else f"float {name}"
        raw = struct.pack("<i", int(value)) if is_int else struct.pack("<f", float(value))
        self._message(b"Q", bytes((1,)) + self._keyed(key, raw))

    def format(self, name: str, fields: list[tuple[str, str]]) -> None:
        self._message(b"F", format_string(name, fields).encode())

    def subscribe(self, name: str, multi_id: int = 0) -> int:
        msg_id = len(self._msg_ids)
        self._msg_ids[name] = msg_id
        self._message(b"A", struct.pack("<BH", multi_id, msg_id) + name.encode())
        return msg_id

    def data(self, msg_id: int, record: bytes) -> None:
        self._file.write(struct.pack("<HBH", len(record) + 2, 0x44, msg_id) + record)

    def logged(self, level: int, timestamp_us: int, text: str) -> None:
        """An 'L' message; level as PX4 writes it, the ASCII digit of the MAVLink severity."""
        self._message(b"L", struct.pack("<BQ", 0x30 + level, timestamp_us) + text.encode())

    def sync(self) -> None:
        """A sync marker, and the file flushed: what was logged so far survives a crash."""
        self._message(b"S", SYNC_MAGIC)
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
