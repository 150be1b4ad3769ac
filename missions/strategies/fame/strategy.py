"""FAME (Bartolomei, Teixeira, Chli, RA-L 2023) as the FroShe paper ran it: the fork
johnd2010/fast_multi_robot_exploration, which feeds FAME's goals to the MRS planner and
senses with a 360° LiDAR clipped at 10 m. Parameters and their sources: params.toml.

Each robot, whenever it is idle (goal reached, unreachable, or the vehicle stopped -- the
fork re-plans only when the MRS planner reports idle), takes a role and a goal:
- role (roles.py): explorer or collector, from the trails and frontiers around it and the
  roles of the robots near it; the switches are counted;
- explorer: among the clusters whose mean is within ftr_max_distance, the one whose mean
  minimises the formation and previous-goal potential fields (explorer/w_distance = 0);
  none in range: the best reachable top viewpoint within that distance;
- collector: the trail viewpoints within region_size in the order of an open asymmetric TSP
  solved by LKH (tour.py), the first one; no trail near: a greedy choice over all top
  viewpoints (travel time, heading change, trail bonus, fields);
- nothing found: the nearest reachable viewpoint; the same goal attempted for longer than
  max_attempts FSM ticks: the nearest one at least force_different_m from it.
Then each robot pairs with the higher-numbered robot it met least recently and moves its
goal (the one the fields and the others see, not the one it flies) to d* from the
partner's (coordination.py). Goals are flown as the nearest reachable free cell.

What changed for the LiDAR, following the fork (and what the 2D map changed):
- range 10 m (perception_utils/max_dist 4.5 -> 10), explorer horizon 15 m
  (explorer/ftr_max_distance 6 -> 15) and no angular cone (max_ang_dist 30 -> 360 deg, and
  the explorer's angular cost term removed, as in the fork);
- no camera frustum and no yaw: a viewpoint sees every cluster cell within 10 m in line of
  sight, and the yaw terms of FAME's costs (the time to turn the camera) are dropped -- the
  fork kept the frustum test although its map came from the LiDAR;
- 3D voxels -> 2D cells: FAME's voxel counts (cluster_min, min_visib_num) are compared with
  the voxels a 2D cluster stands for across FAME's exploration box; the fork's map-scale
  changes (0.5 m voxels, 10 m clusters) are not taken: on this map 10 m clusters put their
  mean in unknown space, get no viewpoint and stop FAME short (figures in params.toml);
- reachability as the project's planner sees it (obstacles inflated by INFLATE_M, where
  the fork set its own inflation to 0 and left clearance to MRS); the fork's collector cost
  reads an uninitialised path length, here it is the path length.
FAME's trajectory planner (and with it collector/velocity_factor, which only scales it) is
not used: the fork flew FAME's goals with MRS, here the project's planner flies them at the
environment's limits. The RACER code FAME carries (hgrid, ACVRP grid allocation, the global
frontier tour) is never called by FAME's FSM and is not re-implemented. FAME's pair
optimisation runs every 0.05 s with 0.1 s / 0.5 s guards; at the 1 s decision period every
robot starts one per decision (the optimum is the same when repeated).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np

from missions.gridgraph import traversable_mask
from missions.strategies.base import Decision, RobotState, Strategy
from missions.strategies.fame.clusters import (FRONTIER, TRAIL, Cluster, ViewContext, classify,
                                               clusters_of, sample_viewpoints)
from missions.strategies.fame.coordination import formation_cost, optimise_pair, previous_goal_cost
from missions.strategies.fame.params import load_params
from missions.strategies.fame.roles import EXPLORER, assign_role
from missions.strategies.fame.tour import open_tour
from missions.strategies.froshe.strategy import snap_to_reachable

NO_COST = sys.float_info.max                      # FAME's std::numeric_limits<double>::max()


@dataclass
class RobotMemory:
    """What one FAME robot keeps between plans."""
    next_pos: np.ndarray                          # ed_->next_pos_: last goal, moved by pair opt
    flown: tuple[float, float] | None = None      # the goal being flown
    since: float = -math.inf                      # when it was set
    role: str | None = None
    switches: int = 0
    repeat_since: float | None = None             # start of a run of repeated goals
    last_xy: np.ndarray | None = None
    last_t: float | None = None
    met: dict = field(default_factory=dict)       # partner id -> last pair optimisation time


class Fame(Strategy):
    name = "fame"

    def __init__(self, n_robots: int, seed: int = 0, params: dict | None = None, **kw):
        super().__init__(n_robots, seed, **kw)
        self.p = dict(params or load_params())
        if self.speed_m_s is not None:                # exploration/vm = max_vel of the run
            self.p["vm"] = self.speed_m_s
        self.mem: dict[int, RobotMemory] = {}
        self._views: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self.last_tour: dict | None = None        # the collector's last TSP (matrix, order)

    # --- the frontier information structure -------------------------------------------------
    def clusters(self, grid, frontiers) -> list[Cluster]:
        """Clusters with at least one viewpoint, labelled. Viewpoints are kept while a
        cluster's cells are unchanged (FUEL recomputes only changed clusters)."""
        p = self.p
        ctx, views, out = None, {}, []
        for c in clusters_of(grid, frontiers, p):
            key = np.round(c.cells, 3).tobytes()
            if key not in self._views:
                ctx = ctx or ViewContext.of(grid, traversable_mask(grid, self.inflate_m),
                                            p["min_candidate_clearance"])
                sample_viewpoints(c, ctx, p)
                self._views[key] = (c.viewpoints, c.visible)
            c.viewpoints, c.visible = views[key] = self._views[key]
            if len(c.viewpoints):
                out.append(c)
        self._views = views
        classify(out, p["cluster_size_xy"])
        return out

    # --- the decision ---------------------------------------------------------------------
    def decide(self, grid, frontiers, robots: list[RobotState], t_s: float) -> Decision:
        clusters = self.clusters(grid, frontiers)
        reach = self.reachable_masks(grid, robots) if robots else {}
        any_reach = np.any(list(reach.values()), axis=0) if reach else np.zeros(grid.shape, bool)
        coverable = any(_at(any_reach, grid, vp) for c in clusters for vp in c.viewpoints)
        for r in robots:
            self.mem.setdefault(r.robot_id, RobotMemory(np.asarray(r.xy, float)))
        if self.finished(grid, coverable):
            return Decision({r.robot_id: None for r in robots}, self._debug(clusters, robots), done=True)
        graph, snaps = None, {}
        for r in sorted(robots, key=lambda r: r.robot_id):
            m = self.mem[r.robot_id]
            if not self._idle(r, m, grid, reach[r.robot_id]):
                continue
            graph = graph or self.graph(grid)
            self._plan(r, m, robots, clusters, grid, graph, reach[r.robot_id], snaps, t_s)
        self._pair_optimise(robots, t_s)
        for r in robots:
            m = self.mem[r.robot_id]
            m.last_xy, m.last_t = np.asarray(r.xy, float), t_s
        return Decision({r.robot_id: self.mem[r.robot_id].flown for r in robots},
                        self._debug(clusters, robots))

    def _debug(self, clusters, robots) -> dict:
        ids = [r.robot_id for r in robots]
        return {"clusters": clusters, "tour": self.last_tour,
                "modes": {i: self.mem[i].role for i in ids if self.mem[i].role},
                "role_switches": {i: self.mem[i].switches for i in ids},
                "goals": {i: tuple(self.mem[i].next_pos) for i in ids}}

    def _idle(self, r: RobotState, m: RobotMemory, grid, reachable) -> bool:
        """The fork plans only while the MRS planner is idle: at the goal, unable to reach
        it, or stopped short of it."""
        if m.flown is None:
            return True
        if math.dist(r.xy, m.flown) < self.p["reach_m"] or not _at(reachable, grid, m.flown):
            return True
        held = m.last_t is not None and m.last_t >= m.since
        return held and float(np.linalg.norm(np.asarray(r.xy) - m.last_xy)) < self.p["idle_motion_m"]

    def _plan(self, r, m, robots, clusters, grid, graph, reachable, snaps, t_s) -> None:
        p = self.p
        xy = np.asarray(r.xy, float)
        others = [(o.xy, self.mem[o.robot_id].next_pos) for o in robots if o.robot_id != r.robot_id]
        roles = [(o.xy, self.mem[o.robot_id].role) for o in robots if o.robot_id != r.robot_id]
        role = assign_role(xy, roles, clusters, p)
        if m.role is not None and role != m.role:
            m.switches += 1
        m.role = role
        vel = (xy - m.last_xy) / (t_s - m.last_t) if m.last_t is not None and t_s > m.last_t \
            else np.zeros(2)
        cell = self.robot_cell(graph, grid, r.xy)
        dist = graph.distances([cell])[0] if cell is not None else np.full(grid.shape, np.inf)
        ctx = _Planning(self, xy, vel, m, others, clusters, grid, graph, dist)
        goal = ctx.explorer() if role == EXPLORER else ctx.collector()
        if goal is None:
            goal = ctx.closest_greedy()
        if goal is not None:
            if np.linalg.norm(goal - m.next_pos) < p["repeat_goal_m"]:
                m.repeat_since = t_s if m.repeat_since is None else m.repeat_since
                attempts = 1 + (t_s - m.repeat_since) / p["fsm_tick_s"]   # FAME re-plans every tick
                if attempts > p["max_attempts"]:
                    other = ctx.closest_greedy(force_different=True)    # (an array: no `or`)
                    goal = goal if other is None else other
            else:
                m.repeat_since = None
            m.next_pos = np.asarray(goal, float)
            m.flown = snap_to_reachable(grid, reachable, goal, snaps)
            m.since = t_s

    def _pair_optimise(self, robots, t_s: float) -> None:
        """optTimerCallback: each robot pairs with the higher-numbered robot it met least
        recently; only the initiator's goal moves (FAME's pair message carries no goals)."""
        ids = sorted(r.robot_id for r in robots)
        for i in ids:
            partners = [j for j in ids if j > i]
            if not partners:
                continue
            mi = self.mem[i]
            j = max(partners, key=lambda j: (t_s - mi.met.get(j, 0.0), -j))
            mi.next_pos, _ = optimise_pair(mi.next_pos, self.mem[j].next_pos, self.p)
            mi.met[j] = t_s


