"""One UAV: JSBSim dynamics, sensors, EKF and the control cascade, stepped on the shared clock.

Control flies on the EKF estimate only; truth is exposed for logging and test harnesses.
Several vehicles share one SimClock and step in lockstep (`Simulation`).
"""
from __future__ import annotations

from math import sqrt  # rotor thrust fraction -> command (thrust ~ omega^2 ~ command^2)
from dataclasses import dataclass

import numpy as np

from froshe_flight.airframe import Airframe, load_airframe
from froshe_flight.allocation import ControlAllocator
from froshe_flight.clock import SimClock
from froshe_flight.control import (AttitudeController, PositionController, RateController,
                                   Setpoint)
from froshe_flight.dynamics import JSBSimDynamics
from froshe_flight.estimation import Ekf
from froshe_flight.frames import GeoOrigin
from froshe_flight.params import Params
from froshe_flight.sensors import Barometer, Gps, Imu, Magnetometer
from froshe_flight.settings import load_settings

DEFAULT_HOME = (47.397742, 8.545594, 488.0)      # PX4 SITL's default home (Zurich)


@dataclass(frozen=True)
class Rates:
    """Physics ticks per period of each task (derived from the Hz figures, checked)."""
    imu: int
    rate_control: int
    attitude_control: int
    position_control: int
    ekf_propagate: int
    ekf_predict: int
    gps: int
    baro: int
    mag: int

    @classmethod
    def from_settings(cls, clock: SimClock, rates_hz: dict) -> "Rates":
        return cls(**{name: clock.divider(rates_hz[name], f"rates_hz.{name}")
                      for name in cls.__dataclass_fields__})


@dataclass(frozen=True)
class AttitudeTarget:
    """Offboard attitude (q) or body-rate target with collective thrust in [0, 1]."""
    q: tuple[float, float, float, float] | None
    body_rates: tuple[float, float, float]
    thrust: float


