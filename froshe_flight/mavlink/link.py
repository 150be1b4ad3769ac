"""One MAVLink 2 link of the autopilot: encode/decode with pymavlink, counters, tlog."""
from __future__ import annotations

import enum
import struct
from pathlib import Path

from froshe_flight.mavlink.dialect import mavlink

#: tlog timestamps: a fixed epoch plus simulated time (the wall clock never enters)
EPOCH_BASE_US = 1_767_225_600_000_000        # 2026-01-01T00:00:00Z
#: what PX4 may queue on a UDP link per MAVLink iteration (get_free_tx_buf: 1500 * 10); its
#: bulk senders (log download, FTP bursts) fill up to it each time
UDP_TX_BUFFER_BYTES = 1500 * 10


def next_slot_us(due_us: int, interval_us: int, now_us: int) -> int:
    """The next send time of a fixed-rate schedule just served at `now_us`: one interval on
    (no drift), or one interval from now after a gap."""
    nxt = due_us + interval_us
    return nxt if nxt > now_us else now_us + interval_us


def tlog_entry(unix_us: int, packet: bytes) -> bytes:
    """One .tlog record as QGC and MAVProxy write it: big-endian UNIX microseconds, packet."""
    return struct.pack(">Q", unix_us) + bytes(packet)


class LinkKind(enum.Enum):
    NORMAL = "normal"        # GCS link (QGC, MAVProxy)
    ONBOARD = "onboard"      # API / offboard link (MAVSDK, mission computer)


class MavlinkLink:
    def __init__(self, transport, kind: LinkKind, sysid: int, compid: int, clock,
                 name: str = ""):
        self.transport = transport
        self.kind = kind
        self.clock = clock
        self.name = name or kind.value
        self.mav = mavlink.MAVLink(self, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.rx_packets = 0
        self.rx_bad = 0
        self.tx_packets = 0
        self._tlog = None
        self.intervals_us: dict[int, int] = {}
        self.next_due_us: dict[int, int] = {}
        self.next_stream_us = 0                    # earliest of next_due_us
        self.scan_interval_us: int | None = 0      # OBSTACLE_DISTANCE: 0 every scan, None off
        self._next_scan_us = 0

    def scan_due(self, now_us: int) -> bool:
        """Whether this scan goes out on this link (SET_MESSAGE_INTERVAL can thin scans)."""
        interval = self.scan_interval_us
        if interval is None or now_us < self._next_scan_us:
            return False
        if interval:
            self._next_scan_us = next_slot_us(self._next_scan_us, interval, now_us)
        return True

    def set_scan_interval(self, interval_us: int | None, now_us: int) -> None:
        self.scan_interval_us = interval_us
        self._next_scan_us = now_us

    # pymavlink calls write() with each packed message
    def write(self, buf: bytes) -> None:
        self.transport.send(buf)
        self.tx_packets += 1
        if self._tlog is not None:
            self._record(buf)

    def send(self, msg) -> None:
        self.mav.send(msg)

    def receive(self) -> list:
        """Decode everything that arrived; malformed bytes are counted, never raised."""
        msgs = []
        for data in self.transport.receive():
            if self._tlog is not None:
                self._record(data)
            decoded = self._decode_one(data)
            if decoded is None:                        # not one whole MAVLink 2 frame
                try:
                    decoded = self.mav.parse_buffer(data) or []
                except Exception:                      # pymavlink raises on some garbage
                    decoded = []
                    self.rx_bad += 1
                if len(self.mav.buf) > self.mav.buf_index:
                    self.rx_bad += 1                   # a datagram ends inside a message
                self._reset_parser()
            for m in decoded:
                if m.get_type() == "BAD_DATA":
                    self.rx_bad += 1
                else:
                    self.rx_packets += 1
                    msgs.append(m)
        return msgs

    def _decode_one(self, data: bytes) -> list | None:
        """A datagram holding exactly one MAVLink 2 frame (what PX4 and every link here send
        per datagram) goes straight to pymavlink's `decode`, as its robust parser would pass
        it, without the parser's byte-wise framing; None for anything else (the parser's)."""
        n = len(data)
        if n < mavlink.HEADER_LEN_V2 + 2 or data[0] != mavlink.PROTOCOL_MARKER_V2 or \
                n != data[1] + mavlink.HEADER_LEN_V2 + 2 + \
                (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if data[2] & mavlink.MAVLINK_IFLAG_SIGNED else 0):
            return None
        mav = self.mav
        mav.total_bytes_received += n
        try:
            if data[2] & ~mavlink.MAVLINK_IFLAG_SIGNED:
                raise mavlink.MAVError(f"invalid incompat_flags 0x{data[2]:x} 0x{data[0]:x} {n}")
            m = mav.decode(bytearray(data))
        except mavlink.MAVError as reason:
            mav.total_receive_errors += 1
            m = mavlink.MAVLink_bad_data(bytearray(data), reason.message)
        except Exception:                              # as parse_buffer would raise it
            self.rx_bad += 1
            return []
        mav.total_packets_received += 1                # (BAD_DATA too, as parse_char counts)
        if mav.callback is not None:
            mav.callback(m, *mav.callback_args, **mav.callback_kwargs)
        return [m]

    def _reset_parser(self) -> None:
        """Datagram transports carry whole messages: never let garbage span datagrams."""
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False

    # --- tlog ---------------------------------------------------------------------------
    def start_tlog(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._tlog = open(path, "wb")

    def _record(self, buf: bytes) -> None:
        self._tlog.write(tlog_entry(EPOCH_BASE_US + self.clock.time_us, buf))

    def close(self) -> None:
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None
        self.transport.close()
