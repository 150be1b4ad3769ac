"""MAVLink FTP and the MAVLink shell as PX4 SITL serves them: each rule on the wire with
lockstep pymavlink, then stock MAVSDK (native 4.x) over UDP listing, downloading (plain and
burst), comparing CRCs and running shell commands."""
from __future__ import annotations

import asyncio
import struct
import zlib

import pytest
from pymavlink.dialects.v20 import common as M

from froshe_flight.px4.autopilot.ftp import HEADER, nuttx_crc32
from tests.test_autopilot_messages import _fleet

LIST, OPEN_RO, READ, TERMINATE, CRC32, BURST, CREATE, WRITE = 3, 4, 5, 1, 14, 15, 6, 7
ACK, NAK = 128, 129


class Ftp:
    """A pymavlink FTP client speaking PX4's header, seq numbers counted as a GCS does."""

    def __init__(self, c):
        self.c, self.seq = c, 0

    def request(self, opcode, data=b"", offset=0, session=0, seconds=0.2, seq=None):
        self.seq = self.seq + 2 if seq is None else seq
        payload = HEADER.pack(self.seq, session, opcode, len(data), 0, 0, 0, offset) + data
        self.c.send(M.MAVLink_file_transfer_protocol_message(0, 1, 1, list(payload.ljust(251, b"\0"))))
        replies = []
        for m in self.c.run(seconds):
            if m.get_type() == "FILE_TRANSFER_PROTOCOL":
                raw = bytes(m.payload)
                seq, sess, op, size, req, burst, _, ofs = HEADER.unpack_from(raw)
                replies.append(dict(seq=seq, session=sess, opcode=op, size=size, req=req,
                                    burst=burst, offset=ofs, data=raw[12:12 + size]))
        return replies

    def one(self, *args, **kw):
        (reply,) = self.request(*args, **kw)
        return reply


