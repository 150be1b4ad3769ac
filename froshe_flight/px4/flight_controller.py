"""The flight controller's per-tick core: estimator and control cascade, each at its own rate.

It polls a `SensorBus` for samples as its tasks fall due and publishes actuator commands;
it never sees the world those samples came from. Control flies on the EKF estimate only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from froshe_flight.clock import SimClock
from froshe_flight.frames import G_M_S2
from froshe_flight.jit import kernel
from froshe_flight.px4.control.attitude_control import AttitudeController
from froshe_flight.px4.control.control_allocation import (MAX_ROTORS, ControlAllocator,
                                                         allocate_rotors)
from froshe_flight.px4.control.mathlib import hypot
from froshe_flight.px4.estimator import Ekf
from froshe_flight.px4.failure_injector import FailureInjector
from froshe_flight.px4.hover_thrust_estimator import HoverThrustEstimator, hte_update
from froshe_flight.px4.params import Params
from froshe_flight.px4.control.position_control import PositionController
from froshe_flight.px4.control.rate_control import ROW_SAT, ROW_TORQUE, RateController, rate_pid
from froshe_flight.msg import AttitudeTarget, BaroSample, GpsFix, SensorBus, Setpoint


_ESC_RANGE = tuple((f"SIM_GZ_EC_MIN{i + 1}", f"SIM_GZ_EC_MAX{i + 1}") for i in range(MAX_ROTORS))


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


class FlightController:
    """EKF + position / attitude / rate control + allocation for one multirotor."""

    def __init__(self, clock: SimClock, params: Params, rates: Rates):
        self.clock = clock
        self.params = params
        self.rates = rates
        self.ekf = Ekf(params)
        r, dt = rates, clock.dt_s
        # mc_pos_control runs on every vehicle_local_position, i.e. every estimator output
        self.position_control = PositionController(params, dt * r.ekf_propagate)
        self.hover_thrust_estimator = HoverThrustEstimator(params)
        self._in_air = False
        self.attitude_control = AttitudeController(params)
        self.rate_control = RateController(params, dt * r.rate_control)
        self.failures = FailureInjector()
        self.allocator = ControlAllocator(params, self.failures)
        self.armed = False
        self.setpoint = Setpoint()
        self.attitude_target: AttitudeTarget | None = None    # offboard attitude/rate control
        self.last_gps: GpsFix | None = None
        self.last_baro: BaroSample | None = None
        self.last_mag = (0.0, 0.0, 0.0)
        # the IMU path's state, updated in place by _imu_tick: last gyro, last accel, PX4
        # vehicle_imu's vibration metric, delta angle and velocity since the last propagate,
        # then the interval handed to the last propagate
        self._imu = np.zeros(_IMU_SIZE)
        self.q_sp = (1.0, 0.0, 0.0, 0.0)
        self.thrust_sp = 0.0
        self.rates_sp = np.zeros(3)                     # written in place by attitude control
        self.torque_sp = self.rate_control.torque
        self.yaw_rate_ff = 0.0
        self.rotor_thrust = [0.0] * self.allocator.n
        self._params_version = self._failures_version = -1     # cached parameters: stale
        self._thr_mdl_fac = 0.0
        self._commands = np.zeros(self.allocator.n)        # the motor outputs the rate loop writes
        # actuator_motors: 0..1 per motor, NaN = stopped (the output's disarmed value)
        self.motor_commands = np.full(self.allocator.n, math.nan)
        self.outputs_seq = 0                              # bumped on every new actuator command
        self.ground_down_m = 0.0
        self.is_landed = True
        self._motor_test: dict[int, tuple[float, int]] = {}   # motor -> (command, until_us)
        self._imu_dt = dt * r.imu
        self._ekf_dt = dt * r.ekf_propagate
        if r.ekf_propagate % r.imu:
            raise ValueError("rates_hz.ekf_propagate must divide rates_hz.imu")
        self._accel_mean = (0.0, 0.0, 0.0)        # specific force over the last propagate, FRD
        self._schedule = _schedule(r)

    # --- commands ------------------------------------------------------------------------
    def arm(self) -> None:
        self._motor_test.clear()
        self.armed = True
        self.ground_down_m = self.ekf.p[2]
        self.position_control.reset()
        self.position_control.yaw_sp = self.ekf.euler[2]
        self.position_control.hover_thrust = self.params["MPC_THR_HOVER"]
        self.rate_control.reset()
        self.hover_thrust_estimator.reset()
        self._in_air = False

    def disarm(self) -> None:
        self.armed = False
        self.rotor_thrust = [0.0] * len(self.rotor_thrust)
        self.hover_thrust_estimator.reset()
        self._publish(np.full(len(self.rotor_thrust), math.nan))

    def actuator_test(self, motor: int, command: float, until_us: int) -> None:
        """Spin one motor at `command` (0..1) until `until_us`; NaN or a past time stops it."""
        if until_us <= self.clock.time_us or command != command:
            self._motor_test.pop(motor, None)
        else:
            self._motor_test[motor] = (min(1.0, max(0.0, command)), until_us)
        self._publish_motor_test()

    def _publish_motor_test(self) -> None:
        now = self.clock.time_us
        self._motor_test = {m: t for m, t in self._motor_test.items() if t[1] > now}
        out = np.full(self.allocator.n, math.nan)
        for m, (u, _) in self._motor_test.items():
            if m < len(out):
                out[m] = u
        self._publish(out)

    @property
    def gyro(self) -> tuple[float, float, float]:
        """The last IMU sample's rates, body FRD rad/s."""
        return tuple(self._imu[_GYRO:_GYRO + 3].tolist())

    @property
    def accel(self) -> tuple[float, float, float]:
        """The last IMU sample's specific force, body FRD m/s^2."""
        return tuple(self._imu[_ACCEL:_ACCEL + 3].tolist())

    @property
    def accel_vibration(self) -> list[float]:
        """PX4 vehicle_imu's vibration metric: the low-passed change of acceleration."""
        return self._imu[_VIB:_VIB + 3].tolist()

    @property
    def hover_thrust(self) -> float:
        """The hover thrust flown on: the estimator's once valid (MPC_USE_HTE), else
        MPC_THR_HOVER; the throttle curve of the manual modes centres on it too."""
        return self.position_control.hover_thrust

    @property
    def landed(self) -> bool:
        """Near the ground it armed on and not climbing (freezes the integrators)."""
        return self.ekf.p[2] > self.ground_down_m - 0.15 and self.thrust_sp < \
            self.position_control.hover_thrust and self.ekf.v[2] > -0.2

    def esc_thrust_fractions(self) -> list[float]:
        """Fraction of full thrust each rotor makes at its ESC output, (omega / MAX)^2 with
        omega = SIM_GZ_EC_MIN + (MAX - MIN) u: the simulated pack's load (the mixer's own
        thrust model is linear in u, the rotor's is not)."""
        p, out = self.params, []
        for u, (k_min, k_max) in zip(self.motor_commands.tolist(), _ESC_RANGE):   # plain floats
            lo, hi = p[k_min], p[k_max]
            w = 0.0 if u != u or hi <= 0 else (lo + (hi - lo) * u) / hi
            out.append(w * w)
        return out

    def _publish(self, commands: np.ndarray) -> None:
        self.motor_commands = commands
        self.outputs_seq += 1

    # --- one physics tick ----------------------------------------------------------------
    def step(self, sensors: SensorBus) -> None:
        """Run the sensor, estimator and control tasks due at this tick."""
        clock = self.clock
        imu, propagate, mag_due, predict, baro_due, gps_due, attitude, rate = \
            self._schedule[clock.tick % len(self._schedule)]
        ekf = self.ekf
        time_us = clock.time_us
        if imu:
            _imu_tick(sensors.imu(), self._imu, self._imu_dt, propagate)
        if propagate:
            d = self._imu[_INTERVAL:_INTERVAL + 6].tolist()
            if ekf.initialised:
                ekf.propagate(d[0:3], d[3:6], self._ekf_dt, time_us)
            k = 1.0 / self._ekf_dt
            self._accel_mean = (d[3] * k, d[4] * k, d[5] * k)
        mag = sensors.mag() if mag_due else None
        if mag is not None:
            self.last_mag = mag
        if not ekf.initialised:
            if mag is not None and time_us >= 500_000:   # let the landing gear settle first
                ekf.initialise(self.accel, mag)
            return
        if predict:
            ekf.predict_covariance()
        baro = sensors.baro() if baro_due else None
        fix = sensors.gps(time_us) if gps_due else None
        if fix is not None:
            self.last_gps = fix
        if baro is not None:
            self.last_baro = baro
        if mag is not None or baro is not None or fix is not None:
            ekf.fuse(fix, baro, mag)
        if not self.armed:
            if self._motor_test and rate:
                self._publish_motor_test()
            return
        att = self.attitude_target
        if propagate:
            self.is_landed = landed = self.landed
            self._hover_thrust_estimate(landed)
            if att is None:
                self.q_sp, self.thrust_sp, self.yaw_rate_ff = self.position_control.update(
                    self.setpoint, ekf.p, ekf.v, landed)
            else:
                self.position_control.reset()
                self.q_sp = att.q if att.q is not None else ekf.q
                self.thrust_sp, self.yaw_rate_ff = att.thrust, 0.0
        else:
            landed = self.is_landed
        if attitude:
            if att is not None and att.q is None:
                self.rates_sp[:] = att.body_rates
            else:
                self.attitude_control.update(ekf.q, self.q_sp, self.yaw_rate_ff, self.rates_sp)
        if rate:
            self._rate_control(landed)

    def _rate_control(self, landed: bool) -> None:
        """Rate control, allocation and the motor outputs, on cached parameters (re-read
        after a parameter change, as PX4's modules do on parameter_update)."""
        rc, alloc = self.rate_control, self.allocator
        if self.params.version != self._params_version or \
                self.failures.version != self._failures_version:
            self._params_version = self.params.version
            self._failures_version = self.failures.version
            rc.refresh()
            alloc.refresh()
            self._thr_mdl_fac = self.params["THR_MDL_FAC"]
            if self._commands.shape[0] != alloc.n:
                self._commands = np.zeros(alloc.n)
        bg = self.ekf.bg
        alloc.saturated = _rate_tick(
            rc.mem, self.rates_sp, self._imu, bg[0], bg[1], bg[2], landed, rc.dt,
            alloc.rows, alloc.exact, alloc.status, alloc.u, self.thrust_sp, self._thr_mdl_fac,
            self._commands)
        self.torque_sp = rc.torque
        self.rotor_thrust = alloc.u
        self._publish(self._commands)

    def _hover_thrust_estimate(self, landed: bool) -> None:
        """mc_hover_thrust_estimator on this estimator output: armed and in the air (1 m above
        the ground it armed on, until landed), fuse the upward acceleration against the
        allocated thrust's upward part; a valid estimate becomes the controller's hover thrust."""
        hte, ekf = self.hover_thrust_estimator, self.ekf
        if landed:
            self._in_air = False
        elif self.ground_down_m - ekf.p[2] > 1.0:
            self._in_air = True
        if not self._in_air:
            hte.invalidate()
            return
        w, x, y, z = ekf.q
        f, ba, v = self._accel_mean, ekf.ba, ekf.v
        hte.refresh()
        valid = _hover_thrust_tick(
            hte.state, hte.gains, w, x, y, z, f[0], f[1], f[2], ba[0], ba[1], ba[2],
            self.thrust_sp, self.allocator.unallocated[3], v[0], v[1], v[2], self._ekf_dt,
            self.clock.time_us * 1e-6)
        if valid and self.params["MPC_USE_HTE"]:
            self.position_control.update_hover_thrust(hte.hover_thrust)


