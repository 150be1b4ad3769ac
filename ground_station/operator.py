"""The operator's side of a run: the fleet view sampled into the replay, the live page when
asked for, and the operator's commands applied exactly as an operator abort is.

The run calls `step(now)` once per mission tick. Sampling follows the run's clock (the same
frames every time for a lockstep run); the page is refreshed on the wall clock, a few times a
second, whatever the simulation's speed.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ground_station.fleet_view import FleetView
from ground_station.replay import ReplayRecorder
from ground_station.terminal import HELP, TerminalCommands
from missions.mission import State

SAMPLE_S = 0.5          # replay frames and tracks, run time
PUBLISH_S = 0.2         # live page refresh, wall time


@dataclass
class WebOptions:
    host: str = "127.0.0.1"
    port: int = 8765
    control: bool = False           # the page's start / abort buttons act (the run waits for start)


class Pacer:
    """Caps a lockstep run at `rtf` simulated seconds per wall second, so a person can watch."""

    def __init__(self, rtf: float, wall=time.monotonic):
        self.rtf, self.wall = rtf, wall
        self._ref: tuple[float, float] | None = None

    def reset(self) -> None:
        self._ref = None

    def wait(self, now: float) -> None:
        w = self.wall()
        if self._ref is None:
            self._ref = (w, now)
        due = self._ref[0] + (now - self._ref[1]) / self.rtf
        if due > w:
            time.sleep(due - w)
        elif w - due > 0.5:                     # behind: a cap, never a catch-up burst
            self._ref = (w, now)


class LivePage:
    """The live page's server, started before the run claims its output folder: a busy port
    is a one-line error (WebServerError) with nothing recorded touched."""

    def __init__(self, web: WebOptions):
        from ground_station.web.server import LiveFeed, WebServer
        self.control = web.control
        self.feed = LiveFeed()
        self.server = WebServer(self.feed, web.host, web.port, web.control)
        self.url = self.server.start()

    def close(self) -> None:
        self.server.stop()


class OperatorConsole:
    def __init__(self, coordinator, missions, run: dict, page: LivePage | None = None,
                 pace: float | None = None, log=print, wall=time.monotonic, terminal=None):
        """`terminal`: a text stream of typed commands (ground_station.terminal), or None."""
        self.gs, self.missions, self.log, self.wall = coordinator, missions, log, wall
        self.terminal = TerminalCommands(terminal, len(missions), log) if terminal is not None else None
        if self.terminal is not None:
            log(f"[gs] {HELP}")
        self.view = FleetView(coordinator, missions, run)
        self.recorder = ReplayRecorder(run)
        self.commands: list[dict] = []
        self.aborted_all = False
        self.pacer = Pacer(pace, wall) if pace else None
        self._next_sample = 0.0
        self._next_publish = -1.0
        self._published_map = -1
        self.page = page
        self.feed = page.feed if page is not None else None
        if page is not None:
            self._publish(0.0)
            if page.control:
                for m in missions:
                    m.hold_for_start = True
            log(f"[gs] live page: {page.url} " + ("(controls on: press Start to arm)" if page.control
                                                   else "(read-only; --web-control enables the controls)"))

    @property
    def alerts(self) -> list[dict]:
        return [a.as_dict() for a in self.view.alerts]

    def holding(self) -> bool:
        """Every vehicle waits for the operator's start (a lockstep run then stops its clock)."""
        waiting = [m.waiting_for_start for m in self.missions if m.state != State.DONE]
        return bool(waiting) and all(waiting)

    def step(self, now: float) -> None:
        for a in self.view.watch.check(now):
            if a.kind != "link":                          # the coordinator logs link losses
                self.log(f"[gs] {a.t_s:8.2f} s  vehicle {a.vehicle}: {a.text}")
        if now + 1e-9 >= self._next_sample:
            self._next_sample = max(self._next_sample + SAMPLE_S, now)
            self.view.sample_tracks()
            self.recorder.add(self.view, now)
        if self.feed is not None:
            if self.wall() >= self._next_publish:
                self._next_publish = self.wall() + PUBLISH_S
                self._publish(now)
            for command in self.feed.drain():
                self._apply(command, now)
        if self.terminal is not None:
            for command in self.terminal.drain():
                self._apply(command, now)
        if self.pacer is not None:
            if self.holding():
                self.pacer.reset()
            else:
                self.pacer.wait(now)

    def _apply(self, command: dict, now: float) -> None:
        action, i = command["action"], command.get("vehicle")
        self.commands.append({"t_s": round(now, 2), **command})
        if action == "start":
            self.log(f"[gs] {now:8.2f} s  operator start")
            for m in self.missions:
                m.start()
        elif action == "abort":
            self.log(f"[gs] {now:8.2f} s  operator abort of vehicle {i}")
            self.missions[i].abort_requested = True
        elif action == "abort_all":
            self.log(f"[gs] {now:8.2f} s  operator abort")
            self.gs.abort_all()
            self.aborted_all = True

    def _publish(self, now: float, finished: bool = False) -> None:
        state = self.view.state(now)
        state |= {"tracks": self.view.tracks, "alerts": self.alerts, "commands": self.commands,
                  "finished": finished}
        version = self.view.map_version
        png = self.view.map_frame().png() if version != self._published_map else None
        self._published_map = version
        self.feed.publish(state, png)

    def finish(self, now: float) -> None:
        """The run is over: the last frame recorded and shown; the page stays readable until
        `close`."""
        self.view.watch.check(now)
        self.view.sample_tracks()
        self.recorder.add(self.view, now)
        if self.feed is not None:
            self._publish(now, finished=True)

    def save_replay(self, path: Path, record: dict, truth: dict | None = None) -> None:
        self.recorder.write(path, record, self.alerts, self.commands, truth)

    def close(self, linger_s: float = 3.0) -> None:
        """Stop the page, once a page that was watching has shown the run's end (or after
        `linger_s`)."""
        if self.page is not None:
            if self.feed.seen.is_set():
                self.feed.seen_final.wait(linger_s)
            self.page.close()
