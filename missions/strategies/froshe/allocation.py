"""Batch allocation, Eq. (1): B_i = argmax_b lambda_m w_b/w_max - lambda_d ||R_i - v_b|| / d_max.

Solved for the team (`allocation`):
- "assignment", the paper's reading (a batch per robot "ensuring that each robot is
  assigned to a distinct frontier region"): linear_sum_assignment maximising the summed
  scores, each robot a distinct batch. With fewer batches than robots the robots left over
  take their own Eq. (1) argmax among all batches and share it -- not in the paper, which
  does not say what a robot without a batch of its own does.
- "greedy", not in the paper: robots served best score first, an allocated batch leaving
  the pool; robots beyond the batches get none.

Not in the paper either: a robot's previous batch scores `switch_margin` more, against
flip-flopping between near-equal batches. Its previous batch is the one with the same id
(batch_identity "warm") or the one whose centroid is nearest the previous one ("refit").
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from missions.strategies.froshe.batching import Batch


def scores(robot_xy, batches: list[Batch], lambda_m: float, lambda_d: float,
           w_max: float, d_max: float) -> np.ndarray:
    c = np.array([b.centroid for b in batches])
    w = np.array([b.weight for b in batches])
    d = np.linalg.norm(c - np.asarray(robot_xy), axis=1)
    return lambda_m * w / w_max - lambda_d * d / d_max


def same_batch_index(prev: Batch, batches: list[Batch], identity: str) -> int | None:
    """Index of `prev` among `batches`: by id ("warm"; None when it is gone), else by the
    centroid nearest prev's."""
    if identity == "warm":
        return next((k for k, b in enumerate(batches) if b.id == prev.id), None)
    return int(np.argmin(np.linalg.norm(np.array([b.centroid for b in batches]) - prev.centroid, axis=1)))


def allocate(robots: dict[int, tuple[float, float]], batches: list[Batch], p: dict,
             previous: dict[int, Batch] | None = None) -> dict[int, int]:
    """robot id -> batch index (`previous`: each robot's batch at its last plan)."""
    if not batches:
        return {}
    c = np.array([b.centroid for b in batches])
    w_max = max(b.weight for b in batches)
    pos = np.array(list(robots.values()))
    d_max = max(1e-6, float(np.max(np.linalg.norm(c[None] - pos[:, None], axis=-1))))
    table = {rid: scores(xy, batches, p["lambda_m"], p["lambda_d"], w_max, d_max)
             for rid, xy in robots.items()}
    for rid, prev in (previous or {}).items():               # stability bonus
        k = same_batch_index(prev, batches, p["batch_identity"]) if rid in table else None
        if k is not None:
            table[rid][k] += p["switch_margin"]
    return _greedy(table, len(batches)) if p["allocation"] == "greedy" else _assignment(table)


def _assignment(table: dict[int, np.ndarray]) -> dict[int, int]:
    rids = sorted(table)
    rows, cols = linear_sum_assignment(np.array([table[r] for r in rids]), maximize=True)
    out = {rids[i]: int(k) for i, k in zip(rows, cols)}
    for rid in rids:                                          # more robots than batches: share
        out.setdefault(rid, int(np.argmax(table[rid])))
    return out


def _greedy(table: dict[int, np.ndarray], n_batches: int) -> dict[int, int]:
    free = set(range(n_batches))
    out: dict[int, int] = {}
    pending = set(table)
    while pending and free:
        rid, k = max(((r, max(free, key=lambda j: (table[r][j], -j))) for r in sorted(pending)),
                     key=lambda rk: (table[rk[0]][rk[1]], -rk[0]))
        out[rid] = k
        free.discard(k)
        pending.discard(rid)
    return out
