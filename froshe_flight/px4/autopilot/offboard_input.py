"""Setpoints and sticks from a companion or GCS: SET_POSITION_TARGET_LOCAL_NED / GLOBAL_INT and
SET_ATTITUDE_TARGET as PX4's mavlink receiver reads them (type masks, frames), and
MANUAL_CONTROL.
"""
from __future__ import annotations

import math

from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.msg import AttitudeTarget, NAN, Setpoint
from froshe_flight.px4.autopilot.coordinates import _GLOBAL_FRAMES
from froshe_flight.px4.commander import WARNING
from froshe_flight.px4.modes import Px4Mode


_SETPOINT_FRAMES = (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_BODY_NED)


def _setpoint_from_mask(mask, pos, vel, acc, yaw, yaw_rate) -> Setpoint | None:
    """PX4's reading of POSITION_TARGET_TYPEMASK; None if a used field is not finite."""
    def pick(values, first_bit):
        out = []
        for k, x in enumerate(values):
            if mask & (1 << (first_bit + k)):
                out.append(NAN)
            elif not math.isfinite(x):
                return None
            else:
                out.append(float(x))
        return tuple(out)
    p, v, a = pick(pos, 0), pick(vel, 3), pick(acc, 6)
    if p is None or v is None or a is None:
        return None
    y = NAN if mask & 1024 else yaw
    yr = NAN if mask & 2048 else yaw_rate
    if not (math.isnan(y) or math.isfinite(y)) or not (math.isnan(yr) or math.isfinite(yr)):
        return None
    if (mask & 1024 == 0 and not math.isfinite(y)) or (mask & 2048 == 0 and not math.isfinite(yr)):
        return None
    if all(math.isnan(x) for x in (*p, *v, *a)):
        return None
    if mask & 512:                                     # force setpoints: not supported by PX4 MC
        return None
    return Setpoint(position=p, velocity=v, acceleration=a, yaw=y, yaw_rate=yr)


class OffboardInput:
    """Part of `Autopilot`; the module docstring says what it does."""

    def _on_set_position_target_local(self, link, msg) -> None:
        c = self.commander
        if msg.coordinate_frame not in _SETPOINT_FRAMES:
            c.invalid_setpoints += 1
            c.say(WARNING, f"Offboard: frame {msg.coordinate_frame} unsupported")
            return
        sp = _setpoint_from_mask(msg.type_mask, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz),
                                 (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate)
        if sp is None:
            c.offboard_setpoint(Setpoint(position=(math.inf,) * 3))    # counted as invalid
            return
        if msg.coordinate_frame == M.MAV_FRAME_BODY_NED:
            sp = self._body_to_local(sp)
        self._offboard_att = None
        c.offboard_setpoint(sp)

    def _body_to_local(self, sp: Setpoint) -> Setpoint:
        yaw = self.fc.ekf.euler[2]
        cy, sy = math.cos(yaw), math.sin(yaw)

        def rot(v):
            return (v[0] * cy - v[1] * sy, v[0] * sy + v[1] * cy, v[2])
        p = self.fc.ekf.p
        pos = sp.position
        if not math.isnan(pos[0]):
            d = rot((pos[0], pos[1], 0.0))
            pos = (p[0] + d[0], p[1] + d[1], p[2] + pos[2] if not math.isnan(pos[2]) else NAN)
        vel = rot(sp.velocity) if not math.isnan(sp.velocity[0]) else sp.velocity
        acc = rot(sp.acceleration) if not math.isnan(sp.acceleration[0]) else sp.acceleration
        return Setpoint(position=pos, velocity=vel, acceleration=acc, yaw=sp.yaw,
                        yaw_rate=sp.yaw_rate)

    def _on_set_position_target_global(self, link, msg) -> None:
        c = self.commander
        if msg.coordinate_frame not in _GLOBAL_FRAMES or self.fc.ekf.origin is None or \
                c.home is None:
            c.invalid_setpoints += 1
            return
        m = msg.type_mask
        pos = (NAN, NAN, NAN)
        if not m & 0b111:
            alt = msg.alt
            if msg.coordinate_frame != M.MAV_FRAME_GLOBAL_INT:
                alt = c.home.alt_m + alt
            pos = c.local_from_global(msg.lat_int * 1e-7, msg.lon_int * 1e-7, alt)
        sp = _setpoint_from_mask(m | 0b111, (0.0, 0.0, 0.0), (msg.vx, msg.vy, msg.vz),
                                 (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate)
        if sp is None or not all(math.isfinite(x) or math.isnan(x) for x in pos):
            c.offboard_setpoint(Setpoint(position=(math.inf,) * 3))
            return
        self._offboard_att = None
        c.offboard_setpoint(Setpoint(position=pos, velocity=sp.velocity,
                                     acceleration=sp.acceleration, yaw=sp.yaw,
                                     yaw_rate=sp.yaw_rate))

    def _on_set_attitude_target(self, link, msg) -> None:
        c = self.commander
        m = msg.type_mask
        q = None if m & 0b10000000 else tuple(msg.q)
        rates = (0.0, 0.0, 0.0) if m & 0b111 else (msg.body_roll_rate, msg.body_pitch_rate,
                                                    msg.body_yaw_rate)
        limits = [self.params[n] * math.pi / 180.0 for n in
                  ("MC_ROLLRATE_MAX", "MC_PITCHRATE_MAX", "MC_YAWRATE_MAX")]
        rates = tuple(max(-k, min(k, r)) if math.isfinite(r) else r for r, k in zip(rates, limits))
        thrust = self.fc.hover_thrust if m & 0b1000000 else msg.thrust
        values = (*(q or ()), *rates, thrust)
        if not all(math.isfinite(x) for x in values) or not 0.0 <= thrust <= 1.0 or \
                (q is not None and abs(sum(x * x for x in q) - 1.0) > 0.05):
            c.offboard_setpoint(Setpoint(position=(math.inf,) * 3))
            return
        self._offboard_att = AttitudeTarget(q, rates, thrust)
        c.offboard_setpoint(Setpoint(position=tuple(self.fc.ekf.p)))   # proof of life

    def _offboard_attitude(self) -> None:
        c = self.commander
        in_offboard = c.mode == Px4Mode.OFFBOARD and c.armed
        self.fc.attitude_target = self._offboard_att if in_offboard else \
            c.manual_target if c.armed else None

    def _on_manual_control(self, link, msg) -> None:
        """PX4 takes MANUAL_CONTROL addressed to it unless COM_RC_IN_MODE says RC only (0) or
        no manual control at all (4)."""
        if msg.target != self.sysid or self.params["COM_RC_IN_MODE"] in (0, 4):
            return
        if not self.commander.manual.receive(msg.x, msg.y, msg.z, msg.r, self.clock.time_s):
            self.commander.invalid_setpoints += 1
