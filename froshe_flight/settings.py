"""Simulation settings (task rates, sensor error models) from data/simulation.toml.

A user file may override any subset; unknown sections/keys and wrong types are refused with
the file and field named.
"""
from __future__ import annotations

import copy
import math
import tomllib
from importlib.resources import files
from pathlib import Path
from typing import Any, Mapping

from froshe_flight.errors import ConfigError


def _default_text() -> str:
    return (files("froshe_flight") / "data" / "simulation.toml").read_text()


def _check(value: Any, default: Any, where: str) -> Any:
    if isinstance(default, bool) or isinstance(value, bool):
        raise ConfigError(f"{where}: booleans are not settings here")
    if isinstance(default, (int, float)):
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ConfigError(f"{where}: expected a finite number >= 0, got {value!r}")
        return type(default)(value) if isinstance(default, int) and float(value).is_integer() else value
    if isinstance(default, list):
        if (not isinstance(value, list) or len(value) != len(default)
                or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)):
            raise ConfigError(f"{where}: expected {len(default)} finite numbers, got {value!r}")
        return [float(v) for v in value]
    raise ConfigError(f"{where}: unsupported setting type")  # pragma: no cover


def merge(base: dict, overrides: Mapping, source: str) -> dict:
    """`base` updated by `overrides`, validated key by key against the defaults' types."""
    out = copy.deepcopy(base)
    for section, table in overrides.items():
        if section not in out:
            raise ConfigError(f"{source}: unknown section [{section}]; known: {', '.join(out)}")
        if not isinstance(table, Mapping):
            raise ConfigError(f"{source}: [{section}] must be a table")
        for key, value in table.items():
            if key not in out[section]:
                raise ConfigError(f"{source}: [{section}] {key}: unknown setting; known: "
                                  f"{', '.join(out[section])}")
            out[section][key] = _check(value, out[section][key], f"{source}: [{section}] {key}")
    return out


def load_settings(path: Path | None = None, overrides: Mapping | None = None) -> dict:
    """Defaults, then a user TOML file, then in-code overrides (e.g. from the CLI or tests)."""
    settings = tomllib.loads(_default_text())
    if path is not None:
        try:
            user = tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"{path}: cannot read settings: {exc}") from exc
        settings = merge(settings, user, str(path))
    if overrides:
        settings = merge(settings, overrides, "overrides")
    return settings
