"""The area of interest as exact geometry: fence, setpoint region, holes, the guard on any
simple polygon, and the non-convex world generators."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from froshe_flight.sim.world import SHAPES, WorldError, generate, load_world
from missions.area import GEOS_SIMPLIFY, Area, braking_margin_m, offset, segments_inside
from missions.guard import SetpointGuard

L_SHAPE = np.array([(0, 0), (40, 0), (40, 20), (20, 20), (20, 40), (0, 40)], float)


def _boundary_points(geom, step_m: float = 0.25) -> np.ndarray:
    rings = [r for p in getattr(geom, "geoms", [geom]) for r in (p.exterior, *p.interiors)]
    return np.array([r.interpolate(d).coords[0] for r in rings
                     for d in np.arange(0.0, r.length, step_m)])


def test_an_l_gets_its_margin_on_every_edge_the_inner_ones_included():
    a = Area(L_SHAPE, margin_m=2.0, brake_m=0.886)
    # every point within margin + brake of the outline is inside the fence ...
    ring = _boundary_points(a.outline.buffer(2.886 - 1e-6))
    assert shapely.intersects_xy(a.fence, ring[:, 0], ring[:, 1]).all()
    # ... the reflex corner's neighbourhood too: the fence lies 2.886 m out from (20, 20)
    assert a.fence.contains(Point(21.0, 22.0)) and not a.fence.contains(Point(23.0, 23.0))
    # every point of the region is at least brake_m from the fence's outside
    edge = _boundary_points(a.region)
    assert shapely.distance(a.fence.exterior, shapely.points(edge)).min() >= 0.886 - 1e-9
    # the region reaches margin_m beyond the area and no further (here, on the inner edges)
    assert a.region.contains(Point(21.9, 30.0)) and not a.region.contains(Point(22.1, 30.0))
    # PX4's fence lies 1 m beyond the mission's, one inclusion polygon, no exclusion
    inclusion, exclusions = a.px4_fence()
    px4 = Polygon(inclusion)
    assert exclusions == [] and px4.contains(a.fence)
    assert shapely.distance(px4.exterior, shapely.points(_boundary_points(a.fence))).min() >= 1.0 - 1e-9


def test_an_obstacle_is_a_hole_kept_brake_m_clear_and_excluded_for_px4():
    hole = np.array([(15, 15), (25, 15), (25, 25), (15, 25)], float)
    a = Area(np.array([(0, 0), (40, 0), (40, 40), (0, 40)], float), [hole], 2.0, 0.886)
    assert a.area.area == pytest.approx(1600 - 100)
    assert not a.fence.contains(Point(20, 20)) and a.fence.contains(Point(14.5, 20))
    assert shapely.distance(Polygon(hole), shapely.points(_boundary_points(a.region))).min() >= 0.886 - 1e-9
    assert not a.region.contains(Point(14.5, 20))
    _, exclusions = a.px4_fence()
    assert len(exclusions) == 1 and Polygon(exclusions[0]).equals(Polygon(hole))
    # a segment across the hole's corner is not inside the region; one round it is
    assert not segments_inside(a.region, (10, 20), [(20, 30)])[0]
    assert segments_inside(a.region, (10, 27), [(30, 27)])[0]


def test_a_polygon_shrunk_past_its_inradius_is_empty_not_an_inverted_copy():
    octagon = Polygon([(4.706 * math.cos(a), 4.706 * math.sin(a)) for a in np.arange(8) * math.pi / 4])
    assert not octagon.buffer(-4.5, join_style="mitre", mitre_limit=2.0).is_empty   # GEOS's sliver
    assert offset(octagon, -4.5).is_empty and not offset(octagon, -4.2).is_empty


def test_bad_polygons_get_a_one_line_error():
    with pytest.raises(ValueError, match="area: not a simple polygon"):
        Area(np.array([(0, 0), (10, 10), (10, 0), (0, 10)], float))      # a bow tie
    with pytest.raises(ValueError, match="nothing is left"):
        Area(np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float), margin_m=-0.6, brake_m=0.0)


@st.composite
def star_polygons(draw, max_vertices: int = 12):
    """Random simple polygons: star-shaped around the origin, 3-12 vertices, radii 2-40 m."""
    n = draw(st.integers(3, max_vertices))
    jitter = draw(st.lists(st.floats(-0.45, 0.45), min_size=n, max_size=n))
    radii = draw(st.lists(st.floats(2.0, 40.0), min_size=n, max_size=n))
    angles = 2 * np.pi * (np.arange(n) + np.array(jitter)) / n
    return np.column_stack([np.array(radii) * np.cos(angles), np.array(radii) * np.sin(angles)])


setpoints = st.tuples(st.floats(-80, 80), st.floats(-80, 80), st.floats(-3, 3), st.floats(-3, 3))


@settings(max_examples=400, deadline=None, derandomize=True)   # 18 000 random ones passed too
@given(star_polygons(), st.floats(0.0, 3.0), st.floats(0.3, 5.0),
       st.lists(setpoints, min_size=1, max_size=25))
def test_guard_outputs_always_lie_in_the_fence_shrunk_by_the_margin(poly, grow, margin, seq):
    fence = offset(Polygon(poly), grow)
    try:
        guard = SetpointGuard(fence, margin, 0.0, (1.0, 4.0), 2.0, 1.0, 20.0)
    except ValueError:                                   # refused: nothing is left of it, so
        x0, y0, x1, y1 = fence.bounds                    # no point lies `margin` inside it
        xs, ys = (a.ravel() for a in np.meshgrid(np.linspace(x0, x1, 200), np.linspace(y0, y1, 200)))
        inside = shapely.contains_xy(fence, xs, ys)
        depth = shapely.distance(fence.exterior, shapely.points(xs[inside], ys[inside]))
        assert depth.max(initial=0.0) < margin + max(x1 - x0, y1 - y0) / 199
        return
    guard.reset_to((seq[0][0], seq[0][1], -2.0))         # starting anywhere, inside or out
    for x, y, vx, vy in seq:
        (px, py, _), *_ = guard.check((x, y, -2.0), (vx, vy, 0.0))
        assert guard.region.intersects(Point(px, py))                   # the shrunk polygon
        # and the margin from the fence, to the 1 % GEOS may simplify a buffer's input by
        assert fence.exterior.distance(Point(px, py)) >= margin * (1 - GEOS_SIMPLIFY) - 1e-9
        assert fence.contains(Point(px, py))


plans = st.lists(st.tuples(st.floats(-60, 60), st.floats(-60, 60), st.floats(-6, 1),
                           st.floats(-10, 10), st.floats(-10, 10), st.integers(1, 30)),
                 min_size=1, max_size=12)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(star_polygons(), st.floats(0.3, 3.0), st.sampled_from([(1.0, 1.0, 1.0), (4.0, 2.0, 2.0)]),
       plans)
def test_setpoints_never_jump(poly, margin, limits, plan):
    """Random plans -- far jumps, targets outside the fence or the band, round concave
    corners, any feed-forward -- held for random numbers of ticks: every setpoint sent after
    the first lies within the speed limit's step (v_max dt; vertically v_z dt) of the one
    before, inside the region and band, its velocity and acceleration within the limits."""
    vmax, vz, amax = limits
    fence = Polygon(poly)
    try:
        guard = SetpointGuard(fence, margin, 0.0, (1.0, 4.0), vmax, vz, 20.0, amax)
    except ValueError:
        return
    c = guard.region.representative_point()
    guard.reset_to((c.x, c.y, -2.0))
    last = np.array([c.x, c.y, -2.0])
    for x, y, z, ax, ay, ticks in plan:
        for _ in range(ticks):
            (px, py, pz), (vx, vy, _), a = guard.check((x, y, z), (2 * vmax, 0.0, 0.0), (ax, ay, 0.0))
            assert math.hypot(vx, vy) <= vmax * (1 + 1e-9) and math.hypot(*a) <= amax * (1 + 1e-9)
            assert math.hypot(px - last[0], py - last[1]) <= vmax / 20.0 * (1 + 1e-9)
            assert abs(pz - last[2]) <= vz / 20.0 * (1 + 1e-9)
            assert guard.region.intersects(Point(px, py)) and -4.0 <= pz <= -1.0
            last = np.array([px, py, pz])
    assert guard.counts.refused == 0 and guard.counts.sent == sum(t for *_, t in plan)


def test_braking_margin_is_the_stopping_distance_plus_the_rotor_tips():
    assert braking_margin_m(1.0, 1.0, 0.386) == pytest.approx(0.886)     # forest limits
    assert braking_margin_m(4.0, 2.0, 0.386) == pytest.approx(4.386)     # grass limits


@pytest.mark.parametrize("shape", [s for s in SHAPES if s != "square"])
def test_generated_non_convex_areas_at_the_papers_density(shape, tmp_path):
    w = generate("forest", 1600, seed=3, shape=shape)
    poly = Polygon(w.area)
    assert poly.is_valid and poly.area == pytest.approx(1600)
    assert poly.area < 0.9 * poly.convex_hull.area                     # really non-convex
    assert len(w.trees) == 80                                           # 0.05 trunks / m^2
    assert shapely.intersects_xy(poly, w.trees[:, 0], w.trees[:, 1]).all()
    for p in w.spawn_points(3):                                         # everyone starts inside
        assert poly.contains(Point(p)) and poly.exterior.distance(Point(p)) >= 2.0
    path = tmp_path / "w.json"
    w.save(path)
    again = load_world(path)
    assert np.array_equal(again.area, w.area) and np.array_equal(again.trees, w.trees)
    assert generate("forest", 1600, seed=3, shape=shape).to_json() == w.to_json()


def test_random_areas_differ_by_seed():
    a, b = (generate("grass", 1600, seed=s, shape="random").area for s in (0, 1))
    assert a.shape != b.shape or not np.allclose(a, b)


def test_a_self_crossing_area_in_a_world_file_is_refused(tmp_path):
    w = generate("grass", 400, seed=0).to_json()
    w["area"] = [[0, 0], [20, 20], [20, 0], [0, 20]]
    w["start"] = [10, 3]
    path = tmp_path / "bowtie.json"
    path.write_text(json.dumps(w))
    with pytest.raises(WorldError, match=r"world field 'area': not a simple polygon \(Self-intersection"):
        load_world(path)


def test_square_worlds_are_unchanged_by_the_shapes():
    w = generate("forest", 1600, seed=0)
    assert w.name == "forest-1600-s0" and w.start == (3.0, 3.0)
    assert np.array_equal(w.area, [[0, 0], [40, 0], [40, 40], [0, 40]])
    # the trunks drawn before non-convex shapes existed (the evidence's worlds), to the bit
    assert w.trees[0].tolist() == [25.478467492858172, 10.791468550554812, 0.11229205718085841]
    assert w.trees[-1].tolist() == [13.195833299757433, 37.747110609167514, 0.15978950220384586]
