"""Which terrain types exist, without importing the simulator.

Terrain types are data files ``terrains/NAME.toml`` at the top of the
repository (``ROCKY7_TERRAINS`` names another folder).  The compiler only
needs their names, to check ``terrain NAME``.
"""

from __future__ import annotations

import os
from pathlib import Path


def terrain_dir() -> Path:
    env = os.environ.get("ROCKY7_TERRAINS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1] / "terrains"


def known_terrain_names() -> list[str] | None:
    """Names of the terrain files, or None when the folder cannot be found (then names are not checked)."""
    d = terrain_dir()
    if not d.is_dir():
        return None
    return sorted(p.stem for p in d.glob("*.toml"))
