"""FroShe's modules against hand-computed cases, property tests, and the three strategies
exploring a small forest with the scripted point-robot harness (unit tests only)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from froshe_flight.sim.world import generate
from missions.frontiers import extract_frontiers
from missions.mapping import OccupancyGrid
from missions.strategies import STRATEGY_NAMES, RobotState, make_strategy
from missions.strategies.froshe.allocation import allocate, scores
from missions.strategies.froshe.allocator import downsample, unknown_in_square
from missions.strategies.froshe.batching import Batch, batch_swarm
from missions.strategies.froshe.estimator import clustering_force, erroneous_force, predatory_force
from missions.strategies.froshe.monitor import ExplorationRateMonitor
from missions.strategies.froshe.params import load_params
from missions.strategies.froshe.picture import render_swarm
from missions.strategies.froshe.predator import (COLLECTING, HERDING, PredatorPlan, collecting_pose,
                                                 herding_pose, is_compact, plan)
from tests.point_robot import run

P = load_params()
SQUARE = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)


def _grid_known_left_half():
    g = OccupancyGrid(SQUARE, resolution_m=1.0, margin_m=0.0)
    g.logodds[:, :5] = -1.0                                   # columns 0-4 (y < 5 m) known free
    return g


def test_sheep_weights_count_unknown_cells_in_the_f_res_square():
    g = _grid_known_left_half()
    w = unknown_in_square(g, np.array([[5.0, 5.0], [5.0, 2.0], [5.0, 8.0]]), 2.0)
    # square [4, 6] x [4, 6]: cells x 4-6, y 4-6 inclusive; unknown columns 5 and 6 -> 3 x 2
    assert w.tolist() == [6, 0, 9]


def test_downsampling_keeps_sheep_at_least_f_res_apart():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 20, (500, 2))
    kept = downsample(pts, 2.0)
    d = np.linalg.norm(kept[:, None] - kept[None], axis=-1) + np.eye(len(kept)) * 99
    assert d.min() >= 2.0
    assert np.linalg.norm(pts[:, None] - kept[None], axis=-1).min(axis=1).max() < 2.0


def test_each_force_on_hand_computed_cases():
    V = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    f = clustering_force(V, 1.05)
    # v_0: others' centroid (1, 1); away from it, magnitude 1.05 * 2/3
    assert f[0] == pytest.approx(-1.05 * 2 / 3 * np.array([1, 1]) / math.sqrt(2))
    R = np.array([[0.0, -2.0], [50.0, 50.0]])                  # second robot far beyond L
    fp = predatory_force(V, R, 1.0, 10.0)
    assert fp[0] == pytest.approx([0.0, 0.5])                 # 1 / 2 m, away from the robot
    assert fp[2] == pytest.approx([0.0, 0.25])
    fe = erroneous_force(100, 0.3, np.random.default_rng(1))
    assert np.linalg.norm(fe, axis=1) == pytest.approx(np.full(100, 0.3))


@pytest.mark.parametrize("allocation", ["assignment", "greedy"])
@pytest.mark.parametrize("identity", ["warm", "refit"])
def test_eq1_scores_and_one_to_one_allocation(allocation, identity):
    batches = [Batch((0.0, 10.0), 50.0, np.array([0]), 0), Batch((20.0, 0.0), 100.0, np.array([1]), 1),
               Batch((0.0, -5.0), 10.0, np.array([2]), 2)]
    s = scores((0.0, 0.0), batches, 1.0, 0.4, 100.0, 20.0)
    assert s == pytest.approx([0.5 - 0.4 * 0.5, 1.0 - 0.4 * 1.0, 0.1 - 0.4 * 0.25])
    p = dict(P, lambda_m=1.0, lambda_d=0.4, switch_margin=0.0, allocation=allocation, batch_identity=identity)
    out = allocate({0: (0.0, 0.0), 1: (19.0, 0.0)}, batches, p)
    assert out == {1: 1, 0: 0}
    # stability: robot 0 keeps batch 2 while it is within the switch margin of the best
    # (its previous batch: id 2 under "warm", the centroid nearest (0, -5) under "refit")
    held = {0: Batch((0.0, -5.0), 10.0, np.array([7]), 2)}
    sticky = allocate({0: (0.0, 0.0)}, batches, dict(p, switch_margin=0.65), held)
    assert sticky == {0: 2}                                   # 0.0 + 0.65 beats 0.6
    moved = allocate({0: (0.0, 0.0)}, batches, dict(p, switch_margin=0.55), held)
    assert moved == {0: 1}                                    # 0.55 does not


def test_eq2_eq3_and_the_compactness_rule():
    Pc = collecting_pose(np.array([10.0, 0.0]), np.array([0.0, 0.0]), 0.5, 10.0)
    assert Pc == pytest.approx([5.0, 0.0])                    # v_f + p_p L towards C_m
    Pd = herding_pose(np.array([0.0, 0.0]), np.array([0.0, 20.0]), 0.5, 10.0)
    assert Pd == pytest.approx([0.0, 5.0])                    # Eq. 3 as printed: p_p L from C_m towards C_h
    V = np.array([[0.0, 0.0], [4.0, 0.0]])
    W = np.array([1.0, 1.0])
    assert is_compact(V, np.array([2.0, 0.0]), 2.0) and not is_compact(V, np.array([2.0, 0.0]), 1.9)
    p = dict(P, p_p=0.5, L=10.0)
    V_hat, W_hat = np.vstack([V, [[2.0, 30.0]]]), np.array([1.0, 1.0, 5.0])
    two = [Batch((2.0, 0.0), 2.0, np.array([0, 1]), 0), Batch((2.0, 30.0), 5.0, np.array([2]), 1)]
    col = plan(V_hat, W_hat, 0, two, p, d_t=1.0)
    assert col.mode == COLLECTING and col.waypoints[1] == pytest.approx([2.0, 0.0])
    her = plan(V_hat, W_hat, 0, two, p, d_t=3.0)
    assert her.mode == HERDING and her.waypoints[0] == pytest.approx([2.0, 5.0])
    assert her.waypoints[1] == pytest.approx([2.0, 30.0])


def test_monitor_changes_d_t_only_when_fma_crosses_below_sma():
    """Fig. 5's events: d_t moves once per downward FMA/SMA crossing, across the dominant
    mode's batch spreads (so the robots switch), never while FMA merely stays below; an
    upward crossing is a "keep"."""
    p = dict(P, fma_window=5, sma_window=20, d_t=6.0, d_t_margin=1.0, d_t_min=2.0, d_t_max=20.0)
    m = ExplorationRateMonitor(p)
    collecting = [(COLLECTING, 9.0), (COLLECTING, 12.5), (HERDING, 4.0)]
    herding = [(HERDING, 7.0), (HERDING, 5.0), (COLLECTING, 15.0)]
    E, d_ts = 0.0, []
    slow, fast, faster = 2.0 ** -7, 2.0 ** -5, 2.0 ** -3     # exact in binary: a steady rate is FMA == SMA

    def feed(dEs, plans):
        nonlocal E
        for dE in dEs:
            E += dE
            d_ts.append(m.update(E, plans))
    feed([slow] * 4, collecting)                              # under a full fast window: nothing
    assert m.decisions == [] and d_ts == [6.0] * 4
    feed([fast] * 16 + [slow] * 30, collecting)               # slowing: one crossing, 30 iterations below
    assert m.decisions == ["raise"] and m.d_t == 13.5         # 12.5 (largest collecting spread) + 1
    assert d_ts[:21] == [6.0] * 21 and d_ts[21:] == [13.5] * 29   # moved once (2nd slow step), stayed
    feed([faster] * 3, collecting)                               # speeding up: FMA back above
    assert m.decisions == ["raise", "keep"] and m.d_t == 13.5
    feed([slow] * 10, herding)                                # herding dominates: lower
    assert m.decisions == ["raise", "keep", "lower"] and m.d_t == 4.0   # 5 (smallest herding) - 1
    feed([faster] * 3 + [0.0] * 10, [(HERDING, 2.5)])            # bounded by d_t_min
    assert m.decisions[-2:] == ["keep", "lower"] and m.d_t == 2.0
    changes = sum(a != b for a, b in zip(d_ts, d_ts[1:]))
    assert changes == 3 == m.decisions.count("raise") + m.decisions.count("lower")


def test_monitor_events_fall_on_frontier_updates_at_r_s():
    """Counted at r_s = 10 Hz with E changing only at the 1 Hz frontier updates (Delta E = 0
    in between): FMA (50) and SMA (200) move only at updates, also while the slow window
    fills, so every event is at an update iteration; the monitor acts within 60 s."""
    m = ExplorationRateMonitor(dict(P, fma_window=50, sma_window=200))
    rng = np.random.default_rng(3)
    E, at = 0.0, []
    for i in range(600):                                       # 60 s
        if i % 10 == 0:
            E += max(0.0, 0.02 - 0.0003 * (i // 10) + rng.normal(0, 0.004))   # slowing, noisy
        n = len(m.decisions)
        m.update(E, [(COLLECTING, 8.0), (HERDING, 5.0), (COLLECTING, 6.0)], i / 10)
        at += [i] * (len(m.decisions) - n)
    assert m.decisions and "raise" in m.decisions
    assert all(i % 10 == 0 for i in at)
    assert len(at) < 20                                        # events, not a drift


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 60), st.integers(1, 4), st.integers(0, 10 ** 6))
def test_batches_partition_the_swarm_and_allocation_is_one_to_one(n, robots, seed):
    rng = np.random.default_rng(seed)
    V, W = rng.uniform(0, 40, (n, 2)), rng.uniform(1, 10, n)
    batches = batch_swarm(V, W, robots, 1, 8, seed=0)
    members = np.sort(np.concatenate([b.members for b in batches]))
    assert np.array_equal(members, np.arange(n))
    assert sum(b.weight for b in batches) == pytest.approx(W.sum())
    assert len({b.id for b in batches}) == len(batches)
    xy = {i: tuple(rng.uniform(0, 40, 2)) for i in range(robots)}
    greedy = allocate(xy, batches, dict(P, allocation="greedy"))
    assert len(set(greedy.values())) == len(greedy)
    if len(batches) >= robots:
        assert len(greedy) == robots
    out = allocate(xy, batches, P)                             # assignment: distinct, then shared
    assert len(out) == robots and len(set(out.values())) == min(robots, len(batches))
    again = batch_swarm(V, W, robots, 1, 8, seed=0)
    assert [b.centroid for b in again] == [b.centroid for b in batches]


@settings(max_examples=10, deadline=None)
@given(st.sampled_from(STRATEGY_NAMES), st.integers(1, 3), st.integers(0, 1000))
def test_targets_are_finite_inside_and_on_known_free_space(name, n, seed):
    world = generate("forest", 400, seed=seed % 7)
    g = OccupancyGrid(world.area, 0.2)
    from froshe_flight.sim.lidar import Lidar, LidarConfig
    lidar = Lidar(world, LidarConfig(noise_m=0.0))
    robots = [RobotState(i, p) for i, p in enumerate(world.spawn_points(n))]
    for r in robots:
        g.insert_scan(*r.xy, 0.0, lidar.angles_rad, lidar.scan(*r.xy, 2.0, 0.0, noise=False), 10.0)
    fr = extract_frontiers(g, 3)
    d1 = make_strategy(name, n, seed=seed).decide(g, fr, robots, 0.0)
    d2 = make_strategy(name, n, seed=seed).decide(g, fr, robots, 0.0)
    assert d1.targets == d2.targets                            # same inputs and seed, same output
    from shapely.geometry import Point, Polygon
    for t in d1.targets.values():
        if t is None:
            continue
        assert all(math.isfinite(c) for c in t)
        assert Polygon(world.area).contains(Point(t))
        ix, iy = g.cell_of(*t)
        assert g.free[int(ix), int(iy)]


@pytest.mark.parametrize("name", STRATEGY_NAMES)
@pytest.mark.parametrize("n", [1, 3])
def test_each_strategy_covers_a_small_forest(name, n):
    cov, decisions, _, _ = run(generate("forest", 400, seed=1), make_strategy(name, n, seed=0), n)
    assert cov >= 0.99
    assert decisions[-1].done


def test_froshe_sends_three_robots_to_different_batches(tmp_path):
    world = generate("forest", 1600, seed=2)
    strategy = make_strategy("froshe", 3, seed=0, n_b_rule="team")     # at least a batch per robot
    cov, decisions, grid, pos = run(world, strategy, 3, max_steps=12)
    multi = [d for d in decisions if len(d.debug.get("assignment", {})) == 3]
    assert multi, "never had three batches to share"
    for d in multi:
        assert len(set(d.debug["assignment"].values())) == 3
    render_swarm(grid, multi[-1].debug, pos, tmp_path / "swarm.png")
    assert (tmp_path / "swarm.png").stat().st_size > 10_000


def test_froshe_keeps_its_waypoint_until_reached_overdue_or_its_batch_moves():
    """Re-clustering every frontier update must not make the robot dither: the plan's
    waypoint holds while it serves the robot's allocated batch, reaching it moves on to the
    next (P_c -> C_m), and an overdue or re-allocated plan is dropped."""
    froshe = make_strategy("froshe", 1, seed=0)
    V_hat = np.array([[6.0, 6.0], [7.0, 5.0], [-20.0, -20.0]])
    labels = np.array([0, 0, 1])
    robot = RobotState(0, (0.0, 0.0))

    def commit(deadline=100.0):
        froshe._committed[0] = PredatorPlan(COLLECTING, [(2.0, 2.0), (5.0, 5.0)], 0, deadline)

    commit()
    assert froshe._kept_plan(robot, 0, labels, V_hat, 1.0).target == (2.0, 2.0)
    on_first = RobotState(0, (2.5, 2.2))                               # 0.54 m < reach_m 1 m
    kept = froshe._kept_plan(on_first, 0, labels, V_hat, 2.0)
    assert kept.target == (5.0, 5.0) and kept.stage == 1
    assert kept.deadline == pytest.approx(2.0 + P["waypoint_slack_s"]
                                          + math.dist((2.5, 2.2), (5, 5)) / P["waypoint_min_speed_m_s"])
    assert froshe._kept_plan(RobotState(0, (5.2, 5.1)), 0, labels, V_hat, 3.0) is None   # done
    commit(deadline=10.0)
    assert froshe._kept_plan(robot, 0, labels, V_hat, 10.5) is None     # overdue
    commit()
    assert froshe._kept_plan(robot, 1, labels, V_hat, 1.0) is None      # robot re-allocated
    commit()
    far_sheep = np.array([[30.0, 30.0], [31.0, 30.0], [-20.0, -20.0]])  # nothing within L
    assert froshe._kept_plan(robot, 0, labels, far_sheep, 1.0) is None


def test_froshe_robot_standing_on_both_waypoints_goes_to_the_furthest_sheep():
    froshe = make_strategy("froshe", 1, seed=0)
    b = Batch((1.0, 0.0), 2.0, np.array([0, 1]))
    V_hat = np.array([[1.0, 0.0], [9.0, 0.0]])
    pl = froshe._fresh_plan(RobotState(0, (0.0, 0.0)), b,
                            PredatorPlan(HERDING, [(0.2, 0.0), (0.0, 0.3)]), V_hat, tuple, 0.0)
    assert pl.stage == 2 and pl.target == (9.0, 0.0)


def _forest_snapshot(n=1, seed=2, area=1600):
    """A forest map after one scan from each spawn point, its frontiers and the robots."""
    from froshe_flight.sim.lidar import Lidar, LidarConfig
    world = generate("forest", area, seed=seed)
    g = OccupancyGrid(world.area, 0.2)
    lidar = Lidar(world, LidarConfig(noise_m=0.0))
    robots = [RobotState(i, p) for i, p in enumerate(world.spawn_points(n))]
    for r in robots:
        g.insert_scan(*r.xy, 0.0, lidar.angles_rad, lidar.scan(*r.xy, 2.0, 0.0, noise=False), 10.0)
    return g, extract_frontiers(g, 3), robots


def test_swarm_estimator_integrates_between_frontier_updates_and_resets_on_one():
    """r_s = 10 Hz, r_f = 1 Hz: nine 0.1 s steps of V-hat between two frontier updates. With
    only the predatory force (e = c_f = 0, rho_f = 1 m^2/s) a sheep at d < L from the one
    robot moves straight away from it, d <- d + dt rho_f / d per step; sheep beyond L stay."""
    g, fr, robots = _forest_snapshot()
    froshe = make_strategy("froshe", 1, seed=0, e=0.0, c_f=0.0, rho_f=1.0)
    assert froshe.tick_hz == 10.0
    froshe.decide(g, fr, robots, 0.0)
    V0 = froshe.estimator.V.copy()
    R = np.asarray(robots[0].xy)
    d0 = np.linalg.norm(V0 - R, axis=1)
    for k in range(1, 10):
        d = froshe.advance(robots, round(0.1 * k, 1))
        assert d.debug["swarm_steps"] == k
    expect = d0.copy()
    for _ in range(9):
        expect = np.where(expect < P["L"], expect + 0.1 / expect, expect)
    d9 = np.linalg.norm(froshe.estimator.V_hat - R, axis=1)
    near = d0 < P["L"] - 0.5
    assert near.sum() >= 5 and (~near).sum() > 0
    assert np.allclose(d9[near], expect[near], atol=1e-9)                   # e.g. 5 m -> 5.18 m
    far = d0 >= P["L"]
    assert np.allclose(froshe.estimator.V_hat[far], V0[far])
    direction = (froshe.estimator.V_hat[near] - V0[near]) / (d9 - d0)[near, None]
    assert np.allclose(direction, (V0[near] - R) / d0[near, None], atol=1e-9)   # radially out
    froshe.decide(g, fr, robots, 1.0)                                       # F again: reset
    assert froshe.steps_since_update == 0 and np.array_equal(froshe.estimator.V_hat, V0)
    assert froshe.trace()["swarm_estimator"] == {"frontier_updates": 2, "steps": 9}


def test_froshe_sends_c_m_onward_of_p_c_and_hands_over_at_braking_distance():
    """Collecting: target P_c with C_m onward (one path); herding: P_d alone. With grass
    limits (4 m/s, 2 m/s^2: 4 m braking) the last waypoint counts as reached 4 m out, so a
    fresh plan comes before the vehicle stops; P_c itself still needs reach_m (1 m)."""
    froshe = make_strategy("froshe", 1, seed=0, speed_m_s=4.0, accel_m_s2=2.0)
    assert froshe.handover_m == 4.0
    assert make_strategy("froshe", 1, seed=0, speed_m_s=1.0, accel_m_s2=1.0).handover_m == P["reach_m"]
    collect = PredatorPlan(COLLECTING, [(2.0, 2.0), (12.0, 2.0)], 0, 100.0)
    assert collect.onward() == [(12.0, 2.0)]
    assert PredatorPlan(HERDING, [(2.0, 2.0), (12.0, 2.0)], 0, 100.0).onward() == []
    assert PredatorPlan(COLLECTING, [(2.0, 2.0), (2.2, 2.1)], 0, 100.0).onward() == []   # same point
    V_hat = np.array([[9.0, 3.0], [10.0, 2.0]])
    labels = np.array([0, 0])
    froshe._committed[0] = collect
    assert froshe._kept_plan(RobotState(0, (3.5, 2.0)), 0, labels, V_hat, 1.0).stage == 0   # 1.5 m from P_c
    kept = froshe._kept_plan(RobotState(0, (2.6, 2.0)), 0, labels, V_hat, 1.1)            # 0.6 m: on to C_m
    assert kept.stage == 1 and kept.onward() == []
    assert froshe._kept_plan(RobotState(0, (7.5, 2.0)), 0, labels, V_hat, 2.0) is kept     # 4.5 m from C_m
    assert froshe._kept_plan(RobotState(0, (8.5, 2.0)), 0, labels, V_hat, 2.2) is None    # 3.5 m: next plan
    g, fr, robots = _forest_snapshot(3)
    for d_t, mode in ((0.5, COLLECTING), (30.0, HERDING)):           # no batch compact / all
        froshe = make_strategy("froshe", 3, seed=0, d_t=d_t)
        d = froshe.decide(g, fr, robots, 0.0)
        assert set(d.debug["modes"].values()) == {mode}
        for rid in d.debug["modes"]:
            p_c, c_m = froshe._committed[rid].waypoints
            apart = math.dist(p_c, c_m) >= 0.5                  # a small batch: P_c lands on C_m
            assert d.targets[rid] == p_c
            assert d.onward[rid] == ([c_m] if mode == COLLECTING and apart else [])
        assert any(d.onward.values()) == (mode == COLLECTING)


def test_burgard2005_keeps_each_target_until_reached_or_explored():
    """As published: a robot's target stands while it is neither reached (within reach_m)
    nor explored; then that robot alone gets a new one. The continuous variant re-assigns
    everyone on every update."""
    g, fr, robots = _forest_snapshot(3)
    b = make_strategy("burgard2005", 3, seed=0)
    first = b.decide(g, fr, robots, 0.0).targets
    assert all(first.values()) and len(set(first.values())) == 3 and b.assignments == 3
    moved = [RobotState(r.robot_id, (r.xy[0] + 0.5, r.xy[1] + 0.5)) for r in robots]
    d = b.decide(g, fr, moved, 1.0)
    assert d.targets == first and d.debug["kept"] == [0, 1, 2] and b.assignments == 3
    at_target = [RobotState(0, (first[0][0] + 0.6, first[0][1]))] + moved[1:]   # robot 0 arrived
    d = b.decide(g, fr, at_target, 2.0)                       # (its map unchanged: it may pick it again)
    assert d.debug["kept"] == [1, 2] and b.assignments == 4
    assert (d.targets[1], d.targets[2]) == (first[1], first[2])
    seen = g.like()                                            # robot 1's target explored:
    seen.logodds[:] = g.logodds
    cx, cy = seen.cell_centres()
    seen.logodds[np.hypot(cx - first[1][0], cy - first[1][1]) < 3.0] = -1.0
    second = dict(d.targets)
    d = b.decide(seen, extract_frontiers(seen, 3), moved, 3.0)
    assert d.debug["kept"] == [0, 2] and (d.targets[0], d.targets[2]) == (second[0], second[2])
    assert math.dist(d.targets[1], first[1]) >= 2.0 and b.assignments == 5
    continuous = make_strategy("burgard", 3, seed=0)
    assert continuous.decide(g, fr, robots, 0.0).targets == first            # the same first choice
    far = [RobotState(0, (first[2][0] + 0.5, first[2][1]))] + moved[1:]      # robot 0 moved away
    assert continuous.decide(g, fr, far, 1.0).targets != first               # re-assigned at once
    again = make_strategy("burgard2005", 3, seed=0)
    again.decide(g, fr, robots, 0.0)
    d = again.decide(g, fr, far, 1.0)
    assert d.debug["kept"] == [0, 1, 2] and d.targets == first               # 2005: all keep theirs


def test_every_strategy_is_offered_wherever_strategies_are_listed():
    from benchmarks import figures, paper
    from froshe_flight import cli
    assert cli.STRATEGIES == STRATEGY_NAMES
    assert paper.DEFAULTS["strategies"] == list(STRATEGY_NAMES)
    assert set(figures.COLOURS) == set(STRATEGY_NAMES)
    assert {make_strategy(n, 2).name for n in STRATEGY_NAMES} == set(STRATEGY_NAMES)
