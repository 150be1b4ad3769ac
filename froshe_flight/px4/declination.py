"""Magnetic declination looked up from the position, as EKF2 does (EKF2_DECL_TYPE bit 0).

PX4 keeps the World Magnetic Model as a 10-degree table (src/lib/world_magnetic_model/
geo_mag_declination.cpp, geo_magnetic_tables.hpp) and interpolates it bilinearly; the table
here is generated from the WMM the same way (froshe_flight/data/mag_declination.toml), so the
flight software's declination carries the table's interpolation error, not the true field.
"""
from __future__ import annotations

import math
import tomllib
from functools import lru_cache
from importlib.resources import files


@lru_cache(maxsize=1)
def _table() -> tuple[list[list[int]], float, float, float]:
    t = tomllib.loads((files("froshe_flight") / "data" / "mag_declination.toml").read_text())
    return t["declination_1e-4_rad"], float(t["res_deg"]), float(t["lat_min_deg"]), \
        float(t["lon_min_deg"])


def declination_rad(lat_deg: float, lon_deg: float) -> float:
    """Bilinear interpolation of the four grid corners around the position."""
    table, res, lat0, lon0 = _table()
    lat_max = lat0 + res * (len(table) - 1)
    lat = min(max(lat_deg, lat0), lat_max)
    lon = (lon_deg - lon0) % 360.0 + lon0                       # wrap into [lon0, lon0 + 360)
    i = min(int((lat - lat0) // res), len(table) - 2)
    j = min(int((lon - lon0) // res), len(table[0]) - 2)
    fy = (lat - (lat0 + i * res)) / res
    fx = (lon - (lon0 + j * res)) / res
    south = table[i][j] + fx * (table[i][j + 1] - table[i][j])
    north = table[i + 1][j] + fx * (table[i + 1][j + 1] - table[i + 1][j])
    return (south + fy * (north - south)) * 1e-4


def declination_deg(lat_deg: float, lon_deg: float) -> float:
    return math.degrees(declination_rad(lat_deg, lon_deg))
