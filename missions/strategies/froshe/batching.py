"""Swarm batching: cluster V-hat into n_b batches with k-means (scikit-learn).

How many (`n_b_rule`), by the silhouette criterion (the k-selection review the paper cites):
- "clustering", the paper's reading ("clusters V-hat into n_b distinct batches using a
  clustering algorithm"): the best k over [n_b_min, n_b_max], whatever the team size. The
  silhouette needs two batches and a spare sheep, so k = 1 only below 3 sheep (or with
  n_b_max = 1). Fewer batches than robots are shared (allocation module).
- "team", not in the paper: the best k over max(n_b_min, robots) .. min(n_b_max, that + 3), at
  least one batch per robot when there are enough sheep.
Either way one k-means run per k, the silhouette scored on a seeded sample: cheap enough
for every frontier update.

Which is which (`batch_identity`), the paper's batches being things a robot keeps or leaves
(Eq. 1's distance penalty is there to prevent "unnecessary switching between batches"):
- "warm", the paper's reading: k-means for a k within one of the last update's count starts
  from the last centroids (one more: plus the sheep furthest from them; one fewer: the two
  nearest merged), other k from k-means++; the chosen batches are matched to their
  predecessors by linear_sum_assignment on centroid distance, and a batch matched within
  `match_m` keeps its predecessor's `id`. Any other batch gets a fresh id.
- "refit", not in the paper: every update starts from k-means++ and every batch is new.

Descriptor per batch: (weighted centroid v_b, total weight w_b). Between frontier updates
(the swarm estimator's r_s steps) each batch keeps its sheep and its descriptor follows
them (`follow_batches`): re-clustering at r_s would cost k-means fits ten times a second.
"""
from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import sklearn
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist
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
    id: int = -1                 # carried across frontier updates under batch_identity "warm"


def batch_swarm(V: np.ndarray, W: np.ndarray, n_robots: int, n_b_min: int, n_b_max: int,
                seed: int = 0, rule: str = "clustering", previous: Sequence[Batch] = (),
                fresh_id: int = 0, match_m: float = np.inf) -> list[Batch]:
    """V's batches by `rule`; `previous` (the last update's batches, "warm" identity) seeds
    k-means and hands its ids on; the other batches are numbered from `fresh_id`."""
    # a few hundred sheep: OpenMP threads only spin (35x slower measured on 2 cores)
    # inputs are ours and finite: skip scikit-learn's per-call validation (~25 % of a fit)
    with _THREADPOOLS.limit(limits=1, user_api="openmp"), \
            sklearn.config_context(assume_finite=True, skip_parameter_validation=True):
        n = len(V)
        if n == 0:
            return []
        prev = np.array([b.centroid for b in previous], dtype=float).reshape(-1, 2)
        labels = _labels(V, W, _k_range(n, n_robots, n_b_min, n_b_max, rule), prev, seed)
        batches = [_describe(V, W, np.flatnonzero(labels == label)) for label in np.unique(labels)]
        ids = _carry_ids(np.array([b.centroid for b in batches]), previous, fresh_id, match_m)
        return [dataclasses.replace(b, id=i) for b, i in zip(batches, ids)]


def _k_range(n: int, n_robots: int, n_b_min: int, n_b_max: int, rule: str) -> range:
    """The k to score; just 1 or just n when the sheep are too few to choose."""
    if rule == "team":
        lo = max(1, min(n, max(n_b_min, n_robots)))
        return range(lo, max(lo, min(n_b_max, n - 1, lo + 3)) + 1)
    ks = range(max(2, n_b_min), min(n_b_max, n - 1) + 1)
    if not ks:
        k = n if n_b_min >= n else 1
        return range(k, k + 1)
    return ks


def _labels(V, W, ks: range, prev: np.ndarray, seed: int) -> np.ndarray:
    n = len(V)
    if len(ks) == 1 and ks[0] in (1, n):          # no choice: one batch, or one sheep each
        return np.zeros(n, dtype=int) if ks[0] == 1 else np.arange(n)
    best, best_score = None, -np.inf
    for k in ks:
        km = KMeans(n_clusters=k, init=_seeds(V, k, prev), n_init=1, random_state=seed).fit(
            V, sample_weight=W)
        if k == 1 or len(set(km.labels_)) < 2:
            score = -1.0 if k > 1 else -0.5
        else:
            score = silhouette_score(V, km.labels_, sample_size=min(n, SILHOUETTE_SAMPLE),
                                     random_state=seed)
        if score > best_score + 1e-9:
            best, best_score = km.labels_, score
    return best


def _seeds(V: np.ndarray, k: int, prev: np.ndarray):
    """k-means's starting centres: the previous centroids when k is their count or one off,
    else k-means++."""
    m = len(prev)
    if m == 0 or abs(k - m) > 1:
        return "k-means++"
    if k == m + 1:
        return np.vstack([prev, V[np.argmax(cdist(V, prev).min(axis=1))]])
    if k == m - 1:
        d = cdist(prev, prev) + np.diag(np.full(m, np.inf))
        i, j = np.unravel_index(np.argmin(d), d.shape)
        return np.vstack([np.delete(prev, [i, j], axis=0), (prev[i] + prev[j]) / 2])
    return prev


def _carry_ids(centroids: np.ndarray, previous: Sequence[Batch], fresh_id: int,
               match_m: float) -> list[int]:
    matched = {}
    if len(previous):
        cost = cdist(centroids, np.array([b.centroid for b in previous]))
        matched = {int(i): previous[j].id for i, j in zip(*linear_sum_assignment(cost))
                   if cost[i, j] <= match_m}
    fresh = itertools.count(fresh_id)
    return [matched[i] if i in matched else next(fresh) for i in range(len(centroids))]


def _describe(V: np.ndarray, W: np.ndarray, idx: np.ndarray, batch_id: int = -1) -> Batch:
    w = W[idx]
    c = (V[idx] * w[:, None]).sum(axis=0) / w.sum()
    return Batch((float(c[0]), float(c[1])), float(w.sum()), idx, batch_id)


def follow_batches(V: np.ndarray, W: np.ndarray, batches: list[Batch]) -> list[Batch]:
    """The same batches (same members, same ids) with centre of mass and weight from V-hat now."""
    return [_describe(V, W, b.members, b.id) for b in batches]
