"""The bridge that joins the simulated world and the flight software for one UAV.

Each physics tick: the actuator commands the flight controller published reach the JSBSim
rotors, the world steps, and the flight controller runs on samples of that world through a
`SensorBus`. Truth is exposed for logging and test harnesses, never fed to the flight
software. Several vehicles share one SimClock and step in lockstep (`Simulation`).
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from froshe_flight.mavlink.dialect import mavlink as M

from froshe_flight.clock import SimClock
from froshe_flight.frames import GeoOrigin
from froshe_flight.jit import kernel
from froshe_flight.px4.autopilot import Autopilot
from froshe_flight.px4.failure_injector import OFF, OK, STUCK, WRONG
from froshe_flight.px4.flight_controller import FlightController, Rates
from froshe_flight.px4.params import Params
from froshe_flight.settings import load_settings
from froshe_flight.sim.airframe import Airframe, load_airframe
from froshe_flight.sim.dynamics import JSBSimDynamics
from froshe_flight.sim.sensors import Barometer, Gps, Imu, Magnetometer

DEFAULT_HOME = (47.397742, 8.545594, 488.0)      # PX4 SITL's default home (Zurich)


class _WorldSensors:
    """The SensorBus of a simulated vehicle: each sample is taken from JSBSim truth, unless
    a failure is injected (off: nothing; stuck: the last sample again, its time stamp
    included, as PX4 SITL's failure injection repeats it; wrong GPS: 100 m north)."""

    WRONG_GPS_NORTH_M = 100.0

    def __init__(self, vehicle: "Vehicle"):
        v = vehicle
        self.v = v
        self.failures = v.fc.failures
        self.imu = functools.partial(v.imu.sample, v.dyn)
        self._last: dict[int, object] = {}

    def _failed(self, unit: int, take):
        state = self.failures.state(unit) if self.failures.failures else OK
        if state == OK:
            sample = self._last[unit] = take()
            return sample
        if state == STUCK:
            return self._last.get(unit)
        return None if state == OFF else take()

    def mag(self):
        return self._failed(M.FAILURE_UNIT_SENSOR_MAG, lambda: self.v.mag.sample(self.v.dyn))

    def baro(self):
        return self._failed(M.FAILURE_UNIT_SENSOR_BARO, lambda: self.v.baro.sample(self.v.dyn))

    def gps(self, time_us: int):
        v = self.v
        fix = self._failed(M.FAILURE_UNIT_SENSOR_GPS, lambda: v.gps.sample(time_us))
        if fix is None or not self.failures.failures:
            return fix
        state = self.failures.state(M.FAILURE_UNIT_SENSOR_GPS)
        if state == WRONG:
            return dataclasses.replace(fix, lat_deg=fix.lat_deg + self.WRONG_GPS_NORTH_M / 111_320.0)
        return fix


@kernel("void(float64[::1], float64[:, ::1], float64[::1])")
def esc_outputs(commands, esc, out):
    """Rotor speed per ESC output (rad/s) from actuator_motors `commands`; esc rows
    (SIM_GZ_EC_MIN, MAX, DIS)."""
    for i in range(out.shape[0]):
        u = commands[i] if i < commands.shape[0] else math.nan
        if u != u:
            out[i] = esc[i, 2]
        else:
            lo = esc[i, 0]
            out[i] = lo + (esc[i, 1] - lo) * (0.0 if u < 0.0 else 1.0 if u > 1.0 else u)


class Vehicle:
    """A simulated multirotor: JSBSim airframe and sensors, flown by its flight controller."""

    def __init__(self, clock: SimClock, airframe: str | Airframe = "x500",
                 home: tuple[float, float, float] = DEFAULT_HOME, yaw_rad: float = 0.0,
                 seed: int = 0, settings: dict | None = None,
                 param_overrides: dict | None = None):
        self.clock = clock
        self.airframe = load_airframe(airframe) if isinstance(airframe, str) else airframe
        self.settings = settings or load_settings()
        if self.settings["rates_hz"]["physics"] != clock.physics_rate_hz:
            raise ValueError("settings rates_hz.physics must equal the clock's physics rate")
        params = Params(overrides={**self.airframe.px4_params(), **(param_overrides or {})},
                        source=f"airframe {self.airframe.name}")
        self.spawn_origin = GeoOrigin(*home)
        self.dyn = JSBSimDynamics(self.airframe, clock.dt_s, home[0], home[1], home[2], yaw_rad)
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]
        s = self.settings
        self.imu = Imu(s["imu"], s["rates_hz"]["imu"], rngs[0])
        self.gps = Gps(s["gps"], s["rates_hz"]["gps"], clock.dt_us, rngs[1])
        self.baro = Barometer(s["baro"], s["rates_hz"]["baro"], rngs[2])
        self.mag = Magnetometer(s["mag"], rngs[3])
        self.fc = FlightController(clock, params, Rates.from_settings(clock, s["rates_hz"]))
        self._sensors = _WorldSensors(self)
        self._outputs_seq = self.fc.outputs_seq
        self._motors = len(self.airframe.rotors)
        self._esc = [tuple(f"SIM_GZ_EC_{k}{i + 1}" for k in ("MIN", "MAX", "DIS"))
                     for i in range(self._motors)]
        self._esc_table = np.zeros((self._motors, 3))     # MIN, MAX, DIS per output
        self._esc_out = np.zeros(self._motors)
        self._esc_version = None
        self._gps_version = None

    @property
    def params(self) -> Params:
        return self.fc.params

    @property
    def ekf(self):
        return self.fc.ekf

    # --- one physics tick ----------------------------------------------------------------
    def step(self) -> None:
        """Advance physics one tick, run the flight software on the new samples and hand its
        actuator commands to the rotors."""
        fc, dyn = self.fc, self.dyn
        if fc.outputs_seq != self._outputs_seq:
            self._apply_outputs()              # e.g. a disarm commanded since the last tick
        p = fc.params
        if p.version != self._gps_version:
            self._gps_version = p.version
            self.gps.enabled = not p["SIM_GPS_BLOCK"]      # PX4 SITL's simulated outage
        dyn.step()
        self.gps.measure(dyn, self.clock.time_us)
        fc.step(self._sensors)
        if fc.outputs_seq != self._outputs_seq:
            self._apply_outputs()

    def _apply_outputs(self) -> None:
        fc = self.fc
        self._outputs_seq = fc.outputs_seq
        self.dyn.set_motor_commands(self._motor_commands(fc.motor_commands))

    def _motor_commands(self, commands: np.ndarray) -> list[float]:
        """PX4's gz bridge ESC outputs: actuator_motors u in [0, 1] becomes the rotor speed
        SIM_GZ_EC_MIN + (MAX - MIN) * u rad/s (idle at MIN), a stopped motor (NaN) gets
        SIM_GZ_EC_DIS. Outputs beyond CA_ROTOR_COUNT get nothing; rotors the mixer lacks
        are stopped; a motor injected off turns no more."""
        p = self.fc.params
        if p.version != self._esc_version:             # PX4's parameter_update
            self._esc_version = p.version
            for i, names in enumerate(self._esc):
                self._esc_table[i] = [p[k] for k in names]
        esc_outputs(commands, self._esc_table, self._esc_out)
        out = self._esc_out.tolist()
        if self.fc.failures.failures:
            for i in self.fc.failures.motors_off(self._motors):
                out[i] = 0.0
        return out

    # --- truth (harness and logs only; never fed back to control) ------------------------
    @property
    def local_origin(self) -> GeoOrigin:
        """The frame the estimate lives in: the EKF origin once set, else the spawn point."""
        return self.fc.ekf.origin or self.spawn_origin

    def truth_position_ned(self) -> tuple[float, float, float]:
        return self.local_origin.to_ned(*self.dyn.geodetic_rad())

    def truth_velocity_ned(self) -> tuple[float, float, float]:
        return self.dyn.velocity_ned_m_s()

    def truth_euler(self) -> tuple[float, float, float]:
        return self.dyn.euler_rad()


