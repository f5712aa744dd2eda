"""A disk cache of generated terrains: the same terrain file, seed and site give the same terrain, so
a terrain is generated once and read back afterwards.

Generating the 15 x 25 m MarsYard with its ~1,700 rocks takes about 0.7 s (a third of it one Qhull call
per rock) plus 0.3 s to import scipy.spatial; reading it back takes a few hundredths of a second.
Every ``rocky7 run`` of a mission after the first on the same terrain and seed, every run of a batch
after the first of its terrain and seed (a batch runs each terrain and seed with every mission),
``rocky7 stereo`` and ``rocky7 terrain`` gain that.

What makes two terrains the same (the cache key, a SHA-256): the terrain file's settings as read
(every value), the seed, the site size, resolution, lander and rover start, the source code of the
generator (``SOURCES``: every module of rocky7 that generating a terrain runs, tested in
tests/test_terrain_cache.py), and the versions of the libraries that compute it (NumPy; SciPy's Qhull
and special functions; OpenCV's blur and warp of the relief; numba and llvmlite, which compile the
placement's and the rasteriser's kernels).  Any change to one of them is a different key, so a stale
terrain is never read.
A cached terrain is the generated one byte for byte (tests/test_terrain_cache.py).

Where: ``$ROCKY7_CACHE_DIR/terrains`` if set, else ``$XDG_CACHE_HOME/rocky7/terrains``, else
``~/.cache/rocky7/terrains``.  ``ROCKY7_TERRAIN_CACHE=off`` turns the cache off.  Each entry is one
uncompressed ``.npz`` (about 16 MB for the MarsYard at 2 cm); the least recently used entries are
removed beyond ``ROCKY7_TERRAIN_CACHE_MB`` (default 1000 MB).  Entries are written to a temporary
file and renamed, so parallel batch workers never read half a file; an entry that cannot be read is
removed and the terrain generated again; a cache folder that cannot be written only means no cache.
Two processes that miss the same entry at once (a batch's workers starting runs of one terrain and seed)
do not both generate it: :func:`generating` holds a lock file per key (``fcntl.flock``) while one of them
does, and the other reads the entry back when the lock comes free.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rocky7.cache_files import cache_root, package_versions, terrain_cache_limit_mb, write_atomic

if TYPE_CHECKING:  # pragma: no cover
    from rocky7.world.terrain import Terrain
    from rocky7.world.terrain_file import TerrainSettings

FORMAT = 1  # bump when the entry layout changes


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is off."""
    if os.environ.get("ROCKY7_TERRAIN_CACHE", "").strip().lower() in ("off", "0", "no", "false"):
        return None
    root = cache_root()
    return None if root is None else root / "terrains"


# what a terrain's arrays depend on, besides its settings: these files of the rocky7 package (the
# constants for the MarsYard's default size) ...
SOURCES = ("world/terrain.py", "world/rocks.py", "world/overlap.py", "world/raster.py", "world/terrain_file.py",
           "world/terrain_cache.py", "constants.py")
# ... and these packages (OpenCV under either of its wheels' names; "?" for the one not installed)
PACKAGES = ("numpy", "scipy", "opencv-python-headless", "opencv-python", "numba", "llvmlite")


@lru_cache(maxsize=1)
def _code_and_versions() -> str:
    here = Path(__file__).resolve().parents[1]  # the rocky7 package
    h = hashlib.sha256()
    for name in SOURCES:
        h.update((here / name).read_bytes())
    h.update(package_versions(*PACKAGES).encode())
    return h.hexdigest()


def terrain_key(settings: TerrainSettings, seed: int, width: float, length: float, resolution: float,
                lander: tuple[float, float], start: tuple[float, float]) -> str:
    """The cache key of one generated terrain (module docstring)."""
    text = repr((FORMAT, settings, int(seed), float(width), float(length), float(resolution),
                 tuple(map(float, lander)), tuple(map(float, start)), _code_and_versions()))
    return hashlib.sha256(text.encode()).hexdigest()[:40]


def has(key: str) -> bool:
    """Whether the cache holds an entry for ``key`` (without reading it)."""
    d = cache_dir()
    return d is not None and (d / f"{key}.npz").is_file()


def load(key: str, settings: TerrainSettings) -> Terrain | None:
    """The cached terrain for ``key``, or None (no cache, no entry, or an entry that cannot be read)."""
    d = cache_dir()
    if d is None:
        return None
    path = d / f"{key}.npz"
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            t = _from_arrays({k: z[k] for k in z.files}, settings)
    except Exception:  # noqa: BLE001 - a damaged entry is a miss: drop it, generate again
        path.unlink(missing_ok=True)
        return None
    try:
        os.utime(path)  # least recently used goes first
    except OSError:
        pass
    return t


