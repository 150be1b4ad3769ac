"""Airframes: rotor geometry and mass read from the JSBSim model, extra data from airframe.toml.

The JSBSim XML is the single source of the physics; the control allocation is computed from
the rotor positions, thrust axes and spin directions found in it, so the mixer and the model
cannot disagree.
"""
from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import vehicle_models
from froshe_flight.errors import ModelError

_KG_PER_LB = 0.45359237
_KGM2_PER_SLUGFT2 = 1.3558179483


@dataclass(frozen=True)
class Rotor:
    """One rotor in the body frame (FRD, metres from the CG)."""
    position_frd_m: tuple[float, float, float]
    axis_frd: tuple[float, float, float]      # thrust direction (unit), (0, 0, -1) = up
    spin: int                                 # +1 CCW seen from above (+yaw reaction), -1 CW


@dataclass(frozen=True)
class Airframe:
    name: str
    description: str
    mav_type: int
    model: str
    mass_kg: float
    inertia_kgm2: tuple[float, float, float]
    kf_n_per_rad2_s2: float
    km_m: float
    omega_max_rad_s: float
    rotors: tuple[Rotor, ...]
    propeller_radius_m: float = 0.0
    param_defaults: dict[str, float] = field(default_factory=dict)

    @property
    def tip_radius_m(self) -> float:
        """Horizontal reach of the rotor tips from the centre (what touches a trunk first)."""
        return max(math.hypot(r.position_frd_m[0], r.position_frd_m[1]) for r in self.rotors) \
            + self.propeller_radius_m

    def px4_params(self) -> dict[str, float]:
        """The PX4 parameters this airframe sets (as a PX4 airframe file does): MAV_TYPE and
        the control allocation geometry from the model, then airframe.toml's defaults."""
        out: dict[str, float] = {"MAV_TYPE": self.mav_type, "CA_ROTOR_COUNT": len(self.rotors)}
        for i, r in enumerate(self.rotors):
            for name, value in zip(("PX", "PY", "PZ", "AX", "AY", "AZ"),
                                   (*r.position_frd_m, *r.axis_frd)):
                out[f"CA_ROTOR{i}_{name}"] = value
            out[f"CA_ROTOR{i}_KM"] = r.spin * self.km_m
            out[f"CA_ROTOR{i}_CT"] = self.max_thrust_per_rotor_n
        return {**out, **self.param_defaults}

    @property
    def max_thrust_per_rotor_n(self) -> float:
        return self.kf_n_per_rad2_s2 * self.omega_max_rad_s ** 2

    @property
    def hover_thrust_norm(self) -> float:
        """Collective thrust (fraction of full) that balances weight."""
        return self.mass_kg * 9.80665 / (len(self.rotors) * self.max_thrust_per_rotor_n)


