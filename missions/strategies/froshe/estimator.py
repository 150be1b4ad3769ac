"""Swarm estimator: moves the virtual sheep between frontier updates (paper Table I).

Per sheep v_i, at r_s Hz: inertial force 0; erroneous force e (seeded random direction);
and, only when a robot is within L of v_i, the dispersive clustering force
-(c_f/n) * sum_j v_j (read relative to v_i: away from the other sheep's centroid) and the
predatory force sum_j rho_f / ||R_j - v_i|| away from each robot within L. Forces are
speeds (m/s), integrated over 1/r_s. V-hat resets to V on each frontier update.
"""
from __future__ import annotations

import numpy as np


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-12)


def clustering_force(V: np.ndarray, c_f: float) -> np.ndarray:
    """c_f * (n-1)/n along the unit vector from the others' centroid to v_i (dispersive)."""
    n = len(V)
    if n < 2:
        return np.zeros_like(V)
    others = (V.sum(axis=0) - V) / (n - 1)
    return c_f * (n - 1) / n * _unit(V - others)


def predatory_force(V: np.ndarray, robots: np.ndarray, rho_f: float, L: float) -> np.ndarray:
    """sum over robots within L of rho_f / d along (v_i - R_j) / d."""
    if len(robots) == 0 or len(V) == 0:
        return np.zeros_like(V)
    diff = V[:, None, :] - robots[None, :, :]
    d = np.linalg.norm(diff, axis=-1)
    active = (d < L) & (d > 1e-9)
    mag = np.where(active, rho_f / np.maximum(d, 1e-9), 0.0)
    return (mag[..., None] * _unit(diff)).sum(axis=1)


def erroneous_force(n: int, e: float, rng: np.random.Generator) -> np.ndarray:
    ang = rng.uniform(-np.pi, np.pi, n)
    return e * np.column_stack([np.cos(ang), np.sin(ang)])


class SwarmEstimator:
    def __init__(self, params: dict, rng: np.random.Generator):
        self.p = params
        self.rng = rng
        self.V = np.zeros((0, 2))
        self.W = np.zeros(0)
        self.V_hat = self.V.copy()

    def reset(self, V: np.ndarray, W: np.ndarray) -> None:
        self.V, self.W = V.copy(), W.copy()
        self.V_hat = V.copy()

    def forces(self, robots: np.ndarray) -> np.ndarray:
        p, V = self.p, self.V_hat
        if len(V) == 0:
            return V.copy()
        near = np.zeros(len(V), dtype=bool)
        if len(robots):
            near = (np.linalg.norm(V[:, None] - robots[None], axis=-1) < p["L"]).any(axis=1)
        f = erroneous_force(len(V), p["e"], self.rng)
        f[near] += clustering_force(V, p["c_f"])[near]
        f += predatory_force(V, robots, p["rho_f"], p["L"])
        return f

    def step(self, robots: np.ndarray, dt: float) -> np.ndarray:
        self.V_hat = self.V_hat + self.forces(robots) * dt
        return self.V_hat
