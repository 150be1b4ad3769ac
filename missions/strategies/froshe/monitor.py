"""Exploration rate monitor: fast and slow moving averages of Delta E steer d_t, as events.

MA(n) = (1/n) sum_{i<n} Delta E_{t-i}, one Delta E per predator-processor iteration (r_s,
the rate the monitor's module runs at: FMA ~50 iterations = 5 s, SMA ~200 = 20 s at 10 Hz;
E itself changes only when the frontier processor merges the map, at r_f; with windows that
are whole seconds, both averages change only then).

"Mode switching is triggered when the FMA drops below the SMA, indicating a slowdown in
exploration progress. If the current dominant mode is collecting, the threshold d_t is
increased to encourage a transition to herding. Conversely, if the dominant mode is herding,
decreasing d_t promotes collecting." (METHODOLOGY, Exploration Rate Monitor.) Fig. 5 marks
these as dots, "mode switches triggered by changes in d_t" and "instances where the current
mode is retained": events, not a drift. So d_t changes only at the iteration FMA crosses
below SMA, and then far enough to switch the dominant mode: just beyond the spread (largest
sheep distance from C_m) of the batches the robots in that mode work on (d_t_margin past the
largest when raising, short of the smallest when lowering), within [d_t_min, d_t_max]. FMA
crossing back above SMA is recorded as "keep" (the paper: the strategy remains unchanged).
Departure: the size of the change is not in the paper; this one makes each black dot a switch.

`trace` keeps (t, E, Delta E, FMA, SMA, d_t, decision) of each iteration where an average
moved or an event happened, for the paper's rate-monitor figure; it is only written, never
read, so recording changes no decision.
"""
from __future__ import annotations

from collections import deque

from missions.strategies.froshe.predator import COLLECTING, HERDING

RAISE, LOWER, KEEP = "raise", "lower", "keep"


class ExplorationRateMonitor:
    def __init__(self, p: dict):
        self.p = p
        self.d_t = float(p["d_t"])
        self.fast = deque(maxlen=int(p["fma_window"]))
        self.slow = deque(maxlen=int(p["sma_window"]))
        self._last_E: float | None = None
        self._below: bool | None = None       # FMA < SMA at the last iteration with history
        self.decisions: list[str] = []
        self.trace: list[tuple] = []

    @staticmethod
    def moving_average(window: deque) -> float:
        """MA(n) with n the window's length: before n iterations have passed, the missing
        Delta E count as 0 (a partial window divided by its own length would drift between
        frontier updates, Delta E being 0 there, and cross the other average spuriously)."""
        return sum(window) / window.maxlen
    def update(self, E: float, plans: list[tuple[str, float]], t_s: float | None = None) -> float:
        """One iteration: the explored fraction E now and the robots' current (mode, batch
        spread); returns d_t."""
        dE = 0.0 if self._last_E is None else E - self._last_E
        self._last_E = E
        self.fast.append(dE)
        self.slow.append(dE)
        fma, sma = self.moving_average(self.fast), self.moving_average(self.slow)
        decision = None
        if len(self.slow) >= self.fast.maxlen:            # a full fast window of history
            below = True if fma < sma else False if fma > sma else self._below   # equal: as was
            if below and self._below is False:
                decision = self._switch(plans)
            elif not below and self._below:
                decision = KEEP
            self._below = below
        if decision is not None:
            self.decisions.append(decision)
        last = self.trace[-1] if self.trace else None
        if decision is not None or last is None or (last[3], last[4]) != (fma, sma):
            self.trace.append((t_s, E, dE, fma, sma, self.d_t, decision))
        return self.d_t

    def _switch(self, plans: list[tuple[str, float]]) -> str | None:
        """FMA dropped below SMA: move d_t across the dominant mode's batch spreads."""
        p = self.p
        collecting = [s for m, s in plans if m == COLLECTING]
        herding = [s for m, s in plans if m == HERDING]
        if not collecting and not herding:
            return None
        if len(collecting) >= len(herding):
            self.d_t = min(p["d_t_max"], max(self.d_t, max(collecting) + p["d_t_margin"]))
            return RAISE
        self.d_t = max(p["d_t_min"], min(self.d_t, min(herding) - p["d_t_margin"]))
        return LOWER
