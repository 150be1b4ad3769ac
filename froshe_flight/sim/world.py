"""Worlds: the area of interest, tree trunks and obstacle polygons, as hand-editable JSON.

Generators reproduce the paper's environments (RESULTS, Setup): `grass` with no obstacles
and `forest` with 0.05 trunks/m^2 of radius 0.1-0.4 m, over areas of 1600, 3600 or 6400 m^2:
the paper's square, or a non-convex L, U, notched rectangle or seeded random simple polygon
of the same area (real survey areas are rarely square). Coordinates are metres in a local
frame, x north and y east of the origin.
"""
from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from scipy.spatial import cKDTree
from shapely.geometry import Point, Polygon
from shapely.ops import nearest_points, polylabel, unary_union

from froshe_flight.errors import ConfigError

PAPER_AREAS_M2 = (1600, 3600, 6400)
FOREST_DENSITY = 0.05            # trees per m^2 (paper)
TREE_RADIUS_M = (0.1, 0.4)
TREE_MIN_SPACING_M = 2.0         # centre to centre, so a UAV fits between trunks
START_CLEARANCE_M = 4.0          # no trunk within 4 m of the start (paper)
START_INSET_M = 3.0              # the start lies 3 m inside a square's corner (paper) ...
SPAWN_INSET_M = 4.5              # ... and 4.5 m inside other shapes: spawn rows stay 2 m inside
# unit outlines with a corner at the origin (scaled to the area asked for); `random` is drawn
SHAPES = {"square": [(0, 0), (1, 0), (1, 1), (0, 1)],
          "L": [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)],
          "U": [(0, 0), (3, 0), (3, 2), (2, 2), (2, 1), (1, 1), (1, 2), (0, 2)],
          "notched": [(0, 0), (2, 0), (2, 1), (1.25, 1), (1.25, 0.5), (0.75, 0.5), (0.75, 1), (0, 1)],
          "random": None}

# What a world may hold (checked before anything flies). The map is a 0.2 m log-odds grid per
# vehicle plus the fleet's copies: 160 000 m^2 of bounding box is 4 M cells, measured at 0.8 GB
# peak with 3 UAVs; the forest density over that box gives 8000 trunks.
MIN_AREA_M2 = 16.0
MAX_AREA_M2 = 160_000.0          # of the area's bounding box
MAX_COORDINATE_M = 5_000.0       # from the origin: the local flat-earth frame stays exact
MAX_TREES = 10_000
MAX_TREE_RADIUS_M = 5.0
MAX_TREE_HEIGHT_M = 500.0
MAX_VERTICES = 10_000            # of the area and of all obstacle polygons together
START_EDGE_M = 1.0               # the start lies this far inside the area's edge
START_TRUNK_M = 0.5              # and no trunk surface is nearer than this
MAX_WORLD_FILE_BYTES = 16 << 20
ORIGIN_LIMITS = {"lat_deg": 89.0, "lon_deg": 180.0, "alt_m": 10_000.0}   # |value| (the local
#                                   east axis is undefined at the poles)


class WorldError(ConfigError):
    """A world file is malformed; the message names the field."""


class WorldWarning(UserWarning):
    """A world file holds something odd but safe to fly (the message names it)."""


