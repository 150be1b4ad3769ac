"""Before a real flight: the preflight report and the safety envelope, verified on the vehicle.

`preflight` reads what a PX4 field team checks before arming — that it talks to PX4
(AUTOPILOT_VERSION and its capabilities), the estimator and GPS, the battery, the home
position against the area of interest, the data link — and gives a go / no-go per item.
`Envelope` then puts the safety envelope on the vehicle and proves it is there: the area as
an inclusion fence (uploaded with the mission protocol, retried as MAVSDK does, read back and
compared), the altitude limit, and failsafe actions that keep the vehicle inside the 1-4 m
band (Land or Hold; never an RTL climb, never a low RTL across the map), each parameter read
back. The vehicle's own values are saved to a file first, so they can be restored at the end
or after a crash of the ground station (`froshe gs --restore FILE`). Nothing here arms.

Everything goes over the mission's MAVLink link; `wait(seconds)` advances time (the wall
clock on a real link, the simulation in lockstep).
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as M
from shapely.geometry import Point, Polygon

from froshe_flight.frames import GeoOrigin
from froshe_flight.mavlink.parameters import decode, encode
from missions.area import to_plane

PX4_MULTIROTORS = {M.MAV_TYPE_QUADROTOR, M.MAV_TYPE_HEXAROTOR, M.MAV_TYPE_OCTOROTOR,
                   M.MAV_TYPE_TRICOPTER, M.MAV_TYPE_COAXIAL}
RETRIES, TIMEOUT_S = 4, 1.0                  # MAVSDK's mission/parameter protocol figures


def failsafe_parameters(altitude_m: float, band_m: tuple[float, float],
                        v_max_m_s: float = 1.0) -> dict[str, tuple[float, str]]:
    """What the vehicle's own failsafes must do while exploring below the canopy: stay in the
    band. Every loss or breach ends in Hold or Land where the vehicle is; RTL is flown by the
    mission itself along a planned path, so PX4's straight-line RTL is kept at band height.
    (With MPC_XY_CRUISE, the speed PX4's Hold repositions fly: all the mission ever sets.)"""
    return {"GF_ACTION": (2, "int32"),              # fence breach: Hold (in the band)
            "GF_MAX_VER_DIST": (band_m[1], "float"),   # altitude limit above home
            "COM_OF_LOSS_T": (1.0, "float"),         # offboard lost after 1 s ...
            "COM_OBL_RC_ACT": (4, "int32"),          # ... -> Land
            "NAV_DLL_ACT": (3, "int32"),             # no GCS heartbeat -> Land
            "COM_DL_LOSS_T": (10, "int32"),
            "NAV_RCL_ACT": (3, "int32"),             # manual control lost -> Land
            "COM_LOW_BAT_ACT": (2, "int32"),         # critical battery -> Land
            "MIS_TAKEOFF_ALT": (altitude_m, "float"),
            "RTL_RETURN_ALT": (altitude_m, "float"),
            "RTL_DESCEND_ALT": (max(2.0, altitude_m), "float"),
            "MPC_XY_CRUISE": (max(3.0, v_max_m_s), "float")}


@dataclass
class Check:
    item: str
    ok: bool
    detail: str


class Session:
    """Blocking request / answer exchanges over a mission link."""

    def __init__(self, link, wait):
        self.link, self.wait = link, wait
        self.seen: dict[str, object] = {}

    def _collect(self) -> list:
        msgs = self.link.poll()
        for m in msgs:
            self.seen[m.get_type()] = m
        return msgs

    def expect(self, msg_type: str, timeout_s: float, where=None, send=None):
        """The first `msg_type` matching `where` within `timeout_s` (`send` re-sent each try)."""
        tries = RETRIES if send is not None else 1
        for _ in range(tries):
            if send is not None:
                self.link.send(send)
            t_end = self.link.now_s() + timeout_s
            while self.link.now_s() < t_end:
                for m in self._collect():
                    if m.get_type() == msg_type and (where is None or where(m)):
                        return m
                self.wait(0.02)
        return None

    def listen(self, seconds: float) -> None:
        t_end = self.link.now_s() + seconds
        while self.link.now_s() < t_end:
            self._collect()
            self.wait(0.02)

    # --- parameters ---------------------------------------------------------------------------
    def get_param(self, name: str):
        ts = self.link.target_system
        m = self.expect("PARAM_VALUE", TIMEOUT_S, lambda m: m.param_id == name,
                        M.MAVLink_param_request_read_message(ts, 1, name.encode(), -1))
        if m is None:
            return None
        ptype = "int32" if m.param_type in (M.MAV_PARAM_TYPE_INT32, M.MAV_PARAM_TYPE_UINT32) else "float"
        return decode(m.param_value, m.param_type, ptype)

    def set_param(self, name: str, value: float, ptype: str):
        """PARAM_SET and the PARAM_VALUE the vehicle answers (the value now in force)."""
        ts = self.link.target_system
        wire, wtype = encode(value, ptype)
        m = self.expect("PARAM_VALUE", TIMEOUT_S, lambda m: m.param_id == name,
                        M.MAVLink_param_set_message(ts, 1, name.encode(), wire, wtype))
        return None if m is None else decode(m.param_value, m.param_type, ptype)

    # --- fence ------------------------------------------------------------------------------
    def upload(self, items: list, mission_type: int) -> int | None:
        """The mission protocol's upload; MISSION_ACK's type, or None when it never came."""
        ts = self.link.target_system
        count = M.MAVLink_mission_count_message(ts, 1, len(items), mission_type)
        for _ in range(RETRIES):
            self.link.send(count)
            t_end = self.link.now_s() + TIMEOUT_S * (len(items) + 1)
            while self.link.now_s() < t_end:
                for m in self._collect():
                    t = m.get_type()
                    if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and \
                            m.mission_type == mission_type and m.seq < len(items):
                        self.link.send(items[m.seq])
                        t_end = self.link.now_s() + TIMEOUT_S
                    elif t == "MISSION_ACK" and m.mission_type == mission_type:
                        return m.type
                self.wait(0.02)
        return None

    def download(self, mission_type: int) -> list | None:
        ts = self.link.target_system
        count = self.expect("MISSION_COUNT", TIMEOUT_S, lambda m: m.mission_type == mission_type,
                            M.MAVLink_mission_request_list_message(ts, 1, mission_type))
        if count is None:
            return None
        items = []
        for seq in range(count.count):
            it = self.expect("MISSION_ITEM_INT", TIMEOUT_S,
                             lambda m, s=seq: m.seq == s and m.mission_type == mission_type,
                             M.MAVLink_mission_request_int_message(ts, 1, seq, mission_type))
            if it is None:
                return None
            items.append(it)
        self.link.send(M.MAVLink_mission_ack_message(ts, 1, M.MAV_MISSION_ACCEPTED, mission_type))
        return items


def preflight(session: Session, area_latlon: np.ndarray, origin: GeoOrigin,
              max_home_distance_m: float = 2.0, min_battery: float = 0.5) -> list[Check]:
    """The go / no-go items for one vehicle (never arms)."""
    checks: list[Check] = []
    hb = session.expect("HEARTBEAT", 3.0, lambda m: m.get_srcComponent() == 1)
    if hb is None:
        return [Check("link", False, "no HEARTBEAT from the autopilot in 3 s")]
    session.link.target_system = hb.get_srcSystem()
    checks.append(Check("link", True, f"system {hb.get_srcSystem()} heard"))
    checks.append(Check("autopilot", hb.autopilot == M.MAV_AUTOPILOT_PX4 and hb.type in PX4_MULTIROTORS,
                        f"autopilot {hb.autopilot}, MAV_TYPE {hb.type}" + (
                            "" if hb.autopilot == M.MAV_AUTOPILOT_PX4 else " (not PX4)")))
    ts = session.link.target_system
    av = session.expect("AUTOPILOT_VERSION", TIMEOUT_S, None, M.MAVLink_command_long_message(
        ts, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0))
    if av is None:
        checks.append(Check("version", False, "no AUTOPILOT_VERSION"))
    else:
        v = av.flight_sw_version
        need = M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        checks.append(Check("version", av.capabilities & need == need,
                            f"PX4 {v >> 24 & 0xFF}.{v >> 16 & 0xFF}.{v >> 8 & 0xFF}, "
                            f"fence {'yes' if av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE else 'NO'}, "
                            f"MAVLink 2 {'yes' if av.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 else 'NO'}"))
    session.listen(1.5)                                        # the streams come in
    gps = session.seen.get("GPS_RAW_INT")
    checks.append(Check("gps", gps is not None and gps.fix_type >= 3 and gps.satellites_visible >= 6,
                        "no GPS_RAW_INT" if gps is None else
                        f"fix {gps.fix_type}, {gps.satellites_visible} satellites, eph {gps.eph / 100:.1f} m"))
    st = session.seen.get("SYS_STATUS")
    prearm = st is not None and bool(st.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
    checks.append(Check("estimator", prearm, "arming checks pass (EKF, sensors)" if prearm else
                        "arming checks not passing (estimator or sensors not ready)"))
    es = session.seen.get("ESTIMATOR_STATUS") or session.expect(
        "ESTIMATOR_STATUS", TIMEOUT_S, None, M.MAVLink_command_long_message(
            ts, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_ESTIMATOR_STATUS, 0, 0, 0, 0, 0, 0))
    need = (M.ESTIMATOR_ATTITUDE | M.ESTIMATOR_VELOCITY_HORIZ | M.ESTIMATOR_POS_HORIZ_ABS
            | M.ESTIMATOR_POS_VERT_ABS)
    bad = M.ESTIMATOR_GPS_GLITCH | M.ESTIMATOR_ACCEL_ERROR
    checks.append(Check("EKF flags", es is not None and es.flags & need == need and not es.flags & bad,
                        "no ESTIMATOR_STATUS" if es is None else
                        f"flags 0x{es.flags:04x}: attitude, velocity, absolute position "
                        + ("yes" if es.flags & need == need else "NOT ALL")
                        + (", GPS glitch or accelerometer error" if es.flags & bad else "")))
    rc = M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    if st is not None:                                            # what a pilot can do now
        checks.append(Check("RC", True, "RC receiver healthy" if st.onboard_control_sensors_health & rc
                            else "no RC: a pilot takes over from a GCS (MANUAL_CONTROL or mode)"))
    battery = None if st is None or st.battery_remaining < 0 else st.battery_remaining / 100.0
    checks.append(Check("battery", battery is not None and battery >= min_battery,
                        "unknown" if battery is None else
                        f"{100 * battery:.0f} % (need {100 * min_battery:.0f} %), {st.voltage_battery / 1000:.1f} V"))
    home = session.seen.get("HOME_POSITION") or session.expect("HOME_POSITION", 2.0)
    if home is None:
        checks.append(Check("home", False, "no HOME_POSITION"))
    else:
        lat, lon = home.latitude * 1e-7, home.longitude * 1e-7
        area, here = Polygon(to_plane(area_latlon, origin)), _home_point(home, origin)
        inside = area.contains(here)
        dist = 0.0 if inside else area.exterior.distance(here)
        checks.append(Check("home", dist <= max_home_distance_m,          # inside, or just beside it
                            f"{lat:.6f}, {lon:.6f}: " + ("inside the area" if inside else
                                                        f"{dist:.1f} m outside the area (at most "
                                                        f"{max_home_distance_m:g} m)")))
    now = {n: session.get_param(n) for n in ("COM_RC_IN_MODE", "GF_ACTION", "COM_OBL_RC_ACT", "NAV_DLL_ACT",
                                             "COM_LOW_BAT_ACT", "RTL_RETURN_ALT")}
    checks.append(Check("parameters", None not in now.values(),
                        ", ".join(f"{n} {v:g}" for n, v in now.items() if v is not None)
                        if None not in now.values() else "PARAM_REQUEST_READ unanswered"))
    return checks


def _home_point(home, origin: GeoOrigin) -> Point:
    """A HOME_POSITION in `origin`'s plane."""
    x, y, _ = origin.to_ned(math.radians(home.latitude * 1e-7), math.radians(home.longitude * 1e-7),
                            origin.alt_m)
    return Point(x, y)


def fence_holds_home(session: Session, geometry, origin: GeoOrigin) -> Check:
    """PX4 accepts the upload of a fence whose inclusion polygon leaves home out, then does
    not use it ("Geofence invalid, doesn't contain Home"): a NO-GO before it is uploaded.
    `geometry`: the flight's `Area` (its `fence`)."""
    home = session.seen.get("HOME_POSITION")
    if home is None:
        return Check("fence", False, "no HOME_POSITION to check the fence against")
    here = _home_point(home, origin)
    inside = geometry.fence.contains(here)
    return Check("fence", inside, "holds home" if inside else
                 f"home {geometry.fence.exterior.distance(here):.1f} m outside the fence: "
                 "PX4 would not use it")


class Envelope:
    """The safety envelope on one vehicle: set, verified by readback, and restorable."""

    def __init__(self, session: Session, altitude_m: float, band_m: tuple[float, float],
                 v_max_m_s: float = 1.0):
        self.session = session
        self.wanted = failsafe_parameters(altitude_m, band_m, v_max_m_s)
        self.original: dict[str, float] = {}

    def save_originals(self, path: Path, vehicle: int) -> list[Check]:
        """The vehicle's values, read before any change, into `path` (merged per vehicle)."""
        missing = []
        for name in self.wanted:
            value = self.session.get_param(name)
            if value is None:
                missing.append(name)
            else:
                self.original[name] = value
        data = json.loads(path.read_text()) if path.is_file() else {}
        data[str(vehicle)] = {n: [v, self.wanted[n][1]] for n, v in self.original.items()}
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
        os.replace(tmp, path)
        return [Check("originals", not missing, f"saved to {path}" if not missing else
                      f"could not read {', '.join(missing)}")]

    def apply_parameters(self) -> list[Check]:
        checks = []
        for name, (value, ptype) in self.wanted.items():
            got = self.session.set_param(name, value, ptype)
            ok = got is not None and math.isclose(got, value, rel_tol=1e-6, abs_tol=1e-6)
            checks.append(Check(name, ok, f"{got} (want {value})" if got is not None else "no answer"))
        return checks

    def apply_fence(self, fence_items: list) -> list[Check]:
        result = self.session.upload(fence_items, M.MAV_MISSION_TYPE_FENCE)
        if result != M.MAV_MISSION_ACCEPTED:
            return [Check("fence", False, "upload unanswered" if result is None else
                          f"upload refused (MISSION_ACK {result})")]
        back = self.session.download(M.MAV_MISSION_TYPE_FENCE)
        same = back is not None and [(i.command, i.x, i.y, int(i.param1)) for i in back] == \
            [(i.command, i.x, i.y, int(i.param1)) for i in fence_items]
        return [Check("fence", same, f"{len(fence_items)} vertices, read back" if same else
                      "read back differs from what was uploaded")]


def restore(session: Session, saved: dict[str, list]) -> list[Check]:
    """Put every saved parameter back, each read back to prove it."""
    checks = []
    for name, (value, ptype) in saved.items():
        got = session.set_param(name, value, ptype)
        checks.append(Check(name, got is not None and math.isclose(got, value, abs_tol=1e-6),
                            f"{got} (saved {value})"))
    return checks


def fence_items(geometry, origin: GeoOrigin, target_system: int) -> list:
    """The PX4 fence of an `Area` (missions.area, in `origin`'s plane) as MISSION_ITEM_INT:
    its inclusion polygon, then its exclusion polygons. The mission uploads exactly these
    before it arms, so what preflight puts on the vehicle is what the flight will use."""
    inclusion, exclusions = geometry.px4_fence()
    items = []
    for cmd, poly in [(M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, inclusion)] + \
            [(M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, p) for p in exclusions]:
        for x, y in poly:
            lat, lon, _ = origin.to_geodetic(x, y, 0.0)
            items.append(M.MAVLink_mission_item_int_message(
                target_system, 1, len(items), M.MAV_FRAME_GLOBAL_INT, cmd, int(not items), 1, len(poly),
                0, 0, 0, int(round(lat * 1e7)), int(round(lon * 1e7)), 0, M.MAV_MISSION_TYPE_FENCE))
    return items


def table(vehicle: int, checks: list[Check]) -> str:
    rows = [f"vehicle {vehicle}: {'GO' if all(c.ok for c in checks) else 'NO-GO'}"]
    rows += [f"  {'ok ' if c.ok else 'NO '} {c.item:16s} {c.detail}" for c in checks]
    return "\n".join(rows)
