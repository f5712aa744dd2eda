"""What rocky7's disk caches (terrains: rocky7/world/terrain_cache.py; compiled kernels:
rocky7/native.py) share: where they live, how an entry is written, the package versions in their keys."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import BinaryIO


def cache_root() -> Path | None:
    """The folder of rocky7's caches: ``$ROCKY7_CACHE_DIR``, else ``$XDG_CACHE_HOME/rocky7``, else
    ``~/.cache/rocky7``; None when no home folder is to be found."""
    root = os.environ.get("ROCKY7_CACHE_DIR")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg:
        return Path(xdg) / "rocky7"
    try:
        return Path.home() / ".cache" / "rocky7"
    except (RuntimeError, KeyError, OSError):
        return None


def write_atomic(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """Write ``path`` through ``write(file)`` into a temporary file beside it, then rename it into
    place, so that a reader (a parallel batch worker) never sees half an entry.  The folder is made
    if needed; OSError when it cannot be written (the temporary file is removed)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@lru_cache(maxsize=None)
def package_versions(*names: str) -> str:
    """``name=version;`` for each installed package ("?" for one not installed), read once."""
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for name in names:
        try:
            out.append(f"{name}={version(name)};")
        except PackageNotFoundError:  # pragma: no cover - all are dependencies
            out.append(f"{name}=?;")
    return "".join(out)
