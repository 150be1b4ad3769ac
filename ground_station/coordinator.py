"""Fleet coordination: one shared map from every vehicle's scans, frontiers, and the strategy's
one-to-one batch allocation turned into a target per vehicle.

Map updates travel as compact deltas (`OccupancyGrid.take_delta`) into a per-vehicle copy, so
the coordinator holds what a ground station would receive over a radio; M is their merge.
Link state comes from each vehicle's heartbeats (missions.mission): a vehicle never heard is
"waiting", not lost; one that falls silent is reported lost and drops out of the allocation
(its batch goes to the others, its own PX4 failsafe looks after it); when its heartbeats
return it is reported back and rejoins. A vehicle an autopilot failsafe took out of OFFBOARD
drops out of the allocation too, left to its mission's recovery rule (missions.mission), and so
does one a pilot took over; the run then lasts until the pilot has it disarmed.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from missions.frontiers import extract_frontiers
from missions.mapping import merge
from missions.mission import State, mode_label
from missions.strategies import RobotState

STOPPED_M_S = 0.2            # slower than this while exploring counts as stopped
FAR_FROM_FRONTIER_M = 10.0   # the LiDAR's range: farther than this from every frontier cell


@dataclass
class VehicleFigures:
    """Where a vehicle's exploring time went (issue 18): sampled at the frontier rate."""
    explore_s: float = 0.0
    stopped_s: float = 0.0
    far_from_frontier_s: float = 0.0

    def as_dict(self, explore_path_m: float) -> dict:
        d = {k: round(v, 1) for k, v in asdict(self).items()}
        d["explore_path_m"] = round(explore_path_m, 1)
        d["mean_speed_m_s"] = round(explore_path_m / self.explore_s, 3) if self.explore_s else None
        return d


IDLE = (State.DONE, State.LINK_LOST, State.CONNECT)      # states that no longer hold a run


