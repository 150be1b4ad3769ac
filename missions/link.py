"""The mission's MAVLink link to one vehicle (pymavlink), on sim time in lockstep or wall time.

`LockstepLink` rides an in-memory transport and reads time from the simulation clock (the
harness steps the world); `RealtimeLink` opens any pymavlink/MAVSDK connection string and
reads the wall clock. Both give the mission the same non-blocking calls: `send`, `poll`,
`now_s`, and `CommandSender` for COMMAND_LONG with ACK matching and PX4/MAVSDK-style retries
(0.5 s timeout, 3 retries) that never block the loop.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from froshe_flight.mavlink.link import LinkKind, MavlinkLink, tlog_entry

GCS_SYSID, GCS_COMPID = 245, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER


def normalise_url(url: str) -> tuple[str, int | None]:
    """MAVSDK or pymavlink spelling -> (pymavlink device, baud or None)."""
    if "://" in url:
        scheme, rest = url.split("://", 1)
        if scheme == "serial":
            dev, _, baud = rest.rpartition(":")
            return (dev, int(baud)) if baud.isdigit() and dev else (rest, 57600)
        mapping = {"udpin": "udpin", "udpout": "udpout", "udp": "udpin", "tcpin": "tcpin",
                   "tcpout": "tcp", "tcp": "tcp"}
        if scheme not in mapping:
            raise ValueError(f"unsupported connection scheme {scheme!r} in {url!r}")
        host, _, port = rest.rpartition(":")
        return f"{mapping[scheme]}:{host or '0.0.0.0'}:{port}", None
    if url.startswith("serial:"):
        dev, _, baud = url[len("serial:"):].rpartition(":")
        return (dev, int(baud)) if baud.isdigit() and dev else (url[len("serial:"):], 57600)
    if url.split(":", 1)[0] in ("udpin", "udpout", "udp", "tcp", "tcpin", "udpbcast"):
        return url, None
    return url, 57600                                    # a bare device path


class LockstepLink:
    def __init__(self, transport, clock, name: str = "vehicle"):
        self.clock = clock
        self.link = MavlinkLink(transport, LinkKind.ONBOARD, GCS_SYSID, GCS_COMPID, clock, name)
        self.mav = self.link.mav
        self.target_system = 1

    def now_s(self) -> float:
        return self.clock.time_s

    def send(self, msg) -> None:
        self.link.send(msg)

    def poll(self) -> list:
        return self.link.receive()

    def start_tlog(self, path) -> None:
        self.link.start_tlog(path)

    def close(self) -> None:
        self.link.close()


class RealtimeLink:
    def __init__(self, url: str, name: str = "vehicle"):
        device, baud = normalise_url(url)
        kw = {"baud": baud} if baud else {}
        self.conn = mavutil.mavlink_connection(device, source_system=GCS_SYSID,
                                               source_component=GCS_COMPID, dialect="common", **kw)
        self.mav = self.conn.mav
        self.target_system = 1
        self.name = name
        self._tlog = None

    def now_s(self) -> float:
        return time.monotonic()

    def send(self, msg) -> None:
        self.conn.mav.send(msg)
        self._record(msg)

    def poll(self) -> list:
        out = []
        while (m := self.conn.recv_match(blocking=False)) is not None:
            if m.get_type() != "BAD_DATA":
                out.append(m)
                self._record(m)
        return out

    def start_tlog(self, path) -> None:
        """Both directions, as QGC/MAVProxy .tlog: 8-byte big-endian UNIX microseconds, then
        the packet (pymavlink's own logfile skips UDP links)."""
        self._tlog = open(path, "wb")

    def _record(self, msg) -> None:
        if self._tlog is not None:
            self._tlog.write(tlog_entry(int(time.time() * 1e6), msg.get_msgbuf()))

    def close(self) -> None:
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None
        self.conn.close()


class TimeSync:
    """The offset of a remote clock from ours, from TIMESYNC round trips (as PX4 and MAVROS
    estimate a companion's clock): every `period_s` a request carries our time in ts1 (ns,
    tc1 = 0); the answer's tc1 is the remote's time as it answered, taken to be the middle
    of the round trip, so each sample is off by at most half its round trip. Of the last
    `window` samples the one with the shortest round trip is the estimate (the least
    delayed, as NTP does)."""

    def __init__(self, link, component: int | None = None, period_s: float = 1.0, window: int = 10,
                 max_rtt_s: float = 0.5):
        """`component`: only that component's answers count (every component of a system
        answers a TIMESYNC request: PX4 as 1, a companion as its own id); None: any."""
        self.link, self.component = link, component
        self.period_s, self.max_rtt_s = period_s, max_rtt_s
        self.samples: list[tuple[float, float]] = []          # (round trip, offset) in s
        self.window = window
        self._next_s = -float("inf")

    @property
    def offset_s(self) -> float | None:
        """Remote time minus ours (s), None before the first answer."""
        return min(self.samples)[1] if self.samples else None

    @property
    def rtt_s(self) -> float | None:
        return min(self.samples)[0] if self.samples else None

    def tick(self, now_s: float) -> None:
        if now_s >= self._next_s:
            self._next_s = now_s + self.period_s
            self.link.send(mavlink.MAVLink_timesync_message(0, int(now_s * 1e9)))

    def handle(self, msg, now_s: float) -> None:
        if msg.get_type() != "TIMESYNC" or msg.tc1 <= 0 or \
                (self.component is not None and msg.get_srcComponent() != self.component):
            return
        sent_s = msg.ts1 / 1e9
        rtt = now_s - sent_s
        if not 0.0 <= rtt <= self.max_rtt_s:               # not an answer to a recent request
            return
        self.samples = (self.samples + [(rtt, msg.tc1 / 1e9 - (sent_s + now_s) / 2.0)])[-self.window:]


@dataclass
class PendingCommand:
    command: int
    params: tuple
    sent_at: float
    retries: int = 0
    result: int | None = None
    frame: int | None = None             # COMMAND_INT in this frame; None: COMMAND_LONG


class CommandSender:
    """COMMAND_LONG (or COMMAND_INT, for positions) with ACK matching and retries; poll
    `result(cmd)` from the state machine."""
    TIMEOUT_S, RETRIES = 0.5, 3

    def __init__(self, link):
        self.link = link
        self.pending: dict[int, PendingCommand] = {}
        self.results: dict[int, int] = {}

    def send(self, command: int, *params: float) -> None:
        p = tuple(params) + (0.0,) * (7 - len(params))
        self.results.pop(command, None)
        self.pending[command] = PendingCommand(command, p, self.link.now_s())
        self._emit(self.pending[command])

    def send_int(self, command: int, frame: int, p1: float, p2: float, p3: float, p4: float,
                 x: int, y: int, z: float) -> None:
        """COMMAND_INT: x, y as degrees * 1e7 (a float param5/6 would round a latitude to ~0.4 m)."""
        self.results.pop(command, None)
        self.pending[command] = PendingCommand(command, (p1, p2, p3, p4, x, y, z), self.link.now_s(),
                                               frame=frame)
        self._emit(self.pending[command])

    def _emit(self, pc: PendingCommand) -> None:
        if pc.frame is not None:
            self.link.send(mavlink.MAVLink_command_int_message(
                self.link.target_system, 1, pc.frame, pc.command, 0, 1, *pc.params))
        else:
            self.link.send(mavlink.MAVLink_command_long_message(
                self.link.target_system, 1, pc.command, pc.retries, *pc.params))

    def handle(self, msg) -> None:
        """A COMMAND_ACK for one of ours: addressed to us, or to nobody (MAVLink 1 has no
        target) -- another ground station's ACK of the same command is not ours."""
        if msg.get_type() == "COMMAND_ACK" and msg.command in self.pending and \
                getattr(msg, "target_system", 0) in (0, GCS_SYSID) and \
                getattr(msg, "target_component", 0) in (0, GCS_COMPID):
            if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
                self.pending[msg.command].sent_at = self.link.now_s() + 2.5
                return
            self.results[msg.command] = msg.result
            del self.pending[msg.command]

    def tick(self) -> None:
        now = self.link.now_s()
        for cmd, pc in list(self.pending.items()):
            if now - pc.sent_at >= self.TIMEOUT_S:
                if pc.retries >= self.RETRIES:
                    self.results[cmd] = -1                  # timed out
                    del self.pending[cmd]
                else:
                    pc.retries += 1
                    pc.sent_at = now
                    self._emit(pc)

    def result(self, command: int) -> int | None:
        """None while waiting; MAV_RESULT, or -1 after the last retry timed out."""
        return self.results.get(command)
