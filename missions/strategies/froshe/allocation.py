"""Batch allocation, Eq. (1): B_i = argmax_b lambda_m w_b/w_max - lambda_d ||R_i - v_b|| / d_max.

One batch per robot (an allocated batch leaves the pool); robots are served best score first,
and a robot keeps its previous batch (the one nearest its previous centroid) unless another
beats it by `switch_margin`, which stops flip-flopping between near-equal batches.
"""
from __future__ import annotations

import numpy as np

from missions.strategies.froshe.batching import Batch


def scores(robot_xy, batches: list[Batch], lambda_m: float, lambda_d: float,
           w_max: float, d_max: float) -> np.ndarray:
    c = np.array([b.centroid for b in batches])
    w = np.array([b.weight for b in batches])
    d = np.linalg.norm(c - np.asarray(robot_xy), axis=1)
    return lambda_m * w / w_max - lambda_d * d / d_max


def allocate(robots: dict[int, tuple[float, float]], batches: list[Batch], p: dict,
             previous: dict[int, tuple[float, float]] | None = None) -> dict[int, int]:
    """robot id -> batch index; robots left without a batch when batches run out."""
    if not batches:
        return {}
    previous = previous or {}
    c = np.array([b.centroid for b in batches])
    w_max = max(b.weight for b in batches)
    pos = np.array(list(robots.values()))
    d_max = max(1e-6, float(np.max(np.linalg.norm(c[None] - pos[:, None], axis=-1))))
    table = {rid: scores(xy, batches, p["lambda_m"], p["lambda_d"], w_max, d_max)
             for rid, xy in robots.items()}
    for rid, prev in previous.items():                      # stability bonus
        if rid in table and prev is not None:
            k = int(np.argmin(np.linalg.norm(c - np.asarray(prev), axis=1)))
            table[rid][k] += p["switch_margin"]
    free = set(range(len(batches)))
    out: dict[int, int] = {}
    pending = set(robots)
    while pending and free:
        rid, k = max(((r, max(free, key=lambda j: (table[r][j], -j))) for r in sorted(pending)),
                     key=lambda rk: (table[rk[0]][rk[1]], -rk[0]))
        out[rid] = k
        free.discard(k)
        pending.discard(rid)
    return out
