"""After a flight: each vehicle's newest ULog, downloaded as QGroundControl downloads it
(LOG_REQUEST_LIST / LOG_ENTRY, LOG_REQUEST_DATA / LOG_DATA, LOG_REQUEST_END), so the team
keeps PX4's own log beside the mission's record.

The newest is the entry with the latest time (the highest id on a tie). Data lost on the
radio is asked for again, range by range, until the file is whole or the link stays silent;
a partial file is kept under a `.part` name and said so, never passed off as the log.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as M

CHUNK = 90                       # LOG_DATA's payload
QUIET_S = 2.0                    # no answer for this long: ask again (or give up)
DATA_S = 0.5                     # a data request unanswered this long: asked again
GAP_S = 0.3                      # no more data for this long after some: the burst is over
TRIES = 5


@dataclass
class Download:
    path: Path | None            # the file written (None: no log on the vehicle, or no answer)
    size: int                    # the size the vehicle listed
    complete: bool
    reason: str = ""


def _entries(link, target: int, wait) -> list:
    entries: dict[int, object] = {}
    total = None
    for _ in range(TRIES):
        link.send(M.MAVLink_log_request_list_message(target, 1, 0, 0xFFFF))
        t_end = link.now_s() + QUIET_S
        while link.now_s() < t_end:
            for m in link.poll():
                if m.get_type() == "LOG_ENTRY" and m.get_srcSystem() == target:
                    entries[m.id] = m
                    total = m.num_logs
                    t_end = link.now_s() + 0.5            # more may follow
            if total is not None and len(entries) >= total:
                return list(entries.values())
            wait(0.02)
        if entries:
            return list(entries.values())
    return list(entries.values())


def _name(entry) -> str:
    when = time.strftime("%Y-%m-%d_%H-%M-%S", time.gmtime(entry.time_utc)) if entry.time_utc else "no-time"
    return f"log_{entry.id}_{when}.ulg"               # as QGroundControl names its downloads


def download_newest(link, target: int, folder: Path, wait=time.sleep) -> Download:
    """The newest log of system `target` into `folder` (created when there is one)."""
    entries = [e for e in _entries(link, target, wait) if e.size > 0]
    if not entries:
        return Download(None, 0, False, "no log on the vehicle (or no answer)")
    entry = max(entries, key=lambda e: (e.time_utc, e.id))
    data = bytearray(entry.size)
    have = [False] * ((entry.size + CHUNK - 1) // CHUNK)
    silent = 0
    deadline = link.now_s() + 60.0 + entry.size / 20_000.0        # 20 kB/s at the least
    while not all(have) and silent < TRIES and link.now_s() < deadline:
        # from the first missing chunk to the last: one burst fills most gaps at once
        first = have.index(False)
        last = len(have) - 1 - have[::-1].index(False)
        ofs = first * CHUNK
        count = min(entry.size, (last + 1) * CHUNK) - ofs
        link.send(M.MAVLink_log_request_data_message(target, 1, entry.id, ofs, count))
        got_any, t_end = False, link.now_s() + DATA_S
        while link.now_s() < t_end:
            for m in link.poll():
                if m.get_type() != "LOG_DATA" or m.id != entry.id or m.get_srcSystem() != target:
                    continue
                k = m.ofs // CHUNK
                if m.ofs % CHUNK or k >= len(have) or m.count != min(CHUNK, entry.size - m.ofs):
                    continue                          # not a whole chunk of this file
                if have[k]:
                    continue                          # a duplicate moves nothing on
                data[m.ofs:m.ofs + m.count] = bytes(m.data[:m.count])
                have[k] = True
                got_any, t_end = True, link.now_s() + GAP_S
            wait(0.005)
        silent = 0 if got_any else silent + 1
    link.send(M.MAVLink_log_request_end_message(target, 1))
    folder.mkdir(parents=True, exist_ok=True)
    complete = all(have)
    path = folder / (_name(entry) + ("" if complete else ".part"))
    kept = bytes(data) if complete else bytes(data[:have.index(False) * CHUNK])
    path.write_bytes(kept)
    return Download(path, entry.size, complete,
                    "" if complete else f"the first {len(kept)} of {entry.size} bytes whole: the "
                                        "link went silent")
