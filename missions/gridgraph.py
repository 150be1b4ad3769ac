"""Shortest paths on an occupancy grid: 8-connected graph of traversable cells (scipy Dijkstra).

Traversable = inside the region setpoints may lead into (`Area.region`), known free, outside
obstacles inflated by the vehicle radius + margin; unknown space is either forbidden
(`allow_unknown=False`) or allowed at a cost factor (optimistic planning towards frontiers).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from froshe_flight.jit import kernel
from missions.mapping import OccupancyGrid, dilate

# Search bounds tried in turn (factor x straight line + slack m), then the whole graph: most
# routes are within 1.3 x the straight line, and the cost of a search grows with its area.
ROUTE_BOUNDS = ((1.3, 2.0), (2.0, 10.0))
_STEPS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


# Obstacle inflation for planning and reachability: the X500's rotor tips reach 0.386 m
# (vehicle_models/aircraft/x500/airframe.toml), plus what the map and the tracking miss -- a
# thin trunk's mapped cell lies up to a half cell diagonal (0.14 m) from its surface, and on
# PX4's cascade (offboard setpoints unsmoothed) the vehicle strays up to ~0.34 m off a
# turning path (held-out 6400 m2 forest, 3 UAVs, seeds 10-19 at 0.7 m: closest 0.359 m).
INFLATE_M = 0.9


def inflated_occupancy(grid: OccupancyGrid, inflate_m: float) -> np.ndarray:
    """Cells whose centre lies within `inflate_m` of an occupied cell's centre (a true disk
    in metres, not rounded up to whole cells). Computed once per map version: the planners
    of every vehicle and the strategy's reachability share it (read-only)."""
    return grid.derived(("inflated", inflate_m), lambda: _inflate(grid, inflate_m))


def _inflate(grid: OccupancyGrid, inflate_m: float) -> np.ndarray:
    occ = grid.occupied
    r = int(math.floor(inflate_m / grid.res))
    if r > 0 and occ.any():
        yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
        occ = dilate(occ, (xx ** 2 + yy ** 2) * grid.res ** 2 <= inflate_m ** 2 + 1e-9)
    occ.flags.writeable = False            # shared through the map's cache: nobody edits it
    return occ


def traversable_mask(grid: OccupancyGrid, inflate_m: float, allow_unknown: bool = False) -> np.ndarray:
    occ = inflated_occupancy(grid, inflate_m)
    return grid.region_mask & ~occ & (grid.free | (allow_unknown & ~grid.known))


class GridGraph:
    def __init__(self, grid: OccupancyGrid, traversable: np.ndarray, unknown_cost: float = 1.0):
        self.grid = grid
        self.mask = traversable
        self.shape = traversable.shape
        self._nearest = None
        n = traversable.size
        cost = np.where(grid.known, 1.0, unknown_cost)
        # CSR built directly: row = cell, its neighbours in _STEPS order (ascending column),
        # an edge where both ends are traversable, weight = step length x mean cell cost
        step = np.array([math.hypot(di, dj) * grid.res * 0.5 for di, dj in _STEPS])
        indptr, cols, weight = _grid_edges(np.ascontiguousarray(traversable, dtype=bool), cost, step)
        self.matrix = csr_matrix((weight, cols, indptr), shape=(n, n))

    def flat(self, ix: int, iy: int) -> int:
        return int(ix) * self.shape[1] + int(iy)

    def nearest_traversable(self, ix: int, iy: int) -> tuple[int, int] | None:
        if not self.mask.any():
            return None
        if 0 <= ix < self.shape[0] and 0 <= iy < self.shape[1] and self.mask[ix, iy]:
            return int(ix), int(iy)
        if self._nearest is None:          # one transform per graph (graphs live per map version)
            self._nearest = ndimage.distance_transform_edt(~self.mask, return_indices=True)[1]
        ii, jj = self._nearest
        ix, iy = np.clip(ix, 0, self.shape[0] - 1), np.clip(iy, 0, self.shape[1] - 1)
        return int(ii[ix, iy]), int(jj[ix, iy])

    def distances(self, sources: list[tuple[int, int]], with_predecessors: bool = False,
                  limit: float = np.inf):
        """Path length (m) from each source cell to every cell (inf where unreachable or
        beyond `limit`)."""
        flat = [self.flat(*s) for s in sources]
        out = dijkstra(self.matrix, directed=True, indices=flat, return_predecessors=with_predecessors,
                       limit=limit)
        if with_predecessors:
            d, pred = out
            return d.reshape(len(flat), *self.shape), pred
        return out.reshape(len(flat), *self.shape)

    def route(self, start_xy, goal_xy):
        """Shortest path between the traversable cells nearest two points (metres): (start
        cell, goal cell, cells from one to the other, [] if unreachable), or None when either
        point has no traversable cell at all."""
        s = self.nearest_traversable(*map(int, self.grid.cell_of(*start_xy)))
        g = self.nearest_traversable(*map(int, self.grid.cell_of(*goal_xy)))
        if s is None or g is None:
            return None
        # Search out to a bound first. With positive edge costs every cell within the bound
        # gets the same predecessor as in a full search, so the path is the same; a wider
        # search runs only when the goal lies beyond the bound.
        straight = math.dist(start_xy, goal_xy)
        for limit in [factor * straight + slack for factor, slack in ROUTE_BOUNDS] + [np.inf]:
            d, pred = self.distances([s], with_predecessors=True, limit=limit)
            if np.isfinite(d[0][g]) or limit == np.inf:
                return s, g, self.path(pred[0], g)

    def path(self, pred_row: np.ndarray, goal: tuple[int, int]) -> list[tuple[int, int]]:
        """Cells from the source to `goal` along the Dijkstra predecessors ([] if unreachable)."""
        node = self.flat(*goal)
        cells = []
        while node >= 0:
            cells.append(divmod(node, self.shape[1]))
            node = pred_row[node]
        return cells[::-1]


@kernel("Tuple((int64[::1], int64[::1], float64[::1]))(boolean[:, ::1], float64[:, ::1], float64[::1])")
def _grid_edges(traversable, cost, step):
    """CSR arrays (indptr, column, weight) of the 8-connected graph of traversable cells,
    cells row-major, each row's neighbours in _STEPS order; the edge to neighbour k weighs
    step[k] (its length x 0.5) x (cost of the cell + cost of the neighbour)."""
    nx, ny = traversable.shape
    indptr = np.zeros(nx * ny + 1, dtype=np.int64)
    for rep in range(2):                  # count the edges, then fill them in
        cols = np.empty(indptr[-1], dtype=np.int64)
        weight = np.empty(indptr[-1], dtype=np.float64)
        e = 0
        for i in range(nx):
            for j in range(ny):
                if traversable[i, j]:
                    k = 0
                    for di in range(-1, 2):
                        for dj in range(-1, 2):
                            if di == 0 and dj == 0:
                                continue
                            ii, jj = i + di, j + dj
                            if 0 <= ii < nx and 0 <= jj < ny and traversable[ii, jj]:
                                if rep == 1:
                                    cols[e] = ii * ny + jj
                                    weight[e] = step[k] * (cost[i, j] + cost[ii, jj])
                                e += 1
                            k += 1
                indptr[i * ny + j + 1] = e
    return indptr, cols, weight
