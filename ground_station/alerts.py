"""Alerts an operator must see as they happen: a link lost, the pilot taking over, a failsafe,
the battery, and what the vehicle itself says (STATUSTEXT, WARNING or worse).

Everything is read from what the ground station hears over MAVLink (the missions' telemetry
and the coordinator's link watch), as QGroundControl would tell it.
"""
from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as M

from missions.mission import State, mode_label

# PX4's battery warning thresholds (BAT_LOW_THR, BAT_CRIT_THR, BAT_EMERGEN_THR defaults), in %
BATTERY_LEVELS = ((15, "low"), (7, "critical"), (5, "emergency"))


@dataclass(frozen=True)
class Alert:
    t_s: float
    vehicle: int
    kind: str            # link | pilot | failsafe | battery | vehicle
    text: str

    def as_dict(self) -> dict:
        return asdict(self)


@functools.lru_cache(maxsize=64)
def px4_mode_name(custom_mode: int | None) -> str:
    """PX4's mode name from a HEARTBEAT's custom_mode, as pymavlink spells it (a handful of
    modes, asked for by every vehicle at the mission rate: each one's name made once)."""
    if custom_mode is None:
        return "-"
    return mavutil.interpret_px4_mode(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)


class AlertWatcher:
    def __init__(self, missions, coordinator):
        self.missions, self.gs = missions, coordinator
        self.alerts: list[Alert] = []
        self._mode = [None] * len(missions)
        self._pilot = [False] * len(missions)
        self._failsafes_seen = [0] * len(missions)
        self._battery_level = [0] * len(missions)
        self._texts_seen = [0] * len(missions)
        self._link_events_seen = 0

    def check(self, now: float) -> list[Alert]:
        """New alerts since the last call (also kept in `alerts`)."""
        new = self._links()
        for i, m in enumerate(self.missions):
            new += self._check_one(i, m, now)
        self.alerts += new
        return new

    def _links(self) -> list[Alert]:
        """The coordinator's link watch (heartbeats): each loss, and each return, once."""
        out = []
        for t, i, what in self.gs.link_events[self._link_events_seen:]:
            if what == "lost":
                silent = t - self.missions[i].last_heartbeat_s
                out.append(Alert(t, i, "link", f"link lost: no heartbeat for {silent:.1f} s; "
                                               "its batch goes to the others"))
            else:
                m = self.missions[i]
                rejoins = "" if m.state in (State.PILOT, State.DONE) else "; it rejoins the exploration"
                out.append(Alert(t, i, "link", f"link back in {mode_label(m.custom_mode)}" + rejoins))
        self._link_events_seen = len(self.gs.link_events)
        return out

    def _check_one(self, i, m, now) -> list[Alert]:
        out = []
        mode = px4_mode_name(m.custom_mode)
        if m.state == State.PILOT and not self._pilot[i]:
            self._pilot[i] = True
            out.append(Alert(now, i, "pilot", f"pilot has control ({mode}): the mission sends it nothing "
                                              "more; its batch goes to the others"))
        for t, label, warning, action in m.record.failsafes[self._failsafes_seen[i]:]:
            said = f" (PX4: {warning})" if warning else ""
            out.append(Alert(t, i, "failsafe", f"failsafe: the vehicle switched to {label}{said}; "
                                               f"the mission's answer: {action}"))
        self._failsafes_seen[i] = len(m.record.failsafes)
        self._mode[i] = mode
        if m.battery is not None and m.battery >= 0:
            level = sum(m.battery < pct for pct, _ in BATTERY_LEVELS)
            if level > self._battery_level[i]:
                self._battery_level[i] = level
                out.append(Alert(now, i, "battery", f"battery {BATTERY_LEVELS[level - 1][1]}: {m.battery} %"))
        for t, severity, text in m.status_texts[self._texts_seen[i]:]:
            if severity <= M.MAV_SEVERITY_WARNING:
                lowered = text.lower()
                kind = "failsafe" if "failsafe" in lowered else "battery" if "battery" in lowered else "vehicle"
                out.append(Alert(t, i, kind, f"vehicle says: {text}"))
        self._texts_seen[i] = len(m.status_texts)
        return out
