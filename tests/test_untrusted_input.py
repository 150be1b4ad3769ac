"""Untrusted input on the wire never stops a vehicle, misleads a client, or is obeyed when
PX4 would refuse it: fuzzed messages and parameters, exclusive ports, a fixed link partner,
target checks, MAVLink 2 signing."""
from __future__ import annotations

import math
import socket

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st
from pymavlink.dialects.v20 import common as M

from froshe_flight.cli import main
from froshe_flight.errors import PortInUseError
from froshe_flight.mavlink.client import LockstepClient
from froshe_flight.mavlink.parameters import encode
from froshe_flight.mavlink.transport import UdpTransport
from froshe_flight.px4.modes import Px4Mode
from froshe_flight.sitl import add_udp_links, build_fleet
from tests.test_autopilot_messages import _ready, _takeoff

_INT_RANGES = {"int8_t": (-2**7, 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-2**15, 2**15 - 1),
               "uint16_t": (0, 2**16 - 1), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
               "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}
_FLOATS = st.one_of(st.floats(width=32, allow_nan=True, allow_infinity=True),
                    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 1.0, -1.0, 3e38]))
# commands that do not, by design, change how the vehicle flies
_HARMLESS_COMMANDS = [M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_GET_MESSAGE_INTERVAL,
                      M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                      M.MAV_CMD_DO_SET_HOME, M.MAV_CMD_DO_CHANGE_SPEED, 31000, 0]
_FUZZED = ["HEARTBEAT", "PING", "TIMESYNC", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ",
           "PARAM_SET", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
           "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL", "COMMAND_LONG",
           "COMMAND_INT", "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
           "SET_ATTITUDE_TARGET", "SETUP_SIGNING"]
_MOVES_THE_VEHICLE = {"SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
                      "SET_ATTITUDE_TARGET", "SETUP_SIGNING"}


def _field(ftype: str, length: int):
    base = ftype.split("[")[0]
    if base == "char":
        return st.binary(max_size=length or 1)
    one = _FLOATS if base in ("float", "double") else st.integers(*_INT_RANGES[base])
    return st.lists(one, min_size=length, max_size=length) if length else one


@st.composite
def hostile_message(draw):
    name = draw(st.sampled_from(_FUZZED))
    cls = next(c for c in M.mavlink_map.values() if c.msgname == name)
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    values = {f: draw(_field(t, lengths[f])) for f, t in zip(cls.fieldnames, cls.fieldtypes)}
    ours = draw(st.booleans()) and name not in _MOVES_THE_VEHICLE
    if "target_system" in values:
        values["target_system"] = 1 if ours else draw(st.integers(2, 255))
    if "target_component" in values and ours:
        values["target_component"] = draw(st.sampled_from([0, 1]))
    if name in ("COMMAND_LONG", "COMMAND_INT"):
        values["command"] = draw(st.sampled_from(_HARMLESS_COMMANDS))
    if name == "PARAM_SET":
        values["param_id"] = draw(st.sampled_from([b"NO_SUCH_PARAM", b"", b"\xff\xfe"]))
    return cls(**values)


@pytest.fixture(scope="module")
def hovering(tmp_path_factory):
    fleet = build_fleet(1, state_dir=tmp_path_factory.mktemp("hover"))
    ap = fleet.autopilots[0]
    c = LockstepClient.attach(fleet.sim, ap)
    _takeoff(c, ap)
    c.run(3.0)
    return fleet, ap, c, np.array(fleet.units[0].vehicle.truth_position_ned())


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(msg=hostile_message())
def test_fuzzed_messages_never_stop_or_move_a_hovering_vehicle(hovering, msg):
    fleet, ap, c, hover = hovering
    c.send(msg)
    got = c.run(0.1)
    acks = [m for m in got if m.get_type() == "COMMAND_ACK"]
    if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
        ours = msg.target_system == 1 and msg.target_component in (0, 1)
        broadcast_ok = msg.target_system == 0 and msg.command in (
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, M.MAV_CMD_REQUEST_PROTOCOL_VERSION)
        assert len(acks) == 1 and acks[0].command == msg.command        # PX4 answers every one
        if not (ours or broadcast_ok):
            assert acks[0].result == M.MAV_RESULT_FAILED
        elif msg.command in (31000, 0):
            assert acks[0].result == M.MAV_RESULT_UNSUPPORTED
    else:
        assert acks == []
    assert any(m.get_type() == "HEARTBEAT" for m in c.run(1.1))          # still streaming
    assert ap.commander.armed and ap.commander.mode == Px4Mode.AUTO_LOITER
    # one hover serves every example: it wanders with the sensors' errors (hover RMS 0.05 m
    # horizontal, 0.04 m vertical with biased GPS); a message that moved it would go further
    drift = np.linalg.norm(np.array(fleet.units[0].vehicle.truth_position_ned()) - hover)
    assert drift < 0.3


