"""`froshe sitl` as users run it: a subprocess on PX4's UDP ports, MAVProxy, pacing, SIGTERM."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from pymavlink import mavutil

BIN = Path(sys.executable).parent


def _start_sitl(tmp_path, *extra):
    cmd = [sys.executable, "-m", "froshe_flight.cli", "sitl", "--state-dir", str(tmp_path / "st"),
           *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    line = proc.stdout.readline()
    assert "MAVSDK udpin://0.0.0.0:14540" in line and "pymavlink udpin:0.0.0.0:14540" in line, line
    return proc


def _stop(proc):
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=20)
    return proc.returncode, out, err


def test_realtime_pacing_and_clean_sigterm(tmp_path):
    proc = _start_sitl(tmp_path, "--speed-factor", "1", "--tlog", str(tmp_path / "tlogs"))
    try:
        m = mavutil.mavlink_connection("udpin:0.0.0.0:14540", source_system=245, source_component=190)
        assert m.wait_heartbeat(timeout=10)
        def latest_attitude():
            """Drain what is queued; the newest ATTITUDE is 'now' on the vehicle."""
            last = m.recv_match(type="ATTITUDE", blocking=True, timeout=5)
            while (msg := m.recv_match(type="ATTITUDE", blocking=False)) is not None:
                last = msg
            return last, time.monotonic()
        first, wall0 = latest_attitude()
        while time.monotonic() - wall0 < 10.0:       # keep reading: a full socket buffer drops
            last, wall1 = latest_attitude()
        wall = wall1 - wall0
        sim = (last.time_boot_ms - first.time_boot_ms) / 1000.0
        assert abs(sim - wall) <= 0.5, (sim, wall)
        m.close()
    finally:
        code, out, err = _stop(proc)
    assert code == 0, err
    assert "SITL stopped" in out
    tlogs = sorted((tmp_path / "tlogs").glob("*.tlog"))
    assert [t.name for t in tlogs] == ["vehicle0-api.tlog", "vehicle0-gcs.tlog"]
    log = mavutil.mavlink_connection(str(tlogs[0]))
    types = set()
    while (msg := log.recv_match()) is not None:
        types.add(msg.get_type())
    assert {"HEARTBEAT", "ATTITUDE", "SYS_STATUS"} <= types


def test_mavproxy_reports_mode_and_position(tmp_path):
    proc = _start_sitl(tmp_path, "--speed-factor", "1")
    mp = subprocess.Popen([sys.executable, str(BIN / "mavproxy.py"), "--master=udpin:127.0.0.1:14550",
                           "--daemon", "--non-interactive", "--logfile", str(tmp_path / "mav.tlog")],
                          cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(15.0)
    finally:
        os.kill(mp.pid, signal.SIGKILL)
        mp_out = mp.communicate(timeout=10)[0]
        code, _, err = _stop(proc)
    assert code == 0, err
    assert "online system 1" in mp_out and "Mode LOITER" in mp_out, mp_out
    log = mavutil.mavlink_connection(str(tmp_path / "mav.tlog"))
    pos = None
    while (msg := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        pos = msg
    assert pos is not None
    assert abs(pos.lat * 1e-7 - 47.397742) < 1e-4 and abs(pos.lon * 1e-7 - 8.545594) < 1e-4


def test_mavproxy_takeoff_climbs_where_it_stands_then_lands_and_disarms(tmp_path):
    """MAVProxy's `takeoff 2` sends lat/lon 0 and 2 m as param7: PX4 takes 0/0 as here and
    param7 as AMSL, raised to home + MIS_TAKEOFF_ALT (2.5 m); it lands and auto-disarms."""
    import threading
    proc = _start_sitl(tmp_path, "--speed-factor", "2")
    mp = subprocess.Popen([sys.executable, str(BIN / "mavproxy.py"), "--master=udpin:127.0.0.1:14550",
                           "--logfile", str(tmp_path / "mav.tlog")], cwd=tmp_path,
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(iter(mp.stdout.readline, "")), daemon=True).start()

    def wait(text, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(text in l for l in lines):
                return True
            time.sleep(0.2)
        return False

    def say(command):
        mp.stdin.write(command + "\n")
        mp.stdin.flush()

    try:
        assert wait("online system 1", 30.0), lines
        armed = False
        for _ in range(30):                                 # the estimator needs a few s
            say("arm throttle")
            if wait("ARMED", 2.0):
                armed = True
                break
        assert armed, lines[-20:]
        say("takeoff 2")
        assert wait("Mode AUTO.LOITER", 30.0) or wait("Mode LOITER", 1.0), lines[-20:]
        time.sleep(2.0)
        # MAVProxy 1.8.75's `mode LAND` fails against PX4 itself (pymavlink's set_mode_px4 is
        # handed the mode table's tuple); the NAV_LAND command is what works on both
        say("long NAV_LAND")
        assert wait("DISARMED", 60.0), "".join(lines[-40:])
    finally:
        mp.kill()
        mp.communicate(timeout=10)
        code, _, err = _stop(proc)
    assert code == 0, err
    log = mavutil.mavlink_connection(str(tmp_path / "mav.tlog"))
    top, first = -1.0, None
    while (msg := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        first = first or msg
        if msg.relative_alt / 1000.0 > top:
            top, at = msg.relative_alt / 1000.0, msg
    assert 2.2 < top < 3.0          # MIS_TAKEOFF_ALT 2.5 m (overshoot seen up to 0.44 m on a loaded host)
    assert abs(at.lat - first.lat) < 50 and abs(at.lon - first.lon) < 50   # where it stood (< 0.5 m)
    assert msg is None and at is not None
