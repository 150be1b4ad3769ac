"""FroShe's one parameter file (paper symbols, unit and meaning per entry)."""
from __future__ import annotations

import tomllib
from importlib.resources import files
from pathlib import Path


def load_params(path: Path | None = None, **overrides) -> dict[str, float]:
    source = files(__package__) / "params.toml" if path is None else Path(path)
    table = tomllib.loads(source.read_text())
    params = {}
    for name, entry in table.items():
        if not isinstance(entry, dict) or not {"value", "unit", "meaning"} <= set(entry):
            raise ValueError(f"{source}: {name}: needs value, unit and meaning")
        params[name] = entry["value"]
    for name, value in overrides.items():
        if name not in params:
            raise ValueError(f"unknown FroShe parameter {name!r}")
        params[name] = value
    return params