class Simulation:
    """Vehicles sharing one clock, stepped in lockstep."""

    def __init__(self, clock: SimClock, vehicles: list | None = None):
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


class SitlVehicle:
    """One `froshe sitl` instance: a simulated vehicle, its emulated PX4 autopilot and, in a
    world, the companion LiDAR whose scans the autopilot publishes as OBSTACLE_DISTANCE."""

    def __init__(self, vehicle: Vehicle, autopilot: Autopilot):
        self.vehicle = vehicle
        self.autopilot = autopilot
        self.lidar = None
        self.world_origin: GeoOrigin | None = None
        self._lidar_div = 0

    def attach_lidar(self, lidar, world_origin: GeoOrigin) -> None:
        """Scan `lidar` from the truth pose and attitude in `world_origin`'s frame at its own rate."""
        self.lidar = lidar
        self.world_origin = world_origin
        self._lidar_div = self.vehicle.clock.divider(lidar.cfg.rate_hz, "lidar rate")
        self.autopilot.obstacle_rate_hz = lidar.cfg.rate_hz

    def truth_position_world(self) -> tuple[float, float, float]:
        """NED position in the world's frame (the frame trees and the area are given in)."""
        return self.world_origin.to_ned(*self.vehicle.dyn.geodetic_rad())

    def step(self) -> None:
        ap = self.autopilot
        ap.update()
        self.vehicle.step()
        if self.lidar is not None and self.vehicle.clock.tick % self._lidar_div == 0:
            links = ap.scan_links()
            if links:                                  # nobody wants this scan: not taken
                n, e, d = self.truth_position_world()
                roll, pitch, yaw = self.vehicle.dyn.euler_rad()
                ap.publish_scan(self.lidar.scan(n, e, -d, yaw, roll=roll, pitch=pitch), self.lidar.cfg, links)
        ap.publish()