class Coordinator:
    def __init__(self, missions, strategy, r_f_hz: float | None = None, explored_target: float = 0.99,
                 log=print, frontier_latency_s: float = 0.0):
        """The frontier processor runs every 1 / r_f_hz s (default: the strategy's own r_f,
        else 1 Hz) and its frontiers reach the strategy `frontier_latency_s` after the map they
        were extracted from, as a 3-D mapping and frontier stack delays them; the same for
        every strategy."""
        self.missions = missions
        self.strategy = strategy
        r_f_hz = r_f_hz or strategy.frontier_hz or 1.0
        if not (math.isfinite(r_f_hz) and r_f_hz > 0 and math.isfinite(frontier_latency_s)
                and frontier_latency_s >= 0):
            raise ValueError(f"frontier processor: rate {r_f_hz} Hz must be > 0 and latency "
                             f"{frontier_latency_s} s >= 0")
        self.period = 1.0 / r_f_hz
        self.latency = float(frontier_latency_s)
        self._in_flight: list = []                    # (due time, map time, map, frontiers)
        self.frontier_deliveries: list[tuple[float, float]] = []   # (handed over, map time)
        self.target = explored_target
        self.log = log
        self.copies = [m.grid.like() for m in missions]
        self.shared = self.copies[0].like()
        self.frontiers = []
        self.decision = None
        self.coverage_curve: list[tuple[float, float]] = []
        self.done_at: float | None = None
        self.started_at: float | None = None
        self._next = 0.0
        self._next_tick = math.inf
        self.delta_bytes = 0
        self.mode_time = [dict() for _ in missions]
        self.mode_switches: list[list[tuple[float, str]]] = [[] for _ in missions]   # (t, new mode)
        self.role_switches: dict[int, int] = {}       # per vehicle, from strategies that have roles
        self.lost: set[int] = set()                       # vehicles whose link was ever lost
        self.link = ["waiting"] * len(missions)
        self.link_events: list[tuple[float, int, str]] = []     # (time, vehicle, "lost"/"back")
        self._exploring: set[int] = set()
        self.figures = [VehicleFigures() for _ in missions]

    def alive(self, i: int, now: float) -> bool:
        return self.missions[i].link_state(now) == "ok"

    def _watch_links(self, now: float) -> None:
        for i, m in enumerate(self.missions):
            state, was = m.link_state(now), self.link[i]
            if state == was:
                continue
            self.link[i] = state
            if state == "lost":
                self.lost.add(i)
                self.link_events.append((round(now, 2), i, "lost"))
                self.log(f"[gs] {now:8.2f} s  vehicle {i} link lost (no heartbeat for "
                         f"{now - m.last_heartbeat_s:.1f} s); re-allocating its batch")
            elif was == "lost":
                self.link_events.append((round(now, 2), i, "back"))
                self.log(f"[gs] {now:8.2f} s  vehicle {i} link back in {mode_label(m.custom_mode)}"
                         + ("" if m.state in (State.PILOT, State.DONE) else "; it rejoins the exploration"))
            else:
                self.log(f"[gs] {now:8.2f} s  vehicle {i} connected (sysid {m.link.target_system})")

    def finished(self, aborted: bool) -> bool:
        """Every vehicle done; or, once one is done or the run aborted, the rest out of reach
        (never connected, or link lost and left to their failsafe)."""
        # a vehicle a pilot flies keeps the run going (and the ground station's heartbeat,
        # which PX4's data-link failsafe watches) until it is disarmed
        states = [State.DONE if m.state == State.PILOT and not m.armed else m.state for m in self.missions]
        if all(s == State.DONE for s in states):
            return True
        return all(s in IDLE for s in states) and (aborted or State.DONE in states)

    def step(self, now: float) -> None:
        update = now + 1e-9 >= self._next
        if update:
            self._next = now + self.period
            self._map_update(now)
        if not self._deliver(now) and not update:
            self._tick(now)

    def _map_update(self, now: float) -> None:
        """Merge the vehicles' deltas into M, follow links and coverage, and start the
        frontier processor on M (its output due `latency` s later)."""
        for i, m in enumerate(self.missions):
            delta = m.grid.take_delta()
            self.delta_bytes += delta.nbytes
            self.copies[i].apply_delta(delta)
        self.shared = merge(*self.copies)
        for m in self.missions:
            m.shared = self.shared
        exploring = self._exploring_now()
        for i in sorted(self._exploring - set(exploring)):     # (a lost link is told below)
            m = self.missions[i]
            if m.state not in (State.RETURN, State.DONE, State.LINK_LOST) and self.done_at is None:
                self.log(f"[gs] {now:8.2f} s  vehicle {i} stopped exploring ({m.state.value}): "
                         "its batch goes to the others")
        self._exploring = set(exploring)
        self._watch_links(now)
        robots = self._robots(exploring, now)
        E = self.shared.explored_fraction()
        if exploring and self.started_at is None:
            self.started_at = now
        if self.started_at is not None:
            self.coverage_curve.append((round(now, 2), round(E, 4)))
        if not robots:
            return
        self.frontiers = extract_frontiers(self.shared, min_cells=3)
        self._sample_figures(robots)
        self._in_flight.append((now + self.latency, now, self.shared, self.frontiers))

    def _deliver(self, now: float) -> bool:
        """The newest frontier set now due goes to the strategy (older ones are superseded),
        with the map it came from and the robots' poses now; True when one did."""
        due = [f for f in self._in_flight if f[0] <= now + 1e-9]
        if not due:
            return False
        self._in_flight = self._in_flight[len(due):]
        _, map_t, grid, frontiers = due[-1]
        exploring = self._exploring_now()
        robots = self._robots(exploring, now)
        if not robots:
            return True
        self._next_tick = now + 1.0 / self.strategy.tick_hz if self.strategy.tick_hz else math.inf
        self.frontier_deliveries.append((now, map_t))
        E = self.shared.explored_fraction()
        d = self.strategy.decide(grid, frontiers, robots, now)
        self.decision = d
        for i, mode in d.debug.get("modes", {}).items():
            self.mode_time[i][mode] = self.mode_time[i].get(mode, 0.0) + self.period
        self._note_modes(d, now)
        self.role_switches.update(d.debug.get("role_switches", {}))
        if (d.done or E >= self.target) and self.done_at is None:
            self.done_at = now
            self.log(f"[gs] {now:8.2f} s  exploration complete: E = {100 * E:.1f} %")
        for i in exploring:
            m = self.missions[i]
            if self.done_at is not None:
                m.finish_requested = True
            else:
                m.assign(d.targets.get(i), d.onward.get(i, ()))
        return True

    def frontier_figures(self) -> dict:
        """The frontier processor as the strategy met it: its period and latency, how many
        frontier sets it handed over, and the spread of their intervals and ages."""
        t = np.array([d[0] for d in self.frontier_deliveries])
        age = t - np.array([d[1] for d in self.frontier_deliveries])
        gaps = np.diff(t)
        span = lambda a: [round(float(a.min()), 3), round(float(a.max()), 3)] if len(a) else None
        return {"period_s": round(self.period, 4), "latency_s": self.latency, "updates": len(t),
                "interval_s": span(gaps), "age_s": span(age)}

    def _tick(self, now: float) -> None:
        """Between frontier updates, at the strategy's own rate: its `advance` with the
        robots' poses now (FroShe's swarm estimator and predator at r_s); new targets go
        to the robots it names, the others keep theirs."""
        if now + 1e-9 < self._next_tick or self.decision is None or self.done_at is not None:
            return
        period = 1.0 / self.strategy.tick_hz
        self._next_tick += period
        if self._next_tick <= now:                    # fallen behind (a wall-clock run): no burst
            self._next_tick = now + period
        exploring = self._exploring_now()
        robots = self._robots(exploring, now)
        d = self.strategy.advance(robots, now) if robots else None
        if d is None:
            return
        self._note_modes(d, now)
        for i in exploring:
            if i in d.targets:
                self.missions[i].assign(d.targets[i], d.onward.get(i, ()))

    def _exploring_now(self) -> list[int]:
        return [i for i, m in enumerate(self.missions) if m.state == State.EXPLORE]

    def _robots(self, exploring: list[int], now: float) -> list[RobotState]:
        return [RobotState(i, self.missions[i].position_map) for i in exploring
                if self.alive(i, now) and self.missions[i].position_map is not None]

    def _note_modes(self, d, now: float) -> None:
        for i, mode in d.debug.get("modes", {}).items():
            if not self.mode_switches[i] or self.mode_switches[i][-1][1] != mode:
                self.mode_switches[i].append((round(now, 2), mode))

    def _sample_figures(self, robots) -> None:
        cells = [f.cells for f in self.frontiers]
        xy = np.column_stack(self.shared.centre_of(*np.concatenate(cells).T)) if cells else None
        for r in robots:
            m, fig = self.missions[r.robot_id], self.figures[r.robot_id]
            fig.explore_s += self.period
            if math.hypot(*m.vel_xy) < STOPPED_M_S:
                fig.stopped_s += self.period
            if xy is not None and np.min(np.hypot(xy[:, 0] - r.xy[0], xy[:, 1] - r.xy[1])) \
                    > FAR_FROM_FRONTIER_M:
                fig.far_from_frontier_s += self.period

    def map_redundancy(self) -> float | None:
        """Sum over the vehicles of the cells each mapped itself, over the cells mapped by any:
        1 when no two vehicles mapped the same cell, n when all mapped the same ones."""
        union = np.count_nonzero(self.shared.known & self.shared.area_mask)
        own = sum(np.count_nonzero(m.grid.known & m.grid.area_mask) for m in self.missions)
        return round(own / union, 3) if union else None

    def abort_all(self, why: str = "operator abort") -> None:
        """Every mission aborts (lands, or RTL on grass); `why` goes into its record."""
        for m in self.missions:
            if not m.abort_requested:
                m.abort_requested, m.abort_why = True, why

    def eta_s(self, now: float) -> float:
        """Time to completion at the mean exploration rate since exploring began (steadier than
        a recent window, which swung 200 -> 852 -> 262 s as vehicles turned); inf before 10 s."""
        c = self.coverage_curve
        if len(c) < 2 or c[-1][0] - c[0][0] < 10.0 or c[-1][1] <= c[0][1]:
            return math.inf
        rate = (c[-1][1] - c[0][1]) / (c[-1][0] - c[0][0])
        return max(0.0, (self.target - c[-1][1]) / rate)
