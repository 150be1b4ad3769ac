"""The mission and geofence transfer protocols: items uploaded, checked and applied, the current
item reported.
"""
from __future__ import annotations

from froshe_flight.mavlink import streams
from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.px4.commander import INFO, WARNING
from froshe_flight.px4.geofence import FenceError, shapes_from_items


class MissionTransfer:
    """Part of `Autopilot`; the module docstring says what it does."""

    def _on_mission(self, link, msg) -> None:
        self.missions.handle(link, msg, self.clock.time_s)

    def _apply_mission(self, items) -> None:
        self.commander.navigator.mission.set_items(items)
        self._mission_reported = None

    def _report_mission(self) -> None:
        """MISSION_ITEM_REACHED and MISSION_CURRENT as soon as the mission moves on."""
        m = self.commander.navigator.mission
        now = (m.current, m.reached, m.finished)
        if now == self._mission_reported:
            return
        if self._mission_reported is not None and m.reached != self._mission_reported[1] \
                and m.reached >= 0:
            self._to_all(M.MAVLink_mission_item_reached_message(m.reached))
        self._mission_reported = now
        self._to_all(streams.mission_current(self))

    def _apply_fence(self, items) -> str | None:
        c = self.commander
        origin = self.fc.ekf.origin
        if origin is None:
            c.say(WARNING, "Geofence upload refused: no position yet")
            return "no origin"
        try:
            shapes = shapes_from_items(items, origin)
        except FenceError as exc:                      # malformed: the whole upload fails
            c.say(M.MAV_SEVERITY_CRITICAL, str(exc))
            return str(exc)
        home = c.home.ned[:2] if c.home else tuple(self.fc.ekf.p[:2])
        kept, dropped = c.geofence.usable(shapes, home)
        for k in dropped:
            c.say(M.MAV_SEVERITY_CRITICAL, f"Geofence invalid, doesn't contain Home ({k})")
        c.geofence.shapes = kept
        c.geofence.breached = False
        c.say(INFO, f"Geofence: {len(kept)} of {len(shapes)} shape(s) in use")
        return None

    def _on_mission_set_current(self, link, msg) -> None:
        if not self.commander.set_mission_current(msg.seq):
            self.commander.say(WARNING, "WPM: WP CURR CMD: Not in list")
        self._mission_reported = None                  # MISSION_CURRENT goes out at once
