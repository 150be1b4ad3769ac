"""Occupancy mapping from MAVLink only, merging, deltas, and frontier extraction."""
from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from froshe_flight.frames import GeoOrigin
from froshe_flight.mavlink.client import LockstepClient
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.sitl import build_world_fleet
from froshe_flight.sim.world import World
from missions.frontiers import extract_frontiers, frontier_mask
from missions.map_picture import render_map
from missions.mapping import L_FREE, MapBuilder, OccupancyGrid, PoseHistory, merge
from tests.test_autopilot_messages import _set_mode, _takeoff

SQUARE = np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float)


def test_carving_a_single_beam_on_a_hand_built_grid():
    g = OccupancyGrid(SQUARE, resolution_m=1.0, margin_m=0.0)
    g.insert_scan(0.5, 0.5, 0.0, np.array([0.0]), np.array([3.2]), 10.0)   # north, hits at 3.7
    free = np.argwhere(g.free)
    assert free.tolist() == [[0, 0], [1, 0], [2, 0]]
    assert np.argwhere(g.occupied).tolist() == [[3, 0]]
    assert g.logodds[1, 0] == pytest.approx(L_FREE)
    g.insert_scan(0.5, 0.5, math.pi / 2, np.array([0.0]), np.array([np.inf]), 4.0)  # east, no return
    assert g.free[0, :4].all() and not g.known[0, 5]


def test_merge_is_order_independent_and_deltas_round_trip():
    rng = np.random.default_rng(0)
    a, b = OccupancyGrid(SQUARE), OccupancyGrid(SQUARE)
    for g in (a, b):
        for _ in range(5):
            g.insert_scan(*rng.uniform(2, 8, 2), rng.uniform(-3, 3), np.linspace(0, 2 * np.pi, 360, endpoint=False),
                          rng.uniform(0.5, 6, 360), 6.0)
    assert np.array_equal(merge(a, b).logodds, merge(b, a).logodds)
    copy = a.like()
    delta = a.take_delta()
    copy.apply_delta(delta)
    assert np.allclose(copy.logodds, a.logodds, atol=0.5 / 20)
    assert a.take_delta().indices.size == 0                  # nothing changed since
    big = OccupancyGrid(SQUARE * 4)                          # 40 m x 40 m at 0.2 m
    big.insert_scan(20, 20, 0.0, np.linspace(0, 2 * np.pi, 360, endpoint=False),
                    np.full(360, np.inf), 10.0)
    one_scan = big.take_delta()
    assert one_scan.nbytes < 0.25 * big.logodds.nbytes       # a scan's update travels compact


def test_frontier_cells_on_hand_built_grids():
    g = OccupancyGrid(SQUARE, resolution_m=1.0, margin_m=0.0)
    g.logodds[:, :] = 0.0
    g.logodds[0:4, 0:4] = -1.0                               # a known-free 4 x 4 corner
    g.logodds[2, 2] = 2.0                                    # one obstacle cell inside it
    expected = {(r, c) for r in range(4) for c in range(4) if r == 3 or c == 3}
    assert set(map(tuple, np.argwhere(frontier_mask(g)))) == expected
    (f,) = extract_frontiers(g)
    assert f.size == 7 and f.centroid_xy == pytest.approx((0.5 + 15 / 7, 0.5 + 15 / 7), abs=1e-9)
    g.logodds[8:10, 8:10] = -1.0                             # a second, separate free patch
    fs = extract_frontiers(g)
    assert [x.size for x in fs] == [7, 3]
    g.logodds[:, :] = -1.0                                   # everything known: no frontier
    assert extract_frontiers(g) == []


def test_unknown_pockets_inside_explored_space_are_holes_not_frontiers():
    g = OccupancyGrid(SQUARE * 2, resolution_m=0.2, margin_m=0.0)          # 20 m x 20 m
    g.logodds[:, :] = -1.0
    g.logodds[40:44, 40:44] = 0.0          # a trunk's unseen inside: 0.64 m^2
    g.logodds[60:68, 20:28] = 0.0          # an unexplored pocket: 2.56 m^2
    g.logodds[:, 90:] = 0.0                # unexplored space beyond y = 18 m
    cells = {tuple(c) for f in extract_frontiers(g) for c in f.cells}
    assert not any(39 <= i <= 44 and 39 <= j <= 44 for i, j in cells)     # no ring round the hole
    assert any(59 <= i <= 68 and 19 <= j <= 28 for i, j in cells)
    assert {j for i, j in cells if not (59 <= i <= 68 and j < 30)} == {89}   # the edge at 18 m
    assert any(39 <= i <= 44 and 39 <= j <= 44 for i, j in np.argwhere(frontier_mask(g, 0.0)))


