"""MANUAL and ACRO as a PX4 multicopter flies them, from pymavlink MANUAL_CONTROL on real UDP:
Manual is Stabilized (sticks to tilt, MPC_MAN_TILT_MAX); Acro maps the sticks through
superexpo to body rates up to MC_ACRO_R_MAX / P_MAX / Y_MAX, the throttle straight to thrust."""
from __future__ import annotations

import math
import time

import pytest
from pymavlink import mavutil

from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.px4.manual_control import superexpo
from froshe_flight.px4.modes import Px4Mode
from tests.sitl_harness import running_fleet

SPEED = 4.0                                  # simulated seconds per wall second


class Pilot:
    """A pymavlink ground station on the API port that keeps the sticks alive at 20 Hz."""

    def __init__(self):
        self.m = mavutil.mavlink_connection("udpin:0.0.0.0:14540", source_system=245,
                                            source_component=190, dialect="development")
        assert self.m.wait_heartbeat(timeout=10)
        self.sticks = (0, 0, 500, 0)
        self.msgs: list = []

    def fly(self, sim_s: float, until=None):
        """Send the sticks for `sim_s` simulated seconds -- on the vehicle's clock, as its
        messages' time_boot_ms tell, so a loaded host that slows the simulation does not cut
        the manoeuvre short -- or until `until(msg)`, keeping what arrives."""
        deadline = time.monotonic() + 20.0 * sim_s / SPEED + 5.0
        got, t0, t = [], None, None
        while time.monotonic() < deadline and (t0 is None or t - t0 < sim_s * 1000):
            self.m.mav.manual_control_send(1, *self.sticks, 0)
            stop = time.monotonic() + 0.05
            while (msg := self.m.recv_match(blocking=True, timeout=max(0.0, stop - time.monotonic()))):
                got.append(msg)
                if hasattr(msg, "time_boot_ms"):
                    t = msg.time_boot_ms
                    t0 = t if t0 is None else t0
                if until is not None and until(msg):
                    self.msgs += got
                    return got
                if time.monotonic() >= stop:
                    break
        self.msgs += got
        return got

    def command(self, cmd, *params):
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(1, 1, cmd, 0, *p)
        got = self.fly(5.0, lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
        return next(m.result for m in got if m.get_type() == "COMMAND_ACK" and m.command == cmd)

    def set_mode(self, mode: Px4Mode):
        return self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            mode.main, mode.sub)

    def set_param(self, name: str, value: float):
        self.m.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
        assert self.fly(3.0, lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name)

    def take_off(self, unit):
        assert self.fly(60.0, lambda m: m.get_type() == "SYS_STATUS" and
                        m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
        assert self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        assert self.command(M.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == M.MAV_RESULT_ACCEPTED
        hold = Px4Mode.AUTO_LOITER.custom_mode
        assert self.fly(40.0, lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == hold
                        and unit.vehicle.dyn.height_agl_m() > 2.2)


@pytest.fixture
def new_pilot():
    """Pilots made in a test, their sockets closed after it (PX4's API port 14540 freed)."""
    made: list[Pilot] = []
    yield lambda: made.append(Pilot()) or made[-1]
    for pilot in made:
        pilot.m.close()


def test_manual_flies_as_stabilized(tmp_path, new_pilot):
    with running_fleet(1, speed_factor=SPEED, state_dir=tmp_path) as fleet:
        unit, ap = fleet.units[0], fleet.autopilots[0]
        pilot = new_pilot()
        pilot.take_off(unit)
        pilot.fly(3.0)                                   # the hover thrust estimate settles
        assert pilot.set_mode(Px4Mode.MANUAL) == M.MAV_RESULT_ACCEPTED
        hb = pilot.fly(3.0, lambda m: m.get_type() == "HEARTBEAT" and
                       m.custom_mode == Px4Mode.MANUAL.custom_mode)[-1]
        # PX4's HEARTBEAT for a multicopter in Manual: manual input and stabilized
        assert hb.base_mode & M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        assert hb.base_mode & M.MAV_MODE_FLAG_STABILIZE_ENABLED
        pilot.sticks = (0, 400, 500, 0)                 # roll right 0.4; mid throttle = hover
        got = pilot.fly(2.0)
        roll = math.degrees(unit.vehicle.truth_euler()[0])
        assert roll == pytest.approx(0.4 * ap.params["MPC_MAN_TILT_MAX"], abs=2.0)
        target = [m for m in got if m.get_type() == "ATTITUDE_TARGET"][-1]
        assert ap.fc.hover_thrust_estimator.valid
        assert target.thrust == pytest.approx(ap.fc.hover_thrust, abs=1e-3)   # mid stick: hover
        pilot.sticks = (0, 0, 500, 0)                   # centred: levels again
        pilot.fly(2.0)
        assert abs(math.degrees(unit.vehicle.truth_euler()[0])) < 2.0


def test_acro_sticks_command_body_rates_through_superexpo(tmp_path, new_pilot):
    with running_fleet(1, speed_factor=SPEED, state_dir=tmp_path) as fleet:
        unit, ap = fleet.units[0], fleet.autopilots[0]
        pilot = new_pilot()
        # 5 m up: at hover throttle the tilting vehicle sinks (1.5 m from a 2.5 m take-off)
        for name, value in (("MC_ACRO_R_MAX", 120.0), ("MC_ACRO_EXPO", 0.4),
                            ("MC_ACRO_SUPEXPO", 0.5), ("MC_ACRO_Y_MAX", 90.0), ("MIS_TAKEOFF_ALT", 5.0)):
            pilot.set_param(name, value)
        pilot.take_off(unit)
        pilot.fly(3.0)                                   # the hover thrust estimate settles
        assert ap.fc.hover_thrust_estimator.valid
        hover = ap.fc.hover_thrust                       # throttle for hover: the estimate
        z = round(hover * 1000)                          # throttle straight to thrust
        pilot.sticks = (0, 0, z, 0)
        pilot.fly(1.0)
        assert pilot.set_mode(Px4Mode.ACRO) == M.MAV_RESULT_ACCEPTED
        hb = pilot.fly(3.0, lambda m: m.get_type() == "HEARTBEAT" and
                       m.custom_mode == Px4Mode.ACRO.custom_mode)[-1]
        assert not hb.base_mode & M.MAV_MODE_FLAG_STABILIZE_ENABLED
        want = 120.0 * superexpo(0.5, 0.4, 0.5)          # 28.0 deg/s for half stick
        assert want == pytest.approx(28.0, abs=0.01)

        def rates(sticks, axis, commanded, sim_s=0.8, settle_ms=150):
            """Mean measured body rate (deg/s) from `settle_ms` after the vehicle took the
            new sticks (its ATTITUDE_TARGET shows the commanded rate) to the end."""
            pilot.sticks = sticks
            got = pilot.fly(sim_s)
            field = ("body_roll_rate", "body_pitch_rate", "body_yaw_rate")[axis]
            taken = [m for m in got if m.get_type() == "ATTITUDE_TARGET" and
                     math.degrees(getattr(m, field)) == pytest.approx(commanded, rel=1e-4)]
            assert taken and all(m.thrust == pytest.approx(z / 1000.0, abs=1e-6) for m in taken)
            t0 = taken[0].time_boot_ms
            att = [m for m in got if m.get_type() == "ATTITUDE" and m.time_boot_ms >= t0 + settle_ms]
            assert len(att) > 20
            name = ("rollspeed", "pitchspeed", "yawspeed")[axis]
            return sum(math.degrees(getattr(m, name)) for m in att) / len(att)

        assert rates((0, 500, z, 0), 0, want) == pytest.approx(want, rel=0.10)   # roll right
        rates((0, -500, z, 0), 0, -want)                                        # and back
        pitch = -100.0 * superexpo(0.5, 0.4, 0.5)        # MC_ACRO_P_MAX 100; forward: nose down
        assert rates((500, 0, z, 0), 1, pitch) == pytest.approx(pitch, rel=0.10)
        rates((-500, 0, z, 0), 1, -pitch)
        # full yaw: the yaw loop rises in ~0.7 s and overshoots (its integrator winds up on
        # the way: 11-20 % seen at 1-2 s), so from 2 s to 4 s, within 15 %
        yaw = rates((0, 0, z, 1000), 2, 90.0, 4.0, 2000)
        assert yaw == pytest.approx(90.0, rel=0.15)
        pilot.sticks = (0, 0, z, 0)
        assert pilot.set_mode(Px4Mode.POSCTL) == M.MAV_RESULT_ACCEPTED
        pilot.fly(3.0)
        assert unit.vehicle.dyn.height_agl_m() > 1.0                   # still flying
