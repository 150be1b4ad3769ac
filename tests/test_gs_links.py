"""The ground station's link state over real UDP against the emulated autopilot: a vehicle
never heard from is "waiting", not lost; a link that goes quiet is reported lost, and back
when heartbeats return; a run that did not complete exits non-zero with the reason."""
from __future__ import annotations

import json
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from froshe_flight.mavlink.link import LinkKind
from froshe_flight.mavlink.transport import UdpTransport
from froshe_flight.sitl import build_fleet, build_world_fleet, run_realtime
from froshe_flight.sim.world import generate
from froshe_flight.harness.explore import ENVIRONMENT_LIMITS
from ground_station.gs import run_gs
from missions.preflight import failsafe_parameters
from missions.mission import LAND_MODE as LAND
from missions.mission import MissionConfig
from tests.sitl_harness import Relay, Run


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Radio(Relay):
    """A relay the test switches off: both directions are dropped while `cut` is set (a
    radio out of range)."""

    def __init__(self, gs_port: int):
        self.cut = threading.Event()
        super().__init__(gs_port)

    def up(self, data: bytes) -> bool:
        return not self.cut.is_set()

    down = up


def test_never_connected_is_waiting_and_a_lost_link_is_reported_both_ways(tmp_path):
    gs_port, silent_port = _free_port(), _free_port()
    radio = Radio(gs_port)
    fleet = build_fleet(1, state_dir=tmp_path / "st")
    fleet.autopilots[0].add_link(UdpTransport(("127.0.0.1", 0), ("127.0.0.1", radio.port)),
                                 LinkKind.ONBOARD, "api")
    done = threading.Event()
    sim = threading.Thread(target=run_realtime, args=(fleet, 1.0), kwargs={"stop": done.is_set}, daemon=True)
    sim.start()
    lines, seen = [], {}

    def log(text):
        lines.append(text)
        for key in ("vehicle 0 connected", "vehicle 0 link lost", "vehicle 0 link back"):
            if key in text and key not in seen:
                seen[key] = re.search(r"\[gs\]\s+([\d.]+) s", text).group(1)

    def scenario():
        """Cut the radio once vehicle 0 is heard, restore it once the loss is reported, stop
        once it is reported back."""
        if "vehicle 0 connected" in seen and "vehicle 0 link lost" not in seen and not radio.cut.is_set():
            radio.cut.set()
            seen["cut"] = True
        elif "vehicle 0 link lost" in seen and radio.cut.is_set():
            radio.cut.clear()
        return "vehicle 0 link back" in seen
    try:
        rec = run_gs([f"udpin:127.0.0.1:{gs_port}", f"udpin:127.0.0.1:{silent_port}"],
                     generate("grass", 100), "greedy", tmp_path / "gs", MissionConfig(**ENVIRONMENT_LIMITS["grass"]),
                     duration_s=60.0, log=log, stop=scenario, map_every_s=1e9)
    finally:
        done.set()
        sim.join(timeout=10)
        fleet.close()
        radio.close()
    assert not any("vehicle 1 link lost" in s or "vehicle 1 connected" in s for s in lines)
    assert any(re.search(r"v1 connect .* link waiting", s) for s in lines)
    assert sum("vehicle 0 link lost" in s for s in lines) == sum("vehicle 0 link back" in s for s in lines) == 1
    events = rec["fleet"]["link_events"]
    assert [(e[1], e[2]) for e in events] == [(0, "lost"), (0, "back")]
    t_connect, t_lost, t_back = (float(seen[k]) for k in ("vehicle 0 connected", "vehicle 0 link lost",
                                                           "vehicle 0 link back"))
    assert 2.5 <= t_lost - t_connect <= 5.0 and 0.0 < t_back - t_lost <= 3.0   # 3 s of silence; 1 Hz
    assert rec["fleet"]["links_lost"] == [0]
    assert [v["link"] for v in rec["vehicles"]] == ["ok", "waiting"]
    assert not rec["completed"] and "vehicle 1 never connected" in rec["reason"]
    assert json.loads((tmp_path / "gs" / "record.json").read_text())["status"] == "interrupted"
    v0 = [t[2] for t in rec["vehicles"][0]["transitions"]]
    assert "link_lost" in v0 and v0[v0.index("link_lost") + 1] != "done"     # it carried on


