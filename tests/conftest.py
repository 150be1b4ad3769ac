"""Test set-up: headless plotting."""
from __future__ import annotations

import os

os.environ.setdefault("MPLBACKEND", "Agg")
