"""COMMAND_LONG and COMMAND_INT as PX4 takes them: each command checked, handed to the commander
(or answered here for the link's own requests) and ACKed with PX4's MAV_RESULT.
"""
from __future__ import annotations

import math

from froshe_flight.mavlink import streams
from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.msg import NAN
from froshe_flight.px4.autopilot.coordinates import INT32_MAX, _GLOBAL_FRAMES, _on_earth
from froshe_flight.px4.commander import (ACCEPTED, DENIED, FAILED, FORCE_MAGIC, INFO, TEMPORARILY_REJECTED,
                                        UNSUPPORTED, WARNING, Commander)
from froshe_flight.px4.modes import Px4Mode


class Commands:
    """Part of `Autopilot`; the module docstring says what it does."""

    def _on_command(self, link, msg) -> None:
        cmd = msg.command
        if not ((msg.target_system == self.sysid and msg.target_component in (0, self.compid))
                or (msg.target_system == 0 and cmd in _BROADCAST_COMMANDS)):
            # PX4 (evaluate_target_ok): a command for another system, or a broadcast one
            # other than the capability and protocol requests, is refused with FAILED
            self.rejected["target"] += 1
            link.send(M.MAVLink_command_ack_message(cmd, FAILED, 0, 0, msg.get_srcSystem(),
                                                    msg.get_srcComponent()))
            return
        if msg.get_type() == "COMMAND_INT":
            def coord(v):
                return NAN if v == INT32_MAX else (v * 1e-7 if msg.frame in _GLOBAL_FRAMES else v)
            args = (msg.param1, msg.param2, msg.param3, msg.param4, coord(msg.x), coord(msg.y), msg.z)
        else:
            args = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                    msg.param7)
        handler = _COMMANDS.get(cmd)
        if handler is None:
            result = UNSUPPORTED
        else:
            try:
                result = handler(self, link, *args)
            except (ValueError, OverflowError, TypeError):
                result = DENIED                        # a parameter no conversion can take
            except Exception as exc:                   # never leave a command unanswered
                self.commander.say(WARNING, f"command {cmd} failed: {type(exc).__name__}")
                result = FAILED
        link.send(M.MAVLink_command_ack_message(cmd, result, 0, 0, msg.get_srcSystem(),
                                                msg.get_srcComponent()))

    def _cmd_arm(self, link, p1, p2, *_):
        force = int(p2) == FORCE_MAGIC if math.isfinite(p2) else False
        if p1 == 1:
            return self.commander.arm(force)
        if p1 == 0:
            return self.commander.disarm(force)
        return DENIED

    def _cmd_takeoff(self, link, p1, p2, p3, p4, lat, lon, alt):
        if not _on_earth(lat if math.isfinite(lat) else 0.0, lon if math.isfinite(lon) else 0.0,
                         alt if math.isfinite(alt) else 0.0):
            return DENIED
        return self.commander.takeoff(alt, lat, lon, math.radians(p4) if math.isfinite(p4) else NAN)

    def _cmd_land(self, link, *_):
        return self.commander.land()

    def _cmd_rtl(self, link, *_):
        return self.commander.set_mode(Px4Mode.AUTO_RTL)

    def _cmd_set_mode(self, link, base, main, sub, *_):
        if not int(base) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return UNSUPPORTED
        mode = Px4Mode.from_main_sub(int(main), int(sub) if math.isfinite(sub) else 0)
        if mode is None:
            return UNSUPPORTED
        return self.commander.set_mode(mode)

    def _cmd_reposition(self, link, speed, flags, p3, yaw, lat, lon, alt):
        if not _on_earth(lat if math.isfinite(lat) else 0.0, lon if math.isfinite(lon) else 0.0,
                         alt if math.isfinite(alt) else 0.0) or not math.isfinite(flags):
            return DENIED
        change_mode = int(flags) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
        if not change_mode and self.commander.mode != Px4Mode.AUTO_LOITER:
            return TEMPORARILY_REJECTED               # PX4 repositions only in Hold otherwise
        return self.commander.reposition(lat, lon, alt, math.radians(yaw) if math.isfinite(yaw)
                                         else NAN, speed if math.isfinite(speed) else -1)

    def _cmd_change_speed(self, link, kind, speed, *_):
        return self.commander.change_speed(speed if math.isfinite(speed) else -1)

    def _cmd_set_home(self, link, use_current, p2, p3, p4, lat, lon, alt):
        c = self.commander
        if use_current == 1:
            gp = c.global_position()
            return TEMPORARILY_REJECTED if gp is None else c.set_home(*gp)
        if not _on_earth(lat, lon, alt):
            return DENIED
        return c.set_home(lat, lon, alt)

    def _cmd_terminate(self, link, p1, *_):
        return self.commander.terminate() if p1 > 0.5 else DENIED

    def _cmd_inject_failure(self, link, unit, ftype, instance, *_):
        if not self.params["SYS_FAILURE_EN"]:
            return DENIED                              # PX4: failure injection is disabled
        if not all(math.isfinite(x) for x in (unit, ftype, instance)):
            return DENIED
        if not self.fc.failures.inject(int(unit), int(ftype), int(instance)):
            return UNSUPPORTED
        self.commander.say(WARNING, f"Failure injected: unit {int(unit)} type {int(ftype)}")
        return ACCEPTED

    def _cmd_actuator_test(self, link, value, timeout_s, p3, p4, function, *_):
        """PX4's handleCommandActuatorTest: a motor (function 101 + i) spun on the ground."""
        if self.commander.armed or not self.params["COM_MOT_TEST_EN"]:
            return DENIED
        if not math.isfinite(function) or not 101 <= function < 101 + self.fc.allocator.n:
            return UNSUPPORTED
        timeout = min(3.0, timeout_s) if math.isfinite(timeout_s) else 0.0
        self.fc.actuator_test(int(function) - 101, value if math.isfinite(value) else math.nan,
                              self.clock.time_us + int(max(0.0, timeout) * 1e6))
        return ACCEPTED

    def _cmd_orbit(self, link, radius, speed, yaw_behaviour, orbits, lat, lon, alt):
        if any(math.isinf(x) for x in (radius, speed, lat, lon, alt)) or not _on_earth(
                lat if math.isfinite(lat) else 0.0, lon if math.isfinite(lon) else 0.0,
                alt if math.isfinite(alt) else 0.0):
            return DENIED
        return self.commander.orbit(radius, speed, yaw_behaviour, lat, lon, alt)

    def _cmd_change_altitude(self, link, alt_amsl, frame, *_):
        return self.commander.change_altitude(alt_amsl)

    def _cmd_mission_start(self, link, first, *_):
        return self.commander.start_mission(first)

    def _cmd_set_mission_current(self, link, seq, reset, *_):
        if not math.isfinite(seq) or seq < -1 or reset not in (0.0, 1.0):
            return DENIED
        m = self.commander.navigator.mission
        target = m.current if seq == -1 else int(seq)
        return ACCEPTED if self.commander.set_mission_current(target, reset == 1.0) else FAILED

    def _cmd_reboot(self, link, p1, *_):
        if p1 not in (1, 2):
            return ACCEPTED                            # other components: nothing to do
        if self.commander.armed:
            return DENIED
        self.param_server.save()
        if p1 == 2:
            return UNSUPPORTED                         # a simulator does not power off
        self.commander = Commander(self.fc, timeout_scale=self.speed_factor)
        self._apply_mission(self.missions.stored[M.MAV_MISSION_TYPE_MISSION])
        self.commander.say(INFO, "Reboot: autopilot restarted")
        return ACCEPTED

    def _cmd_message_interval(self, link, msg_id, interval_us, *_):
        mid = int(msg_id)
        if mid == M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE and self.obstacle_rate_hz is not None:
            link.set_scan_interval(None if interval_us < 0 else 0 if interval_us == 0
                                   else max(int(interval_us), 1000), self.clock.time_us)
            return ACCEPTED
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT or mid not in streams.BUILDERS:
            return FAILED                              # PX4: the heartbeat is not negotiable
        if interval_us < 0:
            link.intervals_us.pop(mid, None)
        elif interval_us == 0:
            default = streams.default_intervals_us(link.kind).get(mid)
            if default is None:
                link.intervals_us.pop(mid, None)
            else:
                link.intervals_us[mid] = default
        else:
            link.intervals_us[mid] = max(int(interval_us), 1000)
        link.next_due_us[mid] = link.next_stream_us = self.clock.time_us
        return ACCEPTED

    def _cmd_get_message_interval(self, link, msg_id, *_):
        mid = int(msg_id)
        if mid == M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE and self.obstacle_rate_hz is not None:
            every_scan = int(1e6 / self.obstacle_rate_hz)
            interval = link.scan_interval_us
            interval = -1 if interval is None else max(interval, every_scan)
        else:
            interval = link.intervals_us.get(mid, -1)
        link.send(M.MAVLink_message_interval_message(mid, interval))
        return ACCEPTED

    def _cmd_request_message(self, link, msg_id, index=0.0, *_):
        if int(msg_id) == M.MAVLINK_MSG_ID_AVAILABLE_MODES:     # param2: mode index, 0 = all
            i = round(index) if math.isfinite(index) else 0     # PX4: roundf(NaN) -> 0
            if i > len(streams.LISTED_MODES):
                return DENIED                                   # PX4: past the last mode
            for msg in streams.available_modes(self, i):
                link.send(msg)
            return ACCEPTED
        # PX4's handle_request_message_command: DENIED whenever nothing was sent
        builder = streams.BUILDERS.get(int(msg_id))
        if builder is None:
            return DENIED
        msg = builder(self)
        if msg is None:
            return DENIED
        link.send(msg)
        return ACCEPTED

    def _cmd_protocol_version(self, link, *_):
        link.send(streams.protocol_version(self))
        return ACCEPTED

    def _cmd_autopilot_capabilities(self, link, *_):
        link.send(streams.autopilot_version(self))
        return ACCEPTED

    def _cmd_home(self, link, *_):
        return self._cmd_request_message(link, M.MAVLINK_MSG_ID_HOME_POSITION)


