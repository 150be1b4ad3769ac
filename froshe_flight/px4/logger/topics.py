"""The topics the logger records, under PX4's uORB topic and field names and types.

Each topic keeps PX4's field order (ULog formats list fields by size, largest first, as
PX4's message generator sorts them) but only the fields this flight stack computes: a
field PX4 fills from hardware we do not model (clipping counters, reset deltas, terrain) is
left out rather than logged as a made-up value. `build` returns the flat record, or None
when PX4 would not publish (no global position before the EKF origin).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from froshe_flight.px4.modes import NAV_STATE

NAN = math.nan


@dataclass(frozen=True)
class Topic:
    name: str
    fields: list[tuple[str, str]]
    rate: str                      # the fc.rates divider the topic is published at
    build: Callable
    # published only when `changed` differs from its last value, or `every_s` after the last
    # publication (PX4's commander publishes vehicle_status on change and at 2 Hz)
    changed: Callable | None = None
    every_s: float = 0.0


def _sensor_combined(ap):
    fc = ap.fc
    g, a = fc.gyro, fc.accel
    dt_us = int(round(fc._imu_dt * 1e6))
    t = ap.clock.time_us
    return (t, g[0], g[1], g[2], dt_us, 0, a[0], a[1], a[2], dt_us)


def _vehicle_attitude(ap):
    q, t = ap.fc.ekf.q, ap.clock.time_us
    return (t, t, q[0], q[1], q[2], q[3])


def _vehicle_local_position(ap):
    ekf, t = ap.fc.ekf, ap.clock.time_us
    p, v, st, o = ekf.p, ekf.v, ekf.status, ekf.origin
    lat, lon, alt = (o.lat_deg, o.lon_deg, o.alt_m) if o else (NAN, NAN, NAN)
    horizontal, vertical = st.gps_fusing, st.attitude_ok
    return (t, t, lat, lon, p[0], p[1], p[2], v[0], v[1], v[2], ekf.euler[2], alt,
            st.pos_horiz_std_m, st.pos_vert_std_m, st.vel_std_m_s, horizontal, vertical,
            horizontal, vertical, o is not None, o is not None)


def _vehicle_global_position(ap):
    gp = ap.commander.global_position()
    if gp is None:
        return None
    st, t = ap.fc.ekf.status, ap.clock.time_us
    return (t, t, gp[0], gp[1], gp[2], st.pos_horiz_std_m, st.pos_vert_std_m, st.gps_fusing, True)


def _vehicle_status(ap):
    c, t = ap.commander, ap.clock.time_us
    armed_us = int(c._armed_at * 1e6) if c.armed else 0
    return (t, armed_us, ap.sysid, 2 if c.armed else 1, NAV_STATE.get(c.mode, 0), c.failsafe,
            1, ap.compid, c.armable)


def _actuator_motors(ap):
    u = list(ap.fc.motor_commands)[:12]
    t = ap.clock.time_us
    return (t, t, *u, *([NAN] * (12 - len(u))), 0)


def _battery_status(ap):
    bat, p = ap.commander.battery, ap.params
    rem = bat.remaining
    warning = 3 if rem < p["BAT_EMERGEN_THR"] else 2 if rem < p["BAT_CRIT_THR"] else \
        1 if rem < p["BAT_LOW_THR"] else 0
    return (ap.clock.time_us, bat.voltage_v, bat.current_a, bat.consumed_mah, rem, True,
            int(p["BAT1_N_CELLS"]), warning)


def _estimator_status(ap):
    st, t = ap.fc.ekf.status, ap.clock.time_us
    return (t, t, st.pos_horiz_std_m, st.pos_vert_std_m, st.mag_test_ratio, st.vel_test_ratio,
            st.pos_test_ratio, st.hgt_test_ratio)


#: (field, (aid source, error-state row)) of EKF2's estimator_innovations that this EKF fuses
_INNOVATIONS = (("gps_v", 3), ("gps_v", 4), ("gps_v", 5), ("gps_p", 6), ("gps_p", 7),
                ("gps_h", 8), ("baro", 8), ("mag", 2))


def _estimator_innovations(ap):
    innov, t = ap.fc.ekf.innovations, ap.clock.time_us
    return (t, t, *(innov.get(k, NAN) for k in _INNOVATIONS))


def _trajectory_setpoint(ap):
    sp = ap.fc.setpoint
    return (ap.clock.time_us, *sp.position, *sp.velocity, *sp.acceleration, sp.yaw, sp.yaw_rate)


def _vehicle_attitude_setpoint(ap):
    fc = ap.fc
    q = fc.q_sp
    return (ap.clock.time_us, fc.yaw_rate_ff, q[0], q[1], q[2], q[3], 0.0, 0.0, -fc.thrust_sp)


TOPICS = {t.name: t for t in (
    Topic("sensor_combined", [("uint64_t", "timestamp"), ("float[3]", "gyro_rad"),
                              ("uint32_t", "gyro_integral_dt"),
                              ("int32_t", "accelerometer_timestamp_relative"),
                              ("float[3]", "accelerometer_m_s2"),
                              ("uint32_t", "accelerometer_integral_dt")], "imu", _sensor_combined),
    Topic("vehicle_attitude", [("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"),
                               ("float[4]", "q")], "ekf_propagate", _vehicle_attitude),
    Topic("vehicle_local_position",
          [("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"), ("double", "ref_lat"),
           ("double", "ref_lon"), ("float", "x"), ("float", "y"), ("float", "z"),
           ("float", "vx"), ("float", "vy"), ("float", "vz"), ("float", "heading"),
           ("float", "ref_alt"), ("float", "eph"), ("float", "epv"), ("float", "evh"),
           ("bool", "xy_valid"), ("bool", "z_valid"), ("bool", "v_xy_valid"),
           ("bool", "v_z_valid"), ("bool", "xy_global"), ("bool", "z_global")],
          "ekf_propagate", _vehicle_local_position),
    Topic("vehicle_global_position",
          [("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"), ("double", "lat"),
           ("double", "lon"), ("float", "alt"), ("float", "eph"), ("float", "epv"),
           ("bool", "lat_lon_valid"), ("bool", "alt_valid")],
          "ekf_propagate", _vehicle_global_position),
    Topic("vehicle_status",
          [("uint64_t", "timestamp"), ("uint64_t", "armed_time"), ("uint32_t", "system_id"),
           ("uint8_t", "arming_state"), ("uint8_t", "nav_state"), ("bool", "failsafe"),
           ("uint8_t", "vehicle_type"), ("uint8_t", "component_id"),
           ("bool", "pre_flight_checks_pass")], "position_control", _vehicle_status,
          changed=lambda ap: (ap.commander.armed, ap.commander.mode, ap.commander.failsafe),
          every_s=0.5),
    Topic("actuator_motors", [("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"),
                              ("float[12]", "control"), ("uint16_t", "reversible_flags")],
          "rate_control", _actuator_motors),
    Topic("battery_status",
          [("uint64_t", "timestamp"), ("float", "voltage_v"), ("float", "current_a"),
           ("float", "discharged_mah"), ("float", "remaining"), ("bool", "connected"),
           ("uint8_t", "cell_count"), ("uint8_t", "warning")], "position_control", _battery_status),
    Topic("estimator_status",
          [("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"),
           ("float", "pos_horiz_accuracy"), ("float", "pos_vert_accuracy"),
           ("float", "hdg_test_ratio"), ("float", "vel_test_ratio"), ("float", "pos_test_ratio"),
           ("float", "hgt_test_ratio")], "ekf_propagate", _estimator_status),
    Topic("estimator_innovations",
          [("uint64_t", "timestamp"), ("uint64_t", "timestamp_sample"), ("float[2]", "gps_hvel"),
           ("float", "gps_vvel"), ("float[2]", "gps_hpos"), ("float", "gps_vpos"),
           ("float", "baro_vpos"), ("float", "heading")], "ekf_propagate", _estimator_innovations),
    Topic("trajectory_setpoint",
          [("uint64_t", "timestamp"), ("float[3]", "position"), ("float[3]", "velocity"),
           ("float[3]", "acceleration"), ("float", "yaw"), ("float", "yawspeed")],
          "position_control", _trajectory_setpoint),
    Topic("vehicle_attitude_setpoint",
          [("uint64_t", "timestamp"), ("float", "yaw_sp_move_rate"), ("float[4]", "q_d"),
           ("float[3]", "thrust_body")], "position_control", _vehicle_attitude_setpoint),
)}
