"""What rocky7's disk caches share: where they live (terrains: rocky7/world/terrain_cache.py; the
compiled kernels: numba's own cache, in ``NUMBA_CACHE_DIR``), how an entry is written, the package
versions in their keys; and the compiled kernels themselves (``kernel``), so that a run can say when
it had to compile one.

The kernels (the stereo matcher's, the rock placement's overlap test, the rocks' rasteriser) are
``numba.njit(signature, cache=True)`` functions: numba compiles each once per machine (and again when
its source file, numba or the CPU changes) and keeps the machine code in its cache; every later process
loads it from there (numba's import, about 0.5 s, plus a few hundredths of a second a kernel).  The
cache folder is ``<cache root>/numba`` (``use_numba_cache_dir``, called by ``rocky7/__init__.py``
before anything imports numba) unless the user set ``NUMBA_CACHE_DIR``.  Where that folder cannot be
written numba uses its documented fallbacks (the ``__pycache__`` beside the source, then the user's
own cache folder); where none can, the kernel is compiled in every process (``kernel``): a slower
run, never a failed one.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, BinaryIO


TERRAIN_CACHE_LIMIT_VARIABLE = "ROCKY7_TERRAIN_CACHE_MB"
TERRAIN_CACHE_DEFAULT_MB = 1000.0  # [MB] the terrain cache's size when the variable is unset


def terrain_cache_limit_mb() -> tuple[float, str | None]:
    """The terrain cache's size [MB] from ``ROCKY7_TERRAIN_CACHE_MB`` (the default when it is unset or is no
    size: a finite number of megabytes, 0 or more), and why it is no size (None when unset or a size)."""
    text = os.environ.get(TERRAIN_CACHE_LIMIT_VARIABLE)
    if text is None:
        return TERRAIN_CACHE_DEFAULT_MB, None
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v >= 0.0):  # NaN, inf and negative sizes are no sizes
        return TERRAIN_CACHE_DEFAULT_MB, (f"{TERRAIN_CACHE_LIMIT_VARIABLE}={text[:40]!r}: the terrain cache's size is "
                                          f"a number of megabytes, 0 or more (default {TERRAIN_CACHE_DEFAULT_MB:g})")
    return v, None


def terrain_cache_limit_problem() -> str | None:
    """Why ``ROCKY7_TERRAIN_CACHE_MB`` is not a cache size, or None (unset, or a size).  The CLI says so before
    any work (``rocky7.cli.main``); the cache itself then uses its default, since a cache write never fails a
    run (rocky7/world/terrain_cache.py)."""
    return terrain_cache_limit_mb()[1]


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


def use_numba_cache_dir() -> None:
    """``NUMBA_CACHE_DIR`` = ``<cache root>/numba`` unless the user set it (or there is no cache root:
    numba's own locations then).  It must run before numba is imported: numba reads it then."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    root = cache_root()
    if root is not None:
        os.environ["NUMBA_CACHE_DIR"] = str(root / "numba")


@dataclass
class Kernel:
    """One compiled kernel of this process: numba's dispatcher, what a note calls it, and the wall time
    its compilation or its load from numba's cache took."""

    title: str  # "the stereo matcher's kernel"
    dispatcher: Any  # numba's CPUDispatcher
    seconds: float  # [s]
    cached: bool  # False: numba could not cache it anywhere (compiled in every process)

    @property
    def compiled(self) -> bool:
        """Whether this process compiled it (a miss in numba's cache statistics) rather than loaded it."""
        st = self.dispatcher.stats
        return not self.cached or sum(st.cache_misses.values()) > 0


_KERNELS: list[Kernel] = []


def kernel(title: str, signature: Any, **options: Any) -> Callable[[Callable[..., Any]], Any]:
    """A decorator: ``numba.njit(signature, cache=True, **options)``, compiled (or loaded from numba's
    cache) at once, and recorded for ``kernels_compiled_here``.  When numba finds no folder it may
    write its cache to (its "no locator available" error), the kernel is compiled without a cache."""
    import numba

    def wrap(fn: Callable[..., Any]) -> Any:
        t0 = time.perf_counter()
        cached = True
        try:
            disp = numba.njit(signature, cache=True, **options)(fn)
        except RuntimeError as err:
            if "cannot cache function" not in str(err):
                raise
            print(f"rocky7: numba cannot cache {title} in any folder ({err}); it is compiled in every process "
                  "(set NUMBA_CACHE_DIR to a folder you can write)", file=sys.stderr)
            cached = False
            disp = numba.njit(signature, **options)(fn)
        _KERNELS.append(Kernel(title, disp, time.perf_counter() - t0, cached))
        return disp

    return wrap


def kernels_compiled_here() -> list[Kernel]:
    """The kernels this process compiled (with numba) rather than loaded from numba's cache."""
    return [k for k in _KERNELS if k.compiled]


# the modules that define kernels (each imports numba; importing one compiles or loads its kernels)
KERNEL_MODULES = ("rocky7.rover.vision.match_kernel", "rocky7.world.overlap", "rocky7.world.raster",
                  "rocky7.world.render_kernel")


def load_kernels() -> list[Kernel]:
    """Every kernel in this process now (numba compiles what its cache lacks); those it compiled."""
    import importlib

    for name in KERNEL_MODULES:
        importlib.import_module(name)
    return kernels_compiled_here()


def compile_note(k: Kernel) -> str:
    """What ``rocky7 run`` and ``rocky7 batch`` say about a kernel they had to compile."""
    later = "later runs load it from numba's cache" if k.cached else "numba could not cache it"
    return f"rocky7: compiled {k.title} in {k.seconds:.1f} s (once: {later})"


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
