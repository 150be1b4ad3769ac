"""Exploration strategies behind one interface, switched by name."""
from __future__ import annotations

from missions.strategies.base import Decision, RobotState, Strategy


def make_strategy(name: str, n_robots: int, seed: int = 0, **kw) -> Strategy:
    from missions.strategies.burgard import Burgard, Burgard2005
    from missions.strategies.fame.strategy import Fame
    from missions.strategies.froshe.strategy import FroShe
    from missions.strategies.greedy import Greedy
    table = {"froshe": FroShe, "greedy": Greedy, "burgard": Burgard, "burgard2005": Burgard2005,
             "fame": Fame}
    if name not in table:
        raise ValueError(f"unknown strategy {name!r}; choose from {', '.join(table)}")
    if name in ("froshe", "fame"):
        from importlib import import_module
        load_params = import_module(f"missions.strategies.{name}.params").load_params
        known = {"explored_target", "speed_m_s", "accel_m_s2"}
        overrides = {k: v for k, v in kw.items() if k not in known}
        kw = {k: v for k, v in kw.items() if k in known}
        if overrides:
            kw["params"] = load_params(**overrides)
    return table[name](n_robots=n_robots, seed=seed, **kw)


STRATEGY_NAMES = ("froshe", "greedy", "burgard", "burgard2005", "fame")
__all__ = ["Decision", "RobotState", "Strategy", "make_strategy", "STRATEGY_NAMES"]
