"""Burgard et al. 2005, coordinated multi-robot exploration.

Targets are frontier cells (thinned to 1 m). Travel cost V from each robot by Dijkstra on the
grid, normalised by its largest finite value; utility U = 1 per target. Repeatedly assign the
(robot, target) maximising U - beta V, then lower the utility of targets within sensor range
L of the assigned one by P(d) = 1 - d / L (the chance the sensor covers them from there).

beta = 0.5, chosen on the 1600 m^2 forest with the full stack, seeds 0-1, 1 | 2 | 3 UAVs,
re-checked after session 2's frontier and follower changes (exploration time, s, per seed):
beta 0.5: 156 146 | 75 88 | 58 67; beta 1: 156 146 | 77 88 | 58 71; beta 2: 156 146 | 73 88 |
62 59 -- within the seed spread, so the first choice stays.
"""
from __future__ import annotations

import numpy as np

from missions.strategies.base import Decision, Strategy
from missions.strategies.froshe.allocator import downsample


class Burgard(Strategy):
    name = "burgard"

    def __init__(self, n_robots: int, seed: int = 0, beta: float = 0.5, sensor_range_m: float = 10.0,
                 target_spacing_m: float = 1.0, **kw):
        super().__init__(n_robots, seed, **kw)
        self.beta, self.L, self.spacing = beta, sensor_range_m, target_spacing_m

    def decide(self, grid, frontiers, robots, t_s):
        graph = self.graph(grid)
        if not frontiers:
            return Decision({r.robot_id: None for r in robots}, done=True)
        cells = np.vstack([f.cells for f in frontiers])
        x, y = grid.centre_of(cells[:, 0], cells[:, 1])
        pts = downsample(np.column_stack([x, y]), self.spacing)
        ti, tj = grid.cell_of(pts[:, 0], pts[:, 1])
        V = np.full((len(robots), len(pts)), np.inf)
        for k, r in enumerate(robots):
            cell = self.robot_cell(graph, grid, r.xy)
            if cell is not None:
                V[k] = graph.distances([cell])[0][ti, tj]
        finite = np.isfinite(V)
        if not finite.any():
            return Decision({r.robot_id: None for r in robots}, done=True)
        Vn = np.where(finite, V / V[finite].max(), np.inf)
        U = np.ones(len(pts))
        targets: dict[int, tuple[float, float] | None] = {r.robot_id: None for r in robots}
        free = list(range(len(robots)))
        while free:
            score = U[None, :] - self.beta * Vn[free]
            k, t = np.unravel_index(int(np.argmax(score)), score.shape)
            if not np.isfinite(score[k, t]):
                break
            robot = robots[free[k]]
            targets[robot.robot_id] = (float(pts[t, 0]), float(pts[t, 1]))
            d = np.linalg.norm(pts - pts[t], axis=1)
            U = U - np.clip(1.0 - d / self.L, 0.0, 1.0)
            free.pop(k)
        return Decision(targets, {"utility": U}, done=self.finished(grid, True))
