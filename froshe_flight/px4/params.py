"""PX4-style parameters: one data file of definitions, typed and range-checked values."""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Mapping

from froshe_flight.errors import ParamError

_FIELDS = ("type", "default", "unit", "min", "max", "description")
_TYPES = {"float": float, "int32": int}
FLOAT32_MAX = 3.4028234663852886e38     # PX4 floats are float32; an unbounded range (inf) ends here


@dataclass(frozen=True)
class ParamDef:
    name: str
    type: str
    default: float
    unit: str
    min: float
    max: float
    description: str

    def coerce(self, value: float, source: str = "") -> float | int:
        """Check `value` against type and range; return it as the parameter's Python type."""
        where = f"{source}: " if source else ""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f"{where}{self.name}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ParamError(f"{where}{self.name}: value {value!r} is not finite")
        if self.type == "int32" and float(value) != int(value):
            raise ParamError(f"{where}{self.name}: int32 parameter given {value!r}")
        if self.type == "float" and abs(value) > FLOAT32_MAX:
            raise ParamError(f"{where}{self.name}: {value!r} does not fit a float32")
        if not self.min <= value <= self.max:
            raise ParamError(
                f"{where}{self.name}: {value!r} outside [{self.min}, {self.max}] {self.unit}")
        return _TYPES[self.type](value)


def load_definitions(path: Path | None = None) -> dict[str, ParamDef]:
    """Read a parameter definition file (TOML, one table per parameter)."""
    source = files("froshe_flight.px4") / "params.toml" if path is None else path
    try:
        tables = tomllib.loads(source.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParamError(f"{source}: cannot read parameter file: {exc}") from exc
    defs: dict[str, ParamDef] = {}
    for name, table in _expand_instances(tables, source).items():
        if not isinstance(table, dict):
            raise ParamError(f"{source}: {name}: expected a table of {', '.join(_FIELDS)}")
        missing = [f for f in _FIELDS if f not in table]
        if missing:
            raise ParamError(f"{source}: {name}: missing field(s) {', '.join(missing)}")
        if table["type"] not in _TYPES:
            raise ParamError(f"{source}: {name}.type: {table['type']!r} is not float or int32")
        for key in ("default", "min", "max"):
            if isinstance(table[key], bool) or not isinstance(table[key], (int, float)):
                raise ParamError(f"{source}: {name}.{key}: expected a number, got {table[key]!r}")
        if len(name) > 16:
            raise ParamError(f"{source}: {name}: PX4 parameter names have at most 16 characters")
        pdef = ParamDef(name, table["type"], table["default"], str(table["unit"]),
                        table["min"], table["max"], str(table["description"]))
        pdef.coerce(pdef.default, f"{source} default")
        defs[name] = pdef
    return defs


def _expand_instances(tables: dict, source) -> dict:
    """`[CA_ROTOR${i}_PX]` with `instances = 8` stands for CA_ROTOR0_PX ... CA_ROTOR7_PX, as
    in PX4's module.yaml (`num_instances`; `instance_start = 1` numbers from 1, as PX4's
    SIM_GZ_EC_MIN1 ...)."""
    out = {}
    for name, table in tables.items():
        if "${i}" not in name:
            out[name] = table
            continue
        count = table.get("instances") if isinstance(table, dict) else None
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ParamError(f"{source}: {name}: a ${{i}} name needs instances = N (N >= 1)")
        start = table.get("instance_start", 0)
        body = {k: v for k, v in table.items() if k not in ("instances", "instance_start")}
        for i in range(start, start + count):
            out[name.replace("${i}", str(i))] = {
                k: v.replace("${i}", str(i)) if isinstance(v, str) else v for k, v in body.items()}
    return out


class Params(dict):
    """Current parameter values of one vehicle, validated against their definitions.

    A dict so that reads in the control loops run at C speed; every write goes through
    `set`, which checks name, type and range.
    """

    def __init__(self, defs: Mapping[str, ParamDef] | None = None,
                 overrides: Mapping[str, float] | None = None, source: str = "overrides"):
        super().__init__()
        self.version = 0                      # bumped by every write: PX4's parameter_update
        self.defs = dict(load_definitions() if defs is None else defs)
        for n, d in self.defs.items():
            dict.__setitem__(self, n, d.coerce(d.default))
        for name, value in (overrides or {}).items():
            self.set(name, value, source)

    def definition(self, name: str) -> ParamDef:
        try:
            return self.defs[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def set(self, name: str, value: float, source: str = "") -> float | int:
        """Set a parameter; raises ParamError for an unknown name or out-of-range value."""
        if name not in self.defs:
            where = f"{source}: " if source else ""
            raise ParamError(f"{where}unknown parameter {name!r}")
        value = self.defs[name].coerce(value, source)
        dict.__setitem__(self, name, value)
        self.version += 1
        return value

    def __setitem__(self, name: str, value: float) -> None:
        self.set(name, value)

    def __missing__(self, name: str):
        raise ParamError(f"unknown parameter {name!r}")

    def update(self, *args, **kwargs) -> None:  # keep every write validated
        for name, value in dict(*args, **kwargs).items():
            self.set(name, value)
