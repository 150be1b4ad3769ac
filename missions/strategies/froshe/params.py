"""FroShe's one parameter file (paper symbols, unit and meaning per entry). Most values are
numbers; the options that choose between the paper's reading and ours are strings or a
boolean, checked here so a misspelt option fails at load rather than silently taking a branch."""
from __future__ import annotations

from pathlib import Path

from missions.strategies.parameters import load_table

CHOICES = {"n_b_rule": ("clustering", "team"), "batch_identity": ("warm", "refit"),
           "allocation": ("assignment", "greedy"), "herd_target": ("adjacent", "nearest2")}
FLAGS = ("herd_others",)


def load_params(path: Path | None = None, **overrides) -> dict[str, float | str | bool]:
    p = load_table(__package__, {"value", "unit", "meaning"}, "FroShe", path, **overrides)
    for name, value in p.items():
        if name in CHOICES:
            ok = value in CHOICES[name]
            expected = " or ".join(map(repr, CHOICES[name]))
        elif name in FLAGS:
            ok, expected = isinstance(value, bool), "true or false"
        else:
            ok, expected = isinstance(value, (int, float)) and not isinstance(value, bool), "a number"
        if not ok:
            raise ValueError(f"FroShe parameter {name} = {value!r}: expected {expected}")
    missing = [n for n in (*CHOICES, *FLAGS) if n not in p]
    if missing:
        raise ValueError(f"FroShe parameters missing: {', '.join(missing)}")
    if not 1 <= p["n_b_min"] <= p["n_b_max"]:
        raise ValueError(f"FroShe: need 1 <= n_b_min <= n_b_max, got {p['n_b_min']}, {p['n_b_max']}")
    return p
