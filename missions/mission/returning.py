"""Home along a planned path, then land over it."""
from __future__ import annotations

import math

from missions.mission.states import State


class Returning:
    """Part of `Mission`; the module docstring says what it does."""

    def _go_home(self, why: str) -> None:
        hn, he = self.home_local_xy()
        self._last_plan = -math.inf
        self._home_goal = (hn + self.offset[0], he + self.offset[1])
        self._go(State.RETURN, why)

    def home_local_xy(self):
        o = self.ekf_origin
        n, e, _ = o.to_ned(math.radians(self.home[0]), math.radians(self.home[1]), o.alt_m)
        return (n, e)

    def _s_return(self, now):
        # The explored map hardly changes on the way home and the goal stays put: a path found
        # is kept until newly mapped obstacles block it (a whole-map search every replan_s was
        # a tenth of a 10-UAV run's wall time); until one is found, retry every replan_s.
        if self._guards(now):
            return
        self._follow(now, self._home_goal, math.inf if self._planned else self.cfg.replan_s)
        if self.position_map is not None and math.dist(self.position_map, self._home_goal) < 0.5 \
                and self.follower.finished:
            self._land("over home")
        elif self.in_state_s() > 600:
            self._land("return timed out, landing here")