def _gs(tmp_path, *extra, connect=None):
    return subprocess.Popen([sys.executable, "-u", "-m", "froshe_flight.cli", "gs", "--connect",
                             connect or f"udpin://127.0.0.1:{_free_port()}", "--world", "grass", "--area", "100",
                             "--out", str(tmp_path / "gs"), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})


def test_gs_with_nothing_connected_is_a_no_go_and_exits_3(tmp_path):
    proc = _gs(tmp_path, "--preflight-wait", "1")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 3 and "Traceback" not in err, err
    assert "NO  link             no HEARTBEAT from the autopilot in 3 s" in out
    assert "no flight: preflight NO-GO, nothing armed" in out
    assert not (tmp_path / "gs" / "record.json").exists()             # never flew: no record


class Observer:
    """A pymavlink ground station on PX4 SITL's API port once the ground station is gone."""

    def __init__(self, port: int = 14540):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=246,
                                               dialect="common")
        self.hb = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
        assert self.hb is not None, "the vehicle is silent"
        self.conn.target_system = self.hb.get_srcSystem()

    def param(self, name: str) -> float:
        for _ in range(5):
            self.conn.mav.param_request_read_send(self.conn.target_system, 1, name.encode(), -1)
            m = self.conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
            if m is not None and m.param_id == name:
                if m.param_type == M.MAV_PARAM_TYPE_INT32:
                    return float(struct.unpack("<i", struct.pack("<f", m.param_value))[0])
                return m.param_value
        raise AssertionError(f"{name} unanswered")

    def until(self, test, timeout_s: float):
        """The first HEARTBEAT (from the autopilot) for which test(hb) holds."""
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            m = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if m is not None and m.get_srcComponent() == 1 and test(m):
                return time.monotonic(), m
        raise AssertionError("the vehicle never got there")


def test_gs_killed_mid_flight_leaves_the_vehicle_to_px4_and_restore_puts_everything_back(tmp_path):
    """SIGKILL while exploring: nothing of the ground station survives, so PX4's own
    envelope flies the vehicle -- offboard lost after COM_OF_LOSS_T (1 s) -> Land, then
    disarm on the ground; `froshe gs --restore` then puts back every parameter the
    envelope changed, each read back."""
    world = ["--world", "grass", "--area", "1600", "--seed", "1"]
    sitl = Run(["-m", "froshe_flight.cli", "sitl", "--vehicles", "1", *world, "--state-dir", str(tmp_path / "st")])
    try:
        sitl.wait_for("SITL running", timeout_s=30)
        before = Observer()
        names = list(failsafe_parameters(2.0, (1.0, 4.0)))
        original = {n: before.param(n) for n in names}
        before.conn.close()
        gs = Run(["-m", "froshe_flight.cli", "gs", "--sitl", "1", *world, "--out", str(tmp_path / "gs")])
        gs.wait_for("ok  fence", timeout_s=90)                            # the envelope is on
        gs.wait_for("-> explore", timeout_s=90)
        time.sleep(1.0)                                                   # mid-exploration
        gs.proc.kill()
        killed = time.monotonic()
        gs.finish(10)
        saved = tmp_path / "gs" / "vehicle-parameters.json"
        assert json.loads(saved.read_text())["0"] == {n: [original[n], failsafe_parameters(2.0, (1.0, 4.0))[n][1]]
                                                      for n in names}
        px4 = Observer()
        assert px4.param("COM_OBL_RC_ACT") == 4 and px4.param("GF_ACTION") == 2     # still the envelope's
        t_land, _ = px4.until(lambda m: m.custom_mode == LAND, 10)                    # PX4's failsafe
        assert t_land - killed < 4.0                                      # 1 s + heartbeat + slack
        px4.until(lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, 40)     # landed, disarmed
        px4.conn.close()
        restore = Run(["-m", "froshe_flight.cli", "gs", "--sitl", "1", "--restore", str(saved)])
        assert restore.finish(60) == 0
        after = Observer()
        assert {n: after.param(n) for n in names} == original
        after.conn.close()
    finally:
        sitl.proc.terminate()
        sitl.finish(20)


