"""The pilot's authority over real UDP against `froshe sitl`: a second ground station (raw
pymavlink, sticks centred) switches one of two vehicles to POSCTL mid-exploration. From the
vehicle's first HEARTBEAT in POSCTL on, the mission sends that vehicle nothing but
heartbeats -- counted on the wire by a relay between the ground station and the vehicle --
the vehicle stays in POSCTL, and the other vehicle explores the rest of the area. The run
(and its heartbeat, which PX4's data-link failsafe watches) lasts until the pilot has
landed it."""
from __future__ import annotations

import socket
import threading
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from froshe_flight.mavlink.link import LinkKind
from froshe_flight.mavlink.transport import UdpTransport
from froshe_flight.sim.world import generate
from froshe_flight.sitl import build_world_fleet, run_realtime
from froshe_flight.harness.explore import ENVIRONMENT_LIMITS
from ground_station.gs import run_gs
from missions.mission import MissionConfig
from tests.sitl_harness import Relay

POSCTL = 3 << 16


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class CountingRelay(Relay):
    """A relay decoding both directions: once the vehicle's HEARTBEAT reports POSCTL, every
    ground-station message is counted by type."""

    def __init__(self, gs_port: int):
        self.up_parser, self.down_parser = M.MAVLink(None), M.MAVLink(None)     # decoders only
        self.up_parser.robust_parsing = self.down_parser.robust_parsing = True
        self.switched_at: float | None = None
        self.after: dict[str, int] = {}
        self.modes: list[int] = []
        super().__init__(gs_port)

    def up(self, data: bytes) -> bool:
        if self.switched_at is not None:
            for m in self.up_parser.parse_buffer(data) or []:
                self.after[m.get_type()] = self.after.get(m.get_type(), 0) + 1
        return True

    def down(self, data: bytes) -> bool:
        for m in self.down_parser.parse_buffer(data) or []:
            if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                self.modes.append(m.custom_mode)
                if m.custom_mode == POSCTL and self.switched_at is None:
                    self.switched_at = time.monotonic()
        return True


class Pilot:
    """A second GCS on the vehicle's GCS link: heartbeat, centred sticks at 20 Hz, and on
    `take()` DO_SET_MODE POSCTL until PX4 accepts it."""

    def __init__(self, port: int):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                               source_component=190, dialect="common")
        self.want = threading.Event()
        self.accepted = threading.Event()
        self.land = threading.Event()
        self.landing_at: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        mav, last_hb, last_cmd = self.conn.mav, 0.0, 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.conn.target_system and now - last_hb >= 1.0:
                last_hb = now
                mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
            if self.conn.target_system:
                mav.manual_control_send(self.conn.target_system, 0, 0, 500, 0, 0)
            if self.want.is_set() and not self.accepted.is_set() and now - last_cmd >= 0.5:
                last_cmd = now
                mav.command_long_send(self.conn.target_system, 1, M.MAV_CMD_DO_SET_MODE, 0,
                                      M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3, 0, 0, 0, 0, 0)
            if self.land.is_set() and self.landing_at is None:
                self.landing_at = now
                mav.command_long_send(self.conn.target_system, 1, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
            while (m := self.conn.recv_match(blocking=False)) is not None:
                if m.get_type() == "HEARTBEAT" and not self.conn.target_system:
                    self.conn.target_system = m.get_srcSystem()
                if m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_DO_SET_MODE and \
                        m.result == M.MAV_RESULT_ACCEPTED:
                    self.accepted.set()
            time.sleep(0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.conn.close()


def test_a_pilot_switching_one_of_two_vehicles_to_posctl_gets_it_and_the_other_finishes(tmp_path):
    gs_ports = [_free_port(), _free_port()]
    relays = [CountingRelay(p) for p in gs_ports]
    pilot_port = _free_port()
    world = generate("grass", 900, seed=1)
    fleet = build_world_fleet(world, 2, state_dir=tmp_path / "st")
    for i, ap in enumerate(fleet.autopilots):
        ap.add_link(UdpTransport(("127.0.0.1", 0), ("127.0.0.1", relays[i].port)), LinkKind.ONBOARD, "api")
    fleet.autopilots[1].add_link(UdpTransport(("127.0.0.1", 0), ("127.0.0.1", pilot_port)),
                                 LinkKind.NORMAL, "gcs")
    pilot = Pilot(pilot_port)
    done = threading.Event()
    sim = threading.Thread(target=run_realtime, args=(fleet, 1.0), kwargs={"stop": done.is_set}, daemon=True)
    sim.start()
    lines = []

    def log(text):
        lines.append(text)
        if "[vehicle 1]" in text and "-> explore" in text:
            pilot.want.set()                     # the pilot takes vehicle 1 once it explores
        if "[vehicle 0]" in text and "-> done" in text:
            pilot.land.set()                     # and lands it once the other is down
    try:
        rec = run_gs([f"udpin:127.0.0.1:{p}" for p in gs_ports], world, "greedy",
                     tmp_path / "gs", MissionConfig(**ENVIRONMENT_LIMITS["grass"]), duration_s=150.0,
                     log=log, map_every_s=1e9)
        ended = time.monotonic()
    finally:
        done.set()
        sim.join(timeout=10)
        fleet.close()
        pilot.close()
        for r in relays:
            r.close()
    assert pilot.accepted.is_set() and relays[1].switched_at is not None
    after = relays[1].after
    # from its first HEARTBEAT in POSCTL on: nothing from the mission but its 1 Hz heartbeat
    assert set(after) == {"HEARTBEAT"} and after["HEARTBEAT"] >= 3, after
    assert pilot.landing_at is not None and ended > pilot.landing_at       # it waited for the pilot
    switched = relays[1].modes.index(POSCTL)
    pilots = relays[1].modes[switched:]
    k = next(i for i, mode in enumerate(pilots) if mode != POSCTL)
    assert k >= 5 and pilots[k] == (4 << 16) | (6 << 24)                # POSCTL until the pilot's LAND
    assert set(pilots[k:]) <= {(4 << 16) | (6 << 24), (4 << 16) | (3 << 24)}   # (Hold once disarmed)
    v0, v1 = rec["vehicles"]
    assert v1["final_state"] == "pilot" and v1["pilot"]["mode_label"] == "POSCTL"
    assert "disarmed at the end of the run" in v1["outcome"]
    assert any(a["vehicle"] == 1 and a["kind"] == "pilot" for a in rec["fleet"]["alerts"])
    assert v0["final_state"] == "done" and v0["outcome"] == "landed and disarmed (over home)"
    assert rec["fleet"]["explored_fraction"] >= 0.99                # vehicle 0 covered the rest
