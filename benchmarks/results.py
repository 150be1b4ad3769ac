"""The grid's results file: JSON lines, one row per finished run, appended as runs finish.

A crash loses at most the runs in flight. A last line cut short by one (no newline, or not
JSON) is reported, moved to `<file>.rejected` and its run is run again; a bad line anywhere
else is reported and left where it is. One writer at a time (an exclusive lock).

`invalid_reason(row)` says whether a row is a result of its cell at all: a run in which a
vehicle took no part (it never took off properly, never explored) is a run with fewer UAVs
than its cell says, whatever its `completed` says. The tables and figures leave such rows
out and list them.
"""
from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

from benchmarks.grid import CONFIG_FIELDS, FIELD_DEFAULTS


def _vehicles(indices: list[int]) -> str:
    return ("vehicle " if len(indices) == 1 else "vehicles ") + ", ".join(map(str, indices))


def participation_recorded(row: dict) -> bool:
    """Whether the row says which vehicles took part: the simulator's `valid` /
    `vehicles_explored`, or (older rows) the per-vehicle `vehicle_figures`."""
    return any(k in row for k in ("valid", "vehicles_explored", "vehicle_figures")) or row.get("status") == "invalid"


def invalid_reason(row: dict) -> str | None:
    """Why this row is not a result of its cell (world, area, UAVs, strategy), or None.

    Rows that carry the simulator's `vehicles_explored` are judged by it; older rows: a
    vehicle took part iff its `vehicle_figures[i]["explore_s"]` > 0; a row marked `"valid":
    false` or `"status": "invalid"` (by the run, or re-read) is invalid in any case. Any row: one `path_length_m` per vehicle. Rows with
    none of these fields (the earliest files) cannot be judged and count as valid."""
    n = int(row["vehicles"])
    reasons = []
    explored, figures = row.get("vehicles_explored"), row.get("vehicle_figures")
    if explored is not None:
        if len(explored) != n:
            reasons.append(f"vehicles_explored has {len(explored)} entries for {n} vehicles")
        idle = [i for i, took_part in enumerate(explored) if not took_part]
        if idle:
            reasons.append(f"{_vehicles(idle)} took no part (vehicles_explored)")
    elif figures is not None:
        if len(figures) != n:
            reasons.append(f"vehicle_figures has {len(figures)} entries for {n} vehicles")
        idle = [i for i, f in enumerate(figures) if not ((f or {}).get("explore_s") or 0) > 0]
        if idle:
            reasons.append(f"{_vehicles(idle)} never explored (explore_s 0)")
    if not reasons and (row.get("valid") is False or row.get("status") == "invalid"):
        reasons.append("marked invalid by the run" + (f": {row['reason']}" if row.get("reason") else ""))
    paths = row.get("path_length_m")
    if paths is not None and len(paths) != n:
        reasons.append(f"path_length_m has {len(paths)} entries for {n} vehicles")
    return "; ".join(reasons) or None


def split_rows(rows) -> tuple[list[dict], list[tuple[dict, str]], int]:
    """The valid rows, the invalid ones with their reasons, and how many interrupted rows
    (runs stopped by the grid: not results, normally never written) were left out."""
    valid, invalid, interrupted = [], [], 0
    for r in rows:
        if r.get("interrupted"):
            interrupted += 1
        elif (reason := invalid_reason(r)) is not None:
            invalid.append((r, reason))
        else:
            valid.append(r)
    return valid, invalid, interrupted


def valid_rows(rows) -> list[dict]:
    return split_rows(rows)[0]


class ResultsFileBusy(RuntimeError):
    pass


def _parse(line: bytes) -> dict | None:
    try:
        row = json.loads(line)
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(row, dict):
        return None
    row = {**{k: v for k, v in FIELD_DEFAULTS.items() if k not in row}, **row}   # older rows
    return row if all(k in row for k in CONFIG_FIELDS) else None


def read_rows(path: Path) -> tuple[list[dict], list[str], int | None]:
    """Rows, one problem line per bad line, and the byte offset of a broken last line."""
    data = Path(path).read_bytes() if Path(path).exists() else b""
    rows, problems, broken_tail = [], [], None
    offset = 0
    lines = data.split(b"\n")
    for number, line in enumerate(lines, 1):
        last = number == len(lines)
        if line.strip():
            row = _parse(line)
            if row is not None and not last:
                rows.append(row)
            elif last:                              # no newline after it: the write never finished
                broken_tail = offset
                problems.append(f"{path}: last line {number} is cut short ({len(line)} bytes, "
                                f"{line[:60]!r}...): not a finished row; its run is run again")
            else:
                problems.append(f"{path}: line {number} is not a results row ({line[:60]!r}...): "
                                "ignored; its run is run again unless another row has it")
        offset += len(line) + 1
    return rows, problems, broken_tail


class ResultsFile:
    """Append-only writer; `open()` takes the lock and sets a broken last line aside."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._fh = None
        self.problems: list[str] = []            # what `open()` found wrong with the file

    def open(self) -> "ResultsFile":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "ab+")
        try:
            fcntl.flock(self._fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._fh.close()
            raise ResultsFileBusy(f"{self.path} is being written by another `froshe bench paper`")
        _, self.problems, broken_tail = read_rows(self.path)
        if broken_tail is not None:
            rejected = self.path.with_name(self.path.name + ".rejected")
            self._fh.seek(broken_tail)
            with open(rejected, "ab") as fh:
                fh.write(self._fh.read() + b"\n")
            self._fh.truncate(broken_tail)
            self.problems[-1] += f" (its bytes are kept in {rejected})"
        return self

    def append(self, row: dict) -> None:
        self._fh.seek(0, os.SEEK_END)
        self._fh.write(json.dumps(row, separators=(",", ":"), allow_nan=False).encode() + b"\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self):
        return self.open()

    def __exit__(self, *exc):
        self.close()
