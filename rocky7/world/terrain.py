"""The MarsYard terrain: a 2.5D height field with trimesh rocks, generated from a terrain file and a seed.

Paper section 6: the MarsYard is a 15 x 25 m test area whose rock frequency
follows three terrain types from Viking data (Mars nominal, Viking Lander 1,
Viking Lander 2; Fig. 12).  A terrain file (``terrains/*.toml``, format in
``terrains/README.md``) gives the site, the rock population model
(Golombek & Rapp 1997, see :mod:`rocky7.world.rocks`), rock shapes, soil and
explicit rocks; :func:`load_terrain` turns it and a seed into a
:class:`Terrain`:

1. rock diameters from the model (Poisson count, inverse-transform sizes),
2. placement without overlap, largest first, keeping the lander and the rover
   start clear,
3. each rock a convex hull of jittered points (a trimesh mesh), scaled to its
   diameter and height and partly buried,
4. soil micro-relief (smooth noise bands), rocks rasterised into the height
   field (vectorised facet-plane evaluation), per-cell rock index and albedo.

Every draw comes from one ``numpy.random.Generator`` seeded with ``seed`` in a
fixed order (rocks first, then the relief, then the texture), so the same
name, seed and resolution give byte-identical arrays, and the rocks do not
depend on the grid resolution.

The Terrain is ground truth for the simulator and the evaluation
(``height_at``, ``normal_at``, ``nearest_rock``, ``rocks_in_region``).  The
rover's onboard software (``rocky7/rover``) must never call these: it sees the
terrain only through its sensors.  Digging changes the terrain through the soil
API (``remove_soil``, ``deposit_soil``) only; the arrays handed out are
read-only views.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from rocky7.errors import UserError
from rocky7.world import rocks as R
from rocky7.world.terrain_file import (
    MIN_SITE,
    ROCK_MATERIALS,
    SOIL_MATERIAL,
    TerrainSettings,
    check_budget,
    check_positions,
    known_terrains,
    read_terrain_file,
    resolve_terrain,
    terrains_dir,
)

if TYPE_CHECKING:  # pragma: no cover
    import trimesh

__all__ = [
    "Rock",
    "Terrain",
    "TerrainSettings",
    "RockInTheWay",
    "NoSoilHere",
    "load_terrain",
    "known_terrains",
    "terrains_dir",
    "ROCK_MATERIALS",
    "SOIL_MATERIAL",
    "MATERIAL_ALBEDO",
    "DEFAULT_LANDER",
    "DEFAULT_START",
]

DEFAULT_LANDER = (7.5, 1.5)  # [m] LANGUAGE.md: default `lander at (7.5 m, 1.5 m)`
DEFAULT_START = (7.5, 2.5)  # [m] LANGUAGE.md: default start 1 m north of the lander
MAX_OFF_SITE = 100.0  # [m] a lander or start may lie off the site (its disc then removes nothing), but not further

# Visible-band (camera) albedo of each rock material: project choice, rounded
# band averages of typical laboratory reflectance (dark mafic basalt, bright
# carbonates ...), placeholders until the science issue's spectral library
# gives band-averaged values.  The cameras are black and white, so one number.
MATERIAL_ALBEDO: dict[str, float] = {
    "basalt": 0.10,
    "calcite": 0.70,
    "dolomite": 0.55,
    "siderite": 0.22,
    "chalcedony": 0.45,
    "chlorite": 0.28,
    "antigorite": 0.33,
    "chrysotile": 0.50,
    "illite": 0.42,
}


class RockInTheWay(Exception):
    """``remove_soil`` met rock inside the region and depth asked for (a dig into rock).

    ``rock`` is the :class:`Rock` in the way; nothing was removed.
    """

    def __init__(self, rock: Rock, x: float, y: float) -> None:
        super().__init__(f"rock {rock.id} ({rock.material}, {rock.diameter * 100:.0f} cm at "
                         f"{rock.x:.2f}, {rock.y:.2f} m) is in the way at ({x:.2f}, {y:.2f}) m")
        self.rock = rock
        self.x = x
        self.y = y


def hull_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """[m^3] volume of a closed, outward-wound triangle mesh (divergence theorem: sum of v0 . (v1 x v2) / 6)."""
    v = np.asarray(vertices, dtype=float)[np.asarray(faces)]
    return float(abs(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum()) / 6.0)


class NoSoilHere(Exception):
    """``deposit_soil`` found no soil cell to put the soil on (the region is all rock or outside the site)."""


@dataclass(frozen=True)
class Rock:
    """One rock, ground truth.

    id : index into ``Terrain.rocks``
    x, y : [m] centre in the site frame
    diameter : [m] the largest horizontal extent (the model's D)
    height : [m] top above the local soil surface (after burial)
    material : a spectral-library name (``ROCK_MATERIALS``)
    vertices : (v, 3) [m] the convex hull's vertices in the site frame, z up; the buried part is below the soil
    faces : (f, 3) int, wound outward
    explicit : True when the terrain file placed it
    mesh : (property) the same hull as a trimesh.Trimesh, built on first use — a run never needs it
        (rasterising, contact outlines and ground-truth queries use the hull's arrays), so neither
        trimesh's import nor 1,700 mesh objects cost a ``rocky7 run`` anything
    """

    id: int
    x: float
    y: float
    diameter: float
    height: float
    material: str
    vertices: np.ndarray
    faces: np.ndarray
    explicit: bool

    @cached_property
    def mesh(self) -> "trimesh.Trimesh":
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def __repr__(self) -> str:  # the mesh would flood a repr
        return (f"Rock(id={self.id}, x={self.x:.3f}, y={self.y:.3f}, diameter={self.diameter:.3f}, "
                f"height={self.height:.3f}, material={self.material!r}, explicit={self.explicit})")


def _smooth_noise(rng: np.random.Generator, width: float, length: float, wavelength: float,
                  nx: int, ny: int, res: float) -> np.ndarray:
    """(ny, nx) float32 smooth Gaussian noise of unit rms and the given wavelength [m].

    White noise on a coarse lattice of spacing wavelength / 4 (its size depends
    only on the site and the wavelength, so the same seed gives the same field
    at any grid resolution), smoothed over one lattice step and sampled at the
    cell centres by bicubic interpolation (cv2.warpAffine).
    """
    import cv2

    s = wavelength / 4.0
    pad = 3
    cnx = int(math.ceil(width / s)) + 2 * pad
    cny = int(math.ceil(length / s)) + 2 * pad
    if cnx >= 32000 or cny >= 32000:
        raise UserError(f"noise wavelength {wavelength:g} m is too small for a {width:g} x {length:g} m site")
    g = rng.standard_normal((cny, cnx)).astype(np.float32)
    g = cv2.GaussianBlur(g, (0, 0), sigmaX=1.0, borderType=cv2.BORDER_REFLECT)
    # cell (j, i) centre (i + 0.5) res maps to lattice coordinate (i + 0.5) res / s + pad: an affine
    # map, so cv2.warpAffine samples it without per-pixel coordinate arrays
    m = np.array([[res / s, 0.0, 0.5 * res / s + pad], [0.0, res / s, 0.5 * res / s + pad]])
    f = cv2.warpAffine(g, m, (nx, ny), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
                       borderMode=cv2.BORDER_REFLECT)
    sd = float(f.std())
    if sd > 0:
        f /= sd
    return f


class Terrain:
    """A generated MarsYard: height field, rocks, albedo; ground truth queries and the soil API.

    Attributes
    ----------
    name, seed : the terrain type and seed it was generated from
    settings : TerrainSettings, everything the terrain file said (``settings.dust_coating``,
        ``settings.soil_albedo``, ``settings.k`` ...)
    model : RockModel or None, the rock population model
    width, length : [m] site extent in x (east) and y (north)
    resolution : [m] grid cell size; nx, ny the grid size
    heights : (ny, nx) float32 [m] surface height, soil or rock top; cell (j, i) centre at
        x = (i + 0.5) res, y = (j + 0.5) res  (read-only view)
    rock_id : (ny, nx) int32, -1 soil, else ``Rock.id`` (read-only view)
    albedo : (ny, nx) float32 in [0, 1], visible-band texture for the cameras (read-only view)
    soil : (ny, nx) float32 [m] the soil surface, continued under the rocks (read-only view)
    rocks : list[Rock]
    lander, lander_radius, start, start_radius : [m] keep-clear discs
    stats : dict, generation facts (expected and drawn rock counts, rocks that found no place, free area)
    """

    def __init__(self, *, name: str, seed: int, settings: TerrainSettings, model: R.RockModel | None,
                 width: float, length: float, resolution: float, heights: np.ndarray, soil: np.ndarray,
                 rock_id: np.ndarray, albedo: np.ndarray, rocks: list[Rock],
                 hulls: list[R.Hull], lander: tuple[float, float], start: tuple[float, float],
                 stats: dict[str, float]) -> None:
        self.name = name
        self.seed = seed
        self.settings = settings
        self.model = model
        self.width = width
        self.length = length
        self.resolution = resolution
        self.ny, self.nx = heights.shape
        self._heights = heights
        self._soil = soil
        self.version = 0  # counts changes of the heights (digging, dumping): renderers key their caches on it
        self._rock_id = rock_id
        self._albedo = albedo
        self.rocks = rocks
        self._hulls = hulls
        self.lander = lander
        self.lander_radius = settings.lander_radius
        self.start = start
        self.start_radius = settings.start_radius
        self.stats = stats
        n = len(rocks)
        self.rock_x = np.array([r.x for r in rocks], dtype=float).reshape(n)
        self.rock_y = np.array([r.y for r in rocks], dtype=float).reshape(n)
        self.rock_diameter = np.array([r.diameter for r in rocks], dtype=float).reshape(n)
        self.rock_height = np.array([r.height for r in rocks], dtype=float).reshape(n)
        self.rock_taken = np.zeros(n, dtype=bool)  # taken out of the ground by a scoop (take_rock)

    # ------------------------------------------------------------- arrays
    @staticmethod
    def _ro(a: np.ndarray) -> np.ndarray:
        v = a.view()
        v.flags.writeable = False
        return v

    @property
    def heights(self) -> np.ndarray:
        return self._ro(self._heights)

    @property
    def rock_id(self) -> np.ndarray:
        return self._ro(self._rock_id)

    @property
    def albedo(self) -> np.ndarray:
        return self._ro(self._albedo)

    @property
    def soil(self) -> np.ndarray:
        return self._ro(self._soil)

    @property
    def x_coords(self) -> np.ndarray:
        """(nx,) [m] cell-centre x."""
        return (np.arange(self.nx) + 0.5) * self.resolution

    @property
    def y_coords(self) -> np.ndarray:
        """(ny,) [m] cell-centre y."""
        return (np.arange(self.ny) + 0.5) * self.resolution

    def __repr__(self) -> str:
        return (f"Terrain(name={self.name!r}, seed={self.seed}, {self.width:g} x {self.length:g} m at "
                f"{self.resolution * 100:g} cm, {len(self.rocks)} rocks)")

    # ------------------------------------------------------------- queries (ground truth)
    def _bilinear(self, field: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        res = self.resolution
        fx = np.clip(np.asarray(x, dtype=float) / res - 0.5, 0.0, self.nx - 1.0)
        fy = np.clip(np.asarray(y, dtype=float) / res - 0.5, 0.0, self.ny - 1.0)
        i0 = np.minimum(np.floor(fx).astype(np.int64), max(self.nx - 2, 0))
        j0 = np.minimum(np.floor(fy).astype(np.int64), max(self.ny - 2, 0))
        i1 = np.minimum(i0 + 1, self.nx - 1)
        j1 = np.minimum(j0 + 1, self.ny - 1)
        tx = fx - i0
        ty = fy - j0
        f = field
        return ((f[j0, i0] * (1 - tx) + f[j0, i1] * tx) * (1 - ty)
                + (f[j1, i0] * (1 - tx) + f[j1, i1] * tx) * ty)

    def height_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """[m] surface height at (x, y), bilinear between cell centres; any array shapes that broadcast.

        Outside the site the edge value is used.
        """
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return self._bilinear(self._heights, x, y)

    def normal_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """(..., 3) unit surface normals (z up) from central differences of ``height_at`` over one cell."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        h = self.resolution
        dzdx = (self.height_at(x + h, y) - self.height_at(x - h, y)) / (2 * h)
        dzdy = (self.height_at(x, y + h) - self.height_at(x, y - h)) / (2 * h)
        n = np.stack([-dzdx, -dzdy, np.ones_like(dzdx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def rock_at(self, x: float, y: float) -> Rock | None:
        """The rock whose raster cell contains (x, y), or None on soil."""
        i = int(np.clip(x / self.resolution, 0, self.nx - 1))
        j = int(np.clip(y / self.resolution, 0, self.ny - 1))
        rid = int(self._rock_id[j, i])
        return self.rocks[rid] if rid >= 0 else None

    def nearest_rock(self, x: float, y: float, within: float | None = None) -> Rock | None:
        """The rock whose edge (its disc of radius diameter / 2) is nearest to (x, y).

        The distance is max(0, |p - centre| - diameter / 2): 0 on the rock.  With
        ``within`` [m], None when no rock edge is that close.  None without rocks.
        """
        if not self.rocks:
            return None
        d = np.maximum(np.hypot(self.rock_x - x, self.rock_y - y) - 0.5 * self.rock_diameter, 0.0)
        d = np.where(self.rock_taken, np.inf, d)
        i = int(np.argmin(d))
        if within is not None and d[i] > within:
            return None
        return self.rocks[i]

    def rocks_in_region(self, xmin: float, ymin: float, xmax: float, ymax: float, *,
                        touching: bool = True) -> list[Rock]:
        """Rocks in the rectangle [xmin, xmax] x [ymin, ymax] [m], in id order.

        touching=True (default): every rock whose disc (radius diameter / 2)
        overlaps the rectangle; touching=False: rocks whose centre lies inside.
        """
        if not self.rocks:
            return []
        if touching:
            cx = np.clip(self.rock_x, xmin, xmax)
            cy = np.clip(self.rock_y, ymin, ymax)
            sel = np.hypot(self.rock_x - cx, self.rock_y - cy) <= 0.5 * self.rock_diameter
        else:
            sel = (self.rock_x >= xmin) & (self.rock_x <= xmax) & (self.rock_y >= ymin) & (self.rock_y <= ymax)
        return [self.rocks[i] for i in np.flatnonzero(sel)]

    # ------------------------------------------------------------- soil API
    def _disc_cells(self, x: float, y: float, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cells (j, i) whose centres lie within ``radius`` of (x, y), and their distances; at least the
        cell containing (x, y) when the disc is smaller than a cell.  Empty outside the site."""
        res = self.resolution
        i0 = max(int(math.floor((x - radius) / res)), 0)
        i1 = min(int(math.ceil((x + radius) / res)), self.nx - 1)
        j0 = max(int(math.floor((y - radius) / res)), 0)
        j1 = min(int(math.ceil((y + radius) / res)), self.ny - 1)
        if i1 < i0 or j1 < j0:
            e = np.empty(0, dtype=np.int64)
            return e, e, np.empty(0)
        jj, ii = np.mgrid[j0 : j1 + 1, i0 : i1 + 1]
        d = np.hypot((ii + 0.5) * res - x, (jj + 0.5) * res - y)
        sel = d <= radius
        if not sel.any() and 0 <= x < self.width and 0 <= y < self.length:
            ic = min(int(x / res), self.nx - 1)
            jc = min(int(y / res), self.ny - 1)
            return np.array([jc]), np.array([ic]), np.array([0.0])
        return jj[sel], ii[sel], d[sel]

    def remove_soil(self, x: float, y: float, radius: float, depth: float) -> float:
        """Dig: lower the soil by ``depth`` [m] over the disc of ``radius`` [m] at (x, y); returns [m^3] removed.

        The cells whose centres lie in the disc (at least one cell) each lose
        ``depth`` of soil, following the surface.  Refuses, removing nothing and
        raising :class:`RockInTheWay`, when rock lies in that region down to
        that depth: an exposed rock cell in the disc, or the buried part of a
        rock reaching above the hole's bottom.  ValueError for a non-positive
        radius or depth; 0.0 when the disc is outside the site.
        """
        if not (radius > 0 and depth > 0):
            raise ValueError(f"remove_soil: radius and depth must be > 0, got {radius}, {depth}")
        jj, ii, _ = self._disc_cells(x, y, radius)
        if jj.size == 0:
            return 0.0
        rid = self._rock_id[jj, ii]
        if (rid >= 0).any():
            raise RockInTheWay(self.rocks[int(rid[rid >= 0][0])], x, y)
        soil = self._soil[jj, ii].astype(float)
        bottom = soil - depth
        near = np.flatnonzero((np.hypot(self.rock_x - x, self.rock_y - y) <= radius + 0.5 * self.rock_diameter
                               + self.resolution) & ~self.rock_taken)
        xs = (ii + 0.5) * self.resolution
        ys = (jj + 0.5) * self.resolution
        for k in near:  # the few rocks near the hole: do their buried parts reach into it?
            ztop, zbot, inside = R.hull_columns(self._hulls[k].planes, xs, ys)
            hit = inside & (zbot < soil) & (ztop > bottom)
            if hit.any():
                raise RockInTheWay(self.rocks[int(k)], x, y)
        new = bottom.astype(np.float32)
        self._soil[jj, ii] = new
        self._heights[jj, ii] = new
        self.version += 1
        return float(depth * jj.size * self.resolution ** 2)

    def take_rock(self, rock_id: int) -> float:
        """Take a (small) rock out of the ground: a scoop lifted it or pushed it aside (issue 13, digging).

        Its raster cells become soil again (height = the soil surface continued under it, the soil's mean
        albedo); the rock stays in ``rocks`` (ids are stable) but is marked in ``rock_taken`` and no longer
        stops ``remove_soil`` nor is ``nearest_rock``.  Returns its hull volume [m^3].
        """
        k = int(rock_id)
        if self.rock_taken[k]:
            return 0.0
        sel = self._rock_id == k
        self._heights[sel] = self._soil[sel]
        self._albedo[sel] = np.float32(self.settings.soil_albedo)
        self._rock_id[sel] = -1
        self.rock_taken[k] = True
        self.version += 1
        return hull_volume(self.rocks[k].vertices, self.rocks[k].faces)

    def deposit_soil(self, x: float, y: float, radius: float, volume: float) -> None:
        """Dump ``volume`` [m^3] of soil as a mound over the disc of ``radius`` [m] at (x, y).

        The soil cells in the disc (not rock cells) rise by a paraboloid profile
        w = 1 - (r / (radius + res))^2 scaled so that the added volume is exactly
        ``volume``.  Raises :class:`NoSoilHere` when the disc holds no soil cell,
        ValueError for a non-positive radius or a negative volume.
        """
        if not radius > 0 or volume < 0:
            raise ValueError(f"deposit_soil: radius must be > 0 and volume >= 0, got {radius}, {volume}")
        jj, ii, d = self._disc_cells(x, y, radius)
        soil_cells = self._rock_id[jj, ii] < 0 if jj.size else np.empty(0, dtype=bool)
        if not soil_cells.any():
            raise NoSoilHere(f"no soil to deposit on within {radius:g} m of ({x:.2f}, {y:.2f}) m")
        jj, ii, d = jj[soil_cells], ii[soil_cells], d[soil_cells]
        if volume == 0:
            return
        w = 1.0 - (d / (radius + self.resolution)) ** 2
        dh = volume * w / (w.sum() * self.resolution ** 2)
        new = (self._soil[jj, ii] + dh).astype(np.float32)
        self._soil[jj, ii] = new
        self._heights[jj, ii] = new
        self.version += 1

    def free_area(self) -> float:
        """[m^2] site area outside the lander and start keep-clear discs (where random rocks may lie)."""
        return _free_area(self.width, self.length, self._zones())

    def _zones(self) -> list[tuple[float, float, float]]:
        return [(self.lander[0], self.lander[1], self.lander_radius), (self.start[0], self.start[1], self.start_radius)]


def _free_area(width: float, length: float, zones: list[tuple[float, float, float]], step: float = 0.005) -> float:
    """[m^2] area of the site outside the union of the keep-clear discs (midpoint rule on a 5 mm grid
    over the discs' bounding box: error well below 0.01 m^2)."""
    zs = [z for z in zones if z[2] > 0]
    if not zs:
        return width * length
    x0 = max(min(z[0] - z[2] for z in zs), 0.0)
    x1 = min(max(z[0] + z[2] for z in zs), width)
    y0 = max(min(z[1] - z[2] for z in zs), 0.0)
    y1 = min(max(z[1] + z[2] for z in zs), length)
    if x1 <= x0 or y1 <= y0:
        return width * length
    xs = np.arange(x0 + step / 2, x1, step)
    ys = np.arange(y0 + step / 2, y1, step)
    inside = np.zeros((ys.size, xs.size), dtype=bool)
    for zx, zy, zr in zs:
        inside |= ((xs[None, :] - zx) ** 2 + (ys[:, None] - zy) ** 2) <= zr * zr
    return width * length - float(inside.sum()) * step * step


def _point(value: object, what: str) -> tuple[float, float]:
    try:
        x, y = value  # type: ignore[misc]
        return float(x), float(y)
    except (TypeError, ValueError):
        raise UserError(f"{what} must be a point (x, y) in metres, got {value!r}") from None


def load_terrain(name_or_path: str | os.PathLike, seed: int = 0, *, resolution: float | None = None,
                 lander: tuple[float, float] = DEFAULT_LANDER, start: tuple[float, float] = DEFAULT_START,
                 site: tuple[float, float] | None = None) -> Terrain:
    """Generate the terrain NAME (``terrains/NAME.toml``) or the terrain file at PATH with ``seed``.

    resolution : [m] grid cell size; default the file's (``site.resolution``, 2 cm in the shipped files)
    lander, start : [m] lander centre and rover start; both kept clear of random rocks (a position off
        the site is allowed: its keep-clear disc then removes nothing)
    site : (width, length) [m] to override the file's site size (e.g. for benchmarks)

    Raises UserError for an unknown name (listing the known terrains), a bad
    file (naming the file and key), a bad seed, resolution or position.

    A terrain generated once is read back from the disk cache afterwards, byte for byte the same
    (rocky7/world/terrain_cache.py; ``ROCKY7_TERRAIN_CACHE=off`` turns it off).
    """
    p = _prepare(name_or_path, seed, resolution, lander, start, site)
    from rocky7.world import terrain_cache

    cached = terrain_cache.load(p.key, p.settings)
    if cached is not None:  # generated before, so within the budget: not checked again (scipy.special's import)
        return cached
    with terrain_cache.generating(p.key):  # another process may be generating it: wait, then read it back
        cached = terrain_cache.load(p.key, p.settings)
        if cached is not None:
            return cached
        _check_budgets(p)
        settings, width, length, res, lander, start = p.settings, p.width, p.length, p.res, p.lander, p.start
        nx = max(int(round(width / res)), 2)
        ny = max(int(round(length / res)), 2)
        terrain = _generate(settings, int(seed), width, length, res, nx, ny, lander, start)
        terrain_cache.store(p.key, terrain)
    return terrain


@dataclass(frozen=True)
class _Prepared:
    """A terrain request read and checked (all but its budget), with its terrain-cache key."""

    path: os.PathLike | str
    settings: TerrainSettings
    seed: int
    width: float
    length: float
    res: float
    lander: tuple[float, float]
    start: tuple[float, float]
    key: str
    files_resolution: bool


def _prepare(name_or_path: str | os.PathLike, seed: int, resolution: float | None, lander: tuple[float, float],
             start: tuple[float, float], site: tuple[float, float] | None) -> _Prepared:
    path = resolve_terrain(name_or_path)
    settings = read_terrain_file(path, budget=False)  # the budget: _check_budgets, when generating
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise UserError(f"seed must be a non-negative integer, got {seed!r}")
    width, length = settings.width, settings.length
    if site is not None:
        width, length = _point(site, "site")
        if not (MIN_SITE <= width <= 1000.0 and MIN_SITE <= length <= 1000.0):
            raise UserError(f"site size must be between {MIN_SITE:g} and 1000 m a side, got {width:g} x {length:g} m")
    res = settings.resolution if resolution is None else float(resolution)
    if not (0.001 <= res <= 1.0):
        raise UserError(f"resolution must be between 0.001 and 1 m, got {res:g}")
    lander = _point(lander, "lander")
    start = _point(start, "start")
    for what, (px, py) in (("lander", lander), ("start", start)):
        if not (math.isfinite(px) and math.isfinite(py)):
            raise UserError(f"{what} position must be finite, got ({px}, {py})")
        if not (-MAX_OFF_SITE <= px <= width + MAX_OFF_SITE and -MAX_OFF_SITE <= py <= length + MAX_OFF_SITE):
            raise UserError(f"{what} position ({px:g}, {py:g}) m is more than {MAX_OFF_SITE:g} m off the "
                            f"{width:g} x {length:g} m site")
        # a position off the site is allowed (a small test site with the default lander): its keep-clear
        # disc then simply removes nothing
    for rk in settings.explicit_rocks:
        if rk.x + rk.diameter / 2 > width or rk.y + rk.diameter / 2 > length:
            raise UserError(f"{path}: an explicit rock at ({rk.x:g}, {rk.y:g}) m lies outside the "
                            f"{width:g} x {length:g} m site")
    check_positions(settings, path, lander, start)
    from rocky7.world import terrain_cache

    key = terrain_cache.terrain_key(settings, int(seed), width, length, res, lander, start)
    return _Prepared(path, settings, int(seed), width, length, res, lander, start, key, resolution is None)


def _check_budgets(p: _Prepared) -> None:
    """The file's own budget (as read_terrain_file checks it) and the one of the site and grid asked for."""
    st = p.settings
    check_budget(st, st.width, st.length, st.resolution, p.path)
    check_budget(st, p.width, p.length, p.res, p.path,
                 resolution_key="site.resolution" if p.files_resolution else f"site.resolution (given as {p.res:g} m)")


def check_terrain(name_or_path: str | os.PathLike, seed: int = 0, *, resolution: float | None = None,
                  lander: tuple[float, float] = DEFAULT_LANDER, start: tuple[float, float] = DEFAULT_START,
                  site: tuple[float, float] | None = None) -> None:
    """Every check ``load_terrain`` makes (UserError naming the file and key), without generating or reading
    the terrain: ``rocky7 run`` calls it before anything runs.  The budget is checked only when the terrain
    is not in the terrain cache (an entry there passed it when it was generated)."""
    p = _prepare(name_or_path, seed, resolution, lander, start, site)
    from rocky7.world import terrain_cache

    if not terrain_cache.has(p.key):
        _check_budgets(p)


def _generate(st: TerrainSettings, seed: int, width: float, length: float, res: float, nx: int, ny: int,
              lander: tuple[float, float], start: tuple[float, float]) -> Terrain:
    rng = np.random.default_rng(seed)
    zones = [(lander[0], lander[1], st.lander_radius), (start[0], start[1], st.start_radius)]
    free = _free_area(width, length, zones)

    # --- 1. rock sizes (model) -------------------------------------------
    model = R.RockModel(st.k, st.d_min, st.d_max) if st.model == "golombek_rapp" else None
    expected = model.density * free if (model is not None and st.random_rocks) else 0.0
    n_draw = int(rng.poisson(expected)) if expected > 0 else 0
    diam = np.sort(model.sample_diameters(rng, n_draw))[::-1] if n_draw else np.empty(0)

    # --- 2. placement (explicit rocks are fixed obstacles) ----------------
    ex = st.explicit_rocks
    ex_xy = np.array([[r.x, r.y] for r in ex], dtype=float).reshape(-1, 2)
    ex_r = np.array([r.diameter / 2 for r in ex], dtype=float)
    xy = R.place_discs(rng, diam / 2, width, length, ex_xy, ex_r, zones, gap=st.min_gap) if n_draw else \
        np.empty((0, 2))
    ok = np.isfinite(xy[:, 0])
    diam, xy = diam[ok], xy[ok]
    n_rand = diam.size

    # --- 3. shapes, materials -------------------------------------------------
    if n_rand:
        if st.height_ratio_sd > 0:
            ratio = R.truncated_normal(rng, st.height_ratio_mean, st.height_ratio_sd, st.height_ratio_min,
                                       st.height_ratio_max, n_rand)
        else:
            ratio = np.full(n_rand, st.height_ratio_mean)
        names = [m for m, _ in st.materials]
        wts = np.array([w for _, w in st.materials], dtype=float)
        mat_idx = rng.choice(len(names), size=n_rand, p=wts / wts.sum())
    else:
        ratio = np.empty(0)
        names, mat_idx = [], np.empty(0, dtype=int)
    n_all = len(ex) + n_rand
    burial = rng.uniform(st.burial_min, st.burial_max, size=n_all)
    unit = R.unit_rock_points(rng, n_all, st.shape_points, st.shape_jitter)
    albedo_var = rng.standard_normal(n_all)

    all_x = np.concatenate([ex_xy[:, 0], xy[:, 0]])
    all_y = np.concatenate([ex_xy[:, 1], xy[:, 1]])
    all_d = np.concatenate([np.array([r.diameter for r in ex]), diam])
    all_h = np.concatenate([np.array([r.height for r in ex]), ratio * diam])
    for i, r in enumerate(ex):
        if r.burial is not None:
            burial[i] = r.burial
    all_m = [r.material for r in ex] + [names[int(i)] for i in mat_idx]

    # --- 4. soil micro-relief -------------------------------------------------
    soil = np.zeros((ny, nx), dtype=np.float32)
    for octave in st.relief:
        if octave.rms > 0:
            soil += np.float32(octave.rms) * _smooth_noise(rng, width, length, octave.wavelength, nx, ny, res)

    # --- 5. rock meshes and rasterisation --------------------------------
    fx = np.clip(all_x / res - 0.5, 0, nx - 1.0)
    fy = np.clip(all_y / res - 0.5, 0, ny - 1.0)
    i0 = np.minimum(np.floor(fx).astype(np.int64), nx - 2)
    j0 = np.minimum(np.floor(fy).astype(np.int64), ny - 2)
    tx, ty = fx - i0, fy - j0
    base = ((soil[j0, i0] * (1 - tx) + soil[j0, i0 + 1] * tx) * (1 - ty)
            + (soil[j0 + 1, i0] * (1 - tx) + soil[j0 + 1, i0 + 1] * tx) * ty).astype(float)
    clouds = R.shape_rocks(unit, all_d, all_h, burial) if n_all else []
    for k, p in enumerate(clouds):  # into the site frame, on the soil at each rock's centre
        p += (all_x[k], all_y[k], base[k])
    hulls = R.convex_hulls(clouds)  # Qhull, one call a rock; the rest for all rocks at once
    cells, rid, top = R.rasterise_hulls(hulls, res, nx, ny)
    heights = soil.copy()
    rock_id = np.full((ny, nx), -1, dtype=np.int32)
    hflat, idflat = heights.reshape(-1), rock_id.reshape(-1)
    above = top > soil.reshape(-1)[cells]
    cells, rid, top = cells[above], rid[above], top[above]
    hflat[cells] = top.astype(np.float32)
    idflat[cells] = rid.astype(np.int32)

    # --- 6. albedo ------------------------------------------------------------
    dust = st.dust_coating
    rock_alb = np.array([MATERIAL_ALBEDO[m] for m in all_m], dtype=float) * (1.0 + st.rock_albedo_sd * albedo_var)
    rock_alb = (1.0 - dust) * np.clip(rock_alb, 0.02, 1.0) + dust * st.soil_albedo
    base_alb = np.full((ny, nx), st.soil_albedo, dtype=np.float32)
    if n_all:
        base_alb.reshape(-1)[cells] = rock_alb[rid].astype(np.float32)
    if st.albedo_texture > 0:
        wl = st.albedo_texture_wavelength
        tex = _smooth_noise(rng, width, length, wl, nx, ny, res)
        tex += 0.5 * _smooth_noise(rng, width, length, 8 * wl, nx, ny, res)
        tex *= np.float32(st.albedo_texture / math.sqrt(1.25))
        tex += 1.0
        base_alb *= tex
        del tex
    albedo = np.clip(base_alb, 0.0, 1.0, out=base_alb)

    rocks = [
        Rock(id=k, x=float(all_x[k]), y=float(all_y[k]), diameter=float(all_d[k]), height=float(all_h[k]),
             material=all_m[k], vertices=hulls[k].vertices, faces=hulls[k].faces,
             explicit=k < len(ex))
        for k in range(n_all)
    ]
    stats = {"expected_random_rocks": float(expected), "drawn_random_rocks": float(n_draw),
             "placed_random_rocks": float(n_rand), "unplaced_random_rocks": float(n_draw - n_rand),
             "free_area_m2": float(free), "explicit_rocks": float(len(ex))}
    return Terrain(name=st.name, seed=seed, settings=st, model=model, width=width, length=length, resolution=res,
                   heights=heights, soil=soil, rock_id=rock_id, albedo=albedo, rocks=rocks,
                   hulls=hulls, lander=lander, start=start, stats=stats)

