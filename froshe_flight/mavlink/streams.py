"""Telemetry messages of the emulated PX4 and their default rates per link kind.

Every figure comes from the EKF estimate and the commander, never from truth; every stamp
from the simulation clock. Rates: PX4 `Mavlink::configure_streams_to_default` (NORMAL with
the SITL GCS overrides of px4-rc.mavlink, ONBOARD), in Hz.
"""
from __future__ import annotations

import math

from froshe_flight.mavlink.dialect import mavlink

from froshe_flight.frames import euler_from_quat, quat_to_dcm, rotate_transposed
from froshe_flight.mavlink.link import EPOCH_BASE_US, LinkKind
from froshe_flight.px4.modes import MODE_NAMES, NAV_STATE, STANDARD_MODE, Px4Mode, base_mode

M = mavlink
UINT16_MAX = 65535


def _fit(x: float, lo: int, hi: int) -> int:
    """An integer field's value, held inside what the field can carry (a 16-cell pack's
    67.2 V does not fit SYS_STATUS's uint16 mV: it is sent as the largest it can say)."""
    return lo if not x > lo else hi if x > hi else int(x)


SENSORS_PRESENT = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                   | M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                   | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                   | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                   | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                   | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_BATTERY)


def _boot_ms(ap) -> int:
    return (ap.clock.time_us // 1000) & 0xFFFFFFFF


def heartbeat(ap):
    c = ap.commander
    status = (M.MAV_STATE_CRITICAL if c.failsafe else
              M.MAV_STATE_ACTIVE if c.armed else M.MAV_STATE_STANDBY)
    return M.MAVLink_heartbeat_message(ap.mav_type, M.MAV_AUTOPILOT_PX4,
                                       base_mode(c.mode, c.armed), c.mode.custom_mode, status, 3)


def sys_status(ap):
    c, st = ap.commander, ap.fc.ekf.status
    health = SENSORS_PRESENT
    if not st.gps_checks_ok:
        health &= ~M.MAV_SYS_STATUS_SENSOR_GPS
    if not st.attitude_ok:
        health &= ~M.MAV_SYS_STATUS_AHRS
    if c.armable:
        health |= M.MAV_SYS_STATUS_PREARM_CHECK
    fence = M.MAV_SYS_STATUS_GEOFENCE
    fenced = bool(c.geofence.shapes) or ap.params["GF_MAX_HOR_DIST"] > 0 or \
        ap.params["GF_MAX_VER_DIST"] > 0
    if not c.geofence.breached:
        health |= fence
    bat = c.battery
    errors = sum(l.rx_bad for l in ap.links) & 0xFFFF
    present = SENSORS_PRESENT | M.MAV_SYS_STATUS_PREARM_CHECK | (fence if fenced else 0)
    return M.MAVLink_sys_status_message(
        present, SENSORS_PRESENT | (fence if fenced else 0), health, 250,
        _fit(bat.voltage_v * 1000, 0, UINT16_MAX - 1), _fit(bat.current_a * 100, -1, 32767),
        int(round(bat.remaining * 100)), 0, errors, 0, 0, 0, 0)


def extended_sys_state(ap):
    return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED,
                                                int(ap.commander.landed_state))


def _rates(ap):
    g, bg = ap.fc.gyro, ap.fc.ekf.bg
    return g[0] - bg[0], g[1] - bg[1], g[2] - bg[2]


def attitude(ap):
    r, p, y = ap.fc.ekf.euler
    return M.MAVLink_attitude_message(_boot_ms(ap), r, p, y, *_rates(ap))


def attitude_quaternion(ap):
    q = ap.fc.ekf.q
    return M.MAVLink_attitude_quaternion_message(_boot_ms(ap), q[0], q[1], q[2], q[3],
                                                 *_rates(ap), [0.0, 0.0, 0.0, 0.0])


def local_position_ned(ap):
    p, v = ap.fc.ekf.p, ap.fc.ekf.v
    return M.MAVLink_local_position_ned_message(_boot_ms(ap), p[0], p[1], p[2], v[0], v[1], v[2])