def test_every_command_of_any_parameters_is_answered_on_the_ground(tmp_path):
    """Flight commands with values from each field's whole range (NaN, inf, 1e38, lat 1000):
    every one gets one COMMAND_ACK and the vehicle keeps streaming."""
    fleet = build_fleet(1, state_dir=tmp_path)
    ap = fleet.autopilots[0]
    c = LockstepClient.attach(fleet.sim, ap)
    _ready(c, ap)
    from froshe_flight.px4.autopilot import _COMMANDS
    rng = np.random.default_rng(3)
    specials = [math.nan, math.inf, -math.inf, 3e38, -3e38, 1000.0, 400.0, 3e6, 0.0, 1.0, -1.0]
    answered = 0
    for cmd in sorted(_COMMANDS):
        if cmd == M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            continue                                  # a reboot restarts the commander
        for _ in range(8):
            params = [float(rng.choice(specials)) if rng.random() < 0.6 else float(rng.normal(0, 1e3))
                      for _ in range(7)]
            ack = c.command(cmd, *params)
            assert ack is not None, (cmd, params)
            answered += 1
    assert answered == 8 * (len(_COMMANDS) - 1)
    # still alive and streaming (the fuzz may legitimately have turned streams off; HEARTBEAT
    # cannot be)
    assert c.wait_for("HEARTBEAT", 2.0) is not None


def test_set_home_and_takeoff_to_impossible_coordinates_are_denied(tmp_path):
    fleet = build_fleet(1, state_dir=tmp_path)
    ap = fleet.autopilots[0]
    c = LockstepClient.attach(fleet.sim, ap)
    _ready(c, ap)
    for lat, lon, alt in ((47.0, 400.0, 500.0), (1000.0, 8.0, 500.0), (47.0, 8.0, 3e6)):
        assert c.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, lat, lon, alt).result == M.MAV_RESULT_DENIED
    assert c.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
    assert c.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 1000.0, 8.0, math.nan).result == \
        M.MAV_RESULT_DENIED
    home = c.wait_for("HOME_POSITION", 2.0)
    assert abs(home.latitude * 1e-7 - 47.397742) < 1e-3             # home where it was
    assert c.wait_for("SYS_STATUS", 2.0) is not None


@settings(max_examples=120, deadline=None)
@given(data=st.data())
def test_any_parameter_inside_its_range_streams_and_survives_a_restart(tmp_path_factory, data):
    state = tmp_path_factory.mktemp("params")
    fleet = build_fleet(1, state_dir=state)
    ap = fleet.autopilots[0]
    name = data.draw(st.sampled_from(sorted(n for n in ap.params
                                            if not n.startswith(("MAV_SYS_ID", "MAV_COMP_ID")))))
    d = ap.params.definition(name)
    value = data.draw(st.integers(int(d.min), int(d.max)) if d.type == "int32"
                      else st.floats(max(d.min, -1e38), min(d.max, 1e38)))     # float32 span
    c = LockstepClient.attach(fleet.sim, ap)
    c.send(M.MAVLink_param_set_message(1, 1, name.encode(), *encode(value, d.type)))
    got = c.run(1.2)
    assert any(m.get_type() == "PARAM_VALUE" and m.param_id == name for m in got)
    assert any(m.get_type() == "SYS_STATUS" for m in got)
    fleet.close()
    again = build_fleet(1, state_dir=state)                           # the value persisted
    c2 = LockstepClient.attach(again.sim, again.autopilots[0])
    assert c2.wait_for("SYS_STATUS", 2.0) is not None
    assert again.autopilots[0].params[name] == pytest.approx(ap.params[name], rel=1e-6, abs=1e-6)
    again.close()


