"""A MAVLink client (pymavlink encoder/decoder) that waits on the simulation clock.

In lockstep the client cannot block on wall time: `wait_for` steps the simulation until a
matching message arrives or a simulated timeout passes. Used by the mission link and tests.
"""
from __future__ import annotations

from froshe_flight.mavlink.dialect import mavlink

from froshe_flight.mavlink.link import LinkKind, MavlinkLink
from froshe_flight.mavlink.transport import MemoryTransport


class LockstepClient:
    def __init__(self, sim, transport, sysid: int = 245, compid: int = 190):
        self.sim = sim
        self.link = MavlinkLink(transport, LinkKind.ONBOARD, sysid, compid, sim.clock, "client")
        self.mav = self.link.mav
        self.inbox: list = []

    @classmethod
    def attach(cls, sim, autopilot, kind: LinkKind = LinkKind.ONBOARD, **kw) -> "LockstepClient":
        ours, theirs = MemoryTransport.pair()
        autopilot.add_link(theirs, kind, f"lockstep-{kind.value}")
        return cls(sim, ours, **kw)

    def send(self, msg) -> None:
        self.link.send(msg)

    def poll(self) -> list:
        new = self.link.receive()
        self.inbox.extend(new)
        return new

    def wait_for(self, msg_type: str | tuple, timeout_s: float, where=None):
        """First message of `msg_type` (matching `where`) within `timeout_s` simulated seconds."""
        types = (msg_type,) if isinstance(msg_type, str) else msg_type
        for _ in range(self.sim.clock.ticks(timeout_s) + 1):
            for i, m in enumerate(self.inbox):
                if m.get_type() in types and (where is None or where(m)):
                    del self.inbox[: i + 1]
                    return m
            self.inbox.clear()
            self.sim.step()
            self.poll()
        return None

    def command(self, command: int, *params: float, target=(1, 1), timeout_s: float = 0.5):
        """COMMAND_LONG and its COMMAND_ACK (None if no ACK within `timeout_s`)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.send(mavlink.MAVLink_command_long_message(*target, command, 0, *p))
        return self.wait_for("COMMAND_ACK", timeout_s, lambda m: m.command == command)

    def run(self, seconds: float) -> list:
        """Step `seconds` of simulated time; returns every message received meanwhile."""
        got = []
        for _ in range(self.sim.clock.ticks(seconds)):
            self.sim.step()
            got.extend(self.poll())
        self.inbox.clear()
        return got
