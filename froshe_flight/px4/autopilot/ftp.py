"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) as PX4's mavlink_ftp serves it, over the vehicle's
own folder (PX4 SITL's rootfs/N: here the instance folder with `log/` and the parameters).

PX4's rules kept: the 12-byte header (seq, session, opcode, size, req_opcode,
burst_complete, offset) and 239 data bytes; the reply reuses the request, seq + 1, ACK 128
or NAK 129 with the error in data[0] (errno in data[1] for FailErrno, ENOENT reported as
FileNotFound, EEXIST as FileExists); one session at a time (a second open: NoSessions);
a read gives up to 239 bytes from the offset whatever size is asked, EOF at or past the
size the open saw; a list packs `F<name>\\t<size>\\0`, `D<name>\\0` and `S\\0` (`.`, `..`,
anything else) from the offset (entries counted, skipped ones too), EOF past the end; a
burst streams ACKs of 239 bytes, about 15 kB per MAVLink tick, marks `burst_complete`
after 35 kB and ends the file with NAK EOF; the CRC is NuttX's crc32 (init 0, no final
xor); a repeated request whose short reply was sent is answered again, not re-run; an idle
session closes after 10 s. Kept from PX4's newer FTP: a path that leaves the folder is
FileProtected rather than served.
"""
from __future__ import annotations

import errno
import os
import struct
import zlib
from pathlib import Path

from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.mavlink.link import UDP_TX_BUFFER_BYTES

HEADER = struct.Struct("<HBBBBBBI")          # seq, session, opcode, size, req, burst, pad, offset
MAX_DATA = 251 - HEADER.size                 # 239
(NONE, TERMINATE, RESET, LIST, OPEN_RO, READ, CREATE, WRITE, REMOVE, MKDIR, RMDIR, OPEN_WO,
 TRUNCATE, RENAME, CRC32, BURST) = range(16)
ACK, NAK = 128, 129
(ERR_NONE, ERR_FAIL, ERR_ERRNO, ERR_SIZE, ERR_SESSION, ERR_NO_SESSIONS, ERR_EOF, ERR_UNKNOWN,
 ERR_EXISTS, ERR_PROTECTED, ERR_NOT_FOUND) = range(11)
BURST_CHUNK_BYTES = 35_000                   # then burst_complete: the client asks again
IDLE_CLOSE_S = 10.0
PACKET_BYTES = 3 + 251 + 12                  # a FILE_TRANSFER_PROTOCOL on the wire (MAVLink 2)


class FtpError(Exception):
    def __init__(self, code: int, err: int = 0):
        super().__init__(code)
        self.code, self.errno = code, err


def nuttx_crc32(data: bytes, crc: int = 0) -> int:
    """PX4's crc32part: reflected 0xEDB88320, the register starting at `crc`, no final xor."""
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


class Request:
    """A decoded FTP payload (the reply is built from it, as PX4 reuses the buffer)."""

    def __init__(self, payload: bytes):
        (self.seq, self.session, self.opcode, self.size, self.req_opcode, self.burst_complete,
         self.padding, self.offset) = HEADER.unpack_from(payload)
        self.data = payload[HEADER.size:HEADER.size + min(self.size, MAX_DATA)]

    def text(self) -> str:
        return self.data.split(b"\0", 1)[0].decode("utf-8", "replace")


