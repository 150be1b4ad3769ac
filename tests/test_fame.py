"""FAME: its pieces against hand-computed cases and the solver libraries, and full-stack runs
(`froshe explore`) of the default forest and grass worlds with 1-3 UAVs."""
from __future__ import annotations

import itertools
import math

import elkai
import numpy as np
import pytest

from froshe_flight.harness.explore import ExploreOptions, run_explore
from missions.frontiers import extract_frontiers
from missions.mapping import OccupancyGrid
from missions.strategies import RobotState, make_strategy
from missions.strategies.fame.clusters import FRONTIER, TRAIL, classify, make_cluster, split_large
from missions.strategies.fame.coordination import (attractive, optimise_pair, repulsive,
                                                   target_separation)
from missions.strategies.fame.params import load_params
from missions.strategies.fame.roles import COLLECTOR, EXPLORER, assign_role
from missions.strategies.fame.tour import open_tour

P = load_params()
# a fixed asymmetric instance: node 0 is the robot, the return legs to it cost nothing
COST = np.array([[0, 3.1, 7.4, 2.2, 9.0, 5.5],
                 [0, 0, 1.7, 6.3, 2.9, 8.8],
                 [0, 4.9, 0, 3.3, 1.2, 2.6],
                 [0, 1.4, 8.1, 0, 6.6, 3.9],
                 [0, 7.7, 2.0, 5.1, 0, 1.1],
                 [0, 2.4, 6.8, 0.9, 4.3, 0]])


def test_trail_tour_is_lkhs_answer_and_the_optimum():
    order = open_tour(COST, P["tsp_scale"], int(P["tsp_runs"]))
    ints = np.trunc(100 * COST).astype(int).tolist()
    cycle = elkai.DistanceMatrix(ints).solve_tsp(runs=1)[:-1]
    k = cycle.index(0)
    assert order == cycle[k + 1:] + cycle[:k]                   # the library's tour, as is
    length = lambda o: sum(ints[a][b] for a, b in zip([0] + list(o), o))
    best = min(itertools.permutations(range(1, 6)), key=length)
    assert length(order) == length(best) == 760                 # 2.2 + 1.4 + 1.7 + 1.2 + 1.1 (x 100)
    assert order == [3, 1, 2, 4, 5]


def test_negative_costs_keep_the_tour():
    """Formation-cost differences make FAME's matrix negative in places; the shift keeps the
    optimum (every cycle uses n off-diagonal edges)."""
    shifted = COST - 4.0
    np.fill_diagonal(shifted, 0.0)
    shifted[1:, 0] = -4.0
    assert open_tour(shifted, 100, 1) == open_tour(COST, 100, 1)


def test_potential_fields_on_hand_computed_points():
    assert attractive(3.0, P) == 0.0 and attractive(5.5, P) == pytest.approx(-0.25)
    lam = 1.0 / math.atan(0.6)
    assert attractive(10.0, P) == pytest.approx(-lam * math.atan(10.0 - 5.4))
    assert repulsive(6.0, P) == 0.0 and repulsive(3.0, P) == pytest.approx(4.0)
    lam0 = 9.0 * math.sqrt(10.0) / (math.sqrt(5.0) - math.sqrt(2.0))
    assert repulsive(1.0, P) == pytest.approx(lam0 * (1.0 - 1.0 / math.sqrt(5.0)))
    assert repulsive(2.0, P) == pytest.approx(9.0)                # continuous at dc


def test_pair_optimisation_settles_the_goals_d_star_apart():
    assert target_separation(P) == pytest.approx(12.0)          # (0.3 x 5 + 0.7 x 15) / 1
    for a, b in (((0.0, 0.0), (3.0, 1.0)), ((5.0, 5.0), (30.0, -2.0))):
        x1, x2 = optimise_pair(a, b, P)
        assert np.linalg.norm(x1 - x2) == pytest.approx(12.0, abs=1e-3)
    same = optimise_pair((1.0, 1.0), (1.0, 1.0), P)
    assert np.allclose(same, [[1, 1], [1, 1]])                 # no gradient: goals kept


def _square_cluster(x, y, half=0.5):
    xs = np.arange(x - half, x + half + 1e-9, 0.2)
    ring = [(a, y - half) for a in xs] + [(a, y + half) for a in xs] + \
           [(x - half, b) for b in xs] + [(x + half, b) for b in xs]
    return make_cluster(np.array(ring), 0.2)


