"""The emulated PX4 at the message level (pymavlink encoding, lockstep on the sim clock)."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as M

from froshe_flight.mavlink.client import LockstepClient
from froshe_flight.mavlink.parameters import encode
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.sitl import build_fleet

NAN = math.nan
OFFBOARD, HOLD = Px4Mode.OFFBOARD, Px4Mode.AUTO_LOITER


def _fleet(tmp_path, n=1):
    fleet = build_fleet(n, state_dir=tmp_path)
    clients = [LockstepClient.attach(fleet.sim, ap) for ap in fleet.autopilots]
    return fleet, clients


def _ready(client, ap):
    assert client.wait_for("SYS_STATUS", 40.0,
                           lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)


def _takeoff(client, ap):
    _ready(client, ap)
    assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert client.command(M.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7).result == M.MAV_RESULT_ACCEPTED
    assert client.wait_for("HEARTBEAT", 20.0, lambda m: m.custom_mode == HOLD.custom_mode and
                           ap.commander.height_above_home() > 2.3)


def _stream_setpoint(client, ap, seconds, n, e, d):
    msgs = []
    for _ in range(int(seconds * 20)):
        client.send(M.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x9F8, n, e, d, 0, 0, 0, 0, 0, 0, 0.0, 0))
        msgs += client.run(0.05)
    return msgs


def _set_mode(client, mode):
    return client.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                          mode.main, mode.sub).result


def test_identity_heartbeat_and_capabilities(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    hb = c.wait_for("HEARTBEAT", 2.0)
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert (hb.type, hb.autopilot) == (M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4)
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.custom_mode == 50593792 and hb.system_status == M.MAV_STATE_STANDBY
    ack = c.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    c.inbox.clear()
    c.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                          M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
    av = c.wait_for("AUTOPILOT_VERSION", 0.5)
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert av.capabilities & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    _ready(c, fleet.autopilots[0])
    assert c.wait_for("HOME_POSITION", 3.0) and c.wait_for("GPS_GLOBAL_ORIGIN", 2.0)


def test_refusals_get_px4_acks(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    c.run(2.0)
    # PX4 (UserModeIntention): takeoff and any mode are accepted while disarmed; whether
    # the vehicle can fly them is an arming check. Termination while disarmed is DENIED.
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7).result == M.MAV_RESULT_ACCEPTED
    assert _set_mode(c, OFFBOARD) == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1).result == M.MAV_RESULT_DENIED
    assert c.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 0).result == M.MAV_RESULT_DENIED
    assert c.command(31999).result == M.MAV_RESULT_UNSUPPORTED
    # arming before the GPS is usable (EKF2_REQ_GPS_H not yet elapsed)
    ack = c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert _set_mode(c, HOLD) == M.MAV_RESULT_ACCEPTED
    _ready(c, fleet.autopilots[0])
    assert _set_mode(c, OFFBOARD) == M.MAV_RESULT_ACCEPTED
    c.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    got = c.run(0.3)                                           # OFFBOARD with no setpoints
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_TEMPORARILY_REJECTED]
    assert "Arming denied: offboard signal lost" in [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert _set_mode(c, HOLD) == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, NAN).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    n0, e0, _ = fleet.units[0].vehicle.truth_position_ned()
    assert c.wait_for("HEARTBEAT", 20.0, lambda m: m.custom_mode == HOLD.custom_mode)
    n, e, _ = fleet.units[0].vehicle.truth_position_ned()      # lat/lon 0: took off where it stood
    # Hold follows once within NAV_MC_ALT_RAD (0.8 m) of MIS_TAKEOFF_ALT (2.5 m), as PX4's
    # take-off: the jerk-limited climb is still braking into its last metre there
    params = fleet.autopilots[0].params
    assert math.hypot(n - n0, e - e0) < 0.3 and fleet.units[0].vehicle.dyn.height_agl_m() > \
        params["MIS_TAKEOFF_ALT"] - params["NAV_MC_ALT_RAD"]
    c.run(4.0)                                                  # and holds the take-off height
    assert abs(fleet.units[0].vehicle.dyn.height_agl_m() - params["MIS_TAKEOFF_ALT"]) < 0.3


def test_arm_refused_without_gps_fix(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    _ready(c, fleet.autopilots[0])
    c.send(M.MAVLink_param_set_message(1, 1, b"COM_ARM_WO_GPS", *encode(0, "int32")))  # deny
    c.send(M.MAVLink_param_set_message(1, 1, b"SIM_GPS_BLOCK", *encode(1, "int32")))
    c.run(2.0)
    msgs = []
    ack = c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    msgs += c.run(0.2)
    assert ack.result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert any(m.get_type() == "STATUSTEXT" and "GPS" in m.text for m in msgs)
    gps = c.wait_for("GPS_RAW_INT", 1.0)
    assert gps.fix_type == M.GPS_FIX_TYPE_NO_FIX


def test_every_command_is_acked_within_half_a_second(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    _ready(c, fleet.autopilots[0])
    for cmd, params in ((M.MAV_CMD_SET_MESSAGE_INTERVAL, (M.MAVLINK_MSG_ID_ATTITUDE, 100000)),
                        (M.MAV_CMD_DO_CHANGE_SPEED, (1, 2.0)), (M.MAV_CMD_DO_SET_HOME, (1,)),
                        (M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_HOME_POSITION,)),
                        (M.MAV_CMD_NAV_LAND, ()), (M.MAV_CMD_DO_ORBIT, ()), (42424, ()),
                        (M.MAV_CMD_COMPONENT_ARM_DISARM, (0,))):
        t0 = fleet.clock.time_s
        ack = c.command(cmd, *params)
        assert ack is not None, cmd
        assert fleet.clock.time_s - t0 <= 0.5


def test_set_message_interval_is_honoured(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    c.run(1.0)
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE,
                     100_000).result == M.MAV_RESULT_ACCEPTED
    got = c.run(4.0)
    n = sum(1 for m in got if m.get_type() == "ATTITUDE")
    assert 38 <= n <= 42
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1).result == 0
    assert not any(m.get_type() == "ATTITUDE" for m in c.run(1.0))
    assert c.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, -1).result == \
        M.MAV_RESULT_FAILED                                   # PX4: not negotiable
    assert sum(m.get_type() == "HEARTBEAT" for m in c.run(2.0)) == 2


def test_offboard_loss_triggers_failsafe_within_timeout(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    ap = fleet.autopilots[0]
    _takeoff(c, ap)
    p = ap.fc.ekf.p
    _stream_setpoint(c, ap, 1.5, p[0], p[1], p[2])
    assert _set_mode(c, OFFBOARD) == M.MAV_RESULT_ACCEPTED
    _stream_setpoint(c, ap, 2.0, p[0] + 2.0, p[1], p[2])
    assert ap.commander.mode == OFFBOARD
    t_stop = fleet.clock.time_s
    hb = c.wait_for("HEARTBEAT", 3.0, lambda m: m.custom_mode != OFFBOARD.custom_mode)
    assert hb.custom_mode == HOLD.custom_mode             # COM_OBL_RC_ACT 0 without RC: Hold
    assert hb.system_status == M.MAV_STATE_CRITICAL
    assert fleet.clock.time_s - t_stop <= ap.params["COM_OF_LOSS_T"] + 0.5 + 1.0   # + 1 Hz heartbeat
    assert ap.commander.mode == HOLD


def _fence_items(origin, polygon_ne, radius_circle=None, exclusion=False):
    cmd = (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION if exclusion
           else M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION)
    items = []
    for k, (n, e) in enumerate(polygon_ne):
        lat, lon, _ = origin.to_geodetic(n, e, 0.0)
        items.append((cmd, len(polygon_ne), int(round(lat * 1e7)), int(round(lon * 1e7))))
    if radius_circle:
        lat, lon, _ = origin.to_geodetic(0.0, 0.0, 0.0)
        items.append((M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, radius_circle,
                      int(round(lat * 1e7)), int(round(lon * 1e7))))
    return items


def _upload_fence(c, items):
    c.send(M.MAVLink_mission_count_message(1, 1, len(items), M.MAV_MISSION_TYPE_FENCE))
    for _ in items:
        req = c.wait_for("MISSION_REQUEST_INT", 1.0)
        cmd, p1, x, y = items[req.seq]
        c.send(M.MAVLink_mission_item_int_message(1, 1, req.seq, M.MAV_FRAME_GLOBAL_INT, cmd,
                                                  int(req.seq == 0), 1, p1, 0, 0, 0, x, y, 0,
                                                  M.MAV_MISSION_TYPE_FENCE))
    return c.wait_for("MISSION_ACK", 1.0)


def test_fence_round_trip_refusal_and_breach_action(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    ap = fleet.autopilots[0]
    _ready(c, ap)
    origin = ap.fc.ekf.origin
    square = [(-10.0, -10.0), (-10.0, 10.0), (10.0, 10.0), (10.0, -10.0)]
    # PX4 (Geofence::_updateFence) accepts the upload and drops each shape that excludes home
    c.inbox.clear()
    ack = _upload_fence(c, _fence_items(origin, [(n + 30, e) for n, e in square]))
    assert ack.type == M.MAV_MISSION_ACCEPTED and ap.commander.geofence.shapes == []
    assert any(m.get_type() == "STATUSTEXT" and "doesn't contain Home" in m.text
               and m.severity == M.MAV_SEVERITY_CRITICAL for m in c.run(0.3))
    ack = _upload_fence(c, _fence_items(origin, square, radius_circle=0.0))
    assert ack.type == M.MAV_MISSION_ACCEPTED and len(ap.commander.geofence.shapes) == 1
    items = _fence_items(origin, square, radius_circle=25.0)
    assert _upload_fence(c, items).type == M.MAV_MISSION_ACCEPTED
    c.send(M.MAVLink_mission_request_list_message(1, 1, M.MAV_MISSION_TYPE_FENCE))
    count = c.wait_for("MISSION_COUNT", 1.0)
    assert count.count == len(items)
    down = []
    for seq in range(count.count):
        c.send(M.MAVLink_mission_request_int_message(1, 1, seq, M.MAV_MISSION_TYPE_FENCE))
        it = c.wait_for("MISSION_ITEM_INT", 1.0)
        down.append((it.command, it.param1, it.x, it.y))
    assert down == items
    # fly out of the polygon in OFFBOARD: GF_ACTION 2 (Hold) fires with a CRITICAL text
    _takeoff(c, ap)
    p = ap.fc.ekf.p
    _stream_setpoint(c, ap, 1.0, p[0], p[1], p[2])
    assert _set_mode(c, OFFBOARD) == M.MAV_RESULT_ACCEPTED
    msgs = _stream_setpoint(c, ap, 12.0, 16.0, 0.0, p[2])
    texts = [m for m in msgs if m.get_type() == "STATUSTEXT" and "Geofence" in m.text]
    assert texts and texts[0].severity == M.MAV_SEVERITY_CRITICAL
    assert ap.commander.mode == HOLD
    assert fleet.units[0].vehicle.truth_position_ned()[0] < 13.0         # stopped near the boundary


def test_param_set_persists_across_restart(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    c.send(M.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 3.5, M.MAV_PARAM_TYPE_REAL32))
    v = c.wait_for("PARAM_VALUE", 0.5)
    assert v.param_id == "MIS_TAKEOFF_ALT" and v.param_value == pytest.approx(3.5)
    c.send(M.MAVLink_param_set_message(1, 1, b"MPC_XY_VEL_MAX", 99.0, M.MAV_PARAM_TYPE_REAL32))
    v = c.wait_for("PARAM_VALUE", 0.5)
    assert v.param_value == 12.0                           # out of range: unchanged, echoed
    fleet.close()
    fleet2, (c2,) = _fleet(tmp_path)
    c2.send(M.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1))
    v = c2.wait_for("PARAM_VALUE", 0.5)
    assert v.param_value == pytest.approx(3.5)
    c2.send(M.MAVLink_param_request_list_message(1, 1))
    values = c2.run(0.1)
    assert sum(m.get_type() == "PARAM_VALUE" for m in values) == len(fleet2.autopilots[0].params)


def test_mixed_fleet_reports_each_airframe_type(tmp_path):
    fleet = build_fleet(3, airframes=("x500", "f550", "f550"), state_dir=tmp_path)
    clients = [LockstepClient.attach(fleet.sim, ap) for ap in fleet.autopilots]
    types = [c.wait_for("HEARTBEAT", 2.0).type for c in clients]
    assert types == [M.MAV_TYPE_QUADROTOR, M.MAV_TYPE_HEXAROTOR, M.MAV_TYPE_HEXAROTOR]
    hover = [ap.params["MPC_THR_HOVER"] for ap in fleet.autopilots]
    assert hover == [0.60, 0.66, 0.66]
    assert [c.wait_for("HEARTBEAT", 2.0).get_srcSystem() for c in clients] == [1, 2, 3]


def test_takeoff_ends_within_nav_mc_alt_rad_and_hold_keeps_its_setpoint(tmp_path):
    """PX4: the take-off item is reached within NAV_MC_ALT_RAD of its altitude (a wider
    radius hands over to Hold sooner); Hold keeps the take-off setpoint, so the vehicle
    ends where it was sent either way."""
    switched = {}
    for alt_rad in (0.2, 1.0):
        fleet, (c,) = _fleet(tmp_path / str(alt_rad))
        ap = fleet.autopilots[0]
        ap.params.set("NAV_MC_ALT_RAD", alt_rad)
        _ready(c, ap)
        assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        assert c.command(M.MAV_CMD_NAV_TAKEOFF, *[NAN] * 7).result == M.MAV_RESULT_ACCEPTED
        t0 = fleet.clock.time_s
        while ap.commander.mode != Px4Mode.AUTO_LOITER and fleet.clock.time_s < t0 + 20:
            fleet.sim.step()
        h = ap.commander.height_above_home()
        switched[alt_rad] = fleet.clock.time_s - t0
        assert ap.commander.mode == Px4Mode.AUTO_LOITER and abs(2.5 - h) < alt_rad
        c.run(6.0)
        assert ap.commander.height_above_home() == pytest.approx(2.5, abs=0.1)
        fleet.close()
    assert switched[1.0] < switched[0.2]
