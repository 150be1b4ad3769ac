"""FroShe as a Strategy: frontier processor -> swarm processor -> predator processor.

Where this reading departs from the paper (METHODOLOGY), each with the line it reads:
- r_f = 1 Hz, r_s = 10 Hz: the paper gives only "r_s >> r_f". The coordinator hands F over
  at r_f (`decide`; the run's frontier processor, which may also delay it) and calls
  `advance` at r_s in between.
- Swarm batching: "clusters V-hat into n_b distinct batches using a clustering algorithm" --
  k-means with silhouette k on each frontier update; between updates each batch keeps its
  sheep and its centre of mass follows them (batching.follow_batches). Options, the paper's
  reading first: n_b_rule "clustering" (k by the silhouette alone) or "team" (at least one
  batch per robot); batch_identity "warm" (batches keep an id across updates, so a robot on
  the same id keeps its plan stage and its batch bonus however far the centroid moved) or
  "refit" (none: the same batch is the one whose centroid moved under 2 f_res).
- Allocation, Eq. (1): allocation "assignment" (distinct batches maximising the summed
  scores; robots beyond the batches share, not in the paper) or "greedy" (best score first).
  lambda_d below lambda_m: "For UAVs, a lower lambda_d minimizes the impact of distance".
- Herding's C_h, "the adjacent heaviest swarm batch": herd_target "adjacent" (sheep within
  adjacency_m, our definition) or "nearest2" (heavier of the two nearest centres);
  herd_others true (C_h may be another robot's batch: "the robot attempts to merge the two
  batches") or false.
- Swarm estimator: the clustering force -(c_f/n) sum_j v_j is read relative to v_i, as a
  push away from the others' centroid (estimator module).
- Rate monitor: "Mode switching is triggered when the FMA drops below the SMA" -- an event
  at the crossing; the size of the change of d_t, not given, is set to switch the dominant
  mode; "When SMA exceeds FMA, the strategy remains unchanged" is read as FMA crossing back
  above (monitor module).
- Collecting: "Once positioned at P_c, the robot moves toward C_m" -- flown as one path
  through P_c; herding's P_d then C_h leg by leg; a plan's last waypoint counts as reached
  at the braking distance (predator module).
- Not in the paper at all: targets snapped to reachable known-free cells; a robot keeps its
  plan until its waypoint is reached, overdue or no longer in its batch (`_kept_plan`), and
  its batch unless another beats it by switch_margin (allocation module), against the
  dithering that re-clustering on every frontier update caused. The options' other values
  (team, refit, greedy, nearest2, herd_others false) are this reading's earlier choices.
- Defaults: the paper's reading, except n_b_rule "team" and herd_others false, which the
  ablation on tuning seeds chose (params.toml says by how much).
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from missions.frontiers import Frontier
from missions.mapping import OccupancyGrid
from missions.strategies.base import Decision, RobotState, Strategy
from missions.strategies.froshe.allocation import allocate
from missions.strategies.froshe.allocator import allocate_sheep
from missions.strategies.froshe.batching import Batch, batch_swarm, follow_batches
from missions.strategies.froshe.estimator import SwarmEstimator
from missions.strategies.froshe.monitor import ExplorationRateMonitor
from missions.strategies.froshe.params import load_params
from missions.strategies.froshe.predator import PredatorPlan, plan


def snap_to_reachable(grid: OccupancyGrid, reachable: np.ndarray, xy,
                      cache: dict | None = None) -> tuple[float, float] | None:
    """The centre of the reachable known-free cell nearest `xy` (`cache`: one distance
    transform per reachable mask, shared by the robots of one component)."""
    cache = {} if cache is None else cache
    if id(reachable) not in cache:
        ok = reachable & grid.free
        cache[id(reachable)] = (ndimage.distance_transform_edt(~ok, return_indices=True)[1]
                                if ok.any() else None)
    nearest = cache[id(reachable)]
    if nearest is None:
        return None
    ii, jj = nearest
    ix, iy = grid.cell_of(*xy)
    ix = int(np.clip(ix, 0, grid.shape[0] - 1))
    iy = int(np.clip(iy, 0, grid.shape[1] - 1))
    cx, cy = grid.centre_of(ii[ix, iy], jj[ix, iy])
    return float(cx), float(cy)


class FroShe(Strategy):
    """The frontier processor's output F arrives in `decide` at r_f; the swarm and predator
    processors run at r_s: `decide` resets V-hat to V and plans, then `advance`, called by
    the coordinator every 1 / r_s s in between, integrates V-hat one step with the robots'
    poses then and plans again ("The swarm estimator operates at a higher frequency
    r_s >> r_f, acting as a buffer between the frontier processor and the predator
    processor", METHODOLOGY, Swarm Estimator)."""
    name = "froshe"

    def __init__(self, n_robots: int, seed: int = 0, params: dict | None = None, **kw):
        super().__init__(n_robots, seed, **kw)
        self.p = params or load_params()
        self.tick_hz = float(self.p["r_s"])
        self.frontier_hz = float(self.p["r_f"])        # the frontier processor it asks the run for
        # a plan's last waypoint counts as reached this far out, where the vehicle would start
        # braking for it: the next plan comes before it stops
        brake = (self.speed_m_s ** 2 / (2 * self.accel_m_s2) if self.speed_m_s and self.accel_m_s2 else 0.0)
        self.handover_m = max(float(self.p["reach_m"]), brake)
        self.estimator = SwarmEstimator(self.p, self.rng)
        self.monitor = ExplorationRateMonitor(self.p)
        self._grid: OccupancyGrid | None = None       # M at the last frontier update
        self._reach: dict[int, np.ndarray] = {}
        self._snaps: dict = {}
        self._batches: list = []
        self._fresh_id = 0                            # the next batch id never given out
        self._E = 0.0                                 # explored fraction of M at the last update
        self._last_step_t = 0.0
        self.steps_since_update = 0                   # V-hat integration steps since F arrived
        self._swarm_count = {"frontier_updates": 0, "steps": 0}
        self._prev_batch: dict[int, Batch] = {}   # each robot's batch at its last plan
        self._committed: dict[int, PredatorPlan] = {}
        self.seed = seed

    def decide(self, grid, frontiers: list[Frontier], robots: list[RobotState], t_s: float) -> Decision:
        """A frontier update: V from F, V-hat reset to V, batches chosen anew, then a plan."""
        p = self.p
        V, W = allocate_sheep(grid, frontiers, p["f_res"])               # virtual sheep allocator
        self.estimator.reset(V, W)
        self._last_step_t, self.steps_since_update = t_s, 0
        self._swarm_count["frontier_updates"] += 1
        self._grid, self._snaps = grid, {}
        self._reach = self.reachable_masks(grid, robots) if robots else {}
        any_reach = np.any(list(self._reach.values()), axis=0) if self._reach else np.zeros(grid.shape, bool)
        reachable_frontier = any(np.any(any_reach[f.cells[:, 0], f.cells[:, 1]]) for f in frontiers)
        if self.finished(grid, reachable_frontier) or len(V) == 0:
            self._grid, self._batches = None, []
            return Decision({r.robot_id: None for r in robots}, {"sheep": V, "weights": W}, done=True)
        self._E = grid.explored_fraction()
        previous = self._batches if p["batch_identity"] == "warm" else []
        self._batches = batch_swarm(V, W, len(robots), int(p["n_b_min"]), int(p["n_b_max"]), self.seed,
                                    p["n_b_rule"], previous, self._fresh_id, p["L"])
        self._fresh_id = max([self._fresh_id] + [b.id + 1 for b in self._batches])
        return self._predator(robots, t_s)

    def advance(self, robots: list[RobotState], t_s: float) -> Decision | None:
        """Between frontier updates: V-hat integrated over the time since the last step (one
        1 / r_s step when called on time), the batches' centres of mass moved with their
        sheep, and the predator planning on them."""
        if self._grid is None:
            return None
        robots = [r for r in robots if r.robot_id in self._reach]    # joined after F: wait for it
        if not robots:
            return None
        xy = np.array([r.xy for r in robots], dtype=float).reshape(-1, 2)
        dt = 1.0 / self.p["r_s"]
        while t_s - self._last_step_t >= dt - 1e-9:                        # swarm estimator
            self.estimator.step(xy, dt)
            self._last_step_t += dt
            self.steps_since_update += 1
            self._swarm_count["steps"] += 1
        self._batches = follow_batches(self.estimator.V_hat, self.estimator.W, self._batches)
        return self._predator(robots, t_s)

    def _predator(self, robots: list[RobotState], t_s: float) -> Decision:
        """One predator-processor iteration on V-hat: the rate monitor, Eq. (1) allocation
        and each robot's plan (kept, or made afresh)."""
        p, grid, batches = self.p, self._grid, self._batches
        V_hat, W = self.estimator.V_hat, self.estimator.W
        self.monitor.update(self._E, [(self._committed[r.robot_id].mode, self._committed[r.robot_id].spread)
                                      for r in robots if r.robot_id in self._committed], t_s)
        assignment = allocate({r.robot_id: r.xy for r in robots}, batches, p, self._prev_batch)
        targets, modes, onward = {}, {}, {}
        labels = np.empty(len(V_hat), dtype=int)
        for j, b in enumerate(batches):
            labels[b.members] = j
        for r in robots:
            k = assignment.get(r.robot_id)
            if k is None:
                targets[r.robot_id] = None
                self._committed.pop(r.robot_id, None)
                continue
            b = batches[k]
            pl = self._kept_plan(r, k, labels, V_hat, t_s)
            if pl is None:
                snap = lambda w: snap_to_reachable(grid, self._reach[r.robot_id], w, self._snaps) or tuple(w)
                held = {j for o, j in assignment.items() if o != r.robot_id}
                pl = self._fresh_plan(r, b, plan(V_hat, W, k, batches, p, self.monitor.d_t, held),
                                      V_hat, snap, t_s)
            self._committed[r.robot_id] = pl
            modes[r.robot_id] = pl.mode
            self._prev_batch[r.robot_id] = b
            targets[r.robot_id] = tuple(pl.target)
            onward[r.robot_id] = pl.onward()
        return Decision(targets, {"sheep": V_hat, "weights": W, "batches": batches,
                                  "assignment": assignment, "modes": modes,
                                  "d_t": self.monitor.d_t, "swarm_steps": self.steps_since_update},
                        onward=onward)

    def trace(self) -> dict:
        """The rate monitor's every update as columns, rates to 6 significant digits; how
        many swarm-estimator steps V-hat took, over how many frontier updates."""
        names = ("t_s", "E", "dE", "FMA", "SMA", "d_t", "decision")
        cols = dict(zip(names, map(list, zip(*self.monitor.trace)))) or {k: [] for k in names}
        for k in ("E", "dE", "FMA", "SMA"):
            cols[k] = [float(f"{v:.6g}") for v in cols[k]]
        return {"rate_monitor": cols, "swarm_estimator": dict(self._swarm_count)}

    def _fresh_plan(self, r: RobotState, b, pl: PredatorPlan, V_hat, snap, t_s: float) -> PredatorPlan:
        """Waypoints snapped to reachable free cells; a robot still on the same batch in the
        same mode resumes at the waypoint it had reached; one already standing on its waypoint
        moves on, and one standing on both looks at the batch's furthest sheep itself."""
        pl.waypoints = [snap(w) for w in pl.waypoints]
        prev = self._committed.get(r.robot_id)
        same = (prev is not None and prev.mode == pl.mode
                and self._same_batch(self._prev_batch[r.robot_id], b))
        pl.stage = min(prev.stage, 1) if same else 0
        at = [np.linalg.norm(np.subtract(r.xy, w)) < self._arrive_m(pl, i) for i, w in enumerate(pl.waypoints)]
        if at[pl.stage]:
            pl.stage = 1 if not at[1] else 0 if not at[0] else 2
        if pl.stage == 2:
            Vb = V_hat[b.members]
            pl.waypoints.append(snap(Vb[int(np.argmax(np.linalg.norm(Vb - np.asarray(r.xy), axis=1)))]))
        pl.deadline = self._deadline(r, pl, t_s)
        return pl

    def _same_batch(self, prev: Batch, b: Batch) -> bool:
        """Under "warm" identity the same id, under "refit" a centroid moved under 2 f_res."""
        if self.p["batch_identity"] == "warm":
            return prev.id == b.id
        return bool(np.linalg.norm(np.subtract(prev.centroid, b.centroid)) < self.p["f_res"] * 2)

    def _arrive_m(self, pl: PredatorPlan, stage: int) -> float:
        """A waypoint the path runs on through counts as reached within reach_m; the last
        one already at the vehicle's braking distance (`handover_m`)."""
        return self.handover_m if stage >= len(pl.waypoints) - 1 else self.p["reach_m"]

    def _deadline(self, r: RobotState, pl: PredatorPlan, t_s: float) -> float:
        p = self.p
        return t_s + p["waypoint_slack_s"] + float(np.linalg.norm(np.subtract(r.xy, pl.target))) \
            / p["waypoint_min_speed_m_s"]

    def _kept_plan(self, r: RobotState, k: int, labels: np.ndarray, V_hat: np.ndarray,
                   t_s: float) -> PredatorPlan | None:
        """The robot's current plan while it still serves its allocated batch: its waypoint
        not yet reached nor overdue, the sheep nearest it in batch k and within L. Reaching
        the first waypoint moves on to the next; reaching the last ends the plan."""
        pl, p = self._committed.get(r.robot_id), self.p
        if pl is None or len(V_hat) == 0 or t_s > pl.deadline:
            return None
        if np.linalg.norm(np.subtract(r.xy, pl.target)) < self._arrive_m(pl, pl.stage):
            if pl.stage + 1 >= len(pl.waypoints):
                return None
            pl.stage += 1
            pl.deadline = self._deadline(r, pl, t_s)
        d = np.linalg.norm(V_hat - np.asarray(pl.target), axis=1)
        j = int(np.argmin(d))
        return pl if labels[j] == k and d[j] <= p["L"] else None