@contextlib.contextmanager
def generating(key: str) -> Iterator[None]:
    """Hold the cache's lock of ``key`` while the caller generates and stores it: a second process asking for
    the same key waits here, then finds the entry (``load``).  The lock file goes once the entry is stored
    (under the lock: a process that waited on it finds the entry; one that comes later, a new lock and the
    entry).  Without a cache, a folder that cannot be written or ``fcntl`` (not POSIX), there is no lock: at
    worst two processes generate the same terrain, each the same bytes."""
    d = cache_dir()
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        fcntl = None
    fh = None
    if d is not None and fcntl is not None:
        try:
            d.mkdir(parents=True, exist_ok=True)
            fh = open(d / f"{key}.lock", "a+b")  # noqa: SIM115 - closed below, after the unlock
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        except OSError:
            if fh is not None:
                fh.close()
            fh = None
    try:
        yield
    finally:
        if fh is not None:
            with contextlib.suppress(OSError):
                if (d / f"{key}.npz").is_file():
                    (d / f"{key}.lock").unlink(missing_ok=True)
            fh.close()  # closing the file releases the lock


def store(key: str, terrain: Terrain) -> None:
    """Write ``terrain`` under ``key`` (atomically); then keep the folder under its size limit."""
    d = cache_dir()
    if d is None:
        return
    try:
        arrays = _to_arrays(terrain)
        write_atomic(d / f"{key}.npz", lambda fh: np.savez(fh, **arrays))
        _evict(d)
    except Exception:  # noqa: BLE001 - a read-only or full disk, say: no cache entry, the run goes on
        return


def _limit_bytes() -> float:
    return terrain_cache_limit_mb()[0] * 1e6  # a bad value: the default (the CLI said so before any work)


def _evict(d: Path) -> None:
    entries = []
    for p in d.glob("*.npz"):
        try:
            st = p.stat()
        except OSError:
            continue
        entries.append((st.st_mtime, st.st_size, p))
    total = sum(s for _, s, _ in entries)
    limit = _limit_bytes()
    for _, size, p in sorted(entries, key=lambda e: e[0])[:-1]:  # oldest first; the newest is always kept
        if total <= limit:
            break
        p.unlink(missing_ok=True)
        total -= size


def _to_arrays(t: Terrain) -> dict[str, np.ndarray]:
    rocks = t.rocks
    hulls = t._hulls
    nv = np.array([h.vertices.shape[0] for h in hulls], np.int64)
    nf = np.array([h.faces.shape[0] for h in hulls], np.int64)
    npl = np.array([h.planes.shape[0] for h in hulls], np.int64)
    return {
        "heights": np.asarray(t._heights), "soil": np.asarray(t._soil), "rock_id": np.asarray(t._rock_id),
        "albedo": np.asarray(t._albedo),
        "rock_xydh": np.array([[r.x, r.y, r.diameter, r.height] for r in rocks], float).reshape(-1, 4),
        "rock_material": np.array([r.material for r in rocks], dtype=str),
        "rock_explicit": np.array([r.explicit for r in rocks], bool),
        "hull_nv": nv, "hull_nf": nf, "hull_np": npl,
        "hull_vertices": np.concatenate([h.vertices for h in hulls]) if hulls else np.empty((0, 3)),
        "hull_faces": np.concatenate([h.faces for h in hulls]) if hulls else np.empty((0, 3), np.int64),
        "hull_planes": np.concatenate([h.planes for h in hulls]) if hulls else np.empty((0, 4)),
        "meta": np.array(json.dumps({"name": t.name, "seed": t.seed, "width": t.width, "length": t.length,
                                     "resolution": t.resolution, "lander": list(t.lander), "start": list(t.start),
                                     "stats": t.stats})),
    }


def _split(a: np.ndarray, counts: np.ndarray) -> list[np.ndarray]:
    ends = np.cumsum(counts)
    return [a[e - n:e] for n, e in zip(counts.tolist(), ends.tolist())]


def _from_arrays(z: dict[str, Any], settings: TerrainSettings) -> Terrain:
    from rocky7.world import rocks as R
    from rocky7.world.terrain import Rock, Terrain

    meta = json.loads(str(z["meta"]))
    verts = _split(z["hull_vertices"], z["hull_nv"])
    faces = _split(z["hull_faces"], z["hull_nf"])
    planes = _split(z["hull_planes"], z["hull_np"])
    hulls = [R.Hull(vertices=v, faces=f, planes=p) for v, f, p in zip(verts, faces, planes)]
    xydh = z["rock_xydh"]
    mats = z["rock_material"].tolist()
    expl = z["rock_explicit"].tolist()
    if not (len(hulls) == xydh.shape[0] == len(mats) == len(expl)):
        raise ValueError("inconsistent entry")
    rocks = [Rock(id=k, x=float(xydh[k, 0]), y=float(xydh[k, 1]), diameter=float(xydh[k, 2]),
                  height=float(xydh[k, 3]), material=mats[k], vertices=hulls[k].vertices, faces=hulls[k].faces,
                  explicit=bool(expl[k]))
             for k in range(len(hulls))]
    st = settings
    model = R.RockModel(st.k, st.d_min, st.d_max) if st.model == "golombek_rapp" else None
    return Terrain(name=meta["name"], seed=int(meta["seed"]), settings=st, model=model, width=float(meta["width"]),
                   length=float(meta["length"]), resolution=float(meta["resolution"]), heights=z["heights"],
                   soil=z["soil"], rock_id=z["rock_id"], albedo=z["albedo"], rocks=rocks, hulls=hulls,
                   lander=(float(meta["lander"][0]), float(meta["lander"][1])),
                   start=(float(meta["start"][0]), float(meta["start"][1])), stats=meta["stats"])


__all__ = ["cache_dir", "terrain_key", "load", "store", "FORMAT"]
