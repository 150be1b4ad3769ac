"""Follow Target as PX4 flies it: the mode (4/8, nav_state 19) entered in flight and never
armed in, the vehicle FLW_TGT_DST from the target on the bearing FLW_TGT_FA from its course,
FLW_TGT_HT above home, facing it; stock MAVSDK's follow_me sets the FLW_TGT_* parameters,
starts, feeds the target and stops to Hold over UDP."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as M

from tests.test_autopilot_messages import _fleet, _ready, _takeoff

NAN = math.nan
FOLLOW_CUSTOM_MODE = (4 << 16) | (8 << 24)


def _target(ap, n, e, vn=0.0, ve=0.0):
    lat, lon, alt = ap.fc.ekf.origin.to_geodetic(n, e, ap.commander.home.ned[2])
    return M.MAVLink_follow_target_message(0, 1, int(round(lat * 1e7)), int(round(lon * 1e7)), alt,
                                           [vn, ve, 0.0], [NAN] * 3, [1, NAN, NAN, NAN],
                                           [NAN] * 3, [NAN] * 3, 0)


def _geometry(ap, n, e):
    p = ap.fc.ekf.p
    return (math.hypot(p[0] - n, p[1] - e), math.degrees(math.atan2(p[1] - e, p[0] - n)),
            ap.commander.home.ned[2] - p[2])


def test_follow_target_holds_distance_bearing_and_height(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    ap = fleet.autopilots[0]
    _ready(c, ap)
    # PX4 never arms in Follow Target (mode_req_prevent_arming): switch first, then arm
    assert c.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 8).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert c.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 3).result == M.MAV_RESULT_ACCEPTED
    _takeoff(c, ap)
    c.send(M.MAVLink_param_set_message(1, 1, b"FLW_TGT_DST", 5.0, M.MAV_PARAM_TYPE_REAL32))
    c.run(0.2)
    assert c.command(M.MAV_CMD_DO_SET_MODE, 129, 4, 8).result == M.MAV_RESULT_ACCEPTED
    assert c.wait_for("HEARTBEAT", 1.0, lambda m: m.custom_mode == FOLLOW_CUSTOM_MODE)
    # no target yet: it brakes and holds where it is
    start = tuple(ap.fc.ekf.p)
    c.run(3.0)
    assert math.dist(start, ap.fc.ekf.p) < 0.5
    # a still target 20 m north, 10 m east: course north, FA 180 puts the vehicle south of it
    for _ in range(30):
        c.send(_target(ap, 20.0, 10.0))
        c.run(1.0)
    distance, bearing, height = _geometry(ap, 20.0, 10.0)
    assert distance == pytest.approx(5.0, abs=0.3) and abs(abs(bearing) - 180.0) < 5.0
    assert height == pytest.approx(8.0, abs=0.3)                      # FLW_TGT_HT above home
    assert abs(math.degrees(ap.fc.ekf.euler[2])) < 5.0                # facing the target (north)
    # the target drives east at 2 m/s: the vehicle swings round behind it (west) and keeps up
    e = 10.0
    for _ in range(40):
        e += 2.0
        c.send(_target(ap, 20.0, e, 0.0, 2.0))
        c.run(1.0)
    ahead = e + 2.0 * 1.0                     # the estimate runs on 1 s past the last report
    distance, bearing, _ = _geometry(ap, 20.0, ahead)
    assert distance == pytest.approx(5.0, abs=0.6) and bearing == pytest.approx(-90.0, abs=8.0)
    assert ap.fc.ekf.v[1] == pytest.approx(2.0, abs=0.2)
    # reports stop: after 3 s the estimate stands still where it was; the vehicle stays in mode
    c.run(10.0)
    assert math.hypot(*ap.fc.ekf.v[:2]) < 0.3 and ap.commander.mode.value == (4, 8)


@pytest.mark.asyncio
async def test_stock_mavsdk_follow_me_sets_the_parameters_and_follows(tmp_path):
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.follow_me import Config, FollowMeAsync, TargetLocation
    from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

    from tests.sitl_harness import running_fleet
    from tests.test_mavsdk_client import _until, one_ready_system

    with running_fleet(1, speed_factor=1.0, state_dir=tmp_path) as fleet:
        ap = fleet.autopilots[0]
        async with one_ready_system() as system:
            tel, act, follow = TelemetryAsync(system), ActionAsync(system), FollowMeAsync(system)
            await act.arm()
            await follow.set_config(Config(8.0, 4.0, 0.02, Config.FollowAltitudeMode.TARGET_GPS,
                                           10.0, 90.0))
            assert (ap.params["FLW_TGT_DST"], ap.params["FLW_TGT_RS"], ap.params["FLW_TGT_ALT_M"],
                    ap.params["FLW_TGT_MAX_VEL"], ap.params["FLW_TGT_FA"]) == \
                pytest.approx((4.0, 0.02, 2, 10.0, 90.0))
            await act.takeoff()

            async def airborne():
                return (await tel.position()).relative_altitude_m > 2.0
            await _until(airborne, 30.0, "take-off")
            await follow.start()

            async def following():
                return await follow.is_active()
            await _until(following, 5.0, "follow_me active (FOLLOW_TARGET in the heartbeat)")
            home = await tel.home()
            # a still target 15 m north of home, 8 m above it (ALT_M 2: height above the target)
            lat = home.latitude_deg + 15.0 / 111_195.0
            target = TargetLocation(lat, home.longitude_deg, home.absolute_altitude_m + 8.0,
                                    0.0, 0.0, 0.0)
            await follow.set_target_location(target)

            async def in_place():
                n, e, d = (ap.fc.ekf.p[0], ap.fc.ekf.p[1], ap.fc.ekf.p[2])
                hn, he, hd = ap.commander.home.ned
                tn = hn + 15.0
                # FA 90 from the north course: 4 m east of the target, 16 m above home
                return math.hypot(n - tn, e - (he + 4.0)) < 0.5 and abs((hd - d) - 16.0) < 0.5
            await _until(in_place, 40.0, "4 m east of the target, 16 m up")
            await follow.stop()

            async def holding():
                return await tel.flight_mode() == FlightMode.HOLD
            await _until(holding, 5.0, "Hold after follow_me.stop()")
