"""FroShe's paper-form options against hand cases: the Eq. (1) assignment, batch identity
across refits, n_b by the silhouette alone, the adjacent heaviest C_h, shared batches."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from missions.strategies import RobotState, make_strategy
from missions.strategies.froshe.allocation import allocate, scores
from missions.strategies.froshe.batching import Batch, batch_swarm
from missions.strategies.froshe.params import load_params
from missions.strategies.froshe.predator import COLLECTING, HERDING, PredatorPlan, plan
from tests.test_strategies import _forest_snapshot

P = load_params()


def _blobs(centres, n=30, sd=1.0, seed=0):
    rng = np.random.default_rng(seed)
    V = np.vstack([rng.normal(c, sd, (n, 2)) for c in centres])
    return V, np.ones(len(V)), np.repeat(np.arange(len(centres)), n)


def test_defaults_are_the_ablations_choice_and_options_are_checked():
    """The paper's readings where the ablation on tuning seeds found no larger change than
    its interval; n_b by the team and C_h among unheld batches where it did (params.toml)."""
    assert (P["n_b_rule"], P["batch_identity"], P["allocation"], P["herd_target"], P["herd_others"]) == \
        ("team", "warm", "assignment", "adjacent", False)
    assert P["lambda_d"] == 0.5 < P["lambda_m"] and P["adjacency_m"] == 5.0
    for bad in (dict(n_b_rule="silhouette"), dict(allocation=1.0), dict(herd_others="yes"),
                dict(lambda_d="low"), dict(n_b_min=9)):
        with pytest.raises(ValueError):
            load_params(**bad)


def test_assignment_is_the_optimum_where_greedy_best_first_is_not():
    """Equal weights: Eq. (1) is distance alone. R1 is 1 m from A, so greedy gives it A and
    sends R0 12 m to B (13 m in all); the optimum sends R0 to A and R1 to B (2 + 9 = 11 m)."""
    robots = {0: (0.0, 0.0), 1: (3.0, 0.0)}
    batches = [Batch((2.0, 0.0), 10.0, np.array([0]), 0), Batch((12.0, 0.0), 10.0, np.array([1]), 1)]
    table = {r: scores(xy, batches, P["lambda_m"], P["lambda_d"], 10.0, 12.0) for r, xy in robots.items()}
    best = max(itertools.permutations(range(2)), key=lambda ks: sum(table[r][k] for r, k in zip(robots, ks)))
    out = allocate(robots, batches, P)
    greedy = allocate(robots, batches, dict(P, allocation="greedy"))
    assert out == dict(zip(robots, best)) == {0: 0, 1: 1}
    assert greedy == {0: 1, 1: 0} != out
    dist = lambda a: sum(np.hypot(*np.subtract(robots[r], batches[k].centroid)) for r, k in a.items())
    assert (dist(out), dist(greedy)) == pytest.approx((11.0, 13.0))


def test_assignment_maximises_the_summed_scores_with_the_switch_bonus():
    """Against brute force on random 3-robot, 3-batch cases, each robot's previous batch
    (by id) carrying switch_margin."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        batches = [Batch(tuple(rng.uniform(0, 40, 2)), float(rng.uniform(1, 50)), np.array([i]), 10 + i)
                   for i in range(3)]
        robots = {r: tuple(rng.uniform(0, 40, 2)) for r in range(3)}
        previous = {r: batches[int(rng.integers(3))] for r in range(3)}
        p = dict(P, switch_margin=0.3)
        w_max = max(b.weight for b in batches)
        d_max = max(np.hypot(*np.subtract(xy, b.centroid)) for xy in robots.values() for b in batches)
        table = {r: scores(xy, batches, p["lambda_m"], p["lambda_d"], w_max, d_max) for r, xy in robots.items()}
        for r, b in previous.items():
            table[r][batches.index(b)] += 0.3
        total = lambda a: sum(table[r][k] for r, k in a.items())
        best = max(total(dict(zip(robots, ks))) for ks in itertools.permutations(range(3)))
        out = allocate(robots, batches, p, previous)
        assert sorted(out.values()) == [0, 1, 2] and total(out) == pytest.approx(best)


