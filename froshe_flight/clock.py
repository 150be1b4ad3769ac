"""The one simulation clock: integer microseconds advanced by physics ticks, never wall time."""
from __future__ import annotations

from froshe_flight.errors import RateError


class SimClock:
    """Owns simulated time for every vehicle, autopilot and mission stepped in lockstep."""

    def __init__(self, physics_rate_hz: int):
        if not isinstance(physics_rate_hz, int) or physics_rate_hz <= 0 or 1_000_000 % physics_rate_hz:
            raise RateError(f"physics rate {physics_rate_hz!r} Hz must be a positive integer "
                            "dividing 1 000 000 (a whole number of microseconds per tick)")
        self.physics_rate_hz = physics_rate_hz
        self.dt_us = 1_000_000 // physics_rate_hz
        self.dt_s = self.dt_us / 1e6
        self.tick = 0
        self.time_us = 0          # tick * dt_us and tick * dt_s, kept by advance(): read on
        self.time_s = 0.0         # every tick by every task, so plain attributes

    def divider(self, rate_hz: float, what: str) -> int:
        """Physics ticks per period of a `rate_hz` task; the rate must divide the physics rate."""
        if rate_hz <= 0 or self.physics_rate_hz % rate_hz:
            raise RateError(f"{what}: rate {rate_hz} Hz does not divide the physics rate "
                            f"{self.physics_rate_hz} Hz")
        return int(self.physics_rate_hz // rate_hz)

    def ticks(self, seconds: float) -> int:
        """Number of ticks covering `seconds` of simulated time."""
        return round(seconds * self.physics_rate_hz)

    def advance(self) -> None:
        tick = self.tick = self.tick + 1
        self.time_us = tick * self.dt_us
        self.time_s = tick * self.dt_s