def global_position_int(ap):
    gp = ap.commander.global_position()
    if gp is None:
        return None
    v = ap.fc.ekf.v
    hdg = math.degrees(ap.fc.ekf.euler[2]) % 360.0
    return M.MAVLink_global_position_int_message(
        _boot_ms(ap), int(round(gp[0] * 1e7)), int(round(gp[1] * 1e7)), int(round(gp[2] * 1000)),
        int(round(ap.commander.height_above_home() * 1000)),
        int(round(v[0] * 100)), int(round(v[1] * 100)), int(round(v[2] * 100)),
        int(round(hdg * 100)) % 36000)


GPS_SILENT_US = 500_000         # no fix for this long: GPS_RAW_INT reports NO_FIX


def gps_raw_int(ap):
    fix = ap.last_gps
    now = EPOCH_BASE_US + ap.clock.time_us
    if fix is None or ap.clock.time_us - fix.time_us > GPS_SILENT_US:      # receiver silent
        return M.MAVLink_gps_raw_int_message(now, M.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, UINT16_MAX,
                                             UINT16_MAX, UINT16_MAX, UINT16_MAX, 0)
    vn, ve, _ = fix.vel_ned_m_s
    cog = math.degrees(math.atan2(ve, vn)) % 360.0
    return M.MAVLink_gps_raw_int_message(
        now, fix.fix_type, int(round(fix.lat_deg * 1e7)), int(round(fix.lon_deg * 1e7)),
        int(round(fix.alt_m * 1000)), int(fix.eph_m * 100), int(fix.epv_m * 100),
        int(math.hypot(vn, ve) * 100), int(cog * 100) % 36000, fix.satellites,
        int(round(fix.alt_m * 1000)), int(fix.eph_m * 1000), int(fix.epv_m * 1000),
        int(fix.sacc_m_s * 1000), 0, 0)


def altitude(ap):
    gp = ap.commander.global_position()
    amsl = gp[2] if gp else math.nan
    local = -ap.fc.ekf.p[2]
    return M.MAVLink_altitude_message(EPOCH_BASE_US + ap.clock.time_us, amsl, amsl, local,
                                      ap.commander.height_above_home(), math.nan, math.nan)


def home_position(ap):
    h = ap.commander.home
    if h is None:
        return None
    q = [math.cos(h.yaw / 2), 0.0, 0.0, math.sin(h.yaw / 2)]
    return M.MAVLink_home_position_message(
        int(round(h.lat_deg * 1e7)), int(round(h.lon_deg * 1e7)), int(round(h.alt_m * 1000)),
        h.ned[0], h.ned[1], h.ned[2], q, 0.0, 0.0, 0.0, EPOCH_BASE_US + ap.clock.time_us)


def gps_global_origin(ap):
    o = ap.fc.ekf.origin
    if o is None:
        return None
    return M.MAVLink_gps_global_origin_message(int(round(o.lat_deg * 1e7)),
                                               int(round(o.lon_deg * 1e7)),
                                               int(round(o.alt_m * 1000)),
                                               EPOCH_BASE_US + ap.clock.time_us)


def battery_status(ap):
    bat, p = ap.commander.battery, ap.params
    n = int(p["BAT1_N_CELLS"])
    cells = [int(bat.cell_voltage_v * 1000)] * min(n, 10) + [UINT16_MAX] * (10 - min(n, 10))
    rem = bat.remaining
    charge = (M.MAV_BATTERY_CHARGE_STATE_EMERGENCY if rem < p["BAT_EMERGEN_THR"] else
              M.MAV_BATTERY_CHARGE_STATE_CRITICAL if rem < p["BAT_CRIT_THR"] else
              M.MAV_BATTERY_CHARGE_STATE_LOW if rem < p["BAT_LOW_THR"] else
              M.MAV_BATTERY_CHARGE_STATE_OK)
    t_left = int(rem * p["BAT1_CAPACITY"] * 3.6 / max(bat.current_a, 0.1)) \
        if p["BAT1_CAPACITY"] > 0 else 0                     # 0: unknown (no capacity set)
    return M.MAVLink_battery_status_message(
        0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LIPO, 2500, cells,
        int(bat.current_a * 100), int(bat.consumed_mah), -1, int(round(rem * 100)), t_left,
        charge, [0, 0, 0, 0], 0, 0)


