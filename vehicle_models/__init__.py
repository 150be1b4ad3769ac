"""JSBSim root of froshe-flight's airframes (aircraft/, engine/, systems/), shipped as package data."""
from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def root_dir() -> Path:
    """The JSBSim root directory; a real directory in both editable and wheel installs."""
    return Path(str(files(__name__)))
