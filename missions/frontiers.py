"""Frontiers of the global map M: known-free cells of the area next to unknown cells,
grouped into connected frontiers (whole-grid pass with scipy.ndimage)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from missions.mapping import OccupancyGrid

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class Frontier:
    cells: np.ndarray            # (k, 2) cell indices
    centroid_xy: tuple[float, float]

    @property
    def size(self) -> int:
        return len(self.cells)


def frontier_mask(grid: OccupancyGrid) -> np.ndarray:
    unknown = ~grid.known
    return grid.free & grid.area_mask & ndimage.binary_dilation(unknown, structure=_EIGHT)


def extract_frontiers(grid: OccupancyGrid, min_cells: int = 1) -> list[Frontier]:
    """The frontier set F, largest first; 8-connected groups of at least `min_cells`."""
    mask = frontier_mask(grid)
    labels, n = ndimage.label(mask, structure=_EIGHT)
    if n == 0:
        return []
    idx = np.argwhere(labels)
    lab = labels[idx[:, 0], idx[:, 1]]
    order = np.argsort(lab, kind="stable")
    idx, lab = idx[order], lab[order]
    splits = np.flatnonzero(np.diff(lab)) + 1
    out = []
    for cells in np.split(idx, splits):
        if len(cells) < min_cells:
            continue
        cx, cy = grid.centre_of(cells[:, 0], cells[:, 1])
        out.append(Frontier(cells, (float(cx.mean()), float(cy.mean()))))
    out.sort(key=lambda f: -f.size)
    return out
