"""Whose the vehicle is: the modes the mission commanded, a pilot's take-over, a lost link and the
resume after it.
"""
from __future__ import annotations

from missions.mission.states import HOLD_MODE, State, TAKEOFF_MODE, mode_label


class ControlGate:
    """The mission's one way out to its vehicle. Closed (a pilot has control, or the mission
    is finding out whose the vehicle is), nothing but the ground station's HEARTBEAT passes,
    whatever any state or retry still tries (counted)."""

    def __init__(self, link):
        self.link, self.closed, self.withheld = link, False, 0
        self.now_s = link.now_s                 # asked many times a step: no lookup through the gate

    def __getattr__(self, name):
        return getattr(self.link, name)

    def send(self, msg) -> None:
        if self.closed and msg.get_type() != "HEARTBEAT":
            self.withheld += 1
            return
        self.link.send(msg)


class PilotAuthority:
    """Part of `Mission`; the module docstring says what it does."""

    def _expect(self, *modes) -> None:
        """The mission just commanded a mode change: the mode now and `modes` are its own
        (narrowed to `modes` once the vehicle reports the first of them)."""
        current = {self.custom_mode} if self.custom_mode in self._allowed or not self._allowed else set()
        self._allowed = current | set(modes)
        self._settled = set(modes)

    def _not_ours(self, now) -> bool:
        """True when the vehicle flies a mode the mission did not command, or was disarmed by
        someone else. A failsafe says so: PX4's HEARTBEAT reports MAV_STATE_CRITICAL (or
        worse) while one acts, and it announces it (STATUSTEXT "Failsafe ..." or the cause,
        WARNING or worse); the rule of `mission.py`'s docstring meets it. Anything else is a
        pilot's doing, and the vehicle is theirs from then on (`_pilot_took_over`)."""
        self.link.closed = False                    # decided now: only a pilot's closes it again
        disarm_handled = self.state in (State.TAKEOFF, State.RECOVER, State.LAND, State.ABORT)
        if not self.armed and disarm_handled:       # (PX4 holds a disarmed vehicle: any mode)
            return False
        if self.custom_mode in self._allowed or self.custom_mode is None:
            if self.armed:
                return False
            self._go(State.DONE, "disarmed, not by the mission: it sends the vehicle nothing more")
            return True
        label = mode_label(self.custom_mode)
        failsafe = self._failsafe_now(now)
        if now - self._outage_end_s < 5.0 and self.state in (State.EXPLORE, State.RETURN) and failsafe:
            self._lost_from = self.state            # PX4's offboard-loss failsafe, link back
            self._resume(f"vehicle left OFFBOARD ({label}) during a link outage")
        elif failsafe:
            self._autopilot_took_over()
        else:
            self._pilot_took_over(f"{label}, not commanded by the mission, no failsafe")
        return True

    def _pilot_took_over(self, why: str) -> None:
        """From now on the vehicle is the pilot's: the mission sends it nothing but the ground
        station's HEARTBEAT (the gate withholds the rest), forgets every pending command, and
        drops out of the allocation; PX4's own failsafes still protect it."""
        self.cmd.pending.clear()
        self.link.closed = True
        label = mode_label(self.custom_mode)
        self.record.pilot = {"t_s": round(self.link.now_s(), 3), "mode": self.custom_mode,
                             "mode_label": label, "state": self.state.value}
        self.log(f"[vehicle {self.vehicle}] {self.link.now_s():8.2f} s  OPERATOR: a pilot has control "
                 f"({why}); the mission sends it nothing more")
        self._go(State.PILOT, f"pilot has control: {why}")

    def _resume(self, why: str) -> None:
        """Carry on after the link came back: where the vehicle is now decides how."""
        was = self._lost_from
        self._lost_from = None
        if self.armed and self.custom_mode not in self._allowed and \
                not self._failsafe_now(self.link.now_s()) and not self.abort_requested:
            self._pilot_took_over(f"{mode_label(self.custom_mode)} chosen while the link was down, "
                                  "no failsafe")
            return
        self._allowed, self._settled = {self.custom_mode}, set()   # where it is now is the start
        if self.abort_requested:
            if self.armed:
                self._abort(f"{why}; {self.abort_why} pending")
            else:
                self._go(State.DONE, f"{why}; disarmed, {self.abort_why} pending")
        elif not self.armed:
            if self.finish_requested or was in (State.RETURN, State.LAND, State.ABORT):
                self._go(State.DONE, f"{why}; landed and disarmed")
            else:                                    # from the start: it may have rebooted
                self._request_streams()
                self._fence_sent = False
                self._go(State.WAIT_HEALTH, f"{why}; disarmed: arm and take off again")
        elif was in (State.ARM, State.TAKEOFF):
            self._takeoff_seen = False
            self._expect(TAKEOFF_MODE, HOLD_MODE)
            self._go(State.TAKEOFF, f"{why}; taking off")
        elif was in (State.LAND, State.ABORT):
            self._land(f"{why}; landing")
        elif was == State.RECOVER:                   # still on its way back inside the area
            self._reposition(self._recover_xy)
            self._go(State.RECOVER, f"{why}; on to the recovery point")
        else:                                        # airborne: take back OFFBOARD control
            self._stream_from_here()
            self._go(State.PRESTREAM, f"{why}; airborne: taking back OFFBOARD control")

    def _s_link_lost(self, now):
        pass

    def _s_pilot(self, now):
        pass
