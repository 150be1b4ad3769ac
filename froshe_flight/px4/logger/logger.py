"""PX4's logger module for one emulated vehicle: a ULog file per flight (SDLOG_MODE).

As PX4 SITL's logger: files under the vehicle's log folder, `YYYY-MM-DD/HH_MM_SS.ulg` in UTC
(here the simulation's calendar: the clock's boot epoch plus simulated time, so a run's
names are reproducible); the topics and intervals of `logger_topics.txt`; every parameter
and the defaults of those changed; the vehicle's STATUSTEXTs as logged strings; a file ends
one second after the disarm. A broken topic file is a one-line error at start, never a
crash in flight.
"""
from __future__ import annotations

import math
import platform
from collections import deque
from datetime import datetime, timedelta, timezone
from pathlib import Path

from froshe_flight.mavlink.link import EPOCH_BASE_US
from froshe_flight.mavlink.streams import FLIGHT_SW_VERSION, software_version
from froshe_flight.px4.logger.topics import TOPICS
from froshe_flight.px4.logger.ulog import ULogWriter, struct_for

TOPICS_FILE = Path(__file__).with_name("logger_topics.txt")
STOP_AFTER_DISARM_S = 1.0            # PX4 writes its post-flight counters, then closes
MESSAGE_QUEUE = 8                    # uORB queue length of PX4's mavlink_log topic
PENDING_US = 1_000_000               # ... of which those of the last second open the file
SYNC_PERIOD_US = 500_000             # PX4's sync marker period; the file is flushed with it


class LoggerError(ValueError):
    """The topic file names an unknown topic or a bad interval."""


def read_topics(path: Path = TOPICS_FILE) -> list[tuple[str, int]]:
    """(topic, interval µs) per line of a logger_topics.txt; '#' starts a comment."""
    out = []
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        words = line.split("#")[0].split()
        if not words:
            continue
        name = words[0]
        if name not in TOPICS:
            raise LoggerError(f"{path}:{n}: unknown topic {name!r} (known: {', '.join(TOPICS)})")
        try:
            interval_ms = float(words[1]) if len(words) > 1 else 0.0
        except ValueError:
            raise LoggerError(f"{path}:{n}: interval {words[1]!r} is not a number") from None
        if not math.isfinite(interval_ms) or interval_ms < 0:
            raise LoggerError(f"{path}:{n}: interval {words[1]} ms must be >= 0")
        out.append((name, int(interval_ms * 1000)))
    return out


