"""Burgard et al. 2005, coordinated multi-robot exploration, in two variants.

Targets are frontier cells (thinned to 1 m). Travel cost V from each robot by Dijkstra on the
grid, normalised by its largest finite value; utility U = 1 per target. Repeatedly assign the
(robot, target) maximising U - beta V, then lower the utility of targets within sensor range
L of the assigned one by P(d) = 1 - d / L (the chance the sensor covers them from there):
"Whenever a target point is assigned to a specific robot, the utility of the unexplored area
visible from this target position is reduced" (Burgard et al. 2005, abstract).

`burgard` (continuous) assigns every robot afresh on every frontier update (1 Hz) with exact
path costs on the live map: its targets move ahead with the frontier and a robot never
arrives. Stronger than the paper it is named after, and than the baselines the FroShe paper
ran through the MRS system.

`burgard2005` (as published) keeps a robot's target until the robot reaches it (within
`reach_m`) or the target is explored (no longer a frontier cell, nor next to one), or is no
longer reachable; only then does that robot get a new one, the targets the others keep
lowering the utilities first. Departure: the visibility of a target from another is not
ray-traced; both variants take P(d) over the straight-line distance.

beta = 0.5, chosen on the 1600 m^2 forest with the full stack, seeds 0-1, 1 | 2 | 3 UAVs,
re-checked after session 2's frontier and follower changes (exploration time, s, per seed):
beta 0.5: 156 146 | 75 88 | 58 67; beta 1: 156 146 | 77 88 | 58 71; beta 2: 156 146 | 73 88 |
62 59 -- within the seed spread, so the first choice stays (for both variants).
"""
from __future__ import annotations

import math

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
        return self._assign(grid, frontiers, robots, {})

    def _assign(self, grid, frontiers, robots, kept: dict[int, tuple[float, float]]) -> Decision:
        """Targets for the robots not in `kept`, after the kept targets lowered the utilities."""
        if not frontiers:
            return Decision({r.robot_id: None for r in robots}, done=True)
        graph = self.graph(grid)
        cells = np.vstack([f.cells for f in frontiers])
        x, y = grid.centre_of(cells[:, 0], cells[:, 1])
        pts = downsample(np.column_stack([x, y]), self.spacing)
        ti, tj = grid.cell_of(pts[:, 0], pts[:, 1])
        free = [r for r in robots if r.robot_id not in kept]
        V = np.full((len(free), len(pts)), np.inf)
        for k, r in enumerate(free):
            cell = self.robot_cell(graph, grid, r.xy)
            if cell is not None:
                V[k] = graph.distances([cell])[0][ti, tj]
        finite = np.isfinite(V)
        if free and not finite.any() and not kept:
            return Decision({r.robot_id: None for r in robots}, done=True)
        Vn = np.where(finite, V / V[finite].max(), np.inf) if finite.any() else V
        U = np.ones(len(pts))
        for xy in kept.values():
            U = U - self._coverage(pts, xy)
        targets: dict[int, tuple[float, float] | None] = {r.robot_id: None for r in robots} | kept
        pending = list(range(len(free)))
        while pending:
            score = U[None, :] - self.beta * Vn[pending]
            k, t = np.unravel_index(int(np.argmax(score)), score.shape)
            if not np.isfinite(score[k, t]):
                break
            target = (float(pts[t, 0]), float(pts[t, 1]))
            targets[free[pending[k]].robot_id] = target
            U = U - self._coverage(pts, target)
            pending.pop(k)
        return Decision(targets, {"utility": U}, done=self.finished(grid, True))

    def _coverage(self, pts: np.ndarray, xy) -> np.ndarray:
        """P(d) = 1 - d / L: the chance the sensor at `xy` covers each target."""
        return np.clip(1.0 - np.linalg.norm(pts - np.asarray(xy), axis=1) / self.L, 0.0, 1.0)


class Burgard2005(Burgard):
    name = "burgard2005"

    def __init__(self, n_robots: int, seed: int = 0, reach_m: float = 1.0, **kw):
        super().__init__(n_robots, seed, **kw)
        self.reach_m = reach_m
        self.targets: dict[int, tuple[float, float]] = {}
        self.assignments = 0             # times a robot was given a new target

    def decide(self, grid, frontiers, robots, t_s):
        frontier = np.zeros(grid.shape, bool)
        for f in frontiers:
            frontier[f.cells[:, 0], f.cells[:, 1]] = True
        reach = self.reachable_masks(grid, robots) if robots else {}
        kept = {}
        for r in robots:
            t = self.targets.get(r.robot_id)
            if t is not None and math.dist(r.xy, t) > self.reach_m and self._unexplored(grid, frontier, t) \
                    and reach[r.robot_id][tuple(int(v) for v in grid.cell_of(*t))]:
                kept[r.robot_id] = t
        d = self._assign(grid, frontiers, robots, kept)
        self.assignments += sum(1 for r in robots if r.robot_id not in kept and d.targets.get(r.robot_id))
        self.targets = {rid: t for rid, t in d.targets.items() if t is not None}
        d.debug["kept"] = sorted(kept)
        return d

    @staticmethod
    def _unexplored(grid, frontier: np.ndarray, xy) -> bool:
        """The target's cell, or one next to it, is still a frontier cell."""
        i, j = (int(v) for v in grid.cell_of(*xy))
        return bool(frontier[max(0, i - 1):i + 2, max(0, j - 1):j + 2].any())

    def trace(self) -> dict:
        return {"assignments": self.assignments}