_GYRO, _ACCEL, _VIB, _DANG, _DVEL, _INTERVAL = 0, 3, 6, 9, 12, 15     # rows of the IMU state
_IMU_SIZE = 21


def _schedule(r: Rates) -> tuple[tuple[bool, ...], ...]:
    """Which tasks fall due at each tick of one hyperperiod (the least common multiple of
    the task dividers): (imu, ekf propagate, mag, ekf predict, baro, gps, attitude, rate)."""
    dividers = (r.imu, r.ekf_propagate, r.mag, r.ekf_predict, r.baro, r.gps,
                r.attitude_control, r.rate_control)
    return tuple(tuple(t % d == 0 for d in dividers) for t in range(math.lcm(*dividers)))


@kernel("void(float64[::1], float64[::1], float64, boolean)")
def _imu_tick(sample, imu, dt, propagate):
    """Take an IMU sample [gyro, accel]: the vibration metric (low-passed change of
    acceleration), the deltas integrated; on a propagate tick the deltas become the
    interval handed to the estimator and start again from zero."""
    for j in range(3):
        a = sample[3 + j]
        imu[_VIB + j] += 0.01 * (abs(a - imu[_ACCEL + j]) - imu[_VIB + j])
        imu[_GYRO + j] = sample[j]
        imu[_ACCEL + j] = a
        imu[_DANG + j] += sample[j] * dt
        imu[_DVEL + j] += a * dt
    if propagate:
        for j in range(6):
            imu[_INTERVAL + j] = imu[_DANG + j]
            imu[_DANG + j] = 0.0