def test_pose_history_interpolates_and_refuses_stale():
    h = PoseHistory(stale_s=0.15)
    h.add_position(1_000_000, 0.0, 0.0, -2.0)
    h.add_position(1_100_000, 1.0, 0.0, -2.0)
    h.add_attitude(1_000_000, 0.1, -0.2, math.pi - 0.1)
    h.add_attitude(1_100_000, 0.3, -0.1, -math.pi + 0.1)      # yaw wraps through +-pi
    x, y, z, roll, pitch, yaw = h.pose_at(1_050_000)
    assert x == pytest.approx(0.5) and abs(abs(yaw) - math.pi) < 1e-9
    assert (roll, pitch) == pytest.approx((0.2, -0.15))
    assert h.pose_at(2_000_000) is None


def test_circle_flight_over_grass_explores_the_analytic_swept_area(tmp_path):
    side = 100.0
    world = World("circle", {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0},
                  np.array([[0, 0], [side, 0], [side, side], [0, side]]), np.zeros((0, 3)), [],
                  (50.0, 40.0), 10.0)
    fleet = build_world_fleet(world, 1, state_dir=tmp_path)
    ap = fleet.autopilots[0]
    c = LockstepClient.attach(fleet.sim, ap)
    _takeoff(c, ap)
    ekf_origin = ap.fc.ekf.origin
    wo = GeoOrigin(*world.home)

    def to_local(x, y):
        lat, lon, _ = wo.to_geodetic(x, y, 0.0)
        return ekf_origin.to_ned(math.radians(lat), math.radians(lon), wo.alt_m)[:2]
    grid = OccupancyGrid(np.array([to_local(*p) for p in world.area]))
    builder = MapBuilder(grid, ground_down_m=ap.commander.home.ned[2])
    p0 = tuple(ap.fc.ekf.p)
    R, speed = 10.0, 2.0
    centre = (p0[0], p0[1] + R)
    w = speed / R
    sp = lambda th: M.MAVLink_set_position_target_local_ned_message(   # noqa: E731
        0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0xDC0,
        centre[0] + R * math.sin(th), centre[1] - R * math.cos(th), p0[2],
        R * w * math.cos(th), R * w * math.sin(th), 0, 0, 0, 0, 0, 0)
    c.send(sp(0.0))
    c.run(0.2)
    assert _set_mode(c, Px4Mode.OFFBOARD) == M.MAV_RESULT_ACCEPTED
    track = []
    steps = int((2 * math.pi / w + 2.0) * 20)
    for k in range(steps):
        c.send(sp(min(k / 20 * w, 2 * math.pi)))
        for m in c.run(0.05):
            builder.handle(m)
        track.append(fleet.units[0].vehicle.truth_position_ned()[:2])
    assert builder.inserted > 300 and builder.dropped_stale == 0
    # truth track, in the EKF frame like the map: the circle actually flown
    truth = np.array(track[len(track) // 10:])
    flown_r = float(np.mean(np.hypot(truth[:, 0] - centre[0], truth[:, 1] - centre[1])))
    assert flown_r == pytest.approx(R, abs=0.5)
    L = 10.0                                                  # union of L-disks on the circle
    swept = math.pi * ((flown_r + L) ** 2 - max(0.0, flown_r - L) ** 2)
    assert grid.explored_area_m2() == pytest.approx(swept, rel=0.02)
    render_map(grid, tmp_path / "map.png", tracks=[track])
    assert (tmp_path / "map.png").stat().st_size > 10_000


def test_scans_outside_the_altitude_band_are_dropped_and_counted():
    grid = OccupancyGrid(SQUARE)
    b = MapBuilder(grid, ground_down_m=0.0)
    for t in (0, 100_000):
        b.handle(M.MAVLink_local_position_ned_message(t // 1000, 5, 5, -0.5, 0, 0, 0))
        b.handle(M.MAVLink_attitude_message(t // 1000, 0, 0, 0, 0, 0, 0))
    from froshe_flight.sim.lidar import LidarConfig
    from froshe_flight.mavlink.obstacle_distance import obstacle_distance_messages
    for m in obstacle_distance_messages(np.full(360, 3.0), 50_000, LidarConfig()):
        b.handle(m)
    assert (b.inserted, b.dropped_band) == (0, 1)
    for m in obstacle_distance_messages(np.full(360, 3.0), 900_000, LidarConfig()):
        b.handle(m)
    assert b.dropped_stale == 0                      # waits for the pose after its stamp ...
    b.handle(M.MAVLink_local_position_ned_message(1000, 5, 5, -2.0, 0, 0, 0))
    b.handle(M.MAVLink_attitude_message(1000, 0, 0, 0, 0, 0, 0))
    assert b.dropped_stale == 1 and not grid.known.any()   # ... 0.9 s gap: no pose, dropped


def test_a_scan_is_placed_at_the_pose_interpolated_at_its_stamp():
    from froshe_flight.sim.lidar import LidarConfig
    from froshe_flight.mavlink.obstacle_distance import obstacle_distance_messages
    grid = OccupancyGrid(SQUARE)
    b = MapBuilder(grid, ground_down_m=0.0)
    b.handle(M.MAVLink_local_position_ned_message(0, 2.0, 5.0, -2.0, 0, 0, 0))
    b.handle(M.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0))
    ranges = np.full(360, np.inf)
    ranges[0] = 3.0                                  # one return, straight ahead (north)
    for m in obstacle_distance_messages(ranges, 50_000, LidarConfig()):
        b.handle(m)
    assert b.inserted == 0                           # the pose after 50 ms is not in yet
    b.handle(M.MAVLink_local_position_ned_message(100, 3.0, 5.0, -2.0, 0, 0, 0))
    b.handle(M.MAVLink_attitude_message(100, 0, 0, 0, 0, 0, 0))
    assert b.inserted == 1
    ix, iy = np.argwhere(grid.occupied)[0]
    x, _ = grid.centre_of(ix, iy)
    assert x == pytest.approx(2.5 + 3.0, abs=grid.res)      # from x = 2.5 m, not 2.0 or 3.0


def test_scan_rate_is_set_over_mavlink_like_any_stream(tmp_path):
    world = World("square", {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0},
                  SQUARE * 3, np.array([[15.0, 20.0, 0.3]]), [], (15.0, 15.0), 10.0)
    fleet = build_world_fleet(world, 1, state_dir=tmp_path)
    c = LockstepClient.attach(fleet.sim, fleet.autopilots[0])

    def scans(seconds):
        return {m.time_usec for m in c.run(seconds) if m.get_type() == "OBSTACLE_DISTANCE"}
    assert len(scans(2.0)) == pytest.approx(20, abs=1)                  # the LiDAR's 10 Hz
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE,
                     200_000).result == M.MAV_RESULT_ACCEPTED
    got = sorted(scans(4.0))
    assert len(got) == pytest.approx(20, abs=1)                         # every second scan
    assert set(np.diff(got).tolist()) == {200_000}
    c.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                                          M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE, 0, 0, 0, 0, 0, 0))
    reply = c.wait_for("MESSAGE_INTERVAL", 1.0)
    assert (reply.message_id, reply.interval_us) == (M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE, 200_000)
    c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE, -1)
    assert not scans(1.0)


def test_live_map_is_a_north_up_raster_with_frontiers_and_vehicles(tmp_path):
    from matplotlib.image import imread

    from missions.map_picture import FRONTIER, LIVE_MARGIN, UNKNOWN, VEHICLE, render_live_map
    g = OccupancyGrid(SQUARE, resolution_m=0.5, margin_m=0.0)            # 20 x 20 cells
    g.logodds[:10, :] = -1.0                                               # south half known free
    render_live_map(g, tmp_path / "live.png", vehicles=[(2.0, 5.0)], frontiers=extract_frontiers(g),
                    scale=3)
    left, top, _, bottom = LIVE_MARGIN                                     # axes and legend around
    img = imread(tmp_path / "live.png")[top:-bottom, left:left + 60, :3]
    assert img.shape == (60, 60, 3)
    px = lambda ix, iy: img[60 - 1 - (3 * ix + 1), 3 * iy + 1]           # noqa: E731 (row 0 = north)
    assert np.allclose(px(4, 10), VEHICLE, atol=0.01)                      # x 2 m, y 5 m
    assert np.allclose(px(9, 3), FRONTIER, atol=0.01)                      # the edge of the known half
    assert np.allclose(px(15, 3), UNKNOWN, atol=0.01)
