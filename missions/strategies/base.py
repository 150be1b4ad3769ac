"""The Strategy interface: map, frontiers, robot poses and time in; a target per robot out.

`decide` runs on every frontier update (the frontier processor's rate r_f). A strategy that
plans between frontier updates too (FroShe's swarm and predator processors at r_s) names
its rate in `tick_hz`, and the coordinator calls its `advance` that often in between."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from missions.frontiers import Frontier
from missions.gridgraph import INFLATE_M, GridGraph, traversable_mask
from missions.mapping import OccupancyGrid


@dataclass(frozen=True)
class RobotState:
    robot_id: int
    xy: tuple[float, float]


@dataclass
class Decision:
    """Targets (x, y) per robot id (None: no target), plus what the strategy saw/decided.
    `onward`: waypoints a robot flies on to after its target without stopping there."""
    targets: dict[int, tuple[float, float] | None]
    debug: dict = field(default_factory=dict)
    done: bool = False
    onward: dict[int, list[tuple[float, float]]] = field(default_factory=dict)


class Strategy:
    name = "strategy"
    inflate_m = INFLATE_M           # reachable = where the planner can fly
    tick_hz: float | None = None    # how often `advance` runs between frontier updates
    frontier_hz: float | None = None  # the frontier processor rate it asks for (None: the run's)

    def __init__(self, n_robots: int, seed: int = 0, explored_target: float = 0.99,
                 speed_m_s: float | None = None, accel_m_s2: float | None = None):
        self.n_robots = n_robots
        self.rng = np.random.default_rng(seed)
        self.explored_target = explored_target
        self.speed_m_s = speed_m_s      # the vehicles' top speed, for strategies that cost in time
        self.accel_m_s2 = accel_m_s2    # and acceleration: with the speed, their braking distance

    def decide(self, grid: OccupancyGrid, frontiers: list[Frontier], robots: list[RobotState],
               t_s: float) -> Decision:
        raise NotImplementedError

    def advance(self, robots: list[RobotState], t_s: float) -> Decision | None:
        """Between two frontier updates, every 1 / tick_hz s, with the robots' poses now:
        new targets for the robots it names, or None to keep the last decision."""
        return None

    def trace(self) -> dict:
        """What the strategy recorded of its own workings over the run, for the run record
        and the report figures (JSON-ready); nothing unless a strategy keeps something."""
        return {}

    # shared helpers ---------------------------------------------------------------------
    def graph(self, grid: OccupancyGrid) -> GridGraph:
        return GridGraph(grid, traversable_mask(grid, self.inflate_m))

    def reachable_masks(self, grid: OccupancyGrid, robots: list[RobotState]) -> dict[int, np.ndarray]:
        """Cells each robot can reach: its 8-connected component of traversable space
        (labelling, no path search, when only reachability matters)."""
        from scipy import ndimage
        mask = traversable_mask(grid, self.inflate_m)
        labels, _ = ndimage.label(mask, structure=np.ones((3, 3), bool))
        out, by_label = {}, {}
        nearest = None
        for r in robots:
            ix, iy = (int(np.clip(v, 0, n - 1)) for v, n in zip(grid.cell_of(*r.xy), grid.shape))
            if not mask[ix, iy]:
                if nearest is None:
                    _, nearest = ndimage.distance_transform_edt(~mask, return_indices=True)
                ix, iy = int(nearest[0][ix, iy]), int(nearest[1][ix, iy])
            lab = int(labels[ix, iy])
            if lab not in by_label:                  # robots in one component share one mask
                by_label[lab] = labels == lab if lab else np.zeros(grid.shape, bool)
            out[r.robot_id] = by_label[lab]
        return out

    @staticmethod
    def robot_cell(graph: GridGraph, grid: OccupancyGrid, xy) -> tuple[int, int] | None:
        ix, iy = grid.cell_of(*xy)
        return graph.nearest_traversable(int(ix), int(iy))

    def finished(self, grid: OccupancyGrid, reachable_frontier: bool) -> bool:
        return grid.explored_fraction() >= self.explored_target or not reachable_frontier