class MavlinkFtp:
    def __init__(self, ap, root: Path | None):
        self.ap = ap
        self.root = Path(root).resolve() if root is not None else None
        self._file = None                          # the one session's file
        self._file_size = 0
        self._burst: dict | None = None            # link, seq, offset, sent in this chunk
        self._last_reply: tuple | None = None      # (seq, payload) of the last short reply
        self._last_activity_s = 0.0

    # --- the wire ---------------------------------------------------------------------
    def handle(self, link, msg) -> None:
        if msg.target_system not in (0, self.ap.sysid) or \
                msg.target_component not in (0, self.ap.compid):
            return
        payload = bytes(msg.payload).ljust(251, b"\0")
        req = Request(payload)
        self._last_activity_s = self.ap.clock.time_s
        target = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._last_reply is not None and self._last_reply[0] == (req.seq + 1) & 0xFFFF:
            self._send(link, target, self._last_reply[1])        # a retry: the same answer
            return
        self._last_reply = None
        try:
            if req.size > MAX_DATA:
                raise FtpError(ERR_SIZE)
            handler = _OPCODES.get(req.opcode)
            if handler is None:
                raise FtpError(ERR_UNKNOWN)
            reply = handler(self, link, target, req)
            if reply is None:
                return                                           # a burst answers later
            size, data = reply
            opcode = ACK
        except FtpError as exc:
            opcode = NAK
            if exc.errno == errno.EEXIST:
                exc.code = ERR_EXISTS
            elif exc.errno == errno.ENOENT and exc.code == ERR_ERRNO:
                exc.code = ERR_NOT_FOUND
            data = bytes((exc.code,)) + (bytes((exc.errno & 0xFF,)) if exc.code == ERR_ERRNO else b"")
            size = len(data)
        out = self._payload(req, opcode, size, data)
        if size <= 4:
            self._last_reply = ((req.seq + 1) & 0xFFFF, out)
        self._send(link, target, out)

    @staticmethod
    def _payload(req: Request, opcode: int, size: int, data: bytes, seq: int | None = None,
                 offset: int | None = None, burst_complete=None) -> bytes:
        """The reply to `req`: its header echoed (req_opcode its opcode), the rest as given."""
        head = HEADER.pack((req.seq + 1) & 0xFFFF if seq is None else seq, req.session, opcode,
                           size, req.opcode, req.burst_complete if burst_complete is None
                           else burst_complete, req.padding,
                           req.offset if offset is None else offset)
        return (head + data[:MAX_DATA]).ljust(251, b"\0")

    def _send(self, link, target, payload: bytes) -> None:
        link.send(M.MAVLink_file_transfer_protocol_message(0, *target, list(payload)))

    # --- paths --------------------------------------------------------------------------
    def _path(self, req: Request) -> Path:
        if self.root is None:
            raise FtpError(ERR_ERRNO, errno.ENOENT)
        path = (self.root / req.text().lstrip("/")).resolve()
        if path != self.root and self.root not in path.parents:
            raise FtpError(ERR_PROTECTED)
        return path

    @staticmethod
    def _os(call, *args):
        try:
            return call(*args)
        except OSError as exc:
            raise FtpError(ERR_ERRNO, exc.errno or errno.EIO) from None

    # --- the opcodes --------------------------------------------------------------------
    def _none(self, link, target, req):
        return req.size, req.data

    def _terminate(self, link, target, req):
        if req.session != 0 or self._file is None:
            raise FtpError(ERR_SESSION)
        self._close()
        return 0, b""

    def _reset(self, link, target, req):
        self._close()
        return 0, b""

    def _list(self, link, target, req):
        path = self._path(req)
        try:
            names = [".", ".."] + sorted(os.listdir(path))
        except OSError:
            raise FtpError(ERR_NOT_FOUND) from None
        out = b""
        for name in names[req.offset:]:
            full = path / name
            if name in (".", "..") or full.is_symlink():
                entry = b"S"
            elif full.is_file():
                entry = b"F" + name.encode("utf-8", "surrogateescape") + b"\t" + \
                    str(full.stat().st_size).encode()
            elif full.is_dir():
                entry = b"D" + name.encode("utf-8", "surrogateescape")
            else:
                entry = b"S"
            if len(out) + len(entry) + 2 > MAX_DATA:
                break
            out += entry + b"\0"
        if not out and req.offset != 0:
            raise FtpError(ERR_EOF)
        return len(out), out

    def _open(self, link, target, req, mode: str, flags: int):
        if self._file is not None:
            raise FtpError(ERR_NO_SESSIONS)
        path = self._path(req)
        try:
            size = path.stat().st_size                 # PX4 takes the size before the open
        except OSError:
            size = 0
        fd = self._os(os.open, path, flags, 0o666)
        try:
            self._file = os.fdopen(fd, mode)
        except OSError as exc:                         # a folder opened: PX4's read fails later
            os.close(fd)
            raise FtpError(ERR_ERRNO, exc.errno or errno.EISDIR) from None
        self._file_size = size
        return 4, struct.pack("<I", size)

    def _open_ro(self, link, target, req):
        return self._open(link, target, req, "rb", os.O_RDONLY)

    def _create(self, link, target, req):
        return self._open(link, target, req, "wb", os.O_CREAT | os.O_TRUNC | os.O_WRONLY)

    def _open_wo(self, link, target, req):
        return self._open(link, target, req, "wb", os.O_CREAT | os.O_WRONLY)

    def _session_file(self, req):
        if req.session != 0 or self._file is None:
            raise FtpError(ERR_SESSION)
        return self._file

    def _read(self, link, target, req):
        f = self._session_file(req)
        if req.offset >= self._file_size:
            raise FtpError(ERR_EOF)
        self._os(f.seek, req.offset)
        data = self._os(f.read, MAX_DATA)
        return len(data), data

    def _write(self, link, target, req):
        f = self._session_file(req)
        self._os(f.seek, req.offset)
        n = self._os(f.write, req.data)
        self._os(f.flush)
        return 4, struct.pack("<I", n)

    def _remove(self, link, target, req):
        self._os(os.unlink, self._path(req))
        return 0, b""

    def _mkdir(self, link, target, req):
        self._os(os.mkdir, self._path(req), 0o777)
        return 0, b""

    def _rmdir(self, link, target, req):
        self._os(os.rmdir, self._path(req))
        return 0, b""

    def _truncate(self, link, target, req):
        self._os(os.truncate, self._path(req), req.offset)
        return 0, b""

    def _rename(self, link, target, req):
        parts = req.data.split(b"\0")
        if len(parts) < 2 or not parts[1]:
            raise FtpError(ERR_ERRNO, errno.EINVAL)
        old = self._path(req)
        req_new = Request(HEADER.pack(0, 0, 0, len(parts[1]), 0, 0, 0, 0) + parts[1])
        self._os(os.rename, old, self._path(req_new))
        return 0, b""

    def _crc32(self, link, target, req):
        path = self._path(req)
        crc = 0
        with self._os(open, path, "rb") as f:
            while block := self._os(f.read, 256):
                crc = nuttx_crc32(block, crc)
        return 4, struct.pack("<I", crc)

    def _start_burst(self, link, target, req):
        self._session_file(req)
        self._burst = {"link": link, "target": target, "req": req, "seq": (req.seq + 1) & 0xFFFF,
                       "offset": req.offset, "sent": 0}
        return None

    # --- the periodic part ----------------------------------------------------------------
    def send(self) -> None:
        """At the MAVLink rate: the burst in progress; an idle session closed."""
        if self._file is not None and self._burst is None and \
                self.ap.clock.time_s - self._last_activity_s > IDLE_CLOSE_S:
            self._close()
            return
        b = self._burst
        if b is None:
            return
        self._last_activity_s = self.ap.clock.time_s
        req, budget, packet = b["req"], UDP_TX_BUFFER_BYTES, PACKET_BYTES
        while budget >= 2 * packet:
            if b["offset"] >= self._file_size:
                out = self._payload(req, NAK, 1, bytes((ERR_EOF,)), seq=b["seq"],
                                    offset=b["offset"], burst_complete=1)
                self._send(b["link"], b["target"], out)
                self._burst = None
                return
            try:
                self._file.seek(b["offset"])
                data = self._file.read(MAX_DATA)
            except (OSError, ValueError) as exc:           # e.g. a session opened for writing
                err = getattr(exc, "errno", None) or errno.EBADF
                out = self._payload(req, NAK, 2, bytes((ERR_ERRNO, err & 0xFF)),
                                    seq=b["seq"], burst_complete=1)
                self._send(b["link"], b["target"], out)
                self._burst = None
                return
            if not data:                                   # the file shrank since the open
                self._file_size = b["offset"]
                continue
            b["sent"] += len(data)
            budget -= packet
            last_of_chunk = b["sent"] > BURST_CHUNK_BYTES and budget < 2 * packet
            out = self._payload(req, ACK, len(data), data, seq=b["seq"],
                                offset=b["offset"], burst_complete=int(last_of_chunk))
            self._send(b["link"], b["target"], out)
            b["seq"] = (b["seq"] + 1) & 0xFFFF
            b["offset"] += len(data)
            if last_of_chunk:
                self._burst = None
                return

    def _close(self) -> None:
        self._burst = None
        if self._file is not None:
            self._file.close()
            self._file = None

    close = _close


_OPCODES = {NONE: MavlinkFtp._none, TERMINATE: MavlinkFtp._terminate, RESET: MavlinkFtp._reset,
            LIST: MavlinkFtp._list, OPEN_RO: MavlinkFtp._open_ro, READ: MavlinkFtp._read,
            CREATE: MavlinkFtp._create, WRITE: MavlinkFtp._write, REMOVE: MavlinkFtp._remove,
            MKDIR: MavlinkFtp._mkdir, RMDIR: MavlinkFtp._rmdir, OPEN_WO: MavlinkFtp._open_wo,
            TRUNCATE: MavlinkFtp._truncate, RENAME: MavlinkFtp._rename, CRC32: MavlinkFtp._crc32,
            BURST: MavlinkFtp._start_burst}
