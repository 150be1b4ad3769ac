"""The body-fixed 2-D LiDAR on a tilting vehicle: the ground and trunk tops seen in 3-D, and a
map that places tilted beams by their horizontal projection and keeps the ground out."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from froshe_flight.mavlink.obstacle_distance import obstacle_distance_messages
from froshe_flight.sim.lidar import Lidar, LidarConfig
from froshe_flight.sim.world import World, generate
from missions.mapping import MapBuilder, OccupancyGrid, project_scan

ORIGIN = {"lat_deg": 47.0, "lon_deg": 8.0, "alt_m": 400.0}
SQUARE = np.array([[-20, -20], [20, -20], [20, 20], [-20, 20]], float)
EXACT = LidarConfig(noise_m=0.0)
P15 = math.radians(15.0)


def _world(trees=(), obstacles=(), height=10.0):
    return World("t", ORIGIN, SQUARE, np.array(trees, float).reshape(-1, 3),
                 [np.array(o, float) for o in obstacles], (0.0, 0.0), height)


def test_beams_pitched_down_15_deg_from_2_m_meet_the_ground_where_geometry_puts_it():
    lidar = Lidar(_world(), EXACT)
    r = lidar.scan(0.0, 0.0, 2.0, 0.7, noise=False, pitch=-P15)        # nose 15 deg down
    assert r[0] == pytest.approx(2.0 / math.sin(P15), abs=1e-9)        # 7.727 m ahead
    assert r[0] == pytest.approx(7.727, abs=5e-4)
    a = np.radians(np.arange(360))
    ground = 2.0 / (math.sin(P15) * np.cos(a))                         # depression asin(sin15 cos a)
    sees = (np.cos(a) > 0) & (ground <= 10.0)                          # |a| <= 39.4 deg
    assert np.count_nonzero(sees) == 79
    assert np.allclose(r[sees], ground[sees], atol=1e-9)
    assert np.all(np.isinf(r[~sees]))                                 # the rest rise or reach 10 m first
    rolled = lidar.scan(0.0, 0.0, 2.0, 0.0, noise=False, roll=P15)     # right side down
    assert rolled[90] == pytest.approx(2.0 / math.sin(P15), abs=1e-9) and np.isinf(rolled[270])


def test_a_beam_tilted_up_passes_over_a_trunk_of_known_height():
    lidar = Lidar(_world(trees=[(5.0, 0.0, 0.3)], height=3.0), EXACT)
    level = lidar.scan(0.0, 0.0, 2.0, 0.0, noise=False)
    assert level[0] == pytest.approx(4.7, abs=1e-12)
    up10 = lidar.scan(0.0, 0.0, 2.0, 0.0, noise=False, pitch=math.radians(10))
    assert up10[0] == pytest.approx(4.7 / math.cos(math.radians(10)), abs=1e-9)   # hits at 2.83 m
    up15 = lidar.scan(0.0, 0.0, 2.0, 0.0, noise=False, pitch=P15)                # 3.26 m > 3 m top
    assert np.all(np.isinf(up15[:10])) and np.all(np.isinf(up15[-10:]))
    from_above = lidar.scan(0.0, 0.0, 4.0, 0.0, noise=False, pitch=-P15)         # down onto its top
    top_entry = (4.0 - 3.0) / math.sin(P15)                                      # 3.86 m: short of it
    assert from_above[0] == pytest.approx(4.7 / math.cos(P15), abs=1e-9) and from_above[0] > top_entry
    w = _world(obstacles=[[(4, -1), (6, -1), (6, 1), (4, 1)]], height=3.0)
    box = Lidar(w, EXACT)
    assert box.scan(0.0, 0.0, 2.0, 0.0, noise=False)[0] == pytest.approx(4.0, abs=1e-12)
    assert np.isinf(box.scan(0.0, 0.0, 2.0, 0.0, noise=False, pitch=P15)[0])    # over the wall
    roof = box.scan(0.0, 0.0, 4.2, 0.0, noise=False, pitch=-P15)[0]              # lands on its roof
    assert roof == pytest.approx(1.2 / math.sin(P15), abs=1e-9)                  # 4.64 m: x = 4.48


def test_level_flight_gives_todays_ranges():
    """Level, the 3-D LiDAR is the 2-D one it replaces: the same ranges to the last bit as
    every beam ray-tested in the plane against every trunk, with the same noise draws."""
    w = generate("forest", 400, seed=5)
    lidar, noisy = Lidar(w, EXACT), Lidar(w, LidarConfig(), np.random.default_rng(4))
    rng = np.random.default_rng(2)
    for x, y, yaw in zip(rng.uniform(0, 20, 40), rng.uniform(0, 20, 40), rng.uniform(-4, 4, 40)):
        a = yaw + lidar.angles_rad
        near = np.hypot(w.trees[:, 0] - x, w.trees[:, 1] - y) <= 11.0   # the LiDAR's search radius
        ox, oy, rr = w.trees[near, 0] - x, w.trees[near, 1] - y, w.trees[near, 2]
        b = np.outer(np.cos(a), ox) + np.outer(np.sin(a), oy)
        disc = b * b - (ox * ox + oy * oy - rr ** 2)
        with np.errstate(invalid="ignore"):
            d = np.where((disc >= 0) & (b > 0), np.maximum(b - np.sqrt(disc), 0.0), np.inf).min(axis=1)
        noisy.rng, draws = np.random.default_rng(7), np.random.default_rng(7)
        blurred = d.copy()
        blurred[np.isfinite(d)] += draws.normal(0.0, 0.02, int(np.isfinite(d).sum()))
        for want in (d, blurred):
            want[want > 10.0] = np.inf
            want[want < 0.2] = 0.2
        assert np.array_equal(lidar.scan(x, y, 2.0, yaw, noise=False, roll=0.0, pitch=0.0), d)
        assert np.array_equal(noisy.scan(x, y, 2.0, yaw), blurred)


def _brute_force(world, x, y, z, roll, pitch, yaw, angles):
    """Every beam against the ground and every finite trunk cylinder, in 3-D."""
    d = Rotation.from_euler("ZYX", [yaw, pitch, roll]).apply(
        np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)]))
    dx, dy, up = d[:, 0:1], d[:, 1:2], -d[:, 2:3]
    ox, oy, rr = world.trees[:, 0] - x, world.trees[:, 1] - y, world.trees[:, 2]
    A, B = dx * dx + dy * dy, dx * ox + dy * oy
    disc = B * B - A * (ox * ox + oy * oy - rr ** 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        t_in, t_out = (B - np.sqrt(disc)) / A, (B + np.sqrt(disc)) / A
        z_lo = np.where(up < 0, (world.tree_height_m - z) / up, -np.inf)    # enters the slab
        z_hi = np.where(up > 0, (world.tree_height_m - z) / up, np.inf)     # leaves it
        enter, leave = np.maximum(t_in, z_lo), np.minimum(t_out, z_hi)
        hit = (disc >= 0) & (B > 0) & (enter <= leave) & (leave >= 0)
        r = np.where(hit, np.maximum(enter, 0.0), np.inf).min(axis=1)
        r = np.minimum(r, np.where(up[:, 0] < 0, z / -up[:, 0], np.inf))
    r[r > 10.0] = np.inf
    r[r < 0.2] = 0.2
    return r


def test_tilted_scans_equal_a_brute_force_3d_ray_test():
    w = generate("forest", 400, seed=5)
    w.tree_height_m = 3.0                          # low enough that tilted beams pass over
    lidar = Lidar(w, EXACT)
    rng = np.random.default_rng(3)
    passed_over = 0
    for k in range(66):
        x, y, z = rng.uniform(0, 20), rng.uniform(0, 20), rng.uniform(1.0, 4.0)
        roll, pitch, yaw = rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-4, 4)
        if k >= 60:                                # tumbling: bearings out of beam order
            roll = rng.choice([-1.0, 1.0]) * rng.uniform(1.7, 3.1)
        got = lidar.scan(x, y, z, yaw, noise=False, roll=roll, pitch=pitch)
        want = _brute_force(w, x, y, z, roll, pitch, yaw, lidar.angles_rad)
        assert np.array_equal(np.isinf(got), np.isinf(want))
        assert np.allclose(got[np.isfinite(got)], want[np.isfinite(want)], rtol=0, atol=1e-9)
        tall = _brute_force(World(w.name, ORIGIN, w.area, w.trees, [], w.start, 1e3),
                            x, y, z, roll, pitch, yaw, lidar.angles_rad)
        passed_over += int(np.count_nonzero(tall < want))
    assert passed_over > 100                       # beams the 3 m canopy let through


def _feed(builder, lidar, poses, t0_us=0):
    """The MAVLink a vehicle flying `poses` (x, y, up, roll, pitch, yaw) at 10 Hz sends."""
    for k, (x, y, z, roll, pitch, yaw) in enumerate(poses):
        t_ms = t0_us // 1000 + 100 * k
        builder.handle(M.MAVLink_local_position_ned_message(t_ms, x, y, -z, 0, 0, 0))
        builder.handle(M.MAVLink_attitude_message(t_ms, roll, pitch, yaw, 0, 0, 0))
        for m in obstacle_distance_messages(lidar.scan(x, y, z, yaw, roll=roll, pitch=pitch),
                                            t_ms * 1000, lidar.cfg):
            builder.handle(m)


def _poses(n, pitch, start=(-8.0, -8.0)):
    """A 2 m high diagonal pass, nose first, yawing gently, with small roll."""
    s = np.linspace(0.0, 1.0, n)
    return [(start[0] + 16 * f, start[1] + 16 * f, 2.0, 0.03 * math.sin(9 * f),
             pitch, math.pi / 4 + 0.3 * math.sin(5 * f)) for f in s]


def test_one_scan_pitched_15_deg_maps_the_ground_ahead_free_and_no_trunk():
    lidar = Lidar(_world(), EXACT)
    grid = OccupancyGrid(SQUARE)
    b = MapBuilder(grid, band_m=(1.0, 4.0), ground_down_m=0.0)
    _feed(b, lidar, [(0.1, 0.1, 2.0, 0.0, -P15, 0.0)] * 2)              # at rest, nose north
    assert b.inserted == 2 and b.ground_returns == 2 * 79
    assert not grid.occupied.any()
    reach = 2.0 / math.tan(P15)                                          # 7.46 m along the ground
    xs = np.arange(0.5, 9.9, 0.2)
    ix, iy = grid.cell_of(0.1 + xs, np.full_like(xs, 0.1))
    assert np.all(grid.free[ix, iy][xs < reach - 0.2])
    assert not grid.known[ix, iy][xs > reach + 0.2].any()               # never seen at flying height
    naive = OccupancyGrid(SQUARE)                                        # a level scanner's map
    naive.insert_scan(0.1, 0.1, 0.0, lidar.angles_rad,
                      lidar.scan(0.1, 0.1, 2.0, 0.0, noise=False, pitch=-P15), 10.0)
    assert np.count_nonzero(naive.occupied) > 40                         # an arc of false trunks


def test_the_map_of_a_15_deg_pitched_flight_marks_no_ground_as_a_trunk():
    lidar = Lidar(_world(), LidarConfig(), np.random.default_rng(1))
    grid = OccupancyGrid(SQUARE)
    b = MapBuilder(grid, band_m=(1.0, 4.0), ground_down_m=0.0)
    _feed(b, lidar, _poses(40, -P15))
    assert b.inserted == 40 and b.ground_returns > 40 * 70              # the ground, scan after scan
    assert not grid.occupied.any()                                      # and none of it a trunk


def test_the_map_of_a_pitched_flight_through_trunks_keeps_them_at_their_places():
    w = generate("forest", 400, seed=5)
    w = World(w.name, ORIGIN, SQUARE, w.trees - np.array([10.0, 10.0, 0.0]), [], (0.0, 0.0), 10.0)
    lidar = Lidar(w, LidarConfig(), np.random.default_rng(2))
    grid = OccupancyGrid(SQUARE)
    b = MapBuilder(grid, band_m=(1.0, 4.0), ground_down_m=0.0)
    poses = _poses(60, -P15, start=(-9.0, -9.0))
    poses = [p for p in poses if np.min(np.hypot(w.trees[:, 0] - p[0], w.trees[:, 1] - p[1])
                                        - w.trees[:, 2]) > 0.5]            # not through a trunk
    _feed(b, lidar, poses)
    cx, cy = grid.centre_of(*np.nonzero(grid.occupied))
    dist, idx = cKDTree(w.trees[:, :2]).query(np.column_stack([cx, cy]))
    off_trunk = dist - w.trees[idx, 2]
    assert len(off_trunk) > 50
    assert np.all(off_trunk <= grid.res * math.sqrt(0.5) + 0.05)           # cell centre: half a diagonal
    seen = {int(i) for i in idx}
    path = np.array([p[:2] for p in poses])
    near = np.flatnonzero(np.min(np.hypot(*(w.trees[:, None, :2] - path[None]).transpose(2, 0, 1)),
                                 axis=1) < 3.0)
    assert set(near.tolist()) <= seen and len(seen) >= 15                 # 18 of the 20 trunks seen


def test_ground_tolerance_takes_a_height_error_and_keeps_a_trunk_above_it():
    """Pitched 15 deg down: the ground return at 7.727 m is ground even when the estimate
    puts the vehicle 0.4 m too high (its point then reads 0.4 m up), while a trunk hit at
    5 m, 0.71 m up, lands at its horizontal distance 5 cos 15 = 4.830 m."""
    angles = np.radians([0.0, 0.0, 90.0])
    ranges = np.array([2.0 / math.sin(P15), 5.0, np.inf])
    for height in (2.0, 2.4):
        bearing, hit_h, free_h, ground = project_scan(angles, ranges, 10.0, 0.0, -P15, height, 4.0, 0.2)
        assert ground.tolist() == [True, False, False]
        assert np.isinf(hit_h[0]) and hit_h[1] == pytest.approx(5.0 * math.cos(P15), abs=1e-12)
        assert free_h[0] == pytest.approx(2.0 / math.tan(P15), abs=1e-9)      # free to where it landed
        assert free_h[1] == pytest.approx(5.0 * math.cos(P15) - 0.1, abs=1e-12)
        assert free_h[2] == 10.0 and bearing[2] == pytest.approx(math.pi / 2)  # level beam: whole range
    _, _, free_up, _ = project_scan(np.array([0.0]), np.array([np.inf]), 10.0, 0.0, P15, 2.0, 4.0, 0.2)
    assert free_up[0] == pytest.approx(2.0 / math.tan(P15), abs=1e-9)        # free only below the 4 m top
