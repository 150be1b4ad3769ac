"""A picture of the virtual swarm like the paper's Fig. 2: sheep as blobs sized by weight,
coloured by batch, robots marked with their mode."""
from __future__ import annotations

import numpy as np

from missions.mapping import OccupancyGrid


def render_swarm(grid: OccupancyGrid, debug: dict, robots_xy, path, title: str = "") -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img = np.full(grid.shape + (3,), 0.6)
    img[grid.free] = 1.0
    img[grid.occupied] = 0.15
    x0, y0 = grid.origin
    fig, ax = plt.subplots(figsize=(7, 7))
    ax.imshow(img, origin="lower", interpolation="nearest",
              extent=(y0, y0 + grid.shape[1] * grid.res, x0, x0 + grid.shape[0] * grid.res))
    V, W = debug.get("sheep", np.zeros((0, 2))), debug.get("weights", np.zeros(0))
    colours = plt.cm.tab10(np.arange(10))
    label = np.zeros(len(V), dtype=int)
    for k, b in enumerate(debug.get("batches", [])):
        label[b.members] = k
        ax.plot(b.centroid[1], b.centroid[0], "x", color=colours[k % 10], ms=12, mew=2)
    if len(V):
        ax.scatter(V[:, 1], V[:, 0], s=4 + 60 * W / max(W.max(), 1), c=colours[label % 10], alpha=0.7)
    modes = debug.get("modes", {})
    for i, (x, y) in enumerate(robots_xy):
        ax.plot(y, x, "r^", ms=10)
        ax.annotate(f"R{i} {modes.get(i, '')}", (y, x), textcoords="offset points", xytext=(6, 6))
    ax.set_xlabel("east [m]"), ax.set_ylabel("north [m]")
    ax.set_title(title or f"virtual sheep: {len(V)}, batches: {len(debug.get('batches', []))}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
