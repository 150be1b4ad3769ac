"""Byte transports for MAVLink: UDP sockets (real time) and in-memory pipes (lockstep)."""
from __future__ import annotations

import socket
from collections import deque


class UdpTransport:
    """PX4-style UDP link: bound to a local port, sends to a default remote port and
    replies to whoever talked to it last (MAVSDK may use udpin or udpout)."""

    def __init__(self, local: tuple[str, int], remote: tuple[str, int]):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(local)
        self.sock.setblocking(False)
        self.local = local
        self.peer = remote
        self.heard_from_peer = False

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.peer)
        except OSError:
            pass                                    # nobody listening yet: PX4 carries on too

    def receive(self) -> list[bytes]:
        out = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:                          # e.g. ICMP port unreachable surfacing
                continue
            self.peer = addr
            self.heard_from_peer = True
            out.append(data)

    def close(self) -> None:
        self.sock.close()


class MemoryTransport:
    """One end of an in-memory datagram pipe; `pair()` makes both ends."""

    def __init__(self, inbox: deque, outbox: deque):
        self._in, self._out = inbox, outbox
        self.heard_from_peer = True

    @staticmethod
    def pair() -> tuple["MemoryTransport", "MemoryTransport"]:
        a, b = deque(), deque()
        return MemoryTransport(a, b), MemoryTransport(b, a)

    def send(self, data: bytes) -> None:
        self._out.append(bytes(data))

    def receive(self) -> list[bytes]:
        out = list(self._in)
        self._in.clear()
        return out

    def close(self) -> None:
        self._in.clear()
