"""AUTO.MISSION flown as PX4 flies it: stock MAVSDK uploads, starts and follows a mission to
its RTL; pymavlink sees MISSION_CURRENT / MISSION_ITEM_REACHED, jumps and current-item commands."""
from __future__ import annotations

import asyncio
import math

import pytest
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from pymavlink.dialects.v20 import common as M

from froshe_flight.frames import GeoOrigin
from froshe_flight.mavlink.client import LockstepClient
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.sitl import build_fleet
from tests.sitl_harness import running_fleet
from tests.test_autopilot_messages import _ready
from tests.test_mavsdk_client import _until, one_ready_system

NAN = math.nan


def _item(seq, command, lat=0.0, lon=0.0, alt=3.0, p1=0.0, p2=0.0, p4=NAN):
    return M.MAVLink_mission_item_int_message(
        1, 1, seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, 0, 1, p1, p2, 0.0, p4,
        int(round(lat * 1e7)), int(round(lon * 1e7)), alt, M.MAV_MISSION_TYPE_MISSION)


def _upload(c, items) -> int:
    c.send(M.MAVLink_mission_count_message(1, 1, len(items), M.MAV_MISSION_TYPE_MISSION))
    for _ in range(len(items)):
        req = c.wait_for(("MISSION_REQUEST_INT", "MISSION_REQUEST"), 1.0)
        c.send(items[req.seq])
    return c.wait_for("MISSION_ACK", 1.0).type


@pytest.mark.asyncio
async def test_mavsdk_mission_upload_start_progress_rtl(tmp_path):
    with running_fleet(1, speed_factor=4.0, state_dir=tmp_path) as fleet:
        unit = fleet.units[0]
        async with one_ready_system() as system:
            tel, act, mission = TelemetryAsync(system), ActionAsync(system), MissionAsync(system)

            async def home_known():                              # a fresh plugin's cache fills
                h = await tel.home()
                return h if math.isfinite(h.latitude_deg) else None
            home = await _until(home_known, 10.0, "home position")
            origin = GeoOrigin(home.latitude_deg, home.longitude_deg, home.absolute_altitude_m)
            corners = [(8.0, 0.0), (8.0, 8.0), (0.0, 8.0)]
            items = [MissionItem(*origin.to_geodetic(n, e, 0.0)[:2], relative_altitude_m=3.0,
                                 speed_m_s=3.0, is_fly_through=False, acceptance_radius_m=1.0)
                     for n, e in corners]
            await mission.set_return_to_launch_after_mission(True)
            await mission.upload_mission(MissionPlan(items))
            await act.arm()
            await mission.start_mission()
            seen, near = [], []
            progress = mission.subscribe_mission_progress()
            while True:
                p = await asyncio.wait_for(progress.__anext__(), 60.0)
                seen.append((p.current, p.total))
                if 0 < p.current <= len(corners):         # item p.current - 1 was reached
                    n, e, _ = unit.vehicle.truth_position_ned()
                    near.append(math.dist((n, e), corners[p.current - 1]))
                if p.current == p.total:
                    break
            assert seen[-1] == (3, 3) and [c for c, _ in seen] == sorted(c for c, _ in seen)
            assert max(near) < 1.5                              # each corner flown to
            assert await mission.is_mission_finished()

            async def disarmed():
                return not await tel.armed()
            await _until(disarmed, 90.0, "RTL ends disarmed")
            n, e, _ = unit.vehicle.truth_position_ned()
            assert math.hypot(n, e) < 1.0 and unit.vehicle.dyn.height_agl_m() < 0.3


def test_mission_messages_jump_current_item_and_persistence(tmp_path):
    fleet = build_fleet(1, state_dir=tmp_path)
    ap = fleet.autopilots[0]
    c = LockstepClient.attach(fleet.sim, ap)
    _ready(c, ap)
    assert c.command(M.MAV_CMD_MISSION_START, 0).result == M.MAV_RESULT_DENIED   # no mission
    lat, lon, _ = ap.commander.global_position()
    o = GeoOrigin(lat, lon, 0.0)
    wp = [o.to_geodetic(5.0, 0.0, 0.0)[:2], o.to_geodetic(5.0, 5.0, 0.0)[:2]]
    items = [_item(0, M.MAV_CMD_NAV_TAKEOFF, alt=3.0),
             _item(1, M.MAV_CMD_DO_CHANGE_SPEED, p1=1, p2=2.0),
             _item(2, M.MAV_CMD_NAV_WAYPOINT, *wp[0], p1=1.0),
             _item(3, M.MAV_CMD_NAV_WAYPOINT, *wp[1]),
             _item(4, M.MAV_CMD_DO_JUMP, p1=2, p2=1),
             _item(5, M.MAV_CMD_NAV_LAND, 0.0, 0.0)]
    assert _upload(c, items) == M.MAV_MISSION_ACCEPTED
    assert c.wait_for("MISSION_CURRENT", 1.5, lambda m: m.total == 6).seq == 0
    assert c.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 9).result == M.MAV_RESULT_FAILED
    assert c.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 1, 0.5).result == M.MAV_RESULT_DENIED
    assert c.command(M.MAV_CMD_MISSION_START, 0).result == M.MAV_RESULT_ACCEPTED      # arms too
    assert ap.commander.armed and ap.commander.mode == Px4Mode.AUTO_MISSION
    reached, speeds, landed_at = [], [], None
    for _ in range(int(120 / 0.1)):
        for m in c.run(0.1):
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.append(m.seq)
        speeds.append(math.hypot(*fleet.units[0].vehicle.truth_velocity_ned()[:2]))
        if not ap.commander.armed:
            landed_at = fleet.clock.time_s
            break
    assert landed_at is not None                                  # landed and auto-disarmed
    # takeoff, speed, wp, wp, jump, wp, wp (jump taken once), jump (spent), land
    assert reached == [0, 1, 2, 3, 4, 2, 3, 4, 5], reached
    # DO_CHANGE_SPEED 2 m/s (MPC_XY_CRUISE is 5), flown on the jerk-limited trajectory
    assert 1.8 < max(speeds) < 3.0
    n, e, _ = fleet.units[0].vehicle.truth_position_ned()
    # the land item (lat/lon 0/0: here) lands where the vehicle is when the last waypoint is
    # accepted, inside its NAV_ACC_RAD of 2 m (PX4's mission_block acceptance)
    assert math.hypot(n - 5.0, e - 5.0) < ap.params["NAV_ACC_RAD"] + 0.3
    final = c.wait_for("MISSION_CURRENT", 1.5)
    assert final.mission_state == M.MISSION_STATE_COMPLETE
    fleet.close()
    again = build_fleet(1, state_dir=tmp_path)                    # dataman: the mission stays
    assert [it.command for it in again.autopilots[0].commander.navigator.mission.items] == \
        [it.command for it in items]
    again.close()
