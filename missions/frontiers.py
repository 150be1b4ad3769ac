"""Frontiers of the global map M: known-free cells of the area next to unknown space,
grouped into connected frontiers (whole-grid pass with scipy.ndimage).

Unknown pockets smaller than `MIN_UNKNOWN_M2` are holes, not unexplored space: the inside of a
trunk (never seen) and the slivers of shadow a passing LiDAR leaves. They make no frontier,
as in the authors' frontier processor, which outlines the free region's concave hull
(johnd2010/occupancy_map_generator). Left in, every trunk is ringed by frontier cells that no
flight can clear, and FroShe's batches stretch across the explored space to reach them."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from missions.mapping import OccupancyGrid, dilate

_EIGHT = np.ones((3, 3), dtype=bool)
MIN_UNKNOWN_M2 = 2.0            # trunks are 0.1-0.4 m in radius: interiors are < 0.5 m^2


@dataclass(frozen=True)
class Frontier:
    cells: np.ndarray            # (k, 2) cell indices
    centroid_xy: tuple[float, float]

    @property
    def size(self) -> int:
        return len(self.cells)


def frontier_mask(grid: OccupancyGrid, min_unknown_m2: float = MIN_UNKNOWN_M2) -> np.ndarray:
    unknown = ~grid.known
    if min_unknown_m2 > 0:
        labels, _ = ndimage.label(unknown, structure=_EIGHT)
        big = np.bincount(labels.ravel()) * grid.res ** 2 >= min_unknown_m2
        big[0] = False                                       # label 0: known cells
        unknown = big[labels]
    return grid.free & grid.area_mask & dilate(unknown, _EIGHT)


def extract_frontiers(grid: OccupancyGrid, min_cells: int = 1,
                      min_unknown_m2: float = MIN_UNKNOWN_M2) -> list[Frontier]:
    """The frontier set F, largest first; 8-connected groups of at least `min_cells`."""
    mask = frontier_mask(grid, min_unknown_m2)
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