class Logger:
    def __init__(self, ap, folder: Path, topics: list[tuple[str, int]] | None = None):
        self.ap = ap
        self.clock = ap.clock
        self.folder = Path(folder)
        chosen = read_topics() if topics is None else topics
        rates = ap.fc.rates
        # (topic, interval µs, tick divider, packer)
        self._topics = [(TOPICS[name], interval, getattr(rates, TOPICS[name].rate),
                         struct_for(TOPICS[name].fields)) for name, interval in chosen]
        self._div = rates.position_control          # the start/stop decision's rate
        self.writer: ULogWriter | None = None
        self.files: list[Path] = []
        self._flights = 0                            # disarms seen (SDLOG_MODE 1)
        self._was_armed = False
        self._stop_at_us: int | None = None
        self._boot_file_due = int(ap.params["SDLOG_MODE"]) in (1, 2)
        self._ids: list[int] = []
        self._next_us: list[int] = []
        self._changed: list[object] = []
        self._last_pub_us: list[int] = []
        self._next_sync_us = 0
        self._params_version = -1
        self._params_written: dict[str, float] = {}
        self._pending: deque = deque(maxlen=MESSAGE_QUEUE)

    # --- when a file is open ------------------------------------------------------------
    def _wanted(self) -> bool:
        mode = int(self.ap.params["SDLOG_MODE"])
        armed = self.ap.commander.armed
        if mode < 0:
            return False
        if mode == 2:
            return True
        if mode == 1 and self._flights == 0:
            return True
        return armed

    def update(self) -> None:
        """After each physics tick: start or stop a file, then the records that are due."""
        clock = self.clock
        if clock.tick % self._div == 0:
            self._decide(clock.time_us)
        if self.writer is None:
            return
        now = clock.time_us
        tick = clock.tick
        ap = self.ap
        for k, (topic, interval, div, packer) in enumerate(self._topics):
            if tick % div or now < self._next_us[k]:
                continue
            due = self._next_us[k] + interval             # PX4's SubscriptionInterval: no drift
            self._next_us[k] = due if due > now else now + interval
            if topic.changed is not None:
                key = topic.changed(ap)
                if key == self._changed[k] and now - self._last_pub_us[k] < topic.every_s * 1e6:
                    continue
                self._changed[k] = key
                self._last_pub_us[k] = now
            values = topic.build(ap)
            if values is None:
                continue
            self.writer.data(self._ids[k], packer.pack(*values))
        if self.ap.params.version != self._params_version:
            self._write_changed_parameters()
        if now >= self._next_sync_us:
            self._next_sync_us = now + SYNC_PERIOD_US
            self.writer.sync()

    def _decide(self, now: int) -> None:
        armed = self.ap.commander.armed
        if self._was_armed and not armed:
            self._flights += 1
            if self.writer is not None:
                self._stop_at_us = now + int(STOP_AFTER_DISARM_S * 1e6)
        if armed:
            self._stop_at_us = None
        self._was_armed = armed
        if self.writer is not None:
            if self._stop_at_us is not None and now >= self._stop_at_us:
                self.stop()
            elif int(self.ap.params["SDLOG_MODE"]) < 0:
                self.stop()
        elif self._wanted() and (armed or self._boot_file_due):
            self._boot_file_due = False
            self.start()

    # --- a file -------------------------------------------------------------------------
    def _file_name(self, now_us: int) -> Path:
        offset = timedelta(minutes=int(self.ap.params["SDLOG_UTC_OFFSET"]))
        when = datetime(1970, 1, 1, tzinfo=timezone.utc) + \
            timedelta(microseconds=EPOCH_BASE_US + now_us) + offset
        folder = self.folder / when.strftime("%Y-%m-%d")
        path = folder / when.strftime("%H_%M_%S.ulg")
        k = 1
        while path.exists() or path in self.files:           # never overwrite a log
            path = folder / when.strftime(f"%H_%M_%S_{k}.ulg")
            k += 1
        return path

    def start(self) -> Path:
        ap, now = self.ap, self.clock.time_us
        path = self._file_name(now)
        w = self.writer = ULogWriter(path, now)
        self.files.append(path)
        w.info("sys_name", "PX4")
        w.info("ver_hw", "FROSHE_SITL")
        w.info("ver_sw", f"froshe-flight {software_version()}")
        w.info("ver_sw_release", FLIGHT_SW_VERSION)
        w.info("sys_os_name", platform.system())
        w.info("sys_toolchain", platform.python_implementation())
        w.info("sys_toolchain_ver", platform.python_version())
        w.info("ver_data_format", 2)
        w.info("time_ref_utc", int(ap.params["SDLOG_UTC_OFFSET"]) * 60)
        w.info("boot_time_utc_us", EPOCH_BASE_US, "uint64_t")
        self._params_written = {}
        for name in sorted(ap.params):
            self._write_parameter(name)
            d = ap.params.definition(name)
            if ap.params[name] != d.coerce(d.default):
                w.default_parameter(name, d.coerce(d.default), d.type == "int32")
        self._params_version = ap.params.version
        for topic, *_ in self._topics:
            w.format(topic.name, topic.fields)
        self._ids = [w.subscribe(topic.name) for topic, *_ in self._topics]
        self._next_us = [now] * len(self._topics)
        self._changed = [object()] * len(self._topics)
        self._last_pub_us = [now] * len(self._topics)
        self._next_sync_us = now
        self._stop_at_us = None
        for record in self._pending:                          # what came just before the file
            if now - record[1] <= PENDING_US:
                w.logged(*record)
        self._pending.clear()
        return path

    def _write_parameter(self, name: str) -> None:
        value = self.ap.params[name]
        self.writer.parameter(name, value, self.ap.params.definition(name).type == "int32")
        self._params_written[name] = value

    def _write_changed_parameters(self) -> None:
        """PX4 writes a parameter again when it changes during the log."""
        params = self.ap.params
        for name, value in params.items():
            if self._params_written.get(name) != value:
                self._write_parameter(name)
        self._params_version = params.version

    def log_message(self, severity: int, text: str) -> None:
        """A logged string ('L'), as PX4 logs what it sends as STATUSTEXT. With no file open
        the last few wait, as in PX4's mavlink_log queue, for the file the arming opens."""
        record = (min(max(int(severity), 0), 7), self.clock.time_us, text)
        if self.writer is not None:
            self.writer.logged(*record)
        else:
            self._pending.append(record)

    def stop(self) -> None:
        self._pending.clear()
        if self.writer is not None:
            self.writer.sync()
            self.writer.close()
            self.writer = None

    close = stop