@kernel("float64(float64, float64)")
def thrust_to_command(thrust: float, fac: float) -> float:
    """Invert PX4's thrust model rel_thrust = fac * u^2 + (1 - fac) * u (FunctionMotors)."""
    if thrust <= 0.0:
        return 0.0
    if fac <= 0.0:
        return thrust
    b = 1.0 - fac
    return -b / (2.0 * fac) + math.sqrt(b * b / (4.0 * fac * fac) + thrust / fac)


@kernel("boolean(float64[:, ::1], float64[::1], float64[::1], float64, float64, float64, "
        "boolean, float64, float64[:, ::1], boolean, float64[::1], float64[::1], float64, "
        "float64, float64[::1])")
def _rate_tick(rc_mem, rates_sp, imu, b0, b1, b2, landed, dt, rows, exact, status, u,
               thrust_sp, fac, commands):
    """The 250 Hz path in one call: the allocator's last saturation to the rate controller,
    rate PID on the bias-corrected gyro (the IMU state's first row), allocation with
    desaturation, thrust model inverse. Returns whether a rotor was clipped."""
    for j in range(6):
        rc_mem[ROW_SAT, j] = status[4 + j]
    rate_pid(rc_mem, rates_sp, imu[_GYRO] - b0, imu[_GYRO + 1] - b1, imu[_GYRO + 2] - b2,
             landed, dt)
    saturated = allocate_rotors(rows, exact, rc_mem[ROW_TORQUE, 0], rc_mem[ROW_TORQUE, 1],
                                rc_mem[ROW_TORQUE, 2], thrust_sp, u, status)
    for i in range(u.shape[0]):
        commands[i] = thrust_to_command(u[i], fac)
    return saturated


@kernel("boolean(float64[::1], float64[::1], float64, float64, float64, float64, float64, "
        "float64, float64, float64, float64, float64, float64, float64, float64, float64, "
        "float64, float64, float64)")
def _hover_thrust_tick(state, gains, w, x, y, z, f0, f1, f2, ba0, ba1, ba2, thrust_sp,
                       unallocated_thrust, v0, v1, v2, dt, time_s):
    """The hover thrust estimator's inputs from the estimate (attitude q, mean specific force
    f minus the accelerometer bias, velocity) and the allocated thrust, then its step.
    Returns whether the estimate is valid."""
    r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    acc_down = r20 * (f0 - ba0) + r21 * (f1 - ba1) + r22 * (f2 - ba2) + G_M_S2
    thrust_up = (thrust_sp - unallocated_thrust) * r22
    return hte_update(state, gains, dt, -acc_down, thrust_up, hypot(v0, v1), v2, time_s)