def test_a_second_instance_on_the_same_ports_refuses_to_start(tmp_path, capsys):
    first = UdpTransport(("127.0.0.1", 14580), ("127.0.0.1", 14540))
    try:
        with pytest.raises(PortInUseError, match="14580 is already in use"):
            UdpTransport(("127.0.0.1", 14580), ("127.0.0.1", 14540))
        code = main(["sitl", "--duration", "1", "--state-dir", str(tmp_path)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "14580 is already in use" in err[0]
    finally:
        first.close()


def _udp_client(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    s.setblocking(False)
    return s


def _drain(sock) -> list:
    mav = M.MAVLink(None)
    mav.robust_parsing = True
    msgs = []
    while True:
        try:
            data, _ = sock.recvfrom(65535)
        except BlockingIOError:
            return msgs
        msgs += mav.parse_buffer(data) or []


def test_a_stray_sender_cannot_take_the_link_telemetry(tmp_path):
    fleet = build_fleet(1, state_dir=tmp_path)
    add_udp_links(fleet)
    partner, stranger = _udp_client(14540), _udp_client(14999)
    try:
        gcs = M.MAVLink(None, 245, 190)
        hb = gcs.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs)
        partner.sendto(hb, ("127.0.0.1", 14580))
        fleet.sim.run(8.0)                                # the estimate converges
        stranger.sendto(hb, ("127.0.0.1", 14580))
        _drain(partner), _drain(stranger)
        to_partner = to_stranger = 0
        for _ in range(20):                    # drain often: lockstep outruns a socket buffer
            fleet.sim.run(0.1)
            to_partner += sum(m.get_type() == "LOCAL_POSITION_NED" for m in _drain(partner))
            to_stranger += len(_drain(stranger))
        assert to_partner >= 2 * 28 and to_stranger == 0          # PX4 onboard: 30 Hz
    finally:
        partner.close(), stranger.close(), fleet.close()


def test_broadcast_flight_termination_from_a_stranger_is_refused(tmp_path):
    fleet = build_fleet(1, state_dir=tmp_path)
    ap = fleet.autopilots[0]
    c = LockstepClient.attach(fleet.sim, ap)
    _takeoff(c, ap)
    ack = c.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1, target=(0, 0))
    assert ack.result == M.MAV_RESULT_FAILED
    c.run(2.0)
    assert ap.commander.armed and fleet.units[0].vehicle.dyn.height_agl_m() > 2.0
    assert c.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1, target=(0, 0)).result == \
        M.MAV_RESULT_ACCEPTED


def test_a_signed_vehicle_refuses_unsigned_commands_and_keeps_its_key(tmp_path):
    key = bytes(range(32))
    fleet = build_fleet(1, state_dir=tmp_path)
    ap = fleet.autopilots[0]
    c = LockstepClient.attach(fleet.sim, ap)
    _ready(c, ap)
    c.send(M.MAVLink_setup_signing_message(1, 1, key, 1_000_000))
    c.run(0.2)
    assert ap.signing.enabled
    assert c.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) is None   # unsigned: dropped
    c.mav.signing.secret_key, c.mav.signing.sign_outgoing = key, True     # now sign ours
    c.mav.signing.timestamp = 2_000_000
    assert c.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1).result == M.MAV_RESULT_ACCEPTED
    assert c.wait_for("HEARTBEAT", 2.0) is not None                        # we verify its signature
    fleet.close()
    again = build_fleet(1, state_dir=tmp_path)
    assert again.autopilots[0].signing.enabled                             # key persisted
    plain = LockstepClient.attach(again.sim, again.autopilots[0])
    plain.run(1.0)
    assert plain.command(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) is None
    again.close()