def test_gs_sigterm_stops_cleanly_and_marks_the_record(tmp_path):
    """SIGTERM in flight: every vehicle still under mission control lands, the record says
    interrupted, the vehicles' own parameters are put back once they are down, and the
    vehicle's ULog of the flight comes down into the run folder byte for byte."""
    world = ["--world", "grass", "--area", "1600", "--seed", "1"]
    sitl = Run(["-m", "froshe_flight.cli", "sitl", "--vehicles", "1", *world, "--state-dir", str(tmp_path / "st")])
    try:
        sitl.wait_for("SITL running", timeout_s=30)
        gs = Run(["-m", "froshe_flight.cli", "gs", "--sitl", "1", *world, "--out", str(tmp_path / "gs")])
        gs.wait_for("-> explore", timeout_s=90)
        gs.proc.send_signal(signal.SIGTERM)
        assert gs.finish(120) == 143
        out = "\n".join(line for _, line in gs.lines)
        assert "Traceback" not in out
        assert "-- interrupted by SIGTERM: aborting all vehicles" in out and "result: INTERRUPTED" in out
        assert "putting the vehicles' own parameters back (after the flight)" in out
        rec = json.loads((tmp_path / "gs" / "record.json").read_text())
        assert (rec["status"], rec["interrupted"], rec["signal"]) == ("interrupted", True, "SIGTERM")
        assert "aborted, disarmed" in rec["vehicles"][0]["outcome"]
        assert (tmp_path / "gs" / "vehicle-parameters.restored.json").exists()
        assert not (tmp_path / "gs" / "vehicle-parameters.json").exists()
        (flown,) = (tmp_path / "st" / "instance-0" / "log").glob("*/*.ulg")
        (got,) = (tmp_path / "gs" / "logs" / "vehicle0").glob("log_0_*.ulg")
        assert got.read_bytes() == flown.read_bytes() and f"vehicle 0: ULog {got} (" in out
    finally:
        sitl.proc.terminate()
        sitl.finish(20)


class CompanionClock(Relay):
    """A companion computer with its own clock, AHEAD_S ahead of the vehicle's: its scans'
    time_usec and its TIMESYNC answers (tc1) are rewritten on their way to the ground station.
    `as_component`: the companion sits on the vehicle's link (behind a router) under that
    component id -- the autopilot's scans are re-sent as its, and each TIMESYNC answer of the
    autopilot's is passed on and answered again by the companion; None: a link of its own."""
    AHEAD_S = 1000.0

    def __init__(self, gs_port: int, as_component: int | None = None):
        self.parser = M.MAVLink(None)
        self.parser.robust_parsing = True
        self.as_component = as_component
        self.encoder = M.MAVLink(None, srcSystem=1, srcComponent=as_component or 1)
        super().__init__(gs_port)

    def down(self, data: bytes) -> bool:
        for m in self.parser.parse_buffer(data) or []:
            t = m.get_type()
            if self.as_component is not None and not (t == "OBSTACLE_DISTANCE" or
                                                      (t == "TIMESYNC" and m.tc1 > 0)):
                self.sock.sendto(m.get_msgbuf(), self.gs)          # the autopilot's own
                continue
            if t == "TIMESYNC" and m.tc1 > 0 and self.as_component is not None:
                self.sock.sendto(m.get_msgbuf(), self.gs)          # the autopilot answers too
            if t == "OBSTACLE_DISTANCE":
                m.time_usec += int(self.AHEAD_S * 1e6)
            elif t == "TIMESYNC" and m.tc1 > 0:
                m.tc1 += int(self.AHEAD_S * 1e9)
            else:
                continue
            self.encoder.seq = m.get_seq()
            self.sock.sendto(m.pack(self.encoder), self.gs)
        return False


