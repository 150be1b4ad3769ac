"""Before a real flight (`froshe gs --preflight`, `--envelope`, `--restore`), against `froshe
sitl`'s autopilot over real UDP: the go / no-go table, the safety envelope put on the vehicle
and read back, the vehicle's own values restored, and never an arming."""
from __future__ import annotations

import dataclasses
import json
import re

import pytest
from shapely.geometry import Polygon

from froshe_flight.cli import main
from froshe_flight.frames import GeoOrigin
from froshe_flight.sim.world import generate
from froshe_flight.vehicle import DEFAULT_HOME
from tests.sitl_harness import running_fleet

URL = "udpin://0.0.0.0:14540"


def _world(tmp_path, north_m: float, east_m: float):
    """A 40 m grass square whose corner lies (north, east) of PX4 SITL's default home."""
    lat, lon, _ = GeoOrigin(*DEFAULT_HOME).to_geodetic(north_m, east_m, 0.0)
    w = generate("grass", 1600, origin=(lat, lon, DEFAULT_HOME[2]))
    path = tmp_path / "world.json"
    w.save(path)
    return str(path)


@pytest.fixture
def vehicle(tmp_path):
    with running_fleet(1, speed_factor=4.0, state_dir=tmp_path / "st") as fleet:
        yield fleet


def _wait_ready(fleet):
    import time
    ap = fleet.autopilots[0]
    for _ in range(200):
        if ap.commander.armable and ap.commander.home is not None:
            return
        time.sleep(0.1)
    raise AssertionError("vehicle never ready")


def test_home_far_outside_the_area_is_a_no_go_and_nothing_arms(tmp_path, vehicle, capsys):
    _wait_ready(vehicle)
    far = _world(tmp_path, 1_200_000.0, 0.0)                     # the area 1200 km away
    code = main(["gs", "--connect", URL, "--world", far, "--preflight", "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 3 and "preflight: NO-GO" in out
    assert "NO  home" in out and "m outside the area" in out
    assert not vehicle.autopilots[0].commander.armed and vehicle.autopilots[0].commander._armed_at == 0.0


def test_envelope_is_set_read_back_and_restored(tmp_path, vehicle, capsys):
    _wait_ready(vehicle)
    ap = vehicle.autopilots[0]
    before = {n: ap.params[n] for n in ("GF_ACTION", "NAV_DLL_ACT", "COM_LOW_BAT_ACT", "RTL_RETURN_ALT")}
    world = _world(tmp_path, -5.0, -5.0)                         # home 5 m inside a corner
    saved = tmp_path / "original.json"
    code = main(["gs", "--connect", URL, "--world", world, "--preflight", "--envelope", str(saved),
                 "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 0 and "preflight: GO" in out, out
    assert (ap.params["GF_ACTION"], ap.params["NAV_DLL_ACT"], ap.params["COM_LOW_BAT_ACT"]) == (2, 3, 2)
    assert ap.params["RTL_RETURN_ALT"] == pytest.approx(2.0)
    assert len(ap.commander.geofence.shapes) == 1 and ap.commander.geofence.shapes[0].inclusion
    # the fence the mission itself uploads: the 40 m square grown by 2 m + the grass braking
    # margin (4^2 / (2 * 2) + 0.386 m rotor tips) + 1 m, mitred, so still 4 corners
    fence = Polygon(ap.commander.geofence.shapes[0].polygon_ned)
    assert len(fence.exterior.coords) - 1 == 4
    assert fence.area == pytest.approx((40 + 2 * (2.0 + 4.386 + 1.0)) ** 2, rel=1e-4)   # (1e-7 deg items)
    assert "ok  fence" in out and "read back" in out
    assert json.loads(saved.read_text())["0"]["GF_ACTION"][0] == before["GF_ACTION"]
    assert not ap.commander.armed
    code = main(["gs", "--connect", URL, "--restore", str(saved), "--out", str(tmp_path / "o")])
    assert code == 0
    assert {n: ap.params[n] for n in before} == pytest.approx(before)


def test_a_fence_without_home_is_a_no_go_and_nothing_flies(tmp_path, vehicle, capsys):
    """Home 14 m beside a grass area (allowed by --max-home-distance 20) but outside the fence
    the mission would upload (the area grown by 7.386 m): PX4 would take the upload and then
    not use it (no home inside), so the preflight says NO-GO before anything is changed."""
    _wait_ready(vehicle)
    ap = vehicle.autopilots[0]
    before = ap.params["GF_ACTION"]
    world = _world(tmp_path, 10.0, 10.0)                           # home 10 m south, 10 m west
    code = main(["gs", "--connect", URL, "--world", world, "--max-home-distance", "20",
                 "--preflight-wait", "5", "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 3 and re.search(r"ok  home .* 14\.3 m outside the area \(at most 20 m\)", out), out
    assert re.search(r"NO  fence +home [\d.]+ m outside the fence: PX4 would not use it", out)
    assert "no flight: preflight NO-GO, nothing armed" in out
    assert ap.params["GF_ACTION"] == before and not ap.commander.armed and ap.commander._armed_at == 0.0
    assert not (tmp_path / "o" / "vehicle-parameters.json").exists()          # nothing changed
    assert not (tmp_path / "o" / "record.json").exists()


def test_a_parameter_the_vehicle_does_not_take_is_a_no_go(tmp_path, vehicle, capsys):
    """A vehicle whose firmware caps GF_MAX_VER_DIST at 3 m answers the envelope's 4 m (the
    band's top) with its old value: the readback differs, so it is a NO-GO."""
    _wait_ready(vehicle)
    ap = vehicle.autopilots[0]
    ap.params.defs["GF_MAX_VER_DIST"] = dataclasses.replace(ap.params.definition("GF_MAX_VER_DIST"), max=3)
    world = _world(tmp_path, -5.0, -5.0)
    code = main(["gs", "--connect", URL, "--world", world, "--preflight", "--envelope",
                 str(tmp_path / "saved.json"), "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 3 and "preflight: NO-GO" in out
    assert re.search(r"NO  GF_MAX_VER_DIST +[\d.]+ \(want 4\.0\)", out), out
    assert not ap.commander.armed
