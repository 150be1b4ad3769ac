"""MAV_CMD_INJECT_FAILURE as PX4 SITL honours it (SYS_FAILURE_EN must be 1).

The injector keeps which unit has failed how; the simulated world reads it (a GPS that stops
or sticks, a dead motor) as PX4 SITL's sensor and motor simulators do, and the flight
software sees only the consequence (no fix, a stale sample, a rotor that gives nothing),
plus, for motors, the failure report PX4's ESC telemetry would give the control allocation
(CA_FAILURE_MODE).
"""
from __future__ import annotations

from froshe_flight.mavlink.dialect import mavlink

M = mavlink
OK, OFF, STUCK, WRONG = (M.FAILURE_TYPE_OK, M.FAILURE_TYPE_OFF, M.FAILURE_TYPE_STUCK,
                         M.FAILURE_TYPE_WRONG)
#: failure unit -> failure types simulated
SUPPORTED = {M.FAILURE_UNIT_SENSOR_GPS: {OK, OFF, STUCK, WRONG},
             M.FAILURE_UNIT_SENSOR_MAG: {OK, OFF, STUCK},
             M.FAILURE_UNIT_SENSOR_BARO: {OK, OFF, STUCK},
             M.FAILURE_UNIT_SYSTEM_MOTOR: {OK, OFF},
             M.FAILURE_UNIT_SYSTEM_BATTERY: {OK, OFF}}


class FailureInjector:
    def __init__(self):
        self.failures: dict[tuple[int, int], int] = {}     # (unit, instance) -> failure type
        self.version = 0                                   # bumped on every change

    def inject(self, unit: int, ftype: int, instance: int) -> bool:
        """Record a failure (instance 0: every instance); False when it cannot be simulated."""
        if ftype not in SUPPORTED.get(unit, ()):
            return False
        keys = [k for k in self.failures if k[0] == unit] if instance == 0 else [(unit, instance)]
        if ftype == OK:
            for k in keys:
                self.failures.pop(k, None)
        else:
            self.failures[(unit, instance)] = ftype
        self.version += 1
        return True

    def state(self, unit: int, instance: int = 1) -> int:
        """The failure type in force for `unit` instance `instance` (1-based)."""
        return self.failures.get((unit, instance), self.failures.get((unit, 0), OK))

    def motors_off(self, count: int) -> list[int]:
        """0-based indices of the motors injected off."""
        return [i for i in range(count) if self.state(M.FAILURE_UNIT_SYSTEM_MOTOR, i + 1) == OFF]
