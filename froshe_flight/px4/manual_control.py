"""Manual flight from MANUAL_CONTROL sticks, as PX4's manual flight tasks fly it.

Sticks arrive normalised: x pitch (forward +), y roll (right +), r yaw (right +) in [-1, 1],
z throttle in [0, 1] (0.5 centre). POSCTL (FlightTaskManualPosition): the horizontal sticks
command a velocity in the heading frame up to MPC_VEL_MANUAL, the throttle a climb or descent
rate up to MPC_Z_VEL_MAX_UP / DN, the yaw stick a rate up to MPC_MAN_Y_MAX; inside the
MPC_HOLD_DZ deadzone the vehicle holds position and altitude. ALTCTL: the horizontal sticks
tilt the vehicle up to MPC_MAN_TILT_MAX and the height is held as in POSCTL (its vertical
velocity loop reduced to the P term on MPC_Z_VEL_P_ACC). STABILIZED: tilt as ALTCTL, throttle
straight to thrust through PX4's rescaling (MPC_MANTHR_MIN .. hover .. MPC_THR_MAX, hover
at mid stick). MANUAL: a multicopter's Manual is Stabilized (PX4 enables attitude control
in it for rotary wings). ACRO (MulticopterRateControl): roll, pitch and yaw sticks through
PX4's superexpo (MC_ACRO_EXPO / SUPEXPO, MC_ACRO_EXPO_Y / SUPEXPOY) to body rates up to
MC_ACRO_R_MAX / P_MAX / Y_MAX, the throttle straight to collective thrust.
"""
from __future__ import annotations

import math

from froshe_flight.frames import G_M_S2, quat_from_euler
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.msg import NAN, AttitudeTarget, Setpoint


def _deadzone(x: float, dz: float) -> float:
    """PX4's math::deadzone: 0 inside, rescaled to reach +-1 at full stick outside."""
    if abs(x) <= dz:
        return 0.0
    return math.copysign((abs(x) - dz) / (1.0 - dz), x) if dz < 1.0 else 0.0


def superexpo(x: float, e: float, g: float) -> float:
    """PX4's math::superexpo: expo (1 - e) x + e x^3, sharpened by g near full stick."""
    x = min(1.0, max(-1.0, x))
    e = min(1.0, max(0.0, e))
    g = min(0.99, max(0.0, g))
    return ((1.0 - e) * x + e * x * x * x) * (1.0 - g) / (1.0 - abs(x) * g)


