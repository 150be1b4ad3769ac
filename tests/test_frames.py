"""Frame conversions: geodetic <-> NED and quaternion <-> Euler round trips."""
from __future__ import annotations

import math

import pytest

from froshe_flight.frames import GeoOrigin, euler_from_quat, quat_from_euler, quat_to_dcm, rotate


def test_geodetic_ned_round_trip_and_scale():
    o = GeoOrigin(47.397742, 8.545594, 488.0)
    lat, lon, alt = o.to_geodetic(100.0, -50.0, -3.0)
    n, e, d = o.to_ned(math.radians(lat), math.radians(lon), alt)
    assert (n, e, d) == pytest.approx((100.0, -50.0, -3.0), abs=1e-6)
    # one arc-second of latitude is ~30.9 m at this latitude (WGS84)
    n1, _, _ = o.to_ned(math.radians(47.397742 + 1 / 3600), math.radians(8.545594), 488.0)
    assert n1 == pytest.approx(30.88, abs=0.05)


@pytest.mark.parametrize("rpy", [(0.1, -0.2, 0.3), (0.0, 0.0, -3.0), (-0.5, 0.4, 2.0)])
def test_quaternion_euler_round_trip(rpy):
    assert euler_from_quat(quat_from_euler(*rpy)) == pytest.approx(rpy, abs=1e-12)


def test_dcm_rotates_body_forward_to_heading():
    r = quat_to_dcm(quat_from_euler(0.0, 0.0, math.pi / 2))    # facing east
    assert rotate(r, (1.0, 0.0, 0.0)) == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)
