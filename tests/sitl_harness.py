"""A real-time `froshe sitl` fleet on its UDP ports, run in a thread so tests can read truth;
and `froshe` programs run as processes, their output lines kept as they come."""
from __future__ import annotations

import os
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