def _at(mask: np.ndarray, grid, xy) -> bool:
    ix, iy = grid.cell_of(*xy)
    return bool(grid.inside(ix, iy) and mask[int(ix), int(iy)])


class _Planning:
    """One robot's plan against the current clusters (fame_exploration_manager.cpp)."""

    def __init__(self, fame: Fame, xy, vel, mem: RobotMemory, others, clusters, grid, graph, dist):
        self.f, self.p = fame, fame.p
        self.xy, self.vel, self.m, self.others = xy, vel, mem, others
        self.clusters, self.grid, self.graph, self.dist = clusters, grid, graph, dist

    def path_length(self, xy) -> float:
        """ViewNode::searchPath from the robot (FAME's estimate when no path is found)."""
        ix, iy = self.grid.cell_of(*xy)
        d = self.dist[int(ix), int(iy)] if self.grid.inside(ix, iy) else np.inf
        return float(d) if np.isfinite(d) else self.p["unreachable_path_m"]

    def reachable(self, xy) -> bool:
        ix, iy = self.grid.cell_of(*xy)
        return bool(self.grid.inside(ix, iy) and np.isfinite(self.dist[int(ix), int(iy)]))

    def formation(self, target) -> float:
        return formation_cost(target, self.m.next_pos, self.others, self.p)

    def turn_cost(self, target, min_speed: float) -> float:
        """w_dir x the angle between the velocity and the direction to the target."""
        speed = float(np.linalg.norm(self.vel))
        d = np.asarray(target) - self.xy
        if speed <= min_speed or np.linalg.norm(d) < 1e-9:
            return 0.0
        cos = float(np.clip(self.vel @ d / (speed * np.linalg.norm(d)), -1.0, 1.0))
        return self.p["w_dir"] * math.acos(cos)

    def compute_cost(self, target) -> float:
        """ViewNode::computeCost without its yaw term: travel time plus heading change."""
        return self.path_length(target) / self.p["vm"] + self.turn_cost(target, 1e-3)

    def explorer(self):
        """explorerPlan: in-front clusters ranked by the fields; their mean is the goal."""
        p = self.p
        front = [c for c in self.clusters if np.linalg.norm(c.average - self.xy) <= p["ftr_max_distance"]]
        if not front:
            return self.closest_in_range()
        best, best_cost = None, NO_COST
        for c in front:
            cost = (p["explorer_w_distance"] * self.path_length(c.average) if p["explorer_w_distance"] else 0.0)
            cost += p["explorer_label_penalty"] if c.label == TRAIL else 0.0
            cost += p["explorer_w_others"] * self.formation(c.average)
            cost += p["explorer_w_previous_goal"] * previous_goal_cost(c.average, self.m.next_pos, p)
            if cost < best_cost:
                best_cost, best = cost, self._toward(c.average)
        return best

    def _toward(self, centroid):
        diff = centroid - self.xy
        n = float(np.linalg.norm(diff))
        if 0.5 <= n < self.p["ftr_max_distance"]:
            return np.asarray(centroid, float)
        u = diff / max(n, 1e-9)
        rng = min(self.p["ftr_max_distance"], n)
        goal = self.xy + rng * u
        while not _at(self.grid.free, self.grid, goal) and rng >= 0.5:
            rng -= 0.5
            goal = self.xy + rng * u
        return goal

    def closest_in_range(self):
        """findPathClosestFrontier: the best reachable top viewpoint 0.5 m - ftr_max_distance away."""
        p = self.p
        best, best_cost = None, NO_COST
        for c in self.clusters:
            vp = c.viewpoints[0]
            d = float(np.linalg.norm(self.xy - vp))
            if not self.reachable(vp) or not 0.5 <= d <= p["ftr_max_distance"]:
                continue
            cost = max(1.0, p["explorer_w_distance"]) * self.compute_cost(vp) + \
                p["explorer_w_others"] * self.formation(vp) + \
                p["explorer_w_previous_goal"] * previous_goal_cost(vp, self.m.next_pos, p)
            if cost < best_cost:
                best_cost, best = cost, vp
        return best

    def collector(self):
        """collectorPlan: the tour of the trails within region_size, else greedyPlan."""
        p = self.p
        trails = [c for c in self.clusters
                  if c.label == TRAIL and np.linalg.norm(c.average - self.xy) <= p["region_size"]]
        if not trails:
            return self.greedy()
        if len(trails) == 1:
            return trails[0].viewpoints[0]
        vps = np.array([c.viewpoints[0] for c in trails])
        fields = self.graph.distances([self.f.robot_cell(self.graph, self.grid, vp) for vp in vps])
        ix, iy = self.grid.cell_of(vps[:, 0], vps[:, 1])
        between = fields[:, ix, iy]
        between = np.where(np.isfinite(between), between, p["unreachable_path_m"])
        form = np.array([self.formation(vp) for vp in vps])
        n = len(trails) + 1
        cost = np.zeros((n, n))
        cost[0, 1:] = [p["collector_w_distance"] * self.path_length(vp) + p["collector_w_others"] * f
                       for vp, f in zip(vps, form)]
        cost[1:, 1:] = p["collector_w_distance"] * between + \
            p["collector_w_others"] * (form[:, None] - form[None, :])
        np.fill_diagonal(cost, 0.0)
        cost = np.nan_to_num(cost, nan=0.0, posinf=1e6, neginf=-1e6)   # a target on a robot: d = 0
        order = open_tour(cost, p["tsp_scale"], int(p["tsp_runs"]))
        self.f.last_tour = {"cost": cost, "order": order, "viewpoints": vps}
        return vps[order[0] - 1]

    def greedy(self):
        """greedyPlan over every cluster's top viewpoint."""
        p = self.p
        best, best_cost = None, NO_COST
        for c in self.clusters:
            vp = c.top_viewpoint(self.xy, p["min_candidate_dist"])
            if not self.reachable(vp):
                continue
            cost = p["collector_w_distance"] * self.path_length(vp) / p["vm"]
            cost += p["collector_w_direction"] * self.turn_cost(vp, p["collector_min_vel"])
            cost += p["collector_w_others"] * self.formation(vp)
            cost += p["collector_label_penalty"] if c.label == FRONTIER else 0.0
            cost += p["collector_w_previous_goal"] * previous_goal_cost(vp, self.m.next_pos, p)
            if cost < best_cost:
                best_cost, best = cost, vp
        return best

    def closest_greedy(self, force_different: bool = False):
        """closestGreedyFrontier: the nearest reachable viewpoint of any cluster."""
        best, best_d = None, NO_COST
        for c in self.clusters:
            for vp in c.viewpoints:
                d = self.dist[tuple(int(v) for v in self.grid.cell_of(*vp))]
                if not np.isfinite(d) or d >= best_d:
                    continue
                if force_different and np.linalg.norm(vp - self.m.next_pos) < self.p["force_different_m"]:
                    continue
                best, best_d = vp, float(d)
        return best
