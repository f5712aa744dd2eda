"""Which terrain types exist, without importing the simulator.

Terrain types are data files ``terrains/NAME.toml`` at the top of the
repository (``ROCKY7_TERRAINS`` names another folder).  The compiler only
needs their names, to check ``terrain NAME``.
"""

from __future__ import annotations

import os
from pathlib import Path


ENV_TERRAINS = "ROCKY7_TERRAINS"  # environment variable: folder of terrain files (overrides the repository's terrains/)


def terrain_dir() -> Path:
    """The folder where terrain names are looked up: $ROCKY7_TERRAINS or the repository's ``terrains/``."""
    env = os.environ.get(ENV_TERRAINS)
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1] / "terrains"


def terrain_dir_problem() -> str | None:
    """Why $ROCKY7_TERRAINS names no folder (a file, or nothing: every terrain name was then "unknown"), or None
    (unset, or a folder).  The CLI says so before any work (``rocky7.cli.main``)."""
    env = os.environ.get(ENV_TERRAINS)
    if not env or os.path.isdir(env):
        return None
    what = "is not a folder" if os.path.exists(env) else "does not exist"
    return f"{ENV_TERRAINS}={env[:200]}: {what}; it names the folder of terrain files (*.toml)"


def known_terrain_names() -> list[str] | None:
    """Names of the terrain files, or None when the folder cannot be found (then names are not checked)."""
    d = terrain_dir()
    if not d.is_dir():
        return None
    return sorted(p.stem for p in d.glob("*.toml"))