def vfr_hud(ap):
    v = ap.fc.ekf.v
    gs = math.hypot(v[0], v[1])
    gp = ap.commander.global_position()
    hdg = int(math.degrees(ap.fc.ekf.euler[2]) % 360.0)
    throttle = int(round(ap.fc.thrust_sp * 100)) if ap.commander.armed else 0
    return M.MAVLink_vfr_hud_message(gs, gs, hdg, throttle, gp[2] if gp else 0.0, -v[2])


def estimator_status(ap):
    st = ap.fc.ekf.status
    f = 0
    if st.attitude_ok:
        f |= M.ESTIMATOR_ATTITUDE
    if st.gps_fusing or ap.fc.ekf.origin is None:
        f |= (M.ESTIMATOR_VELOCITY_HORIZ | M.ESTIMATOR_VELOCITY_VERT | M.ESTIMATOR_POS_HORIZ_REL
              | M.ESTIMATOR_POS_VERT_ABS)
    if st.gps_fusing:
        f |= M.ESTIMATOR_POS_HORIZ_ABS | M.ESTIMATOR_PRED_POS_HORIZ_REL | M.ESTIMATOR_PRED_POS_HORIZ_ABS
    if not st.gps_checks_ok:
        f |= M.ESTIMATOR_GPS_GLITCH
    fin = lambda x: x if math.isfinite(x) else 99.0  # noqa: E731
    return M.MAVLink_estimator_status_message(
        EPOCH_BASE_US + ap.clock.time_us, f, st.vel_test_ratio, st.pos_test_ratio,
        st.hgt_test_ratio, st.mag_test_ratio, 0.0, 0.0,
        fin(st.pos_horiz_std_m), fin(st.pos_vert_std_m))


def position_target_local_ned(ap):
    sp = ap.fc.setpoint
    mask, vals = 0, []
    for base, comps in ((0, sp.position), (3, sp.velocity), (6, sp.acceleration)):
        for k, x in enumerate(comps):
            if math.isnan(x):
                mask |= 1 << (base + k)
            vals.append(0.0 if math.isnan(x) else x)
    if math.isnan(sp.yaw_rate):
        mask |= 1 << 11
    return M.MAVLink_position_target_local_ned_message(
        _boot_ms(ap), M.MAV_FRAME_LOCAL_NED, mask, *vals, ap.fc.position_control.yaw_sp,
        0.0 if math.isnan(sp.yaw_rate) else sp.yaw_rate)


def _time_us(ap) -> int:
    return ap.clock.time_us


def highres_imu(ap):
    fc = ap.fc
    a, g, m, b = fc.accel, fc.gyro, fc.last_mag, fc.last_baro
    press = b.pressure_pa / 100.0 if b else math.nan
    return M.MAVLink_highres_imu_message(
        _time_us(ap), a[0], a[1], a[2], g[0], g[1], g[2], m[0], m[1], m[2], press, 0.0,
        b.altitude_m if b else math.nan, b.temperature_c if b else math.nan, 0x1FFF, 0)


def odometry(ap):
    """Pose in local NED, velocity and rates in body FRD (PX4's ODOMETRY stream)."""
    ekf = ap.fc.ekf
    q, p, v = ekf.q, ekf.p, ekf.v
    body_v = rotate_transposed(quat_to_dcm(q), v)
    nan21 = [math.nan] + [0.0] * 20
    return M.MAVLink_odometry_message(
        _time_us(ap), M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_FRD, p[0], p[1], p[2],
        list(q), *body_v, *_rates(ap), nan21, nan21, 0, M.MAV_ESTIMATOR_TYPE_GPS_INS, 100)


def timesync(ap):
    """PX4 asks its onboard peer for the time (tc1 0) to estimate the clock offset."""
    return M.MAVLink_timesync_message(0, ap.clock.time_us * 1000)


