"""PX4's flight logs: a ULog per flight read back with pyulog (PX4's own parser), log
download byte for byte over MAVLink (lockstep pymavlink and stock MAVSDK over UDP), tunes."""
from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from froshe_flight.mavlink.dialect import mavlink as D
from pyulog import ULog

from froshe_flight.px4.logger import LoggerError, read_topics
from tests.test_autopilot_messages import _fleet, _takeoff

NAN = math.nan
TOPICS = {"sensor_combined", "vehicle_attitude", "vehicle_local_position", "vehicle_global_position",
          "vehicle_status", "actuator_motors", "battery_status", "estimator_status",
          "estimator_innovations", "trajectory_setpoint", "vehicle_attitude_setpoint"}


def _fly_and_land(c, ap):
    """Arm, take off, hover 3 s, land, wait for the disarm and the log's end (1 s after)."""
    _takeoff(c, ap)
    c.run(3.0)
    assert c.command(M.MAV_CMD_NAV_LAND, *[NAN] * 7).result == M.MAV_RESULT_ACCEPTED
    assert c.wait_for("HEARTBEAT", 40.0, lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    c.run(1.5)


def test_a_flight_is_one_ulog_that_pyulog_reads_with_the_topics_parameters_and_messages(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    ap = fleet.autopilots[0]
    estimate = {}                       # time_us -> the EKF's position, as the logger saw it

    def record():
        estimate[ap.clock.time_us] = tuple(ap.fc.ekf.p)
    assert ap.logger.files == []        # SDLOG_MODE 0: nothing before arming
    _takeoff(c, ap)
    for _ in range(300):                 # 3 s hover, the estimate kept at every 10 ms
        c.run(0.01)
        record()
    assert c.command(M.MAV_CMD_NAV_LAND, *[NAN] * 7).result == M.MAV_RESULT_ACCEPTED
    assert c.wait_for("HEARTBEAT", 40.0, lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    assert ap.logger.writer is not None                 # still open: it ends 1 s after disarm
    c.run(1.5)
    assert ap.logger.writer is None
    (path,) = ap.logger.files
    assert path.parent.parent == tmp_path / "instance-0" / "log" and path.suffix == ".ulg"
    log = ULog(str(path))
    assert {d.name for d in log.data_list} == TOPICS
    assert log.msg_info_dict["sys_name"] == "PX4" and log.msg_info_dict["ver_data_format"] == 2
    assert log.initial_parameters["MPC_XY_P"] == pytest.approx(ap.params["MPC_XY_P"])
    assert log.initial_parameters["SDLOG_MODE"] == 0 and len(log.initial_parameters) == len(ap.params)
    texts = [m.message for m in log.logged_messages]
    assert "Armed by external command" in texts and any("Disarmed" in t for t in texts)
    # rates: sensor_combined on every IMU sample (250 Hz), vehicle_attitude at PX4's 50 ms
    duration_s = (log.last_timestamp - log.start_timestamp) * 1e-6
    sc = log.get_dataset("sensor_combined").data
    assert len(sc["timestamp"]) == pytest.approx(250 * duration_s, rel=0.02)
    att = log.get_dataset("vehicle_attitude").data
    assert np.diff(att["timestamp"]).max() <= 56_000 and np.median(np.diff(att["timestamp"])) == 48_000
    # the logged position is the estimate at that instant, to float32 precision
    lp = log.get_dataset("vehicle_local_position").data
    matched = 0
    for t, x, y, z in zip(lp["timestamp"], lp["x"], lp["y"], lp["z"]):
        if int(t) in estimate:
            assert (x, y, z) == tuple(np.float32(estimate[int(t)]))
            matched += 1
    assert matched >= 20                                # of about 30 in the 3 s hover
    status = log.get_dataset("vehicle_status").data
    assert set(status["arming_state"]) == {1, 2} and 17 in set(status["nav_state"])   # AUTO_TAKEOFF
    # a second flight opens a second file; SDLOG_MODE -1 logs nothing
    _fly_and_land(c, ap)
    assert len(ap.logger.files) == 2 and ap.logger.files[1] != path
    ap.params.set("SDLOG_MODE", -1)
    _fly_and_land(c, ap)
    assert len(ap.logger.files) == 2


def _download(c, log_id: int, ofs: int, count: int, seconds: float = 2.0) -> dict[int, bytes]:
    c.send(M.MAVLink_log_request_data_message(1, 1, log_id, ofs, count))
    return {m.ofs: bytes(m.data[:m.count]) for m in c.run(seconds) if m.get_type() == "LOG_DATA"}


def test_log_download_as_px4_answers_it(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    ap = fleet.autopilots[0]
    c.send(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    assert [m for m in c.run(0.5) if m.get_type() == "LOG_ENTRY"] == []     # no log: no answer
    _fly_and_land(c, ap)
    _fly_and_land(c, ap)
    files = ap.logger.files
    c.send(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    entries = [m for m in c.run(0.5) if m.get_type() == "LOG_ENTRY"]
    assert [(e.id, e.num_logs, e.size) for e in entries] == [(k, 2, f.stat().st_size) for k, f in enumerate(files)]
    assert entries[1].time_utc > entries[0].time_utc > 1_767_225_600          # the sim's calendar
    whole = _download(c, 1, 0, 0xFFFFFFFF)
    data = b"".join(whole[k] for k in sorted(whole))
    assert data == files[1].read_bytes() and all(len(v) == 90 for k, v in whole.items() if k + 90 < len(data))
    part = _download(c, 0, 900, 200, 0.5)                # whole chunks from 900 until 900 + 200
    assert sorted(part) == [900, 990, 1080] and part[990] == files[0].read_bytes()[990:1080]
    assert _download(c, 0, files[0].stat().st_size, 90, 0.5) == {}            # past the end: nothing
    c.send(M.MAVLink_log_erase_message(1, 1))
    c.run(0.2)
    assert not any(f.exists() for f in files)
    c.send(M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    assert [m for m in c.run(0.5) if m.get_type() == "LOG_ENTRY"] == []


def test_tunes_are_taken_as_px4s_tune_control_takes_them(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    ap = fleet.autopilots[0]
    c.send(D.MAVLink_play_tune_v2_message(1, 1, 1, b"MFT200O2CDE"))
    c.send(D.MAVLink_play_tune_v2_message(1, 1, 2, b"T240 L8 CDE"))             # MML: not taken
    c.send(M.MAVLink_play_tune_message(1, 1, b"MFT100O1" + b"C" * 22, b"DE"))    # 30 chars: tune2 follows
    c.send(M.MAVLink_play_tune_message(1, 1, b"MFT100CDE", b"FG"))               # shorter: tune2 ignored
    msgs = c.run(0.5)
    assert ap.tunes == ["MFT200O2CDE", "MFT100O1" + "C" * 22 + "DE", "MFT100CDE"]
    assert [m for m in msgs if m.get_type() == "COMMAND_ACK"] == []            # no answer, as PX4
    assert any(m.get_type() == "STATUSTEXT" and "Tune format 2" in m.text for m in msgs)


def test_a_broken_topic_file_is_a_one_line_error(tmp_path):
    bad = tmp_path / "logger_topics.txt"
    bad.write_text("sensor_combined 0\nvehicle_odometry 10\n")
    with pytest.raises(LoggerError, match=r"logger_topics.txt:2: unknown topic 'vehicle_odometry'"):
        read_topics(bad)
    bad.write_text("sensor_combined -5\n")
    with pytest.raises(LoggerError, match=r":1: interval -5 ms must be >= 0"):
        read_topics(bad)
    assert dict(read_topics())["vehicle_attitude"] == 50_000


@pytest.mark.asyncio
async def test_stock_mavsdk_lists_and_downloads_the_log_byte_for_byte(tmp_path):
    """MAVSDK 4.x (native binding) log_files over UDP: the entries, a whole download."""
    from mavsdk.asyncio.plugins.log_files import LogFilesAsync, LogFilesResult

    from tests.sitl_harness import running_fleet
    from tests.test_mavsdk_client import fly_arm_takeoff_offboard_land, one_ready_system

    with running_fleet(1, speed_factor=1.0, state_dir=tmp_path) as fleet:
        ap = fleet.autopilots[0]
        async with one_ready_system() as system:
            await fly_arm_takeoff_offboard_land(system, fleet.units[0], north_m=2.0)
            deadline = asyncio.get_running_loop().time() + 10
            while ap.logger.writer is not None and asyncio.get_running_loop().time() < deadline:
                await asyncio.sleep(0.2)
            (path,) = ap.logger.files
            logs = LogFilesAsync(system)
            (entry,) = await logs.get_entries()
            assert entry.size_bytes == path.stat().st_size
            out = tmp_path / "downloaded.ulg"
            results = [r async for r, _ in logs.download_log_file(entry, str(out))]
            assert results[-1] == LogFilesResult.SUCCESS
    assert out.read_bytes() == path.read_bytes()
    assert {d.name for d in ULog(str(out)).data_list} == TOPICS


def test_the_ground_station_downloads_the_newest_log_whole_over_a_lossy_link(tmp_path):
    """ground_station.log_download over UDP through a radio that drops every 5th LOG_DATA:
    the newest of two logs (by time) comes down byte for byte, named as QGroundControl names
    it; the dropped ranges were asked for again."""
    import socket
    import threading

    from froshe_flight.mavlink.link import LinkKind
    from froshe_flight.mavlink.transport import UdpTransport
    from froshe_flight.sitl import build_fleet, run_realtime
    from ground_station.log_download import download_newest
    from missions.link import RealtimeLink
    from tests.sitl_harness import Relay

    class Lossy(Relay):
        def __init__(self, gs_port):
            self.parser, self.log_data, self.dropped = D.MAVLink(None), 0, 0
            self.parser.robust_parsing = True
            super().__init__(gs_port)

        def down(self, data):
            msgs = self.parser.parse_buffer(data) or []
            if any(m.get_type() == "LOG_DATA" for m in msgs):
                self.log_data += 1
                if self.log_data % 5 == 0:
                    self.dropped += 1
                    return False
            return True

    logs = tmp_path / "instance-0" / "log"
    (logs / "2026-01-01").mkdir(parents=True)
    (logs / "2026-01-02").mkdir()
    older, newest = logs / "2026-01-01" / "23_59_00.ulg", logs / "2026-01-02" / "00_00_30.ulg"
    older.write_bytes(b"old" * 1000)
    newest.write_bytes(bytes(range(251)) * 100 + b"tail")           # 25 104 bytes, 279 chunks
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        gs_port = s.getsockname()[1]
    radio = Lossy(gs_port)
    fleet = build_fleet(1, state_dir=tmp_path)
    fleet.autopilots[0].add_link(UdpTransport(("127.0.0.1", 0), ("127.0.0.1", radio.port)),
                                 LinkKind.NORMAL, "radio")
    done = threading.Event()
    sim = threading.Thread(target=run_realtime, args=(fleet, 1.0), kwargs={"stop": done.is_set}, daemon=True)
    sim.start()
    link = RealtimeLink(f"udpin:127.0.0.1:{gs_port}")
    try:
        got = download_newest(link, 1, tmp_path / "down")
    finally:
        link.close()
        done.set()
        sim.join(timeout=10)
        fleet.close()
        radio.close()
    assert got.complete and got.size == newest.stat().st_size
    assert got.path.name == "log_1_2026-01-02_00-00-30.ulg"
    assert got.path.read_bytes() == newest.read_bytes() and radio.dropped >= 50
