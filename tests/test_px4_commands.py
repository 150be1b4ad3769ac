"""PX4 commands with their effect on the vehicle, the estimator and the commander: failure
injection as PX4 SITL does it (SYS_FAILURE_EN + MAV_CMD_INJECT_FAILURE), motor tests,
altitude changes and orbits."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as M

from froshe_flight.mavlink.client import LockstepClient
from froshe_flight.mavlink.parameters import encode
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.sitl import build_fleet
from tests.test_autopilot_messages import _ready, _takeoff

GPS, MOTOR, BATTERY = M.FAILURE_UNIT_SENSOR_GPS, M.FAILURE_UNIT_SYSTEM_MOTOR, M.FAILURE_UNIT_SYSTEM_BATTERY
OFF, STUCK, OK = M.FAILURE_TYPE_OFF, M.FAILURE_TYPE_STUCK, M.FAILURE_TYPE_OK


def _hover(tmp_path, airframe="x500", **params):
    fleet = build_fleet(1, state_dir=tmp_path, airframes=(airframe,))
    ap = fleet.autopilots[0]
    for name, value in params.items():
        ap.params.set(name, value)
    c = LockstepClient.attach(fleet.sim, ap)
    _takeoff(c, ap)
    return fleet, ap, c


def _inject(c, unit, ftype, instance=0):
    return c.command(M.MAV_CMD_INJECT_FAILURE, unit, ftype, instance).result


def test_injection_is_refused_unless_enabled_and_unknown_failures_are_unsupported(tmp_path):
    fleet, ap, c = _hover(tmp_path)
    assert _inject(c, GPS, OFF) == M.MAV_RESULT_DENIED              # SYS_FAILURE_EN = 0
    c.send(M.MAVLink_param_set_message(1, 1, b"SYS_FAILURE_EN", *encode(1, "int32")))
    c.run(0.2)
    assert _inject(c, M.FAILURE_UNIT_SENSOR_AIRSPEED, OFF) == M.MAV_RESULT_UNSUPPORTED
    assert _inject(c, GPS, M.FAILURE_TYPE_SLOW) == M.MAV_RESULT_UNSUPPORTED


def test_gps_off_stops_aiding_and_the_commander_lands(tmp_path):
    fleet, ap, c = _hover(tmp_path, SYS_FAILURE_EN=1)
    assert _inject(c, GPS, OFF) == M.MAV_RESULT_ACCEPTED
    got = c.run(2.0)
    assert not ap.fc.ekf.status.gps_fusing                         # estimator flags
    gps = [m for m in got if m.get_type() == "GPS_RAW_INT"]
    assert gps[-1].fix_type == M.GPS_FIX_TYPE_NO_FIX
    got = c.run(6.0)                                              # past EKF2_NOAID_TOUT (5 s)
    texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert "Failsafe: no position estimate, landing" in texts and ap.commander.mode == Px4Mode.AUTO_LAND
    c.run(15.0)
    assert fleet.units[0].vehicle.dyn.height_agl_m() < 0.3


def test_a_stuck_gps_feeds_the_estimator_nothing_and_the_position_failsafe_lands(tmp_path):
    """PX4 SITL's stuck GPS repeats its last fix, time stamp included; EKF2 takes only fixes
    newer than the last, so the filter dead-reckons (height held on the barometer) and after
    EKF2_NOAID_TOUT the position-loss failsafe lands where it is."""
    fleet, ap, c = _hover(tmp_path, SYS_FAILURE_EN=1)
    assert _inject(c, GPS, STUCK) == M.MAV_RESULT_ACCEPTED
    lat, lon, alt = ap.commander.global_position()
    north = lat + 8.0 / 111_320.0
    assert c.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, north, lon, alt).result == \
        M.MAV_RESULT_ACCEPTED
    vehicle, worst_height_error = fleet.units[0].vehicle, 0.0
    for _ in range(8):
        c.run(0.5)
        worst_height_error = max(worst_height_error, abs(vehicle.truth_position_ned()[2] - ap.fc.ekf.p[2]))
    assert ap.fc.ekf.status.rejected_gps == 0 and ap.fc.ekf.aiding_lost_us > 3_000_000
    assert worst_height_error < 0.3 and vehicle.dyn.height_agl_m() > 1.5
    got = c.run(4.0)                                            # EKF2_NOAID_TOUT 5 s passed
    assert "Failsafe: no position estimate, landing" in [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert ap.commander.mode == Px4Mode.AUTO_LAND


@pytest.mark.parametrize("airframe,mode,falls", [("x500", 0, True), ("f550", 1, False)])
def test_a_motor_off_brings_a_quad_down_and_a_hexarotor_flies_on(tmp_path, airframe, mode, falls):
    fleet, ap, c = _hover(tmp_path, airframe, SYS_FAILURE_EN=1, CA_FAILURE_MODE=mode)
    unit = fleet.units[0]
    start = unit.vehicle.truth_position_ned()
    assert _inject(c, MOTOR, OFF, 1) == M.MAV_RESULT_ACCEPTED
    lowest, drift = math.inf, 0.0
    for _ in range(40):
        c.run(0.25)
        lowest = min(lowest, unit.vehicle.dyn.height_agl_m())
        drift = max(drift, math.dist(unit.vehicle.truth_position_ned()[:2], start[:2]))
    assert unit.vehicle.dyn.motor_commands()[0] == 0.0
    if falls:
        assert lowest < 0.3
    else:
        assert lowest > 1.5 and drift < 2.0
        assert 0 not in [i for i, col in enumerate(ap.fc.allocator.mix[:, 3]) if abs(col) > 1e-9]


def test_battery_off_triggers_the_battery_failsafe(tmp_path):
    fleet, ap, c = _hover(tmp_path, SYS_FAILURE_EN=1, COM_LOW_BAT_ACT=3)
    assert _inject(c, BATTERY, OFF) == M.MAV_RESULT_ACCEPTED
    got = c.run(1.0)
    texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert any("Emergency battery" in t for t in texts)
    # PX4 holds for COM_FAIL_ACT_T (5 s) before the action, and says so
    assert "Failsafe activated: entering Hold for 5 seconds" in texts
    assert ap.commander.mode == Px4Mode.AUTO_LOITER and ap.commander.failsafe
    c.run(3.5)
    assert ap.commander.mode == Px4Mode.AUTO_LOITER                 # 4.5 s after: still holding
    c.run(0.7)
    assert ap.commander.mode == Px4Mode.AUTO_LAND                   # 5.2 s after: landing


def test_actuator_test_spins_one_motor_on_the_ground_only(tmp_path):
    fleet = build_fleet(1, state_dir=tmp_path)
    ap, unit = fleet.autopilots[0], fleet.units[0]
    c = LockstepClient.attach(fleet.sim, ap)
    _ready(c, ap)
    assert c.command(M.MAV_CMD_ACTUATOR_TEST, 0.3, 1.0, 0, 0, 103).result == M.MAV_RESULT_ACCEPTED
    c.run(0.5)
    motors = unit.vehicle.dyn.motor_commands()          # rad/s: 150 + 850 * 0.3, others stopped
    assert motors[2] == pytest.approx(405.0) and max(motors[:2] + motors[3:]) == 0.0
    c.run(1.0)
    assert max(unit.vehicle.dyn.motor_commands()) == 0.0            # timed out
    assert c.command(M.MAV_CMD_ACTUATOR_TEST, 0.3, 1.0, 0, 0, 150).result == M.MAV_RESULT_UNSUPPORTED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_ACTUATOR_TEST, 0.3, 1.0, 0, 0, 101).result == M.MAV_RESULT_DENIED


def test_change_altitude_holds_at_the_new_height(tmp_path):
    fleet, ap, c = _hover(tmp_path)
    home_alt = ap.commander.home.alt_m
    assert c.command(M.MAV_CMD_DO_CHANGE_ALTITUDE, home_alt + 5.0, M.MAV_FRAME_GLOBAL).result == \
        M.MAV_RESULT_ACCEPTED
    c.run(10.0)
    assert ap.commander.mode == Px4Mode.AUTO_LOITER
    assert fleet.units[0].vehicle.dyn.height_agl_m() == pytest.approx(5.0, abs=0.3)


@pytest.mark.parametrize("radius", [5.0, -5.0])
def test_orbit_circles_the_centre_at_the_commanded_radius_and_speed(tmp_path, radius):
    """DO_ORBIT as PX4's FlightTaskOrbit: approach the circle, then go round it at the
    commanded speed (clockwise for a positive radius), nose to the centre."""
    fleet, ap, c = _hover(tmp_path)
    unit = fleet.units[0]
    lat, lon, alt = ap.commander.global_position()
    centre = unit.vehicle.truth_position_ned()[:2]
    assert c.command(M.MAV_CMD_DO_ORBIT, radius, 2.0, 0, 0, lat, lon, math.nan).result == \
        M.MAV_RESULT_ACCEPTED
    c.run(8.0)                                                     # approach and settle
    hb = c.wait_for("HEARTBEAT", 1.5)
    assert hb.custom_mode == Px4Mode.ORBIT.custom_mode
    dists, angles, yaw_err = [], [], []
    for _ in range(40):
        c.run(0.25)
        n, e, _ = unit.vehicle.truth_position_ned()
        dn, de = n - centre[0], e - centre[1]
        dists.append(math.hypot(dn, de))
        angles.append(math.atan2(de, dn))
        yaw_err.append(abs(math.remainder(unit.vehicle.truth_euler()[2] - math.atan2(-de, -dn), 2 * math.pi)))
    assert max(abs(d - abs(radius)) for d in dists) < 0.6
    swept = sum(math.remainder(b - a, 2 * math.pi) for a, b in zip(angles, angles[1:]))
    assert math.copysign(1, swept) == math.copysign(1, radius)     # + clockwise seen from above
    assert abs(swept) / 9.75 == pytest.approx(2.0 / 5.0, rel=0.15)  # v / r in rad/s
    assert max(yaw_err) < math.radians(15)


def test_arming_is_refused_outside_the_geofence_and_without_a_gcs_when_dll_is_set(tmp_path):
    from froshe_flight.px4.geofence import FenceShape
    fleet = build_fleet(1, state_dir=tmp_path)
    ap = fleet.autopilots[0]
    c = LockstepClient.attach(fleet.sim, ap)
    _ready(c, ap)
    c.send(M.MAVLink_param_set_message(1, 1, b"GF_ACTION", *encode(2, "int32")))
    c.run(0.2)
    # a fence the vehicle stands outside (an upload drops shapes excluding home, so set it here)
    ap.commander.geofence.shapes = [FenceShape(True, polygon_ned=[(40.0, 40.0), (40.0, 60.0),
                                                                   (60.0, 60.0), (60.0, 40.0)])]
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert ap.commander.arming_failure() == "Arming denied: vehicle outside geofence"
    ap.commander.geofence.shapes = []
    c.send(M.MAVLink_param_set_message(1, 1, b"NAV_DLL_ACT", *encode(3, "int32")))
    c.run(0.2)
    assert ap.commander.arming_failure() == "Arming denied: no connection to the ground control station"
    c.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    c.run(0.2)
    assert ap.commander.arming_failure() is None
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED


def test_data_link_loss_fires_nav_dll_act(tmp_path):
    fleet, ap, c = _hover(tmp_path, COM_DL_LOSS_T=5)
    ap.params.set("NAV_DLL_ACT", 3)                                 # enabled once airborne
    for _ in range(3):
        c.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        c.run(1.0)
    assert ap.commander.mode == Px4Mode.AUTO_LOITER                 # heartbeats flowing
    got = c.run(6.0)                                                # silence > COM_DL_LOSS_T
    texts = [m.text for m in got if m.get_type() == "STATUSTEXT"]
    assert "Failsafe: ground station connection lost" in texts
    assert ap.commander.mode == Px4Mode.AUTO_LOITER                 # COM_FAIL_ACT_T Hold first
    c.run(5.0)
    assert ap.commander.mode == Px4Mode.AUTO_LAND                   # NAV_DLL_ACT 3: Land


def test_failsafe_delay_is_left_by_a_mode_switch_and_can_be_zero(tmp_path):
    """During the COM_FAIL_ACT_T Hold a user's mode switch takes over (the delayed Land never
    comes); with COM_FAIL_ACT_T 0 the action is immediate."""
    fleet, ap, c = _hover(tmp_path, COM_DL_LOSS_T=5)
    ap.params.set("NAV_DLL_ACT", 3)
    c.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    c.run(6.0)
    assert ap.commander.mode == Px4Mode.AUTO_LOITER and ap.commander.failsafe
    assert c.command(M.MAV_CMD_DO_SET_MODE, 1, 4, 5).result == M.MAV_RESULT_ACCEPTED   # Return, by the user
    c.run(8.0)
    assert ap.commander.mode == Px4Mode.AUTO_RTL and not ap.commander.failsafe
    fleet, ap, c = _hover(tmp_path / "b", COM_DL_LOSS_T=5, COM_FAIL_ACT_T=0.0)
    ap.params.set("NAV_DLL_ACT", 3)
    c.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
    c.run(6.0)
    assert ap.commander.mode == Px4Mode.AUTO_LAND


def test_a_reposition_during_the_takeoff_is_flown_and_one_while_disarmed_only_switches_to_hold(tmp_path):
    """PX4's commander answers DO_REPOSITION by switching to Hold: disarmed it is accepted
    and nothing moves; armed it is flown even while the take-off is still on the ground (as
    MAVSDK-Python's goto.py sends it one second after `takeoff`)."""
    from tests.test_autopilot_messages import _fleet, _ready

    fleet, (c,) = _fleet(tmp_path)
    ap = fleet.autopilots[0]
    _ready(c, ap)
    lat, lon, alt = ap.commander.global_position()
    goto = M.MAVLink_command_int_message(1, 1, M.MAV_FRAME_GLOBAL, M.MAV_CMD_DO_REPOSITION, 0, 0, -1,
                                         M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, 0,
                                         int(round((lat + 1e-4) * 1e7)), int(round(lon * 1e7)), alt + 20.0)
    c.send(goto)
    assert [m.result for m in c.run(0.3) if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED]
    assert ap.commander.mode == Px4Mode.AUTO_LOITER and not ap.commander.armed
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7).result == M.MAV_RESULT_ACCEPTED
    c.run(1.0)
    assert ap.commander.landed                                  # still on the ground
    c.send(goto)
    assert [m.result for m in c.run(0.3) if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED]
    c.run(20.0)
    home = ap.commander.home
    assert home.ned[2] - ap.fc.ekf.p[2] == pytest.approx(20.0, abs=0.3)
    assert ap.fc.ekf.p[0] - home.ned[0] == pytest.approx(11.1, abs=0.3)   # 1e-4 deg north