def system_time(ap):
    return M.MAVLink_system_time_message(EPOCH_BASE_US + ap.clock.time_us, _boot_ms(ap))


def attitude_target(ap):
    fc = ap.fc
    r = fc.rates_sp
    return M.MAVLink_attitude_target_message(_boot_ms(ap), 0, list(fc.q_sp), r[0], r[1], r[2],
                                             fc.thrust_sp)


PWM_DISARMED, PWM_MIN, PWM_MAX = 900, 1000, 2000     # PX4's PWM_MAIN_DIS / MIN / MAX


def servo_output_raw(ap):
    fc = ap.fc
    out = [PWM_MIN + round((PWM_MAX - PWM_MIN) * u) if fc.armed and u == u else PWM_DISARMED
           for u in fc.motor_commands[:16]]
    out += [0] * (16 - len(out))
    return M.MAVLink_servo_output_raw_message(ap.clock.time_us & 0xFFFFFFFF, 0, *out)


def nav_controller_output(ap):
    fc = ap.fc
    roll, pitch, yaw_sp = euler_from_quat(fc.q_sp)
    p, sp = fc.ekf.p, fc.setpoint.position
    dn = 0.0 if math.isnan(sp[0]) else sp[0] - p[0]
    de = 0.0 if math.isnan(sp[1]) else sp[1] - p[1]
    bearing = round(math.degrees(math.atan2(de, dn))) if dn or de else 0
    alt_err = 0.0 if math.isnan(sp[2]) else p[2] - sp[2]
    return M.MAVLink_nav_controller_output_message(
        math.degrees(roll), math.degrees(pitch), round(math.degrees(yaw_sp)), bearing,
        _fit(math.hypot(dn, de), 0, UINT16_MAX), alt_err, 0.0, 0.0)


def scaled_pressure(ap):
    b = ap.fc.last_baro
    if b is None:
        return None
    return M.MAVLink_scaled_pressure_message(_boot_ms(ap), b.pressure_pa / 100.0, 0.0,
                                             _fit(b.temperature_c * 100, -32768, 32767), 0)


def vibration(ap):
    v = ap.fc.accel_vibration
    return M.MAVLink_vibration_message(_time_us(ap), v[0], v[1], v[2], 0, 0, 0)


def position_target_global_int(ap):
    sp, o = ap.fc.setpoint, ap.fc.ekf.origin
    if o is None or any(math.isnan(x) for x in sp.position):
        return None
    lat, lon, alt = o.to_geodetic(*sp.position)
    v = [0.0 if math.isnan(x) else x for x in sp.velocity]
    mask = 0b110111000000 if math.isnan(sp.yaw_rate) else 0b010111000000
    return M.MAVLink_position_target_global_int_message(
        _boot_ms(ap), M.MAV_FRAME_GLOBAL_INT, mask, int(round(lat * 1e7)), int(round(lon * 1e7)),
        alt, *v, 0.0, 0.0, 0.0, ap.fc.position_control.yaw_sp,
        0.0 if math.isnan(sp.yaw_rate) else sp.yaw_rate)


def flight_information(ap):
    c = ap.commander
    armed_us = int(c._armed_at * 1e6) if c.armed else 0
    return M.MAVLink_flight_information_message(_boot_ms(ap), armed_us, 0, 0)


#: what this autopilot reports itself as: PX4 v1.15.0, release (0xMMmmppTT, TT 255)
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255


def software_version() -> str:
    """froshe-flight's own version (installed; from a source tree, pyproject.toml's)."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("froshe-flight")
    except PackageNotFoundError:
        import tomllib
        from pathlib import Path
        pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
        return tomllib.loads(pyproject.read_text())["project"]["version"] if pyproject.is_file() else "unknown"


def vehicle_uid(ap) -> int:
    """The board's 64-bit UID: "FROSHE" and the instance."""
    return 0x46524F5348450000 + ap.instance


