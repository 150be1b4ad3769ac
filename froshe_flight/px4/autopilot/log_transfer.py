"""Log download as PX4's mavlink_log_handler answers it (LOG_REQUEST_LIST / LOG_ENTRY,
LOG_REQUEST_DATA / LOG_DATA, LOG_ERASE, LOG_REQUEST_END).

PX4's rules kept: ids count from 0 over every file one folder below the log folder; a list
runs from `start` to the end (an empty folder gets no answer); data only after a list on the
same link, in 90-byte LOG_DATA from `ofs`, whole chunks until `ofs + count` (uint32: a
count of 0xFFFFFFFF reads to the end from offset 0) or the end of the file; nothing past it;
erase deletes every log. Differences, each to keep a record: the list is in name order
(date, then time: oldest first) where PX4 takes the directory's order; a file's time is the
one its name gives (the simulation's calendar), PX4 takes its modification time; erase
leaves the file the logger is writing.
"""
from __future__ import annotations

import calendar
import shutil
import time
from pathlib import Path

from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.mavlink.link import UDP_TX_BUFFER_BYTES

CHUNK = 90                      # LOG_DATA's payload


class LogTransfer:
    def __init__(self, log_dir: Path | None, writing=lambda: None):
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.writing = writing                   # -> the logger's open file (erase keeps it)
        self.logs: list[Path] = []
        self._listed_links: set[int] = set()
        self._list: tuple | None = None          # (link, first id, last_log_num) to send
        self._data: dict | None = None           # the download in progress

    def _scan(self) -> list[Path]:
        if self.log_dir is None or not self.log_dir.is_dir():
            return []
        return sorted(f for d in self.log_dir.iterdir() if d.is_dir()
                      for f in d.iterdir() if f.is_file())

    @staticmethod
    def _time_utc(path: Path) -> int:
        try:
            t = time.strptime(f"{path.parent.name} {path.stem[:8]}", "%Y-%m-%d %H_%M_%S")
            return calendar.timegm(t)
        except ValueError:
            return int(path.stat().st_mtime)

    def handle(self, link, msg) -> None:
        t = msg.get_type()
        if t == "LOG_REQUEST_LIST":
            self.logs = self._scan()
            self._listed_links.add(id(link))
            if self.logs and msg.start < len(self.logs):
                last = len(self.logs) if msg.end == 0xFFFF else msg.end
                self._list = (link, msg.start, last)
        elif t == "LOG_REQUEST_DATA":
            if id(link) not in self._listed_links or msg.id >= len(self.logs):
                return
            path = self.logs[msg.id]
            try:
                size = path.stat().st_size
            except OSError:
                return                            # erased meanwhile
            if msg.ofs >= size:
                self._close_data()
                return
            if self._data is None or self._data["id"] != msg.id:
                self._close_data()
                self._data = {"id": msg.id, "file": open(path, "rb")}
            self._data.update(link=link, ofs=msg.ofs, end=(msg.ofs + msg.count) & 0xFFFFFFFF,
                              size=size)
            self._data["file"].seek(msg.ofs)
        elif t == "LOG_REQUEST_END":
            self._close_data()
        elif t == "LOG_ERASE":
            self._close_data()
            self._erase()

    def _erase(self) -> None:
        if self.log_dir is None or not self.log_dir.is_dir():
            return
        writing = self.writing()
        for entry in self.log_dir.iterdir():
            if entry.is_dir():
                if writing is not None and writing.parent == entry:
                    for f in entry.iterdir():
                        if f != writing:
                            f.unlink()
                else:
                    shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink()
        self.logs = []

    def _close_data(self) -> None:
        if self._data is not None:
            self._data["file"].close()
            self._data = None

    def send(self) -> None:
        """At the MAVLink rate: the list's entries, then the data, a burst at a time."""
        if self._list is not None:
            link, k, last = self._list
            while k < len(self.logs):
                path = self.logs[k]
                try:
                    size = path.stat().st_size
                except OSError:
                    size = 0
                link.send(M.MAVLink_log_entry_message(k, len(self.logs), last,
                                                      self._time_utc(path), size))
                k += 1
            self._list = None
        d = self._data
        if d is None:
            return
        sent = 0
        while sent < UDP_TX_BUFFER_BYTES:
            if d["ofs"] >= d["end"] or d["ofs"] >= d["size"]:
                self._close_data()
                return
            chunk = d["file"].read(CHUNK)
            if not chunk:
                self._close_data()
                return
            d["link"].send(M.MAVLink_log_data_message(d["id"], d["ofs"], len(chunk),
                                                      list(chunk.ljust(CHUNK, b"\0"))))
            d["ofs"] += len(chunk)
            sent += len(chunk)

    def close(self) -> None:
        self._close_data()
