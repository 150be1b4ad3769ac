"""A picture of the map: known free / occupied / unknown, trunks, vehicles, tracks, frontiers."""
from __future__ import annotations

import numpy as np

from missions.mapping import OccupancyGrid


def render_map(grid: OccupancyGrid, path, trees=None, vehicles=(), tracks=(), frontiers=(),
               title: str = "") -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img = np.full(grid.shape + (3,), 0.55)                   # unknown: grey
    img[grid.free] = (1.0, 1.0, 1.0)
    img[grid.occupied] = (0.1, 0.1, 0.1)
    x0, y0 = grid.origin
    x1, y1 = x0 + grid.shape[0] * grid.res, y0 + grid.shape[1] * grid.res
    fig, ax = plt.subplots(figsize=(8, 8))
    # north up, east right: rows are north (x), columns east (y)
    ax.imshow(img, origin="lower", extent=(y0, y1, x0, x1), interpolation="nearest")
    area = np.vstack([grid.area, grid.area[:1]])
    ax.plot(area[:, 1], area[:, 0], "b-", lw=1, label="area of interest")
    if trees is not None and len(trees):
        for x, y, r in trees:
            ax.add_patch(plt.Circle((y, x), r, color="green", fill=False, lw=0.8))
    for f in frontiers:
        cx, cy = grid.centre_of(f.cells[:, 0], f.cells[:, 1])
        ax.plot(cy, cx, ".", color="orange", ms=1.5)
    for tr in tracks:
        tr = np.asarray(tr)
        if len(tr):
            ax.plot(tr[:, 1], tr[:, 0], "-", lw=1)
    for x, y in vehicles:
        ax.plot(y, x, "r^", ms=8)
    ax.set_xlabel("east [m]"), ax.set_ylabel("north [m]")
    ax.set_title(title or f"explored {100 * grid.explored_fraction():.1f} %")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
