"""The import rule that lets the same mission fly a real X500: only MAVLink crosses the line."""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# what missions/ and ground_station/ may use of froshe_flight: transports, message helpers
# and pure utilities (frames, world files, how a kernel is compiled)
ALLOWED = ("froshe_flight.mavlink.link", "froshe_flight.mavlink.transport",
           "froshe_flight.mavlink.obstacle_distance", "froshe_flight.mavlink.parameters",
           "froshe_flight.frames", "froshe_flight.jit")
# the two places that join both sides: the lockstep harness and the CLI that dispatches to it
JOINERS = {*(ROOT / "froshe_flight" / "cli").rglob("*.py"), *(ROOT / "froshe_flight" / "harness").rglob("*.py")}


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names)


def test_mission_side_sees_only_mavlink_and_pure_utilities():
    offenders = []
    for pkg in ("missions", "ground_station"):
        for path in (ROOT / pkg).rglob("*.py"):
            for mod in _imports(path):
                if mod.startswith("froshe_flight") and not mod.startswith(ALLOWED):
                    offenders.append(f"{path.relative_to(ROOT)} imports {mod}")
    assert offenders == []


def test_flight_core_never_imports_the_mission_side():
    offenders = [f"{p.relative_to(ROOT)} imports {m}"
                 for p in (ROOT / "froshe_flight").rglob("*.py") if p not in JOINERS
                 for m in _imports(p) if m.split(".")[0] in ("missions", "ground_station")]
    assert offenders == []
    # the rule has teeth: the harness does import the mission side and the world
    harness = {m for p in (ROOT / "froshe_flight" / "harness").rglob("*.py") for m in _imports(p)}
    assert any(m.startswith("missions") for m in harness)
    assert any(m.startswith("froshe_flight.sim") for m in harness)


# what the flight software may use: itself, the wire and the pure utilities; never the world
FLIGHT_SOFTWARE_MAY_USE = ("froshe_flight.px4", "froshe_flight.mavlink", "froshe_flight.msg", "froshe_flight.frames",
                           "froshe_flight.clock", "froshe_flight.errors", "froshe_flight.jit")


def test_flight_software_never_imports_the_simulated_world():
    offenders = [f"{p.relative_to(ROOT)} imports {m}"
                 for folder in ("px4", "mavlink") for p in (ROOT / "froshe_flight" / folder).rglob("*.py")
                 for m in _imports(p)
                 if m.startswith("froshe_flight") and not m.startswith(FLIGHT_SOFTWARE_MAY_USE)]
    assert offenders == []
    # the rule has teeth: the bridge does import both sides
    bridge = set(_imports(ROOT / "froshe_flight" / "vehicle.py"))
    assert any(m.startswith("froshe_flight.sim") for m in bridge)
    assert any(m.startswith("froshe_flight.px4") for m in bridge)


def test_the_world_never_imports_the_flight_software():
    """The samples the world's sensors produce and the flight software consumes are defined in
    `froshe_flight.msg`, apart from both (as PX4's msg/)."""
    offenders = [f"{p.relative_to(ROOT)} imports {m}"
                 for p in (ROOT / "froshe_flight" / "sim").rglob("*.py") for m in _imports(p)
                 if m.startswith(("froshe_flight.px4", "froshe_flight.sitl"))]
    assert offenders == []
    sensors = set(_imports(ROOT / "froshe_flight" / "sim" / "sensors.py"))
    assert "froshe_flight.msg" in sensors