@pytest.mark.parametrize("where", ["own link", "vehicle link"])
def test_companion_scans_are_timed_with_timesync(tmp_path, where):
    """A companion LiDAR's OBSTACLE_DISTANCE, stamped in the companion's clock -- 1000 s ahead
    of the vehicle's -- on a link of its own (`--scan URL`), or over the vehicle link under
    the companion's component id (191). TIMESYNC with both ends carries each scan into the
    vehicle's boot clock: the estimated offsets match the true ones (simulation clock - ours,
    + 1000 s for the companion), scans meet their poses (a sign error would drop them all),
    and the area is mapped."""
    world = generate("grass", 400, seed=0)
    fleet = build_world_fleet(world, 1, state_dir=tmp_path / "st")
    gs_port, scan_port = _free_port(), _free_port()
    ap = fleet.autopilots[0]
    if where == "own link":
        companion = CompanionClock(scan_port)
        ap.add_link(UdpTransport(("127.0.0.1", 0), ("127.0.0.1", gs_port)), LinkKind.ONBOARD, "api")
        lidar = ap.add_link(UdpTransport(("127.0.0.1", 0), ("127.0.0.1", companion.port)), LinkKind.NORMAL,
                            "lidar")
        scan_urls = [f"udpin:127.0.0.1:{scan_port}"]
    else:
        companion = CompanionClock(gs_port, as_component=191)
        lidar = ap.add_link(UdpTransport(("127.0.0.1", 0), ("127.0.0.1", companion.port)), LinkKind.ONBOARD,
                            "api")
        scan_urls = []
    lidar.intervals_us[M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE] = 200_000          # the companion's 5 Hz
    lidar.next_due_us[M.MAVLINK_MSG_ID_OBSTACLE_DISTANCE] = 0
    done = threading.Event()
    sim = threading.Thread(target=run_realtime, args=(fleet, 1.0), kwargs={"stop": done.is_set}, daemon=True)
    sim.start()
    seen = {}
    import ground_station.gs as gs_module
    make = gs_module.Mission

    def keep(*a, **k):
        m = make(*a, **k)
        seen.setdefault("missions", []).append(m)
        return m
    gs_module.Mission = keep
    try:
        rec = run_gs([f"udpin:127.0.0.1:{gs_port}"], world, "greedy", tmp_path / "gs",
                     MissionConfig(**ENVIRONMENT_LIMITS["grass"]), duration_s=120.0, log=lambda s: None,
                     map_every_s=1e9, scan_urls=scan_urls)
        truth = fleet.sim.clock.time_s - time.monotonic()
    finally:
        gs_module.Mission = make
        done.set()
        sim.join(timeout=10)
        fleet.close()
        companion.close()
    m = seen["missions"][0]
    sync = m.scan_sync if where == "own link" else m.companion_syncs[191]
    lidar_offset, vehicle_offset = sync.offset_s, m.vehicle_sync.offset_s
    assert abs(lidar_offset - CompanionClock.AHEAD_S - truth) < 0.05, (lidar_offset, truth)
    assert abs(vehicle_offset - truth) < 0.05, (vehicle_offset, truth)
    assert sync.rtt_s < 0.1 and m.scans_stamped_on_arrival <= 5
    assert rec["completed"] and rec["fleet"]["explored_fraction"] >= 0.99
    scans = rec["vehicles"][0]["scans"]
    assert scans["inserted"] > 20 and scans["dropped_stale"] <= 0.05 * scans["inserted"], scans
