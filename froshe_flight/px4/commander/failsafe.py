"""PX4's failsafe framework: data link, manual control, offboard and battery loss, the geofence;
each action delayed in Hold by COM_FAIL_ACT_T as PX4 does.
"""
from __future__ import annotations

from froshe_flight.px4.commander.answers import CRITICAL, INFO, WARNING
from froshe_flight.px4.commander.arming_checks import NEEDS_POSITION
from froshe_flight.px4.modes import MANUAL_INPUT_MODES, Px4Mode


# COM_OBL_RC_ACT / GF_ACTION / battery action -> mode; without RC the manual fall-backs are Hold
_OBL_ACTION = {0: Px4Mode.AUTO_LOITER, 1: Px4Mode.AUTO_LOITER, 2: Px4Mode.AUTO_LOITER,
               3: Px4Mode.AUTO_RTL, 4: Px4Mode.AUTO_LAND, 5: Px4Mode.AUTO_LOITER}


# NAV_RCL_ACT / NAV_DLL_ACT (1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm) -> the action
# codes of _failsafe_action / _OBL_ACTION
_NAV_ACTION = {1: 1, 2: 3, 3: 4, 5: 6, 6: 7}


class Failsafes:
    """Part of `Commander`; the module docstring says what it does."""

    def gcs_heartbeat(self, now_s: float) -> None:
        if self._gcs_lost:
            self.say(INFO, "Data link regained")
        self._gcs_heard_s, self._gcs_lost = now_s, False

    def _failsafes(self) -> None:
        p = self.params
        # offboard loss
        if self.mode == Px4Mode.OFFBOARD and \
                self.now - self._offboard_last > p["COM_OF_LOSS_T"] * self.timeout_scale:
            action = int(p["COM_OBL_RC_ACT"])
            self.say(CRITICAL, "Failsafe: offboard control lost")
            self._failsafe_action(action, _OBL_ACTION)
            self._offboard_sp = None
        # manual control loss (COM_RC_LOSS_T) in a mode flown from the sticks -> NAV_RCL_ACT
        lost = self.mode in MANUAL_INPUT_MODES and not self.manual_available()
        if lost and not self._manual_lost:
            self.say(CRITICAL, "Failsafe: manual control lost")
            action = int(p["NAV_RCL_ACT"])
            if action:
                self._failsafe_action(_NAV_ACTION.get(action, 1), _OBL_ACTION, delay=True)
        self._manual_lost = lost
        # data link loss: no GCS heartbeat for COM_DL_LOSS_T -> NAV_DLL_ACT (once per loss)
        # (PX4 ignores it while the user has the vehicle landing)
        if p["NAV_DLL_ACT"] and self._gcs_heard_s is not None and not self._gcs_lost and \
                not self.data_link_ok() and self.intended_mode != Px4Mode.AUTO_LAND:
            self._gcs_lost = True
            self.say(CRITICAL, "Failsafe: ground station connection lost")
            self._failsafe_action(_NAV_ACTION.get(int(p["NAV_DLL_ACT"]), 1),
                                  _OBL_ACTION, delay=True)
        # position loss: dead reckoning beyond EKF2_NOAID_TOUT in a mode that needs it
        if not self.landed and self.mode in NEEDS_POSITION and \
                self.fc.ekf.aiding_lost_us > p["EKF2_NOAID_TOUT"]:
            self.say(CRITICAL, "Failsafe: no position estimate, landing")
            self._failsafe_action(4, _OBL_ACTION)
        # geofence
        if self.home is not None and not self.landed:
            self._geofence(p)
        # battery
        rem = self.battery.remaining
        level = 3 if rem < p["BAT_EMERGEN_THR"] else 2 if rem < p["BAT_CRIT_THR"] else \
            1 if rem < p["BAT_LOW_THR"] else 0
        if level > self._battery_warned:
            self._battery_warned = level
            self.say(CRITICAL if level > 1 else WARNING,
                     ("Low", "Critical", "Emergency")[level - 1] + " battery level!")
            act = int(p["COM_LOW_BAT_ACT"])
            if level >= 2 and act == 2:
                self._failsafe_action(4, _OBL_ACTION, delay=True)
            elif level == 2 and act == 3:
                self._failsafe_action(3, _OBL_ACTION, delay=True)
            elif level == 3 and act == 3:
                self._failsafe_action(4, _OBL_ACTION, delay=True)

    def _fence_breach(self) -> str | None:
        pos, h = self._pos(), self.home.ned
        return self.geofence.check(self.params, pos[0] - h[0], pos[1] - h[1], h[2] - pos[2],
                                   pos[0], pos[1])

    def _geofence(self, p) -> None:
        reason = self._fence_breach()
        if reason is None:
            self.geofence.breached = False
            return
        if self.geofence.breached:
            return
        self.geofence.breached = True
        self.geofence.breaches += 1
        self.say(CRITICAL, reason)
        action = int(p["GF_ACTION"])
        if action == 4:
            self.terminate()
        elif action >= 2:       # PX4: a fence Hold may be left by a mode switch at once, no delay
            self._failsafe_action({2: 5, 3: 3, 5: 4}[action], _OBL_ACTION, delay=action != 2)

    def _failsafe_action(self, action: int, table, delay: bool = False) -> None:
        """Fly the failsafe `action`. `delay`: a failsafe PX4 lets the user take over from
        (its ActionOptions' Auto takeover: link, RC and battery losses, fence Return/Land)
        holds for COM_FAIL_ACT_T first, unless already in a failsafe beyond Hold or Hold
        cannot fly; the offboard-loss and position-loss mode fall-backs act at once."""
        if action == 6:
            self.terminate()
            return
        if action == 7:
            self.disarm(force=True, reason="Failsafe: disarmed")
            return
        mode = table.get(action, Px4Mode.AUTO_LOITER)
        if not self.failsafe:
            self._intended = self.mode
        beyond_hold = self.failsafe and self.mode != Px4Mode.AUTO_LOITER
        hold_flies = self.fc.ekf.status.converged
        if delay and mode != Px4Mode.AUTO_LOITER and self.params["COM_FAIL_ACT_T"] > 0.1 and \
                not beyond_hold and hold_flies and self._delayed is None:
            wait = self._start_delay_s
            self._delayed = (mode, self.now + wait)
            self.failsafe = True
            self.say(CRITICAL, f"Failsafe activated: entering Hold for {int(wait + 0.5)} seconds")
            self._enter(Px4Mode.AUTO_LOITER)
            return
        self._delayed = None
        self.failsafe = True
        self._enter(mode)

    def _failsafe_delay(self) -> None:
        """Run out a COM_FAIL_ACT_T Hold, then fly its action. As PX4's framework, the delay
        a next failsafe gets shrinks while one runs and grows back at a quarter of the rate
        (so a toggling condition still reaches its action)."""
        configured = float(self.params["COM_FAIL_ACT_T"])
        if configured != self._configured_delay_s:         # PX4 updateParams: refill the pot
            self._configured_delay_s = self._start_delay_s = configured
        if self._delayed is None:
            self._start_delay_s = min(configured, self._start_delay_s + self.dt / 4)
            return
        self._start_delay_s = max(0.0, self._start_delay_s - self.dt)
        mode, due = self._delayed
        if self.now + 1e-9 >= due:
            self._delayed = None
            self._enter(mode)