def _number(el: ET.Element | None, what: str, path: Path) -> float:
    if el is None or el.text is None:
        raise ModelError(f"{path}: missing {what}")
    try:
        value = float(el.text)
    except ValueError:
        raise ModelError(f"{path}: {what}: {el.text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ModelError(f"{path}: {what}: not finite")
    return value


def _to_kg(el: ET.Element, what: str, path: Path) -> float:
    value = _number(el, what, path)
    unit = el.get("unit", "LBS")
    return value if unit == "KG" else value * _KG_PER_LB


def _to_kgm2(el: ET.Element | None, what: str, path: Path) -> float:
    value = _number(el, what, path)
    unit = el.get("unit", "SLUG*FT2")
    return value if unit == "KG*M2" else value * _KGM2_PER_SLUGFT2


def _location_m(el: ET.Element | None, what: str, path: Path) -> tuple[float, float, float]:
    if el is None:
        raise ModelError(f"{path}: missing {what}")
    scale = {"M": 1.0, "IN": 0.0254, "FT": 0.3048}.get(el.get("unit", "IN"))
    if scale is None:
        raise ModelError(f"{path}: {what}: unknown unit {el.get('unit')!r}")
    return tuple(_number(el.find(a), f"{what}/{a}", path) * scale for a in "xyz")  # type: ignore


def parse_model(path: Path) -> dict:
    """Mass, inertia and rotors of a JSBSim multirotor model file; ModelError if inconsistent."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{path}: cannot parse JSBSim model: {exc}") from exc
    mb = root.find("mass_balance")
    if mb is None:
        raise ModelError(f"{path}: missing <mass_balance>")
    mass = _to_kg(mb.find("emptywt"), "mass_balance/emptywt", path)
    inertia = tuple(_to_kgm2(mb.find(a), f"mass_balance/{a}", path) for a in ("ixx", "iyy", "izz"))
    cg = _location_m(mb.find("location[@name='CG']"), "mass_balance/location CG", path)
    if mass <= 0 or min(inertia) <= 0:
        raise ModelError(f"{path}: mass_balance: mass and inertia must be positive")

    props: dict[str, float] = {}
    for prop in root.iter("property"):
        if prop.get("value") is not None and prop.text:
            try:
                props[prop.text.strip()] = float(prop.get("value"))
            except ValueError:
                raise ModelError(f"{path}: property {prop.text.strip()}: value "
                                 f"{prop.get('value')!r} is not a number") from None

    def constant(name: str) -> float:
        if name not in props:
            raise ModelError(f"{path}: missing rotor constant <property value=...>{name}</property>")
        return props[name]

    kf, km, omega_max = (constant("rotor/kf-N_per_rad2_sec2"), constant("rotor/km-m"),
                         constant("rotor/omega-max-rad_sec"))
    if kf <= 0 or km <= 0 or omega_max <= 0:
        raise ModelError(f"{path}: rotor constants kf, km and omega-max must be positive")

    forces = {f.get("name"): f for f in root.iterfind("external_reactions/force")}
    rotors = []
    i = 0
    while f"rotor-{i}-thrust" in forces:
        el = forces[f"rotor-{i}-thrust"]
        what = f"external_reactions/force rotor-{i}-thrust"
        xs, ys, zs = _location_m(el.find("location"), f"{what}/location", path)
        # structural (x aft, y right, z up) relative to the CG -> body FRD
        pos = (-(xs - cg[0]), ys - cg[1], -(zs - cg[2]))
        d = el.find("direction")
        if d is None:
            raise ModelError(f"{path}: {what}: missing <direction>")
        axis = tuple(_number(d.find(a), f"{what}/direction/{a}", path) for a in "xyz")  # body FRD
        norm = math.sqrt(sum(a * a for a in axis))
        if norm == 0:
            raise ModelError(f"{path}: {what}: zero thrust direction")
        if el.get("frame", "BODY") != "BODY":
            raise ModelError(f"{path}: {what}: rotor forces must use frame=\"BODY\"")
        spin = props.get(f"rotor/spin[{i}]")
        if spin not in (1.0, -1.0):
            raise ModelError(f"{path}: rotor {i}: rotor/spin[{i}] must be +1 or -1, got {spin!r}")
        if math.hypot(pos[0], pos[1]) < 1e-3:
            raise ModelError(f"{path}: rotor {i}: zero arm length (rotor at the CG)")
        rotors.append(Rotor(pos, tuple(a / norm for a in axis), int(spin)))  # type: ignore
        i += 1
    extra = [n for n in forces if n and n.startswith("rotor-") and n.endswith("-thrust")
             and n not in {f"rotor-{j}-thrust" for j in range(i)}]
    if extra or i < 3:
        raise ModelError(f"{path}: rotors must be numbered rotor-0-thrust ... consecutively "
                         f"(found {i} in sequence, stray: {extra})")
    if sum(r.spin for r in rotors) != 0:
        raise ModelError(f"{path}: rotor spin directions sum to {sum(r.spin for r in rotors)}, "
                         "not zero: the airframe would have a net yaw torque in hover")
    return dict(mass_kg=mass, inertia_kgm2=inertia, kf_n_per_rad2_s2=kf, km_m=km,
                omega_max_rad_s=omega_max, rotors=tuple(rotors))


def available() -> list[str]:
    base = vehicle_models.root_dir() / "aircraft"
    return sorted(p.parent.name for p in base.glob("*/airframe.toml"))


def _vehicle_defaults(name, meta_path: Path) -> dict:
    """The [param_defaults] of vehicle_models/aircraft/<name>.toml (e.g. mc_defaults)."""
    path = vehicle_models.root_dir() / "aircraft" / f"{name}.toml" if isinstance(name, str) else None
    if path is None or not path.is_file():
        raise ModelError(f"{meta_path}: defaults = {name!r}: no such defaults file")
    try:
        table = tomllib.loads(path.read_text()).get("param_defaults", {})
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{path}: {exc}") from exc
    if not isinstance(table, dict):
        raise ModelError(f"{path}: param_defaults must be a table")
    return table


def load_airframe(name: str) -> Airframe:
    """Load an airframe by name from vehicle_models/aircraft/<name>/."""
    folder = vehicle_models.root_dir() / "aircraft" / name
    meta_path = folder / "airframe.toml"
    if not meta_path.is_file():
        raise ModelError(f"unknown airframe {name!r}; available: {', '.join(available())}")
    try:
        meta = tomllib.loads(meta_path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{meta_path}: {exc}") from exc
    for key in ("name", "mav_type", "model"):
        if key not in meta:
            raise ModelError(f"{meta_path}: missing field {key!r}")
    defaults = meta.get("param_defaults", {})
    if not isinstance(defaults, dict):
        raise ModelError(f"{meta_path}: param_defaults must be a table")
    if "defaults" in meta:            # the vehicle class's defaults first (rc.mc_defaults)
        defaults = {**_vehicle_defaults(meta["defaults"], meta_path), **defaults}
    physics = parse_model(folder / f"{meta['model']}.xml")
    prop_r = meta.get("propeller_radius_m", 0.0)
    if isinstance(prop_r, bool) or not isinstance(prop_r, (int, float)) or not 0 <= prop_r < 2:
        raise ModelError(f"{meta_path}: propeller_radius_m must be a number in metres (0..2)")
    return Airframe(name=meta["name"], description=meta.get("description", ""),
                    mav_type=int(meta["mav_type"]), model=meta["model"],
                    propeller_radius_m=float(prop_r), param_defaults=dict(defaults), **physics)
