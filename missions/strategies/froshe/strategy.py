"""FroShe as a Strategy: frontier processor -> swarm processor -> predator processor."""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from missions.frontiers import Frontier
from missions.mapping import OccupancyGrid
from missions.strategies.base import Decision, RobotState, Strategy
from missions.strategies.froshe.allocation import allocate
from missions.strategies.froshe.allocator import allocate_sheep
from missions.strategies.froshe.batching import batch_swarm
from missions.strategies.froshe.estimator import SwarmEstimator
from missions.strategies.froshe.monitor import ExplorationRateMonitor
from missions.strategies.froshe.params import load_params
from missions.strategies.froshe.predator import plan


def snap_to_reachable(grid: OccupancyGrid, reachable: np.ndarray, xy,
                      cache: dict | None = None) -> tuple[float, float] | None:
    """The centre of the reachable known-free cell nearest `xy` (`cache`: one distance
    transform per reachable mask, shared by the robots of one component)."""
    cache = {} if cache is None else cache
    if id(reachable) not in cache:
        ok = reachable & grid.free
        cache[id(reachable)] = (ndimage.distance_transform_edt(~ok, return_indices=True)[1]
                                if ok.any() else None)
    nearest = cache[id(reachable)]
    if nearest is None:
        return None
    ii, jj = nearest
    ix, iy = grid.cell_of(*xy)
    ix = int(np.clip(ix, 0, grid.shape[0] - 1))
    iy = int(np.clip(iy, 0, grid.shape[1] - 1))
    cx, cy = grid.centre_of(ii[ix, iy], jj[ix, iy])
    return float(cx), float(cy)


class FroShe(Strategy):
    name = "froshe"

    def __init__(self, n_robots: int, seed: int = 0, params: dict | None = None, **kw):
        super().__init__(n_robots, seed, **kw)
        self.p = params or load_params()
        self.estimator = SwarmEstimator(self.p, self.rng)
        self.monitor = ExplorationRateMonitor(self.p)
        self._last_frontiers_t: float | None = None
        self._last_step_t = 0.0
        self._prev_batch: dict[int, tuple[float, float]] = {}
        self._stage: dict[int, int] = {}
        self._mode: dict[int, str] = {}
        self.seed = seed

    def decide(self, grid, frontiers: list[Frontier], robots: list[RobotState], t_s: float) -> Decision:
        p = self.p
        xy = np.array([r.xy for r in robots], dtype=float).reshape(-1, 2)
        if self._last_frontiers_t is None or t_s - self._last_frontiers_t >= 1.0 / p["r_f"] - 1e-9:
            V, W = allocate_sheep(grid, frontiers, p["f_res"])           # frontier processor
            self.estimator.reset(V, W)
            self.monitor.update(grid.explored_fraction(), list(self._mode.values()))
            self._last_frontiers_t = self._last_step_t = t_s
        dt = 1.0 / p["r_s"]
        while t_s - self._last_step_t >= dt - 1e-9:                       # swarm estimator
            self.estimator.step(xy, dt)
            self._last_step_t += dt
        V_hat, W = self.estimator.V_hat, self.estimator.W
        reach = self.reachable_masks(grid, robots) if robots else {}
        any_reach = np.any([m for m in reach.values()], axis=0) if reach else np.zeros(grid.shape, bool)
        reachable_frontier = any(np.any(any_reach[f.cells[:, 0], f.cells[:, 1]]) for f in frontiers)
        if self.finished(grid, reachable_frontier) or len(V_hat) == 0:
            return Decision({r.robot_id: None for r in robots}, {"sheep": V_hat, "weights": W},
                            done=True)
        batches = batch_swarm(V_hat, W, len(robots), int(p["n_b_min"]), int(p["n_b_max"]), self.seed)
        centroids = np.array([b.centroid for b in batches])
        weights = np.array([b.weight for b in batches])
        assignment = allocate({r.robot_id: r.xy for r in robots}, batches, p, self._prev_batch)
        targets, modes, snaps = {}, {}, {}
        for r in robots:
            k = assignment.get(r.robot_id)
            if k is None:
                targets[r.robot_id] = None
                continue
            b = batches[k]
            pl = plan(V_hat[b.members], W[b.members], k, centroids, weights, p, self.monitor.d_t)
            same = (self._mode.get(r.robot_id) == pl.mode and r.robot_id in self._prev_batch and
                    np.linalg.norm(np.subtract(self._prev_batch[r.robot_id], b.centroid)) < p["f_res"] * 2)
            stage = self._stage.get(r.robot_id, 0) if same else 0
            if stage == 0 and np.linalg.norm(np.subtract(r.xy, pl.waypoints[0])) < p["reach_m"]:
                stage = 1
            pl.stage = stage
            self._stage[r.robot_id] = stage
            self._mode[r.robot_id] = modes[r.robot_id] = pl.mode
            self._prev_batch[r.robot_id] = b.centroid
            targets[r.robot_id] = snap_to_reachable(grid, reach[r.robot_id], pl.target, snaps)
        return Decision(targets, {"sheep": V_hat, "weights": W, "batches": batches,
                                  "assignment": assignment, "modes": modes,
                                  "d_t": self.monitor.d_t})
