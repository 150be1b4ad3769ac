"""Predator processor: collecting (Eq. 2) or herding (Eq. 3) the robot's batch.

Compact iff every sheep of the batch is within d_t of its centre of mass C_m.
Collecting: P_c = v_f + p_p L (C_m - v_f)/||C_m - v_f||, then on to C_m (v_f: furthest sheep).
Herding:    P_d = C_m - p_p L (C_m - C_h)/||C_m - C_h||, then on to C_h. Targets are snapped
to reachable free cells.

C_h, "the adjacent heaviest swarm batch" (`herd_target`):
- "adjacent", the paper's reading: the heaviest batch adjacent to the robot's own, adjacent
  meaning a sheep of it within `adjacency_m` of a sheep of ours (the paper gives no
  definition); none adjacent: the batch whose sheep come nearest ours.
- "nearest2", not in the paper: the heavier of the two batches whose centres are nearest C_m.
Held batches (`herd_others`): true, the paper's reading ("the robot attempts to merge the two
batches"), lets C_h be a batch another robot is allocated; false (not in the paper) leaves
those out.

Collecting's two legs are one path: the robot is sent to P_c with C_m onward and flies
through P_c ("A trajectory is planned to P_c and from P_c to C_m" (Fig. 3); "Once positioned
at P_c, the robot moves toward C_m effectively pushing the scattered virtual sheep to the
center", METHODOLOGY, Collecting Mode), slowing only as much as the turn there needs. The
last waypoint of either mode counts as reached at the vehicle's braking distance, so the
next plan is taken before it stops. Departures: the paper does not say whether the robot
halts at P_c (its trajectories come from the MRS planner), nor what follows C_m / C_h.
Herding ("A trajectory is then planned from the current position to P_d ... and
subsequently from P_d to C_h") is flown leg by leg: P_d -> C_h as one path was tried and
was slower in the forest (tuning seeds 0-4, 1600 m^2, 3 UAVs: 72 93 50 65 69 s against
61 50 53 62 63 s with collecting alone flown through).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.distance import cdist

COLLECTING, HERDING = "collecting", "herding"


def centre_of_mass(V: np.ndarray, W: np.ndarray) -> np.ndarray:
    return (V * W[:, None]).sum(axis=0) / W.sum()


def is_compact(V: np.ndarray, C_m: np.ndarray, d_t: float) -> bool:
    return bool(np.all(np.linalg.norm(V - C_m, axis=1) <= d_t))


def collecting_pose(v_f: np.ndarray, C_m: np.ndarray, p_p: float, L: float) -> np.ndarray:
    d = C_m - v_f
    n = np.linalg.norm(d)
    return v_f.copy() if n < 1e-9 else v_f + p_p * L * d / n


def herding_pose(C_m: np.ndarray, C_h: np.ndarray, p_p: float, L: float) -> np.ndarray:
    d = C_m - C_h
    n = np.linalg.norm(d)
    return C_m.copy() if n < 1e-9 else C_m - p_p * L * d / n


def adjacent_heaviest(V_hat: np.ndarray, C_m: np.ndarray, k: int, batches: list, p: dict,
                      held=frozenset()) -> np.ndarray | None:
    """C_h by `herd_target`, among the batches other than k (and, herd_others false, other
    than `held`: those other robots are allocated); None when there is none."""
    others = [j for j in range(len(batches)) if j != k and (p["herd_others"] or j not in held)]
    if not others:
        return None
    if p["herd_target"] == "nearest2":
        near = sorted(others, key=lambda j: (np.linalg.norm(np.subtract(batches[j].centroid, C_m)), j))[:2]
    else:
        gap = cdist(V_hat[batches[k].members], V_hat).min(axis=0)    # each sheep's distance to ours
        gaps = {j: float(gap[batches[j].members].min()) for j in others}
        near = [j for j in others if gaps[j] <= p["adjacency_m"]] or [min(others, key=lambda j: (gaps[j], j))]
    return np.asarray(batches[max(near, key=lambda j: (batches[j].weight, -j))].centroid, dtype=float)


@dataclass
class PredatorPlan:
    mode: str
    waypoints: list                  # [first pose, final pose]
    stage: int = 0
    deadline: float = float("inf")   # simulated s by which the current waypoint must be reached
    spread: float = 0.0              # largest sheep distance from C_m in the batch planned on

    @property
    def target(self):
        return self.waypoints[min(self.stage, len(self.waypoints) - 1)]

    def onward(self, merge_m: float = 0.5) -> list[tuple[float, float]]:
        """Collecting: the waypoints after the target, flown on to through it (one nearer
        than merge_m to the point before it adds nothing). Herding: none, P_d is reached
        before C_h is flown to (see the module docstring)."""
        if self.mode != COLLECTING:
            return []
        out, last = [], self.target
        for w in self.waypoints[self.stage + 1:]:
            if np.hypot(w[0] - last[0], w[1] - last[1]) >= merge_m:
                out.append((float(w[0]), float(w[1])))
                last = w
        return out


def plan(V_hat: np.ndarray, W_hat: np.ndarray, k: int, batches: list, p: dict, d_t: float,
         held=frozenset()) -> PredatorPlan:
    """The plan for batch k of V-hat (`held`: the batches other robots are allocated)."""
    V, W = V_hat[batches[k].members], W_hat[batches[k].members]
    C_m = centre_of_mass(V, W)
    dist = np.linalg.norm(V - C_m, axis=1)
    spread = float(dist.max())
    if not is_compact(V, C_m, d_t):
        v_f = V[int(np.argmax(dist))]
        return PredatorPlan(COLLECTING, [collecting_pose(v_f, C_m, p["p_p"], p["L"]), C_m], spread=spread)
    C_h = adjacent_heaviest(V_hat, C_m, k, batches, p, held)
    if C_h is None:
        return PredatorPlan(HERDING, [C_m, C_m], spread=spread)
    return PredatorPlan(HERDING, [herding_pose(C_m, C_h, p["p_p"], p["L"]), C_h], spread=spread)
