"""Telemetry streams on each link kind at PX4's default rates (configure_streams_to_default),
counted on the wire, and what their fields say."""
from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as M

from froshe_flight.mavlink.client import LockstepClient
from froshe_flight.mavlink.link import LinkKind
from froshe_flight.sitl import build_fleet
from tests.test_autopilot_messages import _takeoff

# PX4 v1.15+ mavlink_main.cpp, Hz: (NORMAL, ONBOARD); 0 = not streamed on that link kind
PX4_RATES = {"HIGHRES_IMU": (0, 50), "ODOMETRY": (0, 30), "TIMESYNC": (0, 10),
             "SYSTEM_TIME": (0, 1), "ATTITUDE_TARGET": (2, 10), "SERVO_OUTPUT_RAW": (1, 10),
             "NAV_CONTROLLER_OUTPUT": (1, 10), "SCALED_PRESSURE": (1, 1), "VIBRATION": (0.1, 0.5),
             "POSITION_TARGET_GLOBAL_INT": (1, 10), "POSITION_TARGET_LOCAL_NED": (1.5, 10),
             "ESTIMATOR_STATUS": (0.5, 1), "EXTENDED_SYS_STATE": (1, 5), "HEARTBEAT": (1, 1),
             # development dialect (px4_sitl_default): the monitor flows once the selectable
             # modes have changed (here: position modes once the estimate converged)
             "CURRENT_MODE": (0.5, 0.5), "AVAILABLE_MODES_MONITOR": (0.3, 0.3)}


@pytest.fixture(scope="module")
def hovering_counts(tmp_path_factory):
    fleet = build_fleet(1, state_dir=tmp_path_factory.mktemp("streams"))
    ap = fleet.autopilots[0]
    onboard = LockstepClient.attach(fleet.sim, ap)
    gcs = LockstepClient.attach(fleet.sim, ap, LinkKind.NORMAL)
    _takeoff(onboard, ap)
    gcs.poll()
    window = 20.0
    got = {LinkKind.NORMAL: [], LinkKind.ONBOARD: []}
    for _ in range(fleet.clock.ticks(window)):
        fleet.sim.step()
        got[LinkKind.ONBOARD] += onboard.poll()
        got[LinkKind.NORMAL] += gcs.poll()
    return fleet, ap, got, window


@pytest.mark.parametrize("name", sorted(PX4_RATES))
@pytest.mark.parametrize("kind", [LinkKind.NORMAL, LinkKind.ONBOARD])
def test_stream_rates_within_ten_percent_of_px4(hovering_counts, name, kind):
    fleet, ap, got, window = hovering_counts
    n = sum(m.get_type() == name for m in got[kind])
    hz = PX4_RATES[name][kind == LinkKind.ONBOARD]
    expected = hz * window
    if expected == 0:
        assert n == 0
    else:
        assert abs(n - expected) <= max(0.1 * expected, 1), (name, kind, n, expected)


def test_stream_contents_describe_the_hover(hovering_counts):
    fleet, ap, got, _ = hovering_counts
    last = {m.get_type(): m for m in got[LinkKind.ONBOARD]}
    imu = last["HIGHRES_IMU"]
    assert abs(imu.zacc + 9.81) < 0.5 and abs(imu.abs_pressure - 1013.25 * (1 - 2.25577e-5 * 490) ** 5.25588) < 2
    odo = last["ODOMETRY"]
    truth = fleet.units[0].vehicle.truth_position_ned()
    assert math.dist((odo.x, odo.y, odo.z), truth) < 0.5 and odo.child_frame_id == M.MAV_FRAME_BODY_FRD
    servo = last["SERVO_OUTPUT_RAW"]
    pwm = [servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw]
    assert all(1500 < p < 1950 for p in pwm)                      # hover thrust of an X500
    assert last["ATTITUDE_TARGET"].thrust == pytest.approx(ap.fc.thrust_sp, abs=0.05)
    assert last["SYSTEM_TIME"].time_boot_ms == pytest.approx(fleet.clock.time_us / 1000, abs=1100)
    assert last["TIMESYNC"].tc1 == 0 and last["TIMESYNC"].ts1 > 0
    assert 0 < last["VIBRATION"].vibration_z < 1.0
    est = last["ESTIMATOR_STATUS"]        # EKF2's innovation test ratios, inside their gates
    assert 0 < est.pos_horiz_ratio < 1 and 0 < est.vel_ratio < 1 and 0 < est.pos_vert_ratio < 1