def test_warm_batches_keep_their_identity_when_a_cluster_moves_3_m():
    centres = [(0.0, 0.0), (20.0, 0.0), (0.0, 20.0)]
    V, W, blob = _blobs(centres)
    first = batch_swarm(V, W, 3, 1, 8, seed=0)
    assert len(first) == 3 and sorted(b.id for b in first) == [0, 1, 2]
    id_of = {int(np.bincount(blob[b.members]).argmax()): b.id for b in first}
    V2 = V.copy()
    V2[blob == 2] += (3.0, 0.0)                                 # the third blob moves 3 m
    order = np.random.default_rng(1).permutation(len(V2))      # sheep come in a new order
    V2, blob2 = V2[order], blob[order]
    warm = batch_swarm(V2, W, 3, 1, 8, seed=0, previous=first, fresh_id=3, match_m=P["L"])
    assert len(warm) == 3
    for b in warm:
        assert np.all(blob2[b.members] == blob2[b.members[0]])  # one blob per batch
        assert b.id == id_of[int(blob2[b.members[0]])]
    moved = next(b for b in warm if b.id == id_of[2])
    assert np.hypot(*np.subtract(moved.centroid, next(b.centroid for b in first if b.id == id_of[2]))) \
        == pytest.approx(3.0, abs=0.01)
    refit = batch_swarm(V2, W, 3, 1, 8, seed=0, fresh_id=3)
    assert sorted(b.id for b in refit) == [3, 4, 5]             # "refit": every batch is new
    gone = batch_swarm(V2[blob2 != 0], W[blob2 != 0], 3, 1, 8, seed=0, previous=warm, fresh_id=3,
                       match_m=P["L"])                            # the first blob explored
    assert sorted((int(blob2[blob2 != 0][b.members[0]]), b.id) for b in gone) == [(1, id_of[1]), (2, id_of[2])]
    V3 = np.vstack([V2, _blobs([(60.0, 60.0)], seed=2)[0]])       # a new blob appears
    grown = batch_swarm(V3, np.ones(len(V3)), 3, 1, 8, seed=0, previous=warm, fresh_id=3, match_m=P["L"])
    assert sorted(b.id for b in grown) == [0, 1, 2, 3]
    assert next(b for b in grown if b.id == 3).centroid == pytest.approx((60.0, 60.0), abs=0.5)


def test_clustering_rule_picks_the_silhouette_k_below_the_team_size():
    V, W, _ = _blobs([(0.0, 0.0), (30.0, 0.0)])
    assert len(batch_swarm(V, W, 3, 1, 8, seed=0, rule="clustering")) == 2
    assert len(batch_swarm(V, W, 3, 1, 8, seed=0, rule="team")) >= 3
    two = np.array([[0.0, 0.0], [10.0, 0.0]])                   # too few sheep for a silhouette
    assert len(batch_swarm(two, np.ones(2), 3, 1, 8, seed=0, rule="clustering")) == 1


def _three_batches():
    """Own batch 0 (x 0-4 m, C_m (2, 0)); batch 1 adjacent (a sheep 4 m from ours), weight 3;
    batch 2 ten times heavier, 30 m off: among the two nearest centres, nearest2 takes it."""
    V = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0],                  # own, C_m (2, 0)
                  [8.0, 0.0], [10.0, 0.0], [12.0, 0.0],                # adjacent: 4 m from ours
                  [-30.0, 0.0], [-32.0, 0.0]])                          # far
    W = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 15.0, 15.0])
    batches = [Batch((2.0, 0.0), 3.0, np.array([0, 1, 2]), 0), Batch((10.0, 0.0), 3.0, np.array([3, 4, 5]), 1),
               Batch((-31.0, 0.0), 30.0, np.array([6, 7]), 2)]
    return V, W, batches


def test_herding_targets_the_heaviest_adjacent_batch_not_a_heavier_far_one():
    V, W, batches = _three_batches()

    def herd(held=frozenset(), **kw):
        return plan(V, W, 0, batches, dict(P, **{"herd_others": True, **kw}), d_t=30.0, held=held)
    her = herd()
    assert her.mode == HERDING and her.waypoints[1] == pytest.approx((10.0, 0.0))
    assert herd(herd_target="nearest2").waypoints[1] == pytest.approx((-31.0, 0.0))
    assert herd(adjacency_m=3.9).waypoints[1] == pytest.approx((10.0, 0.0))   # none adjacent: nearest
    assert herd(held={1}).waypoints[1] == pytest.approx((10.0, 0.0))          # merging with a held batch
    assert herd(held={1}, herd_others=False).waypoints[1] == pytest.approx((-31.0, 0.0))
    lone = herd(held={1, 2}, herd_others=False)
    assert np.allclose(lone.waypoints, [(2.0, 0.0)] * 2)                   # nothing free: stay on C_m


