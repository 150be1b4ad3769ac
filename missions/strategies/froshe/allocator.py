"""Virtual sheep allocator: frontiers F -> virtual sheep V = [(v_i, w_i)].

Down-samples the frontier cells so that no two sheep are closer than f_res (the inter-agent
repulsion of Strombom's model); w_i = unknown cells in the f_res square centred at v_i.
"""
from __future__ import annotations

import math

import numpy as np

from missions.frontiers import Frontier
from missions.mapping import OccupancyGrid


def downsample(points: np.ndarray, f_res: float) -> np.ndarray:
    """Greedy Poisson-disc thinning: keep a point only if no kept point is within f_res."""
    kept: list[tuple[float, float]] = []
    buckets: dict[tuple[int, int], list[int]] = {}
    for x, y in points:
        bx, by = int(math.floor(x / f_res)), int(math.floor(y / f_res))
        close = False
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for k in buckets.get((bx + dx, by + dy), ()):
                    kx, ky = kept[k]
                    if (kx - x) ** 2 + (ky - y) ** 2 < f_res * f_res:
                        close = True
                        break
                if close:
                    break
            if close:
                break
        if not close:
            buckets.setdefault((bx, by), []).append(len(kept))
            kept.append((float(x), float(y)))
    return np.array(kept).reshape(-1, 2)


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