# commands PX4 takes with target_system 0
_BROADCAST_COMMANDS = {M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, M.MAV_CMD_REQUEST_PROTOCOL_VERSION}

_COMMANDS = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: Commands._cmd_arm,
    M.MAV_CMD_NAV_TAKEOFF: Commands._cmd_takeoff,
    M.MAV_CMD_NAV_LAND: Commands._cmd_land,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: Commands._cmd_rtl,
    M.MAV_CMD_DO_SET_MODE: Commands._cmd_set_mode,
    M.MAV_CMD_DO_REPOSITION: Commands._cmd_reposition,
    M.MAV_CMD_DO_CHANGE_SPEED: Commands._cmd_change_speed,
    M.MAV_CMD_DO_SET_HOME: Commands._cmd_set_home,
    M.MAV_CMD_DO_FLIGHTTERMINATION: Commands._cmd_terminate,
    M.MAV_CMD_MISSION_START: Commands._cmd_mission_start,
    M.MAV_CMD_INJECT_FAILURE: Commands._cmd_inject_failure,
    M.MAV_CMD_ACTUATOR_TEST: Commands._cmd_actuator_test,
    M.MAV_CMD_DO_CHANGE_ALTITUDE: Commands._cmd_change_altitude,
    M.MAV_CMD_DO_ORBIT: Commands._cmd_orbit,
    M.MAV_CMD_DO_SET_MISSION_CURRENT: Commands._cmd_set_mission_current,
    M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: Commands._cmd_reboot,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: Commands._cmd_message_interval,
    M.MAV_CMD_GET_MESSAGE_INTERVAL: Commands._cmd_get_message_interval,
    M.MAV_CMD_REQUEST_MESSAGE: Commands._cmd_request_message,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: Commands._cmd_autopilot_capabilities,
    M.MAV_CMD_REQUEST_PROTOCOL_VERSION: Commands._cmd_protocol_version,
    M.MAV_CMD_GET_HOME_POSITION: Commands._cmd_home,
}
