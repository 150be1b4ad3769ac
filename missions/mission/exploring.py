"""Targets from the coordinator flown through (carrot) or to rest (goto)."""
from __future__ import annotations

import math


class Exploring:
    """Part of `Mission`; the module docstring says what it does."""

    def assign(self, target_map_xy, onward=()) -> None:
        """A new exploration target from the coordinator (map frame), or None to hold.
        `onward`: waypoints to fly on to after it, through the target without stopping. When
        the new route is the old one less the waypoint just passed, the path flown already
        runs on through it and is kept."""
        if self.cfg.executor == "goto":
            self._queued_goal = target_map_xy
            return
        if target_map_xy is None:
            self.target, self.onward = None, ()
            return
        new = (tuple(target_map_xy), *(tuple(w) for w in onward))
        old = () if self.target is None else (self.target, *self.onward)

        def same(a, b):
            return len(a) == len(b) and all(math.dist(p, q) <= 0.5 for p, q in zip(a, b))
        if same(new, old):
            return
        self._note_reversal(new[0])
        self.target, self.onward = new[0], new[1:]
        if not same(new, old[1:]):
            self._last_plan = -math.inf

    def _note_reversal(self, new) -> None:
        """Count a new target that lies more than 90 degrees off the way to the old one, both
        over a metre away: the vehicle turns back (a figure of how steady a strategy is)."""
        here, old = self.position_map, self.target
        if here is None or old is None:
            return
        a = (old[0] - here[0], old[1] - here[1])
        b = (new[0] - here[0], new[1] - here[1])
        if math.hypot(*a) > 1.0 and math.hypot(*b) > 1.0 and a[0] * b[0] + a[1] * b[1] < 0:
            self.record.target_reversals += 1

    def _s_explore(self, now):
        if self._guards(now):
            return
        if self.finish_requested:
            self._go_home("exploration complete")
            return
        if self.cfg.executor == "goto":
            self._next_goal(now)
        self._follow(now, self.target, self.cfg.replan_s, self.onward)

    def _next_goal(self, now) -> None:
        """The goto executor: the goal flown now stays until the vehicle rests on it (within
        0.5 m, under 0.2 m/s), no path to it was found, or it is overdue (10 s + twice its
        distance at v_max); then the strategy's newest target becomes the goal."""
        goal = self._queued_goal
        if self.target is not None and self.position_map is not None:
            at_rest = math.dist(self.position_map, self.target) < 0.5 and \
                math.hypot(*self.vel_xy) < 0.2 and self.follower.finished
            if not (at_rest or not self._planned or now > self._goal_due_s):
                return
        if goal is None or (self.target is not None and math.dist(goal, self.target) <= 0.5):
            return
        if self.target is not None:
            why = "at_rest" if at_rest else "no_path" if not self._planned else "overdue"
            self.record.goals[why] = self.record.goals.get(why, 0) + 1
        self._note_reversal(goal)
        self.target, self.onward = tuple(goal), ()
        self._last_plan = -math.inf
        d = math.dist(self.position_map, goal) if self.position_map is not None else 0.0
        self._goal_due_s = now + 10.0 + 2.0 * d / self.cfg.v_max_m_s
