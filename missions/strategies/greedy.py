"""Greedy nearest-frontier exploration (Yamauchi 1997/98): every robot heads for its nearest
reachable frontier by path distance, with no coordination. Goals that stay unreachable or show
no progress for `timeout_s` are blacklisted within `blacklist_radius_m` (explore_lite style).

30 s / 1 m are explore_lite's defaults. Checked on the 1600 m^2 forest with the full stack,
seeds 0-1, 1 | 2 | 3 UAVs: 30 s / 1 m, 15 s / 2 m and 60 s / 1 m all give 146 162 | 85 85 |
61 51 s -- no goal stays unreachable long enough to be blacklisted, so the defaults stay.
"""
from __future__ import annotations

import numpy as np

from missions.strategies.base import Decision, Strategy


class Greedy(Strategy):
    name = "greedy"

    def __init__(self, n_robots: int, seed: int = 0, timeout_s: float = 30.0,
                 blacklist_radius_m: float = 1.0, **kw):
        super().__init__(n_robots, seed, **kw)
        self.timeout_s = timeout_s
        self.radius = blacklist_radius_m
        self.blacklist: list[tuple[float, float]] = []
        self._progress: dict[int, tuple[tuple, float, float]] = {}   # target, best dist, t

    def _blacklisted(self, xy) -> bool:
        return any(np.hypot(xy[0] - bx, xy[1] - by) < self.radius for bx, by in self.blacklist)

    def decide(self, grid, frontiers, robots, t_s):
        graph = self.graph(grid)
        targets, any_goal = {}, False
        for r in robots:
            cell = self.robot_cell(graph, grid, r.xy)
            if cell is None:
                targets[r.robot_id] = None
                continue
            dist = graph.distances([cell])[0]
            best, best_d = None, np.inf
            for f in frontiers:
                d = dist[f.cells[:, 0], f.cells[:, 1]]
                k = int(np.argmin(d))
                if not np.isfinite(d[k]):
                    continue
                x, y = grid.centre_of(*f.cells[k])
                if d[k] < best_d and not self._blacklisted((x, y)):
                    best, best_d = (float(x), float(y)), float(d[k])
            targets[r.robot_id] = best
            if best is None:
                continue
            any_goal = True
            prev = self._progress.get(r.robot_id)
            if prev is None or np.hypot(prev[0][0] - best[0], prev[0][1] - best[1]) > self.radius:
                self._progress[r.robot_id] = (best, best_d, t_s)
            elif best_d < prev[1] - 0.1:
                self._progress[r.robot_id] = (best, best_d, t_s)
            elif t_s - prev[2] > self.timeout_s:
                self.blacklist.append(best)
                self._progress.pop(r.robot_id, None)
        return Decision(targets, {"blacklist": list(self.blacklist)},
                        done=self.finished(grid, any_goal))