def test_trail_and_frontier_labels():
    # a chain of three boxes touching corner to corner, and one far away
    chain = [_square_cluster(0, 0), _square_cluster(1.2, 1.2), _square_cluster(2.4, 2.4)]
    lone = _square_cluster(20, 20)
    pair = [_square_cluster(40, 0), _square_cluster(41.2, 1.2)]
    cs = chain + [lone] + pair
    classify(cs, P["cluster_size_xy"])                          # corners within 0.5 m
    assert [c.label for c in cs] == [FRONTIER, FRONTIER, FRONTIER, TRAIL, TRAIL, TRAIL]


def test_large_clusters_split_along_their_long_axis():
    line = np.column_stack([np.arange(0, 12, 0.2), np.zeros(60)])
    parts = split_large(make_cluster(line, 0.2), 2.0, 0.2)       # 12 m -> 6 m halves -> 3 m
    assert [len(p.cells) for p in parts] == [15, 15, 15, 15]
    assert all(np.max(np.abs(p.cells[:, 0] - p.average[0])) <= 2.0 for p in parts)


def test_role_rule():
    trail, front = _square_cluster(3, 0), _square_cluster(0, 3)
    trail.label, front.label = TRAIL, FRONTIER
    far = _square_cluster(30, 30)
    far.label = TRAIL
    assert assign_role((0, 0), [], [front], P) == EXPLORER
    assert assign_role((0, 0), [], [front, trail], P) == COLLECTOR   # min_num_trails = 1
    assert assign_role((0, 0), [], [far], P) == COLLECTOR            # nothing within 8 m
    assert assign_role((0, 0), [((5, 5), COLLECTOR)], [front, trail], P) == EXPLORER
    assert assign_role((0, 0), [((9, 0), COLLECTOR)], [front, trail], P) == COLLECTOR


def test_a_collector_among_trails_flies_the_first_leg_of_the_solvers_tour():
    area = np.array([[0, 0], [30, 0], [30, 30], [0, 30]], float)
    g = OccupancyGrid(area, 0.2)
    g.logodds[:] = -1.0                                          # all known free ...
    for cx, cy in ((20.0, 15.0), (15.0, 21.0), (10.0, 11.0)):   # ... but three 1.6 m pockets
        ix, iy = g.cell_of(np.array([cx - 0.8, cx + 0.8]), np.array([cy - 0.8, cy + 0.8]))
        g.logodds[ix[0]:ix[1], iy[0]:iy[1]] = 0.0
    fame = make_strategy("fame", 1, seed=0)
    d = fame.decide(g, extract_frontiers(g, 3), [RobotState(0, (15.0, 15.0))], 0.0)
    clusters = d.debug["clusters"]
    assert len(clusters) == 3 and all(c.label == TRAIL for c in clusters)
    assert d.debug["modes"] == {0: COLLECTOR}
    tour = d.debug["tour"]
    assert tour["cost"].shape == (4, 4)
    assert tour["order"] == open_tour(tour["cost"], P["tsp_scale"], int(P["tsp_runs"]))
    first = tour["viewpoints"][tour["order"][0] - 1]
    assert math.dist(d.targets[0], first) < 0.2                  # flown as its free cell


RECORD_CASES = [("forest", 1), ("forest", 3), ("grass", 1), ("grass", 2), ("grass", 3)]


@pytest.mark.parametrize("world,n", RECORD_CASES)
def test_fame_explores_the_default_worlds_full_stack(tmp_path, world, n):
    rec = run_explore(ExploreOptions(world=world, area_m2=1600, vehicles=n, strategy="fame", seed=0,
                                     out=tmp_path, progress=False))
    t = rec["truth"]
    assert t["coverage_reachable"] >= 0.99
    assert t["collisions"] == 0 and t["altitude_excursions"] == 0 and t["max_fence_excursion_m"] <= 0.3
    assert rec["fleet"]["exploration_time_s"] > 0
    for v in rec["vehicles"]:
        assert v["final_state"] == "done" and v["landed_at_end"]
        assert set(v["mode_time_s"]) <= {EXPLORER, COLLECTOR} and v["mode_time_s"]
        assert v["role_switches"] >= 0
    if world == "forest":                                        # trails behind trunks
        assert sum(v["role_switches"] for v in rec["vehicles"]) >= 1
        # collectors appear: every vehicle but at most one (which may explore throughout,
        # as the third does in the 3-UAV run) flies both roles
        both = sum(len(v["mode_time_s"]) == 2 for v in rec["vehicles"])
        assert both >= max(1, n - 1)


def test_other_strategies_records_have_no_role_count(tmp_path):
    rec = run_explore(ExploreOptions(world="forest", area_m2=400, vehicles=1, strategy="greedy", seed=2,
                                     out=tmp_path, progress=False))
    assert "role_switches" not in rec["vehicles"][0]
