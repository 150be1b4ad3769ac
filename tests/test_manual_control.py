"""MANUAL_CONTROL flown as PX4's manual modes fly it: stock MAVSDK in POSCTL, pymavlink in
ALTCTL and STABILIZED, and the manual-control-loss failsafe (COM_RC_LOSS_T -> NAV_RCL_ACT)."""
from __future__ import annotations

import asyncio
import math

import pytest
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync
from pymavlink.dialects.v20 import common as M

from froshe_flight.mavlink.client import LockstepClient
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.sitl import build_fleet
from tests.sitl_harness import running_fleet
from tests.test_autopilot_messages import _set_mode, _takeoff
from tests.test_mavsdk_client import _until, one_ready_system


@pytest.mark.asyncio
async def test_mavsdk_position_control_moves_with_the_stick_and_fails_safe_on_loss(tmp_path):
    with running_fleet(1, speed_factor=2.0, state_dir=tmp_path) as fleet:
        unit = fleet.units[0]
        async with one_ready_system() as system:
            tel, act, man = TelemetryAsync(system), ActionAsync(system), ManualControlAsync(system)
            await act.arm()
            await act.takeoff()

            async def holding():
                return await tel.flight_mode() == FlightMode.HOLD and unit.vehicle.dyn.height_agl_m() > 2.0
            await _until(holding, 30.0, "hold after takeoff")
            for _ in range(10):
                await man.set_manual_control_input(0.0, 0.0, 0.5, 0.0)
                await asyncio.sleep(0.05)
            await man.start_position_control()
            start = unit.vehicle.truth_position_ned()
            for _ in range(40):                                   # 2 s wall = 4 s sim, stick forward
                await man.set_manual_control_input(0.5, 0.0, 0.5, 0.0)
                await asyncio.sleep(0.05)
            moved = unit.vehicle.truth_position_ned()
            assert moved[0] - start[0] > 6.0 and abs(moved[1] - start[1]) < 1.5   # north: heading 0
            for _ in range(60):                                   # centred: brake and hold
                await man.set_manual_control_input(0.0, 0.0, 0.5, 0.0)
                await asyncio.sleep(0.05)
            held = unit.vehicle.truth_position_ned()
            await asyncio.sleep(1.0)                              # 2 s sim without input
            assert await tel.flight_mode() == FlightMode.HOLD     # COM_FAIL_ACT_T: Hold 5 s first
            lost_at = unit.autopilot.commander.now

            async def returning():
                return await tel.flight_mode() == FlightMode.RETURN_TO_LAUNCH   # NAV_RCL_ACT 2
            await _until(returning, 20.0, "return after the failsafe delay")
            ap_time_s = unit.autopilot.commander.now
            assert 3.0 < ap_time_s - lost_at < 5.5
            assert abs(held[2] - start[2]) < 0.5


def _stick(c, x=0, y=0, z=500, r=0, seconds=1.0):
    for _ in range(int(seconds * 20)):
        c.send(M.MAVLink_manual_control_message(1, x, y, z, r, 0))
        c.run(0.05)


@pytest.mark.parametrize("mode", [Px4Mode.ALTCTL, Px4Mode.STABILIZED])
def test_tilt_sticks_fly_and_the_height_holds_in_altitude_mode(tmp_path, mode):
    fleet = build_fleet(1, state_dir=tmp_path)
    ap, unit = fleet.autopilots[0], fleet.units[0]
    c = LockstepClient.attach(fleet.sim, ap)
    assert _set_mode(c, mode) == M.MAV_RESULT_ACCEPTED              # disarmed: accepted
    c.run(1.0)
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert _set_mode(c, Px4Mode.AUTO_LOITER) == M.MAV_RESULT_ACCEPTED
    _takeoff(c, ap)
    _stick(c, seconds=1.0)
    assert _set_mode(c, mode) == M.MAV_RESULT_ACCEPTED
    h0 = unit.vehicle.dyn.height_agl_m()
    start = unit.vehicle.truth_position_ned()
    _stick(c, y=300, z=500, seconds=3.0)        # roll right; mid throttle = hover thrust (PX4)
    end = unit.vehicle.truth_position_ned()
    assert end[1] - start[1] > 3.0                                  # drifted east
    roll = unit.vehicle.truth_euler()[0]
    assert math.degrees(roll) == pytest.approx(0.3 * ap.params["MPC_MAN_TILT_MAX"], abs=3.0)
    if mode == Px4Mode.ALTCTL:
        assert abs(unit.vehicle.dyn.height_agl_m() - h0) < 0.6      # height held under tilt
    _stick(c, z=900 if mode == Px4Mode.ALTCTL else 700, seconds=2.0)
    assert unit.vehicle.dyn.height_agl_m() > h0 + 1.0               # throttle up climbs