def test_ftp_lists_reads_and_errs_as_px4s_mavlink_ftp(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    root = tmp_path / "instance-0"
    blob = bytes(range(256)) * 300                       # 76.8 kB: several burst chunks
    (root / "log").mkdir(parents=True, exist_ok=True)
    (root / "blob.bin").write_bytes(blob)
    ftp = Ftp(c)
    # the list: '.' and '..' as skip entries, files with their size, folders; offset = entries
    r = ftp.one(LIST, b"/")
    names = r["data"].split(b"\0")[:-1]
    assert (r["opcode"], r["req"], r["seq"]) == (ACK, LIST, ftp.seq + 1)
    assert names[:2] == [b"S", b"S"] and b"Fblob.bin\t76800" in names and b"Dlog" in names
    assert ftp.one(LIST, b"/", offset=len(names))["data"] == bytes((6,))        # EOF past the end
    assert ftp.one(LIST, b"/missing")["data"] == bytes((10,))                    # FileNotFound
    assert ftp.one(LIST, b"/../..")["data"] == bytes((9,))                       # FileProtected
    # open: the size; a second open: no sessions; read: 239 bytes whatever is asked, EOF at the end
    r = ftp.one(OPEN_RO, b"/blob.bin")
    assert (r["opcode"], struct.unpack("<I", r["data"])[0]) == (ACK, len(blob))
    assert ftp.one(OPEN_RO, b"/blob.bin")["data"] == bytes((5,))
    r = ftp.one(READ, offset=1000)
    assert (r["size"], r["data"]) == (239, blob[1000:1239])
    assert ftp.one(READ, offset=len(blob))["data"] == bytes((6,))
    assert ftp.one(READ, offset=0, session=3)["data"] == bytes((4,))             # bad session
    # a burst: the whole file in order, burst_complete after 35 kB, ask again, NAK EOF at the end
    got, offset = {}, 0
    for _ in range(5):
        replies = ftp.request(BURST, offset=offset, seconds=0.3)
        for r in replies:
            if r["opcode"] == ACK:
                got[r["offset"]] = r["data"]
        if replies[-1]["opcode"] == NAK:
            assert replies[-1]["data"] == bytes((6,)) and replies[-1]["req"] == BURST
            break
        assert replies[-1]["burst"] == 1 and sum(len(r["data"]) for r in replies) > 35_000
        assert [r["seq"] for r in replies] == list(range(ftp.seq + 1, ftp.seq + 1 + len(replies)))
        offset = replies[-1]["offset"] + replies[-1]["size"]
    assert b"".join(got[k] for k in sorted(got)) == blob
    assert ftp.one(TERMINATE)["opcode"] == ACK and ftp.one(TERMINATE)["data"] == bytes((4,))
    # the CRC is NuttX's crc32 (init 0, no final xor), the value the client computes
    crc = struct.unpack("<I", ftp.one(CRC32, b"/blob.bin")["data"])[0]
    assert crc == nuttx_crc32(blob) == zlib.crc32(blob, 0xFFFFFFFF) ^ 0xFFFFFFFF
    assert nuttx_crc32(b"123456789") == 0x2DFD2D88
    assert ftp.one(OPEN_RO, b"/missing.bin")["data"] == bytes((10,))
    # a retried request (same seq) whose short reply was sent: the same answer, not run again
    first = ftp.one(CREATE, b"/new.txt")
    assert ftp.one(CREATE, b"/new.txt", seq=ftp.seq) == first
    assert ftp.one(WRITE, b"hello", offset=0)["data"] == struct.pack("<I", 5)
    ftp.one(TERMINATE)
    assert (root / "new.txt").read_bytes() == b"hello"
    assert ftp.one(99)["data"] == bytes((7,))                                    # unknown opcode
    # bad requests a client may send are answered, never a crash: a folder opened as a file,
    # a burst read of a session opened for writing (the old size still says there is data)
    assert ftp.one(OPEN_RO, b"/log")["data"][:1] == bytes((2,))                 # FailErrno
    assert ftp.one(CREATE, b"/blob.bin")["opcode"] == ACK
    r = ftp.request(BURST, offset=0, seconds=0.3)
    assert [(x["opcode"], x["data"][:1]) for x in r] == [(NAK, bytes((2,)))]
    assert ftp.one(TERMINATE)["opcode"] == ACK
    assert fleet.sim.clock.time_s > 1.0 and fleet.autopilots[0].fc.armed is False   # still running


def _shell(c, text: str, flags=M.SERIAL_CONTROL_FLAG_RESPOND, seconds=0.3) -> str:
    data = text.encode()
    for i in range(0, len(data), 70):
        chunk = data[i:i + 70]
        c.send(M.MAVLink_serial_control_message(M.SERIAL_CONTROL_DEV_SHELL, flags, 0, 0,
                                                len(chunk), list(chunk.ljust(70, b"\0"))))
    out = [m for m in c.run(seconds) if m.get_type() == "SERIAL_CONTROL"]
    assert all(m.flags == M.SERIAL_CONTROL_FLAG_REPLY and m.count <= 70 for m in out)
    return b"".join(bytes(m.data[:m.count]) for m in out).decode()


def test_the_shell_runs_pxh_commands_as_px4_prints_them(tmp_path):
    fleet, (c,) = _fleet(tmp_path)
    ap = fleet.autopilots[0]
    out = _shell(c, "ver all\n")
    assert out.startswith("ver all\nHW arch: PX4_SITL\n") and out.endswith("UNKNOWN MCU\npxh> ")
    assert "FW version: Release 1.15.0 (17760511)\n" in out
    # param show / set: PX4's line format, the change in force, saved and announced
    out = _shell(c, "param show MPC_XY_VEL_MAX\n")
    assert "x   MPC_XY_VEL_MAX [" in out and "] : 12.0000\n" in out
    c.run(0.1)
    msgs = []
    out = _shell(c, "param set MPC_XY_VEL_MAX 10\n")
    assert "+ MPC_XY_VEL_MAX: curr: 12.0000 -> new: 10.0000\n" in out
    assert ap.params["MPC_XY_VEL_MAX"] == 10.0
    assert '"MPC_XY_VEL_MAX": 10.0' in (tmp_path / "instance-0" / "parameters.json").read_text()
    c.send(M.MAVLink_param_request_read_message(1, 1, b"MPC_XY_VEL_MAX", -1))
    msgs = [m for m in c.run(0.2) if m.get_type() == "PARAM_VALUE"]
    assert msgs[-1].param_value == 10.0
    assert "ERROR [param] Parameter NOPE not found." in _shell(c, "param set NOPE 1\n")
    # commander status and arm, the listener on a logged topic, pxh's unknown command
    out = _shell(c, "commander status\n")
    assert "INFO  [commander] Disarmed\nINFO  [commander] navigation mode: Hold\n" in out
    assert c.wait_for("SYS_STATUS", 40.0,
                      lambda m: m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
    _shell(c, "commander arm\n", seconds=0.5)
    assert ap.commander.armed
    out = _shell(c, "listener vehicle_status\n")
    assert "\nTOPIC: vehicle_status\n vehicle_status\n" in out and "    arming_state: 2\n" in out
    assert "    nav_state: 4\n" in out and "    system_id: 1\n" in out
    assert "Topic nope did not match any known topics\nCommand 'listener' failed, returned -1.\n" in \
        _shell(c, "listener nope\n")
    assert "Invalid command: fly\ntype 'help' for a list of commands\npxh> " in _shell(c, "fly\n")
    out = _shell(c, "commander disarm\n", seconds=0.5)
    assert not ap.commander.armed and "[commander] Disarmed by shell command" in out  # the console
    # input without RESPOND: PX4 closes the shell, nothing comes back; a long line in chunks
    assert _shell(c, "ver hw\n", flags=0) == ""
    line = "param show " + "MPC_XY_VEL_MAX" + " " * 70 + "\n"
    assert "MPC_XY_VEL_MAX [" in _shell(c, line)


@pytest.mark.asyncio
async def test_stock_mavsdk_uses_ftp_and_the_shell(tmp_path):
    """MAVSDK 4.x native: the folder listed, a log downloaded plain and in bursts, byte for
    byte; its CRC check agrees; `ver all` through its shell plugin."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.ftp import FtpAsync, FtpResult
    from mavsdk.asyncio.plugins.shell import Device, ShellAsync

    from tests.sitl_harness import running_fleet
    from tests.test_mavsdk_client import _systems, _until

    (tmp_path / "instance-0" / "log" / "2026-01-01").mkdir(parents=True)
    log = tmp_path / "instance-0" / "log" / "2026-01-01" / "12_00_00.ulg"
    log.write_bytes(bytes(range(256)) * 200 + b"end")                   # 51 203 bytes
    with running_fleet(1, speed_factor=1.0, state_dir=tmp_path):
        async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as mavsdk:
            await mavsdk.add_any_connection("udpin://0.0.0.0:14540")
            (system,) = await _systems(mavsdk, 1)
            ftp = FtpAsync(system)
            listing = await ftp.list_directory("/log/2026-01-01")
            assert [(e.name, e.size_bytes) for e in listing.entries] == [("12_00_00.ulg", 51203)]
            assert "log" in [e.name for e in (await ftp.list_directory("/")).entries]
            for burst, folder in ((False, "plain"), (True, "burst")):
                out = tmp_path / folder
                out.mkdir()
                results = [r async for r, _ in ftp.download("/log/2026-01-01/12_00_00.ulg",
                                                             str(out), burst)]
                assert results[-1] == FtpResult.SUCCESS
                assert (out / "12_00_00.ulg").read_bytes() == log.read_bytes()
            assert await ftp.are_files_identical(str(log), "/log/2026-01-01/12_00_00.ulg")
            shell = ShellAsync(system)
            received: list[str] = []

            async def collect():
                async for r in shell.subscribe_receive():
                    received.append(r.data)
            task = asyncio.create_task(collect())
            await asyncio.sleep(0.5)
            await shell.send("ver all", Device.SHELL)

            async def answered():
                return "UNKNOWN MCU" in "".join(received)
            await _until(answered, 10.0, "the shell's answer to ver all")
            task.cancel()
    text = "".join(received)
    assert "HW arch: PX4_SITL\n" in text and text.rstrip().endswith("pxh>")