def autopilot_version(ap):
    caps = (M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
            | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE)
    version, uid = FLIGHT_SW_VERSION, vehicle_uid(ap)
    return M.MAVLink_autopilot_version_message(
        caps, version, version, 0, 0, list(b"froshe\0\0"), [0] * 8, [0] * 8, 0x26AC, 0x0011, uid,
        list(uid.to_bytes(8, "little")) + [0] * 10)


def current_mode(ap):
    """CURRENT_MODE (development dialect) as PX4's CURRENT_MODE.hpp: the mode flown, its
    standard mode and the one the user asked for."""
    c = ap.commander
    return M.MAVLink_current_mode_message(
        STANDARD_MODE.get(c.mode, M.MAV_STANDARD_MODE_NON_STANDARD), c.mode.custom_mode,
        c.intended_mode.custom_mode)


#: the modes AVAILABLE_MODES lists, in PX4's nav_state order (index 1 .. N)
LISTED_MODES = sorted(NAV_STATE, key=NAV_STATE.get)


def _mode_masks(ap) -> tuple[int, ...]:
    return tuple(m in ap.commander.selectable_modes() for m in LISTED_MODES)


def available_modes(ap, index: int) -> list:
    """AVAILABLE_MODES for mode `index` (1 .. N), or every mode for 0 (PX4's
    request_message with param2); [] for an index past the last."""
    selectable = ap.commander.selectable_modes()
    n = len(LISTED_MODES)
    picks = range(1, n + 1) if index == 0 else [index] if 1 <= index <= n else []
    out = []
    for i in picks:
        mode = LISTED_MODES[i - 1]
        std = STANDARD_MODE.get(mode, M.MAV_STANDARD_MODE_NON_STANDARD)
        props = 0 if mode in (Px4Mode.ALTCTL, Px4Mode.POSCTL) else M.MAV_MODE_PROPERTY_ADVANCED
        if mode not in selectable:
            props |= M.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
        name = MODE_NAMES[mode].encode() if std == M.MAV_STANDARD_MODE_NON_STANDARD else b""
        out.append(M.MAVLink_available_modes_message(n, i, std, mode.custom_mode, props, name))
    return out


def available_modes_monitor(ap):
    """The AVAILABLE_MODES stream: AVAILABLE_MODES_MONITOR once the selectable modes have
    changed (its seq counts the changes), nothing before, as PX4's AVAILABLE_MODES.hpp."""
    masks = _mode_masks(ap)
    last = getattr(ap, "_modes_seen", None)
    if last is not None and masks != last:
        ap._modes_seq = (getattr(ap, "_modes_seq", 0) + 1) & 0xFF
    ap._modes_seen = masks
    seq = getattr(ap, "_modes_seq", None)
    return None if seq is None else M.MAVLink_available_modes_monitor_message(seq)


def protocol_version(ap):
    """PROTOCOL_VERSION as PX4's Mavlink::send_protocol_version: MAVLink 2 (200), 100..200."""
    return M.MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8)


# name -> (message id, builder, NORMAL Hz, ONBOARD Hz)
def mission_current(ap):
    """MISSION_CURRENT as PX4's navigator reports it (1 Hz, and at once on a change)."""
    c = ap.commander
    m = c.navigator.mission
    total = len(m.items)
    if not total:
        return M.MAVLink_mission_current_message(0, UINT16_MAX, M.MISSION_STATE_NO_MISSION, 0)
    state = (M.MISSION_STATE_COMPLETE if m.finished else
             M.MISSION_STATE_NOT_STARTED if m.reached < 0 and c.mode != Px4Mode.AUTO_MISSION else
             M.MISSION_STATE_ACTIVE if c.mode == Px4Mode.AUTO_MISSION else M.MISSION_STATE_PAUSED)
    return M.MAVLink_mission_current_message(min(m.current, total), total, state,
                                             int(c.mode == Px4Mode.AUTO_MISSION))


