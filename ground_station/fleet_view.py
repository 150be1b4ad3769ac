"""What the operator sees of the fleet at one moment, as plain JSON-ready data: the shared map
(a `MapFrame`), the strategy's batches, each vehicle's pose, track, target, assignment and
figures, and the alerts. The live page shows it, and the replay stores the same frames.

Only what the ground station knows goes in: the missions' MAVLink telemetry, the guard's
counts and the coordinator's decisions; simulation truth never does.
"""
from __future__ import annotations

import dataclasses
import math

from ground_station.alerts import AlertWatcher, px4_mode_name
from missions.guard import GuardCounts
from missions.map_picture import MapFrame


def _xy(p) -> list[float] | None:
    return None if p is None else [float(p[0]), float(p[1])]


def _finite(v: float, digits: int = 2) -> float | None:
    return round(v, digits) if v is not None and math.isfinite(v) else None


class FleetView:
    def __init__(self, coordinator, missions, run: dict):
        self.gs, self.missions, self.run = coordinator, missions, run
        self.watch = AlertWatcher(missions, coordinator)
        self.tracks: list[list[list[float]]] = [[] for _ in missions]
        self.map_version = 0
        self._grid = None
        self._frame: MapFrame | None = None

    @property
    def alerts(self):
        return self.watch.alerts

    def map_frame(self) -> MapFrame:
        """The shared map's frame, recomputed only when the coordinator merged a new map."""
        if self.gs.shared is not self._grid:
            self._grid = self.gs.shared
            self._frame = MapFrame.of(self._grid)
            self.map_version += 1
        return self._frame

    def sample_tracks(self) -> None:
        for i, m in enumerate(self.missions):
            p = m.position_map
            if p is not None and m.armed:
                self.tracks[i].append([round(p[0], 2), round(p[1], 2)])

    def state(self, now: float) -> dict:
        """The fleet at `now` (without tracks and map cells: the live page and the replay add
        those their own way)."""
        gs, d = self.gs, self.gs.decision
        debug = d.debug if d is not None else {}
        modes, assignment = debug.get("modes", {}), debug.get("assignment", {})
        batches = [{"centroid": _xy(b.centroid), "weight": round(float(b.weight), 2),
                    "robots": sorted(int(r) for r, k in assignment.items() if k == j)}
                   for j, b in enumerate(debug.get("batches", []))]
        frame = self.map_frame()
        vehicles = []
        for i, m in enumerate(self.missions):
            g = m.guard.counts if m.guard is not None else None
            link_age = now - m.last_heartbeat_s                # the link state's own clock
            vehicles.append({
                "id": i, "state": m.state.value, "px4_mode": px4_mode_name(m.custom_mode),
                "armed": bool(m.armed), "battery_pct": m.battery if m.battery is not None and m.battery >= 0 else None,
                "link_age_s": _finite(link_age, 1), "link_lost": gs.link[i] == "lost",
                "pos": _xy(m.position_map), "height_m": round(m.height_m, 2), "yaw_rad": round(m.yaw, 3),
                "target": _xy(m.target) if m.state.value == "explore" else None,
                "task": modes.get(i), "batch": assignment.get(i),
                "waiting_for_start": m.waiting_for_start,
                "setpoints": dataclasses.asdict(g if g else GuardCounts()),
                "collect_s": round(gs.mode_time[i].get("collecting", 0.0), 1),
                "herd_s": round(gs.mode_time[i].get("herding", 0.0), 1),
            })
        elapsed = None if gs.started_at is None else now - gs.started_at
        eta = gs.eta_s(now) if gs.started_at is not None and gs.done_at is None else None
        return {
            "t_s": round(now, 2), "run": self.run,
            "explored_pct": round(100 * gs.shared.explored_fraction(), 2),
            "explored_target_pct": round(100 * gs.target, 1),
            "elapsed_s": _finite(elapsed, 1), "eta_s": _finite(eta, 0),
            "complete_after_s": None if gs.done_at is None or gs.started_at is None
            else round(gs.done_at - gs.started_at, 1),
            "waiting_for_start": any(v["waiting_for_start"] for v in vehicles),
            "map": {"version": self.map_version, "origin": list(frame.origin), "res": frame.res,
                    "shape": list(frame.classes.shape), "area": frame.area.round(3).tolist()},
            "batches": batches, "vehicles": vehicles,
        }