class Vehicle:
    """A simulated multirotor flying its setpoint on its own estimated state."""

    def __init__(self, clock: SimClock, airframe: str | Airframe = "x500",
                 home: tuple[float, float, float] = DEFAULT_HOME, yaw_rad: float = 0.0,
                 seed: int = 0, settings: dict | None = None,
                 param_overrides: dict | None = None):
        self.clock = clock
        self.airframe = load_airframe(airframe) if isinstance(airframe, str) else airframe
        self.settings = settings or load_settings()
        if self.settings["rates_hz"]["physics"] != clock.physics_rate_hz:
            raise ValueError("settings rates_hz.physics must equal the clock's physics rate")
        self.rates = Rates.from_settings(clock, self.settings["rates_hz"])
        self.params = Params(overrides={**self.airframe.param_defaults, **(param_overrides or {})},
                             source=f"airframe {self.airframe.name}")
        self.spawn_origin = GeoOrigin(*home)
        self.dyn = JSBSimDynamics(self.airframe, clock.dt_s, home[0], home[1], home[2], yaw_rad)
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]
        s = self.settings
        self.imu = Imu(s["imu"], s["rates_hz"]["imu"], rngs[0])
        self.gps = Gps(s["gps"], rngs[1])
        self.baro = Barometer(s["baro"], s["rates_hz"]["baro"], rngs[2])
        self.mag = Magnetometer(s["mag"], rngs[3])
        self.ekf = Ekf(self.params, tuple(s["mag"]["field_ned_gauss"]))
        r = self.rates
        dt = clock.dt_s
        self.position_control = PositionController(self.params, dt * r.position_control)
        self.attitude_control = AttitudeController(self.params)
        self.rate_control = RateController(self.params, dt * r.rate_control)
        self.allocator = ControlAllocator(self.airframe)
        self.armed = False
        self.setpoint = Setpoint()
        self.attitude_target: AttitudeTarget | None = None    # offboard attitude/rate control
        self.last_gps = None
        self.gyro = (0.0, 0.0, 0.0)
        self.accel = (0.0, 0.0, 0.0)
        self.q_sp = (1.0, 0.0, 0.0, 0.0)
        self.thrust_sp = 0.0
        self.rates_sp = [0.0, 0.0, 0.0]
        self.torque_sp = [0.0, 0.0, 0.0]
        self.yaw_rate_ff = 0.0
        self.rotor_thrust = [0.0] * len(self.airframe.rotors)
        self.ground_down_m = 0.0
        self.is_landed = True
        self._imu_dt = dt * r.imu
        self._ekf_dt = dt * r.ekf_propagate
        if r.ekf_propagate % r.imu:
            raise ValueError("rates_hz.ekf_propagate must divide rates_hz.imu")
        self._dang, self._dvel = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]   # IMU deltas since propagate

    # --- commands ------------------------------------------------------------------------
    def arm(self) -> None:
        self.armed = True
        self.ground_down_m = self.ekf.p[2]
        self.position_control.reset()
        self.position_control.yaw_sp = self.ekf.euler[2]
        self.rate_control.reset()

    def disarm(self) -> None:
        self.armed = False
        self.rotor_thrust = [0.0] * len(self.rotor_thrust)
        self.dyn.set_motor_commands(self.rotor_thrust)

    @property
    def landed(self) -> bool:
        """Near the ground it armed on and not climbing (freezes the integrators)."""
        return self.ekf.p[2] > self.ground_down_m - 0.15 and self.thrust_sp < \
            self.params["MPC_THR_HOVER"] and self.ekf.v[2] > -0.2

    # --- one physics tick ----------------------------------------------------------------
    def step(self) -> None:
        """Advance physics by one tick, then run the sensor, estimator and control tasks due."""
        self.dyn.step()
        tick = self.clock.tick
        r, ekf = self.rates, self.ekf
        time_us = self.clock.time_us
        if tick % r.imu == 0:
            self.gyro, self.accel = g, a = self.imu.sample(self.dyn)
            dt, da, dv = self._imu_dt, self._dang, self._dvel
            da[0] += g[0] * dt; da[1] += g[1] * dt; da[2] += g[2] * dt
            dv[0] += a[0] * dt; dv[1] += a[1] * dt; dv[2] += a[2] * dt
        if tick % r.ekf_propagate == 0:
            if ekf.initialised:
                ekf.propagate(self._dang, self._dvel, self._ekf_dt, time_us)
            self._dang, self._dvel = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        mag = self.mag.sample(self.dyn) if tick % r.mag == 0 else None
        if not ekf.initialised:
            if mag is not None and time_us >= 500_000:   # let the landing gear settle first
                ekf.initialise(self.accel, mag)
            return
        if tick % r.ekf_predict == 0:
            ekf.predict_covariance()
        baro = self.baro.sample(self.dyn) if tick % r.baro == 0 else None
        fix = self.gps.sample(self.dyn, time_us) if tick % r.gps == 0 else None
        if fix is not None:
            self.last_gps = fix
        if mag is not None or baro is not None or fix is not None:
            ekf.fuse(fix, baro, mag)
        if not self.armed:
            return
        att = self.attitude_target
        if tick % r.position_control == 0:
            self.is_landed = landed = self.landed
            if att is None:
                self.q_sp, self.thrust_sp, self.yaw_rate_ff = self.position_control.update(
                    self.setpoint, ekf.p, ekf.v, ekf.euler[2], landed)
            else:
                self.position_control.reset()
                self.q_sp = att.q if att.q is not None else ekf.q
                self.thrust_sp, self.yaw_rate_ff = att.thrust, 0.0
        else:
            landed = self.is_landed
        if tick % r.attitude_control == 0:
            if att is not None and att.q is None:
                self.rates_sp = list(att.body_rates)
            else:
                self.rates_sp = self.attitude_control.update(ekf.q, self.q_sp, self.yaw_rate_ff)
        if tick % r.rate_control == 0:
            bg = ekf.bg
            g = self.gyro
            self.torque_sp = self.rate_control.update(
                self.rates_sp, (g[0] - bg[0], g[1] - bg[1], g[2] - bg[2]), landed)
            t = self.torque_sp
            self.rotor_thrust = self.allocator.allocate(t[0], t[1], t[2], self.thrust_sp)
            self.dyn.set_motor_commands([sqrt(u) if u > 0.0 else 0.0 for u in self.rotor_thrust])

    # --- truth (harness and logs only; never fed back to control) ------------------------
    @property
    def local_origin(self) -> GeoOrigin:
        """The frame the estimate lives in: the EKF origin once set, else the spawn point."""
        return self.ekf.origin or self.spawn_origin

    def truth_position_ned(self) -> tuple[float, float, float]:
        return self.local_origin.to_ned(*self.dyn.geodetic_rad())

    def truth_velocity_ned(self) -> tuple[float, float, float]:
        return self.dyn.velocity_ned_m_s()

    def truth_euler(self) -> tuple[float, float, float]:
        return self.dyn.euler_rad()


class Simulation:
    """Vehicles sharing one clock, stepped in lockstep."""

    def __init__(self, clock: SimClock, vehicles: list[Vehicle] | None = None):
        self.clock = clock
        self.vehicles = list(vehicles or [])

    def step(self) -> None:
        self.clock.advance()
        for v in self.vehicles:
            v.step()

    def run(self, seconds: float, each_tick=None) -> None:
        for _ in range(self.clock.ticks(seconds)):
            self.step()
            if each_tick is not None:
                each_tick()


def wait_until(sim: Simulation, condition, timeout_s: float) -> bool:
    """Step until `condition()` holds or `timeout_s` of simulated time passes."""
    for _ in range(sim.clock.ticks(timeout_s)):
        if condition():
            return True
        sim.step()
    return bool(condition())