@dataclass
class World:
    name: str
    origin: dict
    area: np.ndarray                       # (k, 2) polygon vertices, x north / y east
    trees: np.ndarray                      # (n, 3) x, y, radius
    obstacles: list[np.ndarray] = field(default_factory=list)
    start: tuple[float, float] = (0.0, 0.0)
    tree_height_m: float = 10.0
    _index: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def home(self) -> tuple[float, float, float]:
        return (self.origin["lat_deg"], self.origin["lon_deg"], self.origin["alt_m"])

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        lo, hi = self.area.min(axis=0), self.area.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def area_m2(self) -> float:
        x, y = self.area[:, 0], self.area[:, 1]
        return 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))

    def tree_index(self) -> cKDTree | None:
        """KD-tree of the trunk centres, built once per trees array."""
        if self._index is None or self._index[0] is not self.trees:
            self._index = (self.trees, cKDTree(self.trees[:, :2]) if len(self.trees) else None)
        return self._index[1]

    def area_geodetic(self) -> np.ndarray:
        """The area polygon as (lat_deg, lon_deg) vertices, via the world origin."""
        from froshe_flight.frames import GeoOrigin
        o = GeoOrigin(*self.home)
        return np.array([o.to_geodetic(x, y, 0.0)[:2] for x, y in self.area])

    def obstacles_geodetic(self) -> list[np.ndarray]:
        """The obstacle polygons as (lat_deg, lon_deg) vertices, via the world origin."""
        from froshe_flight.frames import GeoOrigin
        o = GeoOrigin(*self.home)
        return [np.array([o.to_geodetic(x, y, 0.0)[:2] for x, y in poly]) for poly in self.obstacles]

    def spawn_points(self, n: int, spacing_m: float = 1.5) -> list[tuple[float, float]]:
        """n start positions within 5 m of each other around the start (paper)."""
        sx, sy = self.start
        if n == 1:
            return [(sx, sy)]
        pts = [(sx, sy + spacing_m * (i - (n - 1) / 2)) for i in range(n)]
        if math.dist(pts[0], pts[-1]) > 5.0:             # more than 4 vehicles: two rows
            half = (n + 1) // 2
            pts = [(sx + spacing_m * (i // half), sy + spacing_m * (i % half - (half - 1) / 2))
                   for i in range(n)]
        return pts

    def to_json(self) -> dict:
        return {"name": self.name, "origin": dict(self.origin),
                "area": self.area.tolist(), "trees": self.trees.tolist(),
                "obstacles": [o.tolist() for o in self.obstacles],
                "start": list(self.start), "tree_height_m": self.tree_height_m}

    def save(self, path: Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=1))


def _points(value, field_name: str, width: int, min_rows: int = 0, source: str = "world") -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise WorldError(f"{source}: world field {field_name!r}: expected a list of [{width} numbers]") from None
    if arr.size == 0 and min_rows == 0:
        return np.zeros((0, width))
    if arr.ndim != 2 or arr.shape[1] != width or len(arr) < min_rows:
        raise WorldError(f"{source}: world field {field_name!r}: expected at least {min_rows} rows of "
                         f"{width} numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise WorldError(f"{source}: world field {field_name!r}: values must be finite")
    return arr


def world_from_json(data, source: str = "world") -> World:
    if not isinstance(data, dict):
        raise WorldError(f"{source}: a world file is a JSON object")
    for key in ("name", "origin", "area", "start"):
        if key not in data:
            raise WorldError(f"{source}: missing world field {key!r}")
    origin = data["origin"]
    if not isinstance(origin, dict):
        raise WorldError(f"{source}: world field 'origin' must be an object")
    for key, lim in ORIGIN_LIMITS.items():
        v = origin.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or abs(v) > lim:
            raise WorldError(f"{source}: world field 'origin.{key}' must be a number within ±{lim:g}")
    area = _points(data["area"], "area", 2, 3, source)
    trees = _points(data.get("trees", []), "trees", 3, source=source)
    if len(trees) and np.any(trees[:, 2] <= 0):
        raise WorldError(f"{source}: world field 'trees': radius_m must be > 0")
    obstacles = []
    for k, poly in enumerate(data.get("obstacles", []) or []):
        obstacles.append(_points(poly, f"obstacles[{k}]", 2, 3, source))
    start = _points([data["start"]], "start", 2, 1, source)[0]
    height = data.get("tree_height_m", 10.0)
    if isinstance(height, bool) or not isinstance(height, (int, float)) or not height > 0:
        raise WorldError(f"{source}: world field 'tree_height_m' must be a number > 0")
    if not isinstance(data["name"], str) or not data["name"]:
        raise WorldError(f"{source}: world field 'name' must be a non-empty string")
    world = World(data["name"], {k: float(origin[k]) for k in ("lat_deg", "lon_deg", "alt_m")},
                  area, trees, obstacles, (float(start[0]), float(start[1])), float(height))
    for line in validate(world, source):
        warnings.warn(line, WorldWarning, stacklevel=2)
    return world


def validate(world: World, source: str = "world") -> list[str]:
    """Raise WorldError naming the field and its allowed range for what no run can fly (or
    would fly for nothing, or run out of memory on); return warnings for what is odd but safe."""
    def bad(field_name, what):
        raise WorldError(f"{source}: world field {field_name!r}: {what}")
    if len(world.area) + sum(len(o) for o in world.obstacles) > MAX_VERTICES:
        bad("area", f"more than {MAX_VERTICES} polygon vertices (area and obstacles together)")
    for name, pts in [("area", world.area), ("trees", world.trees[:, :2]), ("start", np.array([world.start]))] \
            + [(f"obstacles[{k}]", o) for k, o in enumerate(world.obstacles)]:
        if len(pts) and np.abs(pts).max() > MAX_COORDINATE_M:
            bad(name, f"coordinates must lie within ±{MAX_COORDINATE_M:g} m of the origin")
    for name, pts in [("area", world.area)] + [(f"obstacles[{k}]", o) for k, o in enumerate(world.obstacles)]:
        poly = Polygon(pts)                    # (a zero-area outline is named by the area check)
        if not poly.is_valid and (name != "area" or shapely.make_valid(poly).area > 0):
            bad(name, f"not a simple polygon ({shapely.is_valid_reason(poly)})")
    x0, y0, x1, y1 = world.bounds
    if (x1 - x0) * (y1 - y0) > MAX_AREA_M2:
        bad("area", f"bounding box {(x1 - x0) * (y1 - y0):.0f} m^2 exceeds the map memory limit of "
                    f"{MAX_AREA_M2:.0f} m^2")
    if not world.area_m2() >= MIN_AREA_M2:
        bad("area", f"encloses {world.area_m2():.3g} m^2, less than the minimum {MIN_AREA_M2:g} m^2")
    if len(world.trees) > MAX_TREES:
        bad("trees", f"{len(world.trees)} trunks, more than the limit of {MAX_TREES}")
    if len(world.trees) and world.trees[:, 2].max() > MAX_TREE_RADIUS_M:
        bad("trees", f"radius_m must be within (0, {MAX_TREE_RADIUS_M:g}] m")
    if not 0 < world.tree_height_m <= MAX_TREE_HEIGHT_M:
        bad("tree_height_m", f"must be within (0, {MAX_TREE_HEIGHT_M:g}] m")
    boundary = Polygon(world.area)
    shapely.prepare(boundary)
    start = np.array(world.start)
    if not boundary.contains(Point(start)):
        bad("start", f"{list(world.start)} is outside 'area'")
    for k, o in enumerate(world.obstacles):
        if Polygon(o).intersects(Point(start)):
            bad("start", f"{list(world.start)} is inside 'obstacles[{k}]'")
    edge = distance_to_edge(world.area, start)
    if edge < START_EDGE_M:
        bad("start", f"{list(world.start)} is {edge:.2f} m from the edge of 'area'; it must lie at least "
                     f"{START_EDGE_M:g} m inside")
    if len(world.trees):
        clear = np.hypot(*(world.trees[:, :2] - start).T) - world.trees[:, 2]
        k = int(np.argmin(clear))
        if clear[k] < START_TRUNK_M:
            bad("start", f"{list(world.start)} is {'inside' if clear[k] < 0 else f'{clear[k]:.2f} m from'} "
                         f"trunk {k}; no trunk may be within {START_TRUNK_M:g} m of the start")
    odd = []
    if len(world.trees):
        outside = int(np.count_nonzero(~shapely.intersects_xy(boundary, world.trees[:, 0], world.trees[:, 1])))
        if outside:
            odd.append(f"{source}: warning: {outside} of {len(world.trees)} trees lie outside "
                            "'area' (the LiDAR still sees them; coverage ignores them)")
    return odd


def distance_to_edge(polygon: np.ndarray, point) -> float:
    """Shortest distance from `point` to the polygon's boundary."""
    return float(Polygon(polygon).exterior.distance(Point(point)))


def check_spawns(world: World, n: int, reach_m: float, source: str = "world") -> None:
    """Every vehicle's start position inside the area (within `START_EDGE_M` of its edge) and
    its rotor tips (`reach_m`) clear of every trunk."""
    boundary = Polygon(world.area)
    for i, p in enumerate(world.spawn_points(n)):
        if not boundary.contains(Point(p)) and distance_to_edge(world.area, p) > START_EDGE_M:
            raise WorldError(f"{source}: {n} vehicles do not fit at 'start' {list(world.start)}: vehicle "
                             f"{i} would start at ({p[0]:.1f}, {p[1]:.1f}), outside 'area'")
        if len(world.trees):
            clear = np.hypot(world.trees[:, 0] - p[0], world.trees[:, 1] - p[1]) - world.trees[:, 2]
            k = int(np.argmin(clear))
            if clear[k] < reach_m:
                raise WorldError(f"{source}: vehicle {i} would start at ({p[0]:.1f}, {p[1]:.1f}), "
                                 f"{max(clear[k], 0):.2f} m from trunk {k}: its rotors reach {reach_m:.2f} m")


def load_world(path: Path) -> World:
    try:
        size = Path(path).stat().st_size
        if size > MAX_WORLD_FILE_BYTES:
            raise WorldError(f"{path}: world file of {size} bytes exceeds the limit of {MAX_WORLD_FILE_BYTES} "
                             "bytes")
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise WorldError(f"{path}: cannot read world file: {exc.strerror or exc}") from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise WorldError(f"{path}: not valid JSON: {exc}") from exc
    except RecursionError:
        raise WorldError(f"{path}: not a world file: JSON nested too deeply") from None
    return world_from_json(data, str(path))


def outline(shape: str, area_m2: float, seed: int = 0) -> np.ndarray:
    """Vertices of a `shape` (see SHAPES) of `area_m2`, with a convex corner at the origin."""
    if shape not in SHAPES:
        raise WorldError(f"unknown area shape {shape!r}; use {', '.join(SHAPES)}")
    if shape == "random":
        unit = _random_simple_polygon(np.random.default_rng([seed, 1]))
    else:
        unit = np.array(SHAPES[shape], dtype=float)
    return unit * math.sqrt(area_m2 / Polygon(unit).area)


def _random_simple_polygon(rng, n: int = 10, max_convexity: float = 0.85) -> np.ndarray:
    """A star-shaped, hence simple, polygon: n vertices at jittered angles around a centre,
    radii 0.35-1, drawn again until it fills at most `max_convexity` of its convex hull (so
    it has real concave corners), moved so that its lowest-left vertex is the origin."""
    while True:
        angles = 2 * math.pi * (np.arange(n) + rng.uniform(-0.3, 0.3, n)) / n
        radii = rng.uniform(0.35, 1.0, n)
        pts = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
        poly = Polygon(pts)
        if poly.area <= max_convexity * poly.convex_hull.area:
            return pts - pts[int(np.argmin(pts.sum(axis=1)))]


def generate(kind: str, area_m2: float = 1600, seed: int = 0,
             origin=(47.397742, 8.545594, 488.0), shape: str = "square") -> World:
    """The paper's `grass` or `forest` over a `shape` of `area_m2`, start near a corner."""
    if kind not in ("grass", "forest"):
        raise WorldError(f"unknown world kind {kind!r}; use grass, forest or a JSON file")
    if not MIN_AREA_M2 <= area_m2 <= MAX_AREA_M2:
        raise WorldError(f"area must be within [{MIN_AREA_M2:g}, {MAX_AREA_M2:.0f}] m^2, got {area_m2:g}")
    area = outline(shape, area_m2, seed)
    lo, hi = area.min(axis=0), area.max(axis=0)
    if np.prod(hi - lo) > MAX_AREA_M2:
        raise WorldError(f"area: a {shape!r} outline of {area_m2:g} m^2 has a bounding box of {np.prod(hi - lo):.0f} m^2, "
                         f"over the map memory limit of {MAX_AREA_M2:.0f} m^2")
    poly = Polygon(area)
    inner = poly.buffer(-SPAWN_INSET_M, join_style="mitre")
    if shape == "square":
        start = (START_INSET_M, START_INSET_M)
    elif inner.is_empty:                  # too narrow: the point deepest inside
        q = polylabel(poly, tolerance=0.01)
        start = (float(q.x), float(q.y))
    else:                                 # the point SPAWN_INSET_M inside nearest the origin
        q = nearest_points(inner, Point(0, 0))[0]
        start = (float(q.x), float(q.y))
    trees = np.zeros((0, 3))
    if kind == "forest":
        rng = np.random.default_rng(seed)
        want = int(round(FOREST_DENSITY * area_m2))
        placed: list[tuple[float, float, float]] = []
        tries = 0
        while len(placed) < want and tries < 200 * want:
            tries += 1
            x, y = rng.uniform(lo, hi, 2)
            if not shapely.intersects_xy(poly, x, y):
                continue
            if math.dist((x, y), start) < START_CLEARANCE_M:
                continue
            if any((x - px) ** 2 + (y - py) ** 2 < TREE_MIN_SPACING_M ** 2 for px, py, _ in placed):
                continue
            placed.append((float(x), float(y), float(rng.uniform(*TREE_RADIUS_M))))
        trees = np.array(placed)
    name = f"{kind}-{int(area_m2)}-s{seed}" if shape == "square" else f"{kind}-{shape}-{int(area_m2)}-s{seed}"
    return World(name, {"lat_deg": origin[0], "lon_deg": origin[1], "alt_m": origin[2]},
                 area, trees, [], start, 10.0)


def resolve(spec: str, area_m2: float = 1600, seed: int = 0, shape: str = "square") -> World:
    """`grass`, `forest` (over a generated `shape`) or a path to a world file."""
    return generate(spec, area_m2, seed, shape=shape) if spec in ("grass", "forest") else load_world(Path(spec))


def clearances(track_xy: np.ndarray, world: World) -> np.ndarray:
    """Each track sample's clearance to the nearest trunk's surface or obstacle polygon (inf
    when the world has neither)."""
    clearance = np.full(len(track_xy), math.inf)
    if len(track_xy) == 0:
        return clearance
    if len(world.trees):
        dist, idx = world.tree_index().query(track_xy)
        clearance = dist - world.trees[idx, 2]
    if world.obstacles:
        walls = unary_union([Polygon(o) for o in world.obstacles])
        clearance = np.minimum(clearance, shapely.distance(walls, shapely.points(track_xy)))
    return clearance


def collisions(track_xy: np.ndarray, world: World, radius_m: float) -> tuple[int, float]:
    """(number of track samples closer than `radius_m` to a trunk or an obstacle polygon,
    minimum clearance to either)."""
    if len(track_xy) == 0 or (len(world.trees) == 0 and not world.obstacles):
        return 0, math.inf
    clearance = clearances(track_xy, world)
    return int(np.sum(clearance < radius_m)), float(clearance.min())