STREAMS = {
    "HEARTBEAT": (M.MAVLINK_MSG_ID_HEARTBEAT, heartbeat, 1.0, 1.0),
    "SYS_STATUS": (M.MAVLINK_MSG_ID_SYS_STATUS, sys_status, 1.0, 5.0),
    "EXTENDED_SYS_STATE": (M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, extended_sys_state, 1.0, 5.0),
    "ATTITUDE": (M.MAVLINK_MSG_ID_ATTITUDE, attitude, 50.0, 100.0),
    "ATTITUDE_QUATERNION": (M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, attitude_quaternion, 50.0, 50.0),
    "LOCAL_POSITION_NED": (M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, local_position_ned, 50.0, 30.0),
    "GLOBAL_POSITION_INT": (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, global_position_int, 50.0, 50.0),
    "GPS_RAW_INT": (M.MAVLINK_MSG_ID_GPS_RAW_INT, gps_raw_int, 5.0, 10.0),
    "ALTITUDE": (M.MAVLINK_MSG_ID_ALTITUDE, altitude, 1.0, 10.0),
    "HOME_POSITION": (M.MAVLINK_MSG_ID_HOME_POSITION, home_position, 0.5, 0.5),
    "GPS_GLOBAL_ORIGIN": (M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, gps_global_origin, 1.0, 1.0),
    "BATTERY_STATUS": (M.MAVLINK_MSG_ID_BATTERY_STATUS, battery_status, 0.5, 0.5),
    "VFR_HUD": (M.MAVLINK_MSG_ID_VFR_HUD, vfr_hud, 4.0, 10.0),
    "ESTIMATOR_STATUS": (M.MAVLINK_MSG_ID_ESTIMATOR_STATUS, estimator_status, 0.5, 1.0),
    "POSITION_TARGET_LOCAL_NED": (M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
                                  position_target_local_ned, 1.5, 10.0),
    "MISSION_CURRENT": (M.MAVLINK_MSG_ID_MISSION_CURRENT, mission_current, 1.0, 1.0),
    # NORMAL / ONBOARD rates of PX4's configure_streams_to_default (0: not streamed)
    "HIGHRES_IMU": (M.MAVLINK_MSG_ID_HIGHRES_IMU, highres_imu, 0.0, 50.0),
    "ODOMETRY": (M.MAVLINK_MSG_ID_ODOMETRY, odometry, 0.0, 30.0),
    "TIMESYNC": (M.MAVLINK_MSG_ID_TIMESYNC, timesync, 0.0, 10.0),
    "SYSTEM_TIME": (M.MAVLINK_MSG_ID_SYSTEM_TIME, system_time, 0.0, 1.0),
    "ATTITUDE_TARGET": (M.MAVLINK_MSG_ID_ATTITUDE_TARGET, attitude_target, 2.0, 10.0),
    "SERVO_OUTPUT_RAW": (M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, servo_output_raw, 1.0, 10.0),
    "NAV_CONTROLLER_OUTPUT": (M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, nav_controller_output,
                              1.0, 10.0),
    "SCALED_PRESSURE": (M.MAVLINK_MSG_ID_SCALED_PRESSURE, scaled_pressure, 1.0, 1.0),
    "VIBRATION": (M.MAVLINK_MSG_ID_VIBRATION, vibration, 0.1, 0.5),
    "POSITION_TARGET_GLOBAL_INT": (M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT,
                                   position_target_global_int, 1.0, 10.0),
    "CURRENT_MODE": (M.MAVLINK_MSG_ID_CURRENT_MODE, current_mode, 0.5, 0.5),
    "AVAILABLE_MODES": (M.MAVLINK_MSG_ID_AVAILABLE_MODES, available_modes_monitor, 0.3, 0.3),
}
#: messages that can be requested once (REQUEST_MESSAGE) but are not streamed by default
ON_REQUEST = {
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    M.MAVLINK_MSG_ID_FLIGHT_INFORMATION: flight_information,
    M.MAVLINK_MSG_ID_PROTOCOL_VERSION: protocol_version,
}
BUILDERS = {msg_id: builder for msg_id, builder, _, _ in STREAMS.values()} | ON_REQUEST


def default_intervals_us(kind: LinkKind) -> dict[int, int]:
    col = 2 if kind == LinkKind.NORMAL else 3
    return {v[0]: int(1e6 / v[col]) for v in STREAMS.values() if v[col] > 0}