def test_herd_others_false_never_targets_a_batch_another_robot_holds():
    rng = np.random.default_rng(3)
    for _ in range(30):
        V, W, _ = _blobs(rng.uniform(0, 40, (5, 2)), n=6, sd=2.0, seed=int(rng.integers(1000)))
        batches = batch_swarm(V, W, 1, 1, 8, seed=0)
        if len(batches) < 3:
            continue
        k = int(rng.integers(len(batches)))
        held = set(rng.choice([j for j in range(len(batches)) if j != k], 2, replace=False).tolist())
        pl = plan(V, W, k, batches, dict(P, herd_others=False), d_t=100.0, held=held)
        C_h = pl.waypoints[1]
        assert all(np.hypot(*np.subtract(C_h, batches[j].centroid)) > 1e-9 for j in held)


def test_leftover_robots_share_a_batch_when_there_are_fewer_batches():
    batches = [Batch((0.0, 10.0), 50.0, np.array([0]), 0), Batch((20.0, 0.0), 100.0, np.array([1]), 1)]
    robots = {0: (0.0, 0.0), 1: (19.0, 0.0), 2: (18.0, 2.0)}
    out = allocate(robots, batches, P)
    assert set(out) == {0, 1, 2} and set(out.values()) == {0, 1}
    leftover = [r for r in robots if list(out.values()).count(out[r]) == 2]
    d_max = max(np.hypot(*np.subtract(xy, b.centroid)) for xy in robots.values() for b in batches)
    for r in leftover:                                       # its own Eq. (1) argmax among all
        assert out[r] == int(np.argmax(scores(robots[r], batches, P["lambda_m"], P["lambda_d"], 100.0, d_max)))
    assert len(allocate(robots, batches, dict(P, allocation="greedy"))) == 2     # greedy: one gets none
    g, fr, three = _forest_snapshot(3)
    d = make_strategy("froshe", 3, seed=0, n_b_rule="clustering").decide(g, fr, three, 0.0)
    assert len(d.debug["batches"]) < 3 and all(d.targets[r.robot_id] is not None for r in three)


@pytest.mark.parametrize("identity, stage, bonus_to", [("warm", 1, 0), ("refit", 0, 1)])
def test_a_robot_on_the_same_batch_id_keeps_its_stage_and_bonus(identity, stage, bonus_to):
    """Its batch (id 4) moved 6 m: under "warm" it is still the robot's (plan stage resumed,
    switch bonus on it); under "refit" the batch now nearest the old centroid is."""
    froshe = make_strategy("froshe", 1, seed=0, batch_identity=identity, switch_margin=0.5)
    was = Batch((0.0, 0.5), 10.0, np.array([0]), 4)
    now = [Batch((6.0, 0.0), 10.0, np.array([0]), 4), Batch((0.0, 1.0), 10.0, np.array([1]), 9)]
    froshe._committed[0] = PredatorPlan(COLLECTING, [(30.0, 0.0), (35.0, 0.0)], stage=1)
    froshe._prev_batch[0] = was
    pl = froshe._fresh_plan(RobotState(0, (50.0, 50.0)), now[0], PredatorPlan(COLLECTING, [(10.0, 0.0), (15.0, 0.0)]),
                            np.array([[6.0, 0.0], [0.0, 1.0]]), tuple, 0.0)
    assert pl.stage == stage
    # scores (d_max 6 m): id 4: 1 - 0.5 = 0.5, id 9: 1 - 0.5/6 = 0.92; +0.5 to the robot's batch
    assert allocate({0: (0.0, 0.0)}, now, froshe.p, {0: was}) == {0: bonus_to}


def test_the_strategy_carries_batch_ids_across_frontier_updates():
    g, fr, robots = _forest_snapshot(3)
    warm = make_strategy("froshe", 3, seed=0)
    first = sorted(b.id for b in warm.decide(g, fr, robots, 0.0).debug["batches"])
    assert sorted(b.id for b in warm.decide(g, fr, robots, 1.0).debug["batches"]) == first
    refit = make_strategy("froshe", 3, seed=0, batch_identity="refit")
    n = len(refit.decide(g, fr, robots, 0.0).debug["batches"])
    assert sorted(b.id for b in refit.decide(g, fr, robots, 1.0).debug["batches"]) == list(range(n, 2 * n))
