"""PX4's arming checks: what must hold (estimate, GNSS, home, battery, data link, fence, manual
control, mission, offboard signal) before the vehicle may arm in its mode.
"""
from __future__ import annotations

from froshe_flight.px4.modes import FLOWN_MODES, MANUAL_INPUT_MODES, PREVENTS_ARMING, Px4Mode


# modes PX4 flies on the position estimate (a Land descends on what is left of it)
NEEDS_POSITION = {Px4Mode.POSCTL, Px4Mode.ORBIT, Px4Mode.AUTO_LOITER, Px4Mode.AUTO_MISSION, Px4Mode.AUTO_RTL,
                  Px4Mode.AUTO_TAKEOFF, Px4Mode.OFFBOARD, Px4Mode.AUTO_FOLLOW_TARGET}


class ArmingChecks:
    """Part of `Commander`; the module docstring says what it does."""

    def arming_failure(self) -> str | None:
        st = self.fc.ekf.status
        if self.mode in PREVENTS_ARMING:
            return "Arming denied: Mode not suitable for arming"
        if not st.attitude_ok:
            return "Arming denied: attitude estimate not ready"
        gnss_ok = st.gps_checks_ok and st.gps_fusing
        if not gnss_ok and self.params["COM_ARM_WO_GPS"] == 0:
            return "Arming denied: GPS fix too low"
        if self.mode in NEEDS_POSITION:
            # PX4's mode requirements: these modes fly on a position estimate and home
            if not st.converged:
                return "Arming denied: position estimate not converged"
            if self.home is None:
                return "Arming denied: home position not set"
        if self.battery.remaining < self.params["BAT_CRIT_THR"]:
            return "Arming denied: battery critically low"
        if self.params["NAV_DLL_ACT"] and not self.data_link_ok():
            return "Arming denied: no connection to the ground control station"
        if self.params["GF_ACTION"] and self.home is not None and self._fence_breach() is not None:
            return "Arming denied: vehicle outside geofence"
        if self.mode not in FLOWN_MODES or (self.mode in MANUAL_INPUT_MODES and
                                            not self.manual_available()):
            return "Arming denied: manual control lost"
        if self.mode == Px4Mode.AUTO_MISSION and not self.navigator.mission.valid:
            return "Arming denied: no valid mission"
        if self.mode == Px4Mode.OFFBOARD and not self.offboard_signal_ok():
            return "Arming denied: offboard signal lost"
        return None

    def data_link_ok(self) -> bool:
        """A GCS heartbeat within COM_DL_LOSS_T (scaled with the SITL speed, as PX4)."""
        return self._gcs_heard_s is not None and \
            self.now - self._gcs_heard_s <= self.params["COM_DL_LOSS_T"] * self.timeout_scale

    @property
    def armable(self) -> bool:
        return not self.armed and self.arming_failure() is None
