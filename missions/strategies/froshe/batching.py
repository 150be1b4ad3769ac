"""Swarm batching: cluster V-hat into n_b batches with k-means (scikit-learn).

k is chosen by the silhouette criterion (the k-selection review the paper cites) over
max(n_b_min, robots) .. min(n_b_max, that + 3): at least as many batches as robots when there
are enough sheep, so every robot can get a batch of its own, and few enough candidates that
the choice stays cheap (k-means++ seeding, one run per k). Descriptor per batch: (weighted centroid v_b, total weight w_b).

The clustering runs on each frontier update. Between updates (the swarm estimator's r_s
steps) each batch keeps its sheep and its descriptor follows them (`follow_batches`): the
same sheep moved a few centimetres per step, and re-clustering at r_s would cost k-means
fits ten times a second and could relabel batches from one step to the next.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sklearn
from sklearn.cluster import KMeans
from sklearn.metrics import silhouette_score
from threadpoolctl import ThreadpoolController

_THREADPOOLS = ThreadpoolController()       # inspecting the loaded libraries costs ~2 ms: once
SILHOUETTE_SAMPLE = 300                     # silhouette is O(n^2): score k on a seeded sample


@dataclass(frozen=True)
class Batch:
    centroid: tuple[float, float]
    weight: float
    members: np.ndarray          # indices into V-hat


def batch_swarm(V: np.ndarray, W: np.ndarray, n_robots: int, n_b_min: int, n_b_max: int,
                seed: int = 0) -> list[Batch]:
    # a few hundred sheep: OpenMP threads only spin (35x slower measured on 2 cores)
    # inputs are ours and finite: skip scikit-learn's per-call validation (~25 % of a fit)
    with _THREADPOOLS.limit(limits=1, user_api="openmp"), \
            sklearn.config_context(assume_finite=True, skip_parameter_validation=True):
        return _batch_swarm(V, W, n_robots, n_b_min, n_b_max, seed)


def _batch_swarm(V, W, n_robots, n_b_min, n_b_max, seed) -> list[Batch]:
    n = len(V)
    if n == 0:
        return []
    if n == 1:
        return [Batch((float(V[0, 0]), float(V[0, 1])), float(W[0]), np.array([0]))]
    lo = max(1, min(n, max(n_b_min, n_robots)))
    hi = max(lo, min(n_b_max, n - 1, lo + 3))       # a few candidates beyond one per robot
    best, best_score = None, -np.inf
    if lo >= n:                                   # no more sheep than robots: one batch each
        best, hi = np.arange(n), lo - 1
    for k in range(lo, hi + 1):
        km = KMeans(n_clusters=k, n_init=1, random_state=seed).fit(V, sample_weight=W)
        if k == 1 or len(set(km.labels_)) < 2:
            score = -1.0 if k > 1 else -0.5
        else:
            score = silhouette_score(V, km.labels_, sample_size=min(n, SILHOUETTE_SAMPLE),
                                     random_state=seed)
        if score > best_score + 1e-9:
            best, best_score = km.labels_, score
    batches = []
    for label in np.unique(best):
        idx = np.flatnonzero(best == label)
        w = W[idx]
        c = (V[idx] * w[:, None]).sum(axis=0) / w.sum()
        batches.append(Batch((float(c[0]), float(c[1])), float(w.sum()), idx))
    return batches


def follow_batches(V: np.ndarray, W: np.ndarray, batches: list[Batch]) -> list[Batch]:
    """The same batches (same members) with centre of mass and weight from V-hat now."""
    out = []
    for b in batches:
        w = W[b.members]
        c = (V[b.members] * w[:, None]).sum(axis=0) / w.sum()
        out.append(Batch((float(c[0]), float(c[1])), float(w.sum()), b.members))
    return out
