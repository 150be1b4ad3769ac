"""The messages the flight software exchanges, as PX4's uORB topics do, kept apart from both
the world and the flight software as PX4's `msg/` is.

Sensor samples come in (`sensor_gps`, `sensor_baro`, the IMU and magnetometer as FRD
tuples), setpoints flow between the modules (`trajectory_setpoint`,
`vehicle_attitude_setpoint`), actuator commands go out. A `SensorBus` is what the flight
controller polls for samples when its tasks fall due, as PX4's drivers poll their chips: in
simulation the world provides one, on hardware the drivers would. `sim/` and `px4/` both
import this module; neither imports the other.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

NAN = float("nan")

Vector3 = tuple[float, float, float]


@dataclass
class GpsFix:
    """sensor_gps: one GNSS fix."""
    time_us: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    vel_ned_m_s: Vector3
    eph_m: float
    epv_m: float
    sacc_m_s: float
    fix_type: int
    satellites: int


@dataclass
class BaroSample:
    """sensor_baro: static pressure and the pressure altitude it gives."""
    pressure_pa: float
    altitude_m: float
    temperature_c: float


class SensorBus(Protocol):
    """The sensors as the flight controller sees them: each call returns a fresh sample."""

    def imu(self):
        """Gyro (rad/s) then accelerometer (m/s^2), body FRD: a float64 array of 6 that the
        next sample overwrites."""

    def mag(self) -> Vector3:
        """Magnetic field in body FRD, gauss."""

    def baro(self) -> BaroSample: ...

    def gps(self, time_us: int) -> GpsFix | None:
        """A fix, or None while the receiver has none."""


@dataclass
class Setpoint:
    """A trajectory setpoint in local NED; NaN components are not controlled (PX4 semantics).

    Position components with a finite value are held with P control and the velocity is a
    feed-forward; without position, velocity is the setpoint. Acceleration is feed-forward.
    """
    position: tuple[float, float, float] = (NAN, NAN, NAN)
    velocity: tuple[float, float, float] = (NAN, NAN, NAN)
    acceleration: tuple[float, float, float] = (NAN, NAN, NAN)
    yaw: float = NAN
    yaw_rate: float = NAN

    def is_valid(self) -> bool:
        """Each axis needs a position or a velocity; nothing may be infinite."""
        values = (*self.position, *self.velocity, *self.acceleration, self.yaw, self.yaw_rate)
        if any(math.isinf(v) for v in values):
            return False
        return all(not (math.isnan(p) and math.isnan(v))
                   for p, v in zip(self.position, self.velocity))


@dataclass(frozen=True)
class AttitudeTarget:
    """Offboard attitude (q) or body-rate target with collective thrust in [0, 1]."""
    q: tuple[float, float, float, float] | None
    body_rates: Vector3
    thrust: float
