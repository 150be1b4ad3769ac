"""A real-time `froshe sitl` fleet on its UDP ports, run in a thread so tests can read truth;
and `froshe` programs run as processes, their output lines kept as they come."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from froshe_flight.sitl import add_udp_links, build_fleet, run_realtime

REPO = Path(__file__).resolve().parents[1]


@contextmanager
def running_fleet(n: int = 1, speed_factor: float = 1.0, state_dir=None, **kw):
    fleet = build_fleet(n, speed_factor=speed_factor, state_dir=state_dir, **kw)
    add_udp_links(fleet)
    stop = threading.Event()
    thread = threading.Thread(target=run_realtime, args=(fleet, speed_factor),
                              kwargs={"stop": stop.is_set}, daemon=True)
    thread.start()
    try:
        yield fleet
    finally:
        stop.set()
        thread.join(timeout=10)
        fleet.close()


class Run:
    """A `froshe` process whose stdout lines are kept with their wall-clock arrival time."""

    def __init__(self, argv: list[str]):
        env = {**os.environ, "PYTHONPATH": str(REPO), "MPLBACKEND": "Agg"}
        self.proc = subprocess.Popen([sys.executable, "-u", *argv], cwd=REPO, env=env, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        self.lines: list[tuple[float, str]] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append((time.monotonic(), line.rstrip()))

    def wait_for(self, text: str, timeout_s: float = 60.0) -> tuple[float, str]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for w, line in self.lines:
                if text in line:
                    return w, line
            if self.proc.poll() is not None and not self._reader.is_alive():
                break
            time.sleep(0.02)
        raise AssertionError(f"no line with {text!r}; output:\n" + "\n".join(s for _, s in self.lines[-30:]))

    def url(self) -> str:
        _, line = self.wait_for("live page: ") if "replay" not in " ".join(self.proc.args) else \
            self.wait_for("Replay of ")
        return next(word for word in line.split() if word.startswith("http://"))

    def finish(self, timeout_s: float = 180.0) -> int:
        try:
            return self.proc.wait(timeout=timeout_s)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()


class Relay:
    """A UDP relay between one vehicle and the ground station (the GS listens on `gs_port`,
    the vehicle sends to `port`). Subclasses look at or drop each datagram: `up` (ground
    station -> vehicle) and `down` return False to drop it."""

    def __init__(self, gs_port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.gs, self.vehicle = ("127.0.0.1", gs_port), None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def up(self, data: bytes) -> bool:
        return True

    def down(self, data: bytes) -> bool:
        return True

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65535)
            except (TimeoutError, OSError):
                continue
            if addr == self.gs:
                if self.up(data) and self.vehicle:
                    self.sock.sendto(data, self.vehicle)
            else:
                self.vehicle = addr
                if self.down(data):
                    self.sock.sendto(data, self.gs)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.sock.close()