class ManualControl:
    """The latest sticks and the setpoints the manual modes make of them."""

    def __init__(self, params):
        self.params = params
        self.sticks = (0.0, 0.0, 0.5, 0.0)            # x, y, z, r
        self.last_s = -math.inf
        self._hold_xy: tuple[float, float] | None = None
        self._hold_z: float | None = None
        self._yaw = 0.0

    def receive(self, x: int, y: int, z: int, r: int, now_s: float) -> bool:
        """MANUAL_CONTROL's -1000..1000 (z 0..1000) axes; out-of-range values are refused."""
        if not (-1000 <= x <= 1000 and -1000 <= y <= 1000 and 0 <= z <= 1000 and
                -1000 <= r <= 1000):
            return False
        self.sticks = (x / 1000.0, y / 1000.0, z / 1000.0, r / 1000.0)
        self.last_s = now_s
        return True

    def present(self, now_s: float, scale: float = 1.0) -> bool:
        """A stick input within COM_RC_LOSS_T (the loss delay scales with SITL speed)."""
        return now_s - self.last_s <= self.params["COM_RC_LOSS_T"] * scale

    def enter(self, pos, yaw: float) -> None:
        self._hold_xy, self._hold_z, self._yaw = (pos[0], pos[1]), pos[2], yaw

    def _down_rate(self) -> float:
        """Vertical velocity (down +) the throttle asks for; 0 inside the deadzone."""
        p = self.params
        climb = _deadzone((self.sticks[2] - 0.5) * 2.0, p["MPC_HOLD_DZ"])
        return -climb * (p["MPC_Z_VEL_MAX_UP"] if climb > 0 else p["MPC_Z_VEL_MAX_DN"])

    def _vertical(self, pos):
        """(position z or NaN, velocity z) from the throttle, altitude held when centred."""
        vz = self._down_rate()
        if vz == 0.0:
            if self._hold_z is None:
                self._hold_z = pos[2]
            return self._hold_z, 0.0
        self._hold_z = None
        return NAN, vz

    def _yaw_rate(self, dt: float) -> float:
        rate = math.radians(self.params["MPC_MAN_Y_MAX"]) * _deadzone(self.sticks[3], self.params["MPC_HOLD_DZ"])
        self._yaw = math.remainder(self._yaw + rate * dt, 2 * math.pi)
        return rate

    def position_setpoint(self, pos, yaw: float, dt: float) -> Setpoint:
        """POSCTL."""
        p = self.params
        dz = p["MPC_HOLD_DZ"]
        fwd, right = _deadzone(self.sticks[0], dz), _deadzone(self.sticks[1], dz)
        z, vz = self._vertical(pos)
        rate = self._yaw_rate(dt)
        if fwd == 0.0 and right == 0.0:
            if self._hold_xy is None:
                self._hold_xy = (pos[0], pos[1])
            return Setpoint(position=(*self._hold_xy, z), velocity=(0.0, 0.0, vz),
                            yaw=self._yaw, yaw_rate=rate)
        self._hold_xy = None
        v = p["MPC_VEL_MANUAL"]
        c, s = math.cos(yaw), math.sin(yaw)
        vn, ve = v * (fwd * c - right * s), v * (fwd * s + right * c)
        return Setpoint(position=(NAN, NAN, z), velocity=(vn, ve, vz), yaw=self._yaw,
                        yaw_rate=rate)

    def attitude_target(self, mode: Px4Mode, vel, dt: float, hover: float) -> AttitudeTarget:
        """ALTCTL, STABILIZED and MANUAL: the tilt the sticks ask for, and a thrust; `hover`
        is the hover thrust flown on (the estimate once valid, as mc_att_control's throttle
        curve takes it)."""
        p = self.params
        tilt = math.radians(p["MPC_MAN_TILT_MAX"])
        pitch = -self.sticks[0] * tilt                # stick forward: nose down
        roll = self.sticks[1] * tilt
        self._yaw_rate(dt)
        q = quat_from_euler(roll, pitch, self._yaw)
        if mode in (Px4Mode.STABILIZED, Px4Mode.MANUAL):
            t = self.sticks[2]
            thrust = (p["MPC_MANTHR_MIN"] + (hover - p["MPC_MANTHR_MIN"]) * 2.0 * t if t < 0.5
                      else hover + (p["MPC_THR_MAX"] - hover) * (2.0 * t - 1.0))
        else:
            acc = p["MPC_Z_VEL_P_ACC"] * (self._down_rate() - vel[2])
            thrust = hover * (1.0 - acc / G_M_S2) / max(0.3, math.cos(roll) * math.cos(pitch))
        return AttitudeTarget(q, (0.0, 0.0, 0.0), min(p["MPC_THR_MAX"], max(0.0, thrust)))

    def rate_target(self) -> AttitudeTarget:
        """ACRO: body rates (FRD) from the sticks, thrust = throttle (0 .. 1)."""
        p = self.params
        x, y, z, r = self.sticks
        e, g = p["MC_ACRO_EXPO"], p["MC_ACRO_SUPEXPO"]
        rates = (math.radians(p["MC_ACRO_R_MAX"]) * superexpo(y, e, g),
                 math.radians(p["MC_ACRO_P_MAX"]) * superexpo(-x, e, g),   # forward: nose down
                 math.radians(p["MC_ACRO_Y_MAX"]) * superexpo(r, p["MC_ACRO_EXPO_Y"],
                                                              p["MC_ACRO_SUPEXPOY"]))
        return AttitudeTarget(None, rates, min(1.0, max(0.0, z)))
