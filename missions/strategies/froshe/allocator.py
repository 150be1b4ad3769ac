"""Virtual sheep allocator: frontiers F -> virtual sheep V = [(v_i, w_i)].

Down-samples the frontier cells so that no two sheep are closer than f_res (the inter-agent
repulsion of Strombom's model); w_i = unknown cells in the f_res square centred at v_i.
"""
from __future__ import annotations

import math

import numpy as np

from froshe_flight.jit import kernel
from missions.frontiers import Frontier
from missions.mapping import OccupancyGrid


def downsample(points: np.ndarray, f_res: float) -> np.ndarray:
    """Greedy Poisson-disc thinning: keep a point only if no kept point is within f_res."""
    pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
    return pts[_thin(pts, float(f_res), 2.0)]


@kernel("boolean[::1](float64[:, ::1], float64, float64)")
def _thin(pts, f_res, two):
    """Which points the greedy thinning keeps, in order: each is checked against the kept
    points of the 3 x 3 buckets of side f_res round its own (bucket lists linked through
    `after`). Squares are `** two` with the 2 given at run time, so they are the C pow()
    numpy's scalars use, not the x * x a literal 2 compiles to (they differ in ~0.1 % of
    inputs, which decides points lying exactly f_res apart)."""
    n = pts.shape[0]
    keep = np.zeros(n, dtype=np.bool_)
    if n == 0:
        return keep
    bx, by = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    for i in range(n):
        bx[i], by[i] = math.floor(pts[i, 0] / f_res), math.floor(pts[i, 1] / f_res)
    x0, y0 = bx.min() - 1, by.min() - 1
    ny = by.max() - y0 + 2
    first = np.full((bx.max() - x0 + 2) * ny, -1, dtype=np.int64)
    after = np.full(n, -1, dtype=np.int64)
    limit = f_res * f_res
    for i in range(n):
        x, y = pts[i, 0], pts[i, 1]
        close = False
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                k = first[(bx[i] + dx - x0) * ny + by[i] + dy - y0]
                while k >= 0 and not close:
                    close = (pts[k, 0] - x) ** two + (pts[k, 1] - y) ** two < limit
                    k = after[k]
        if not close:
            keep[i] = True
            b = (bx[i] - x0) * ny + by[i] - y0
            after[i], first[b] = first[b], i
    return keep


def unknown_in_square(grid: OccupancyGrid, centres: np.ndarray, f_res: float) -> np.ndarray:
    """Number of unknown cells in the f_res x f_res square around each centre (summed table)."""
    unknown = (~grid.known).astype(np.int64)
    table = np.zeros((unknown.shape[0] + 1, unknown.shape[1] + 1), dtype=np.int64)
    table[1:, 1:] = unknown.cumsum(0).cumsum(1)
    half = f_res / 2.0
    i0, j0 = grid.cell_of(centres[:, 0] - half, centres[:, 1] - half)
    i1, j1 = grid.cell_of(centres[:, 0] + half, centres[:, 1] + half)
    i0 = np.clip(i0, 0, grid.shape[0]); i1 = np.clip(i1 + 1, 0, grid.shape[0])
    j0 = np.clip(j0, 0, grid.shape[1]); j1 = np.clip(j1 + 1, 0, grid.shape[1])
    return table[i1, j1] - table[i0, j1] - table[i1, j0] + table[i0, j0]


def allocate_sheep(grid: OccupancyGrid, frontiers: list[Frontier], f_res: float):
    """(positions (n_v, 2), weights (n_v,)) of the virtual sheep; sheep with weight 0 dropped."""
    if not frontiers:
        return np.zeros((0, 2)), np.zeros(0)
    cells = np.vstack([f.cells for f in frontiers])
    cells = cells[np.lexsort((cells[:, 1], cells[:, 0]))]
    x, y = grid.centre_of(cells[:, 0], cells[:, 1])
    v = downsample(np.column_stack([x, y]), f_res)
    w = unknown_in_square(grid, v, f_res).astype(float)
    keep = w > 0
    return v[keep], w[keep]
