"""Shared fixtures: headless plotting, and flights that several tests measure."""
from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def square_flight():
    from froshe_flight.fly import fly_pattern
    return fly_pattern("square", seed=3)
