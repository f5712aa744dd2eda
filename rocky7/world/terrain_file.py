"""Reading and validating terrain files (``terrains/*.toml``; format in ``terrains/README.md``).

Every problem becomes a :class:`~rocky7.errors.UserError` naming the file and
the key: malformed TOML (with line and column), unknown keys (with a "did you
mean" hint), wrong types, values out of range, unknown materials.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rocky7 import constants as C
from rocky7.errors import UserError

# Rock and soil materials: the keys of the science issue's spectral library
# (USGS splib07 and RELAB reflectance spectra).  "soil" is the soil's own spectrum.
ROCK_MATERIALS: tuple[str, ...] = (
    "basalt",
    "calcite",
    "dolomite",
    "siderite",
    "chalcedony",
    "chlorite",
    "antigorite",
    "chrysotile",
    "illite",
)
SOIL_MATERIAL = "soil"

# Keep-clear defaults (project choices, the paper gives no sizes):
LANDER_RADIUS = 0.75  # [m] lander footprint kept free of rocks; < 1 m so the default start (1 m north) stays outside it
START_RADIUS = 0.50  # [m] rover start kept clear: half-diagonal of the 61 x 49 cm vehicle (Table 1) is 0.39 m, + 0.11 m margin

# Ranges that keep generation within bounds of time and memory (issue 14; measured on the project's
# 2-core machine under load, terrains/README.md "Limits"): a 100 x 100 m site at 2 cm (25 M cells)
# generates in 7.2 s with a peak of 1.5 GB; 43,500 rocks in 21 s and 1.2 GB (about 25 kB and 0.5 ms a
# rock).  A terrain may use cells / MAX_CELLS + rocks / MAX_ROCKS <= 1 of the budget: under 2 GB and
# about 30 s whatever the mix.
MAX_CELLS = 30_000_000  # height-field cells
MAX_LATTICE = 4 * MAX_CELLS  # points of one smooth-noise lattice (the 100 x 100 m case above had 100 M)
MAX_ROCKS = 40_000  # rocks: the model's expected count on the site plus the explicit ones
MAX_EXPLICIT_ROCKS = 10_000  # [[rock]] tables in one file (more is a population: use the model)
ROCK_POINTS_UNIT = 24  # a rock of more shape_points counts as shape_points / 24 rocks (its hull grows with them)
MIN_SITE = 1.0  # [m] smallest site side: room for the 0.61 x 0.49 m rover (Table 1)
MIN_CELLS_ACROSS = 10  # a site is at least 10 cells across (resolution <= side / 10)
MAX_MATERIAL_WEIGHT = 1e6  # rocks.materials weights: any scale in [0, 1e6]
MAX_KEEP_CLEAR = 10.0  # [m] keep-clear radii (the lander footprint is 0.75 m)
MIN_K = 0.001  # rocks.k: a smaller total rock cover overflows the model's q = 1.79 + 0.152 / k
MIN_HEIGHT_RATIO = 0.05  # rock height / diameter at least this (a flatter hull is degenerate)
MIN_ROCK = 0.001  # [m] smallest rock diameter and height, and noise wavelength (the finest grid's cell)
MAX_NAME = 64
_NAME_OK = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*")
SOIL_MATERIALS: tuple[str, ...] = (SOIL_MATERIAL, *ROCK_MATERIALS)  # soil spectra of the spectral library

def terrains_dir() -> Path:
    """The folder where terrain names are looked up: $ROCKY7_TERRAINS or the repository's ``terrains/`` (one rule
    with the compiler's: ``dsl.terrains.terrain_dir``)."""
    from dsl.terrains import terrain_dir

    return terrain_dir()


def known_terrains() -> list[str]:
    """Names of the terrain files in :func:`terrains_dir` (sorted)."""
    d = terrains_dir()
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.toml"))


def resolve_terrain(name_or_path: str | os.PathLike) -> Path:
    """A path to an existing file is used as is; otherwise NAME is ``terrains_dir()/NAME.toml``."""
    text = os.fspath(name_or_path)
    if not text:  # Path("") is ".", the current folder
        raise UserError(f"{text!r}: the terrain's name or path is empty",
                        hint=f"name a terrain ({', '.join(known_terrains()) or 'none found'}) or a terrain file")
    p = Path(text)
    if p.is_file():
        return p
    if p.is_dir():
        raise UserError(f"{text}: is a folder, not a terrain file")
    looks_like_path = os.sep in text or "/" in text or text.endswith(".toml")
    if not looks_like_path:
        cand = terrains_dir() / f"{text}.toml"
        if cand.is_file():
            return cand
    known = known_terrains()
    close = difflib.get_close_matches(Path(text).stem, known, n=1)
    hint = f"did you mean '{close[0]}'?" if close else "pass a terrain name or the path of a .toml terrain file"
    what = "no such terrain file" if looks_like_path else "unknown terrain"
    raise UserError(
        f"{text}: {what}; known terrains: {', '.join(known) if known else '(none found in ' + str(terrains_dir()) + ')'}",
        hint=hint,
    )


def safe_name(text: str) -> str:
    """``text`` made safe as one path component: letters, digits and ``_.+-`` only (anything else
    becomes ``_``), no leading dot, no ``..``, at most MAX_NAME characters; never empty."""
    name = re.sub(r"[^A-Za-z0-9_.+-]", "_", text)[:MAX_NAME].lstrip(".")
    while ".." in name:
        name = name.replace("..", "_")
    return name or "terrain"


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot name a terrain in output paths (None: it can)."""
    if not 1 <= len(name) <= MAX_NAME:
        return f"must be 1 to {MAX_NAME} characters long, got {len(name)}"
    if not _NAME_OK.fullmatch(name) or ".." in name:
        return "must be letters, digits and _ . + - only (it names output folders: no separators, no '..')"
    return None


@dataclass(frozen=True)
class ReliefOctave:
    """One band of soil micro-relief: smooth Gaussian noise of a wavelength [m] and rms [m]."""

    wavelength: float
    rms: float


@dataclass(frozen=True)
class ExplicitRock:
    """A rock the file places: centre (x, y) [m], diameter [m], height above the soil [m], material."""

    x: float
    y: float
    diameter: float
    height: float
    material: str
    burial: float | None = None  # fraction of the full height below the soil; None: the file's mean burial


@dataclass(frozen=True)
class TerrainSettings:
    """Everything a terrain file says, validated (SI units).  Defaults are the project's choices."""

    name: str
    description: str = ""
    source: str = ""  # the file it came from
    # site
    width: float = C.MARSYARD_WIDTH  # [m] section 6
    length: float = C.MARSYARD_LENGTH  # [m] section 6
    resolution: float = 0.02  # [m] project choice: 2 cm, a sixth of a wheel diameter, affordable per step
    # rock population (Golombek & Rapp 1997)
    model: str = "golombek_rapp"  # or "none"
    k: float = 0.05
    d_min: float = 0.04  # [m]
    d_max: float = 0.60  # [m]
    random_rocks: bool = True
    min_gap: float = 0.01  # [m] clearance between neighbouring rocks
    # rock shape
    height_ratio_mean: float = 0.5
    height_ratio_sd: float = 0.12
    height_ratio_min: float = 0.2
    height_ratio_max: float = 0.9
    burial_min: float = 0.10
    burial_max: float = 0.35
    shape_points: int = 24
    shape_jitter: float = 0.3
    materials: tuple[tuple[str, float], ...] = (("basalt", 1.0),)
    rock_albedo_sd: float = 0.10  # relative rock-to-rock albedo variation
    # soil
    soil_material: str = SOIL_MATERIAL
    soil_albedo: float = 0.25
    albedo_texture: float = 0.15  # relative rms of the albedo texture noise
    albedo_texture_wavelength: float = 0.04  # [m]
    dust_coating: float = 0.0  # fraction [0, 1] of a rock's surface under soil dust (science issue)
    relief: tuple[ReliefOctave, ...] = ()
    # keep clear
    lander_radius: float = LANDER_RADIUS
    start_radius: float = START_RADIUS
    explicit_rocks: tuple[ExplicitRock, ...] = field(default=())


# ---------------------------------------------------------------- validation
class _Reader:
    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, msg: str, hint: str | None = None) -> UserError:
        return UserError(f"{self.path}: key '{key}': {msg}", hint=hint)

    def check_keys(self, table: dict[str, Any], allowed: tuple[str, ...], where: str) -> None:
        for k in table:
            if k not in allowed:
                close = difflib.get_close_matches(k, allowed, n=1)
                hint = f"did you mean '{close[0]}'?" if close else f"known keys here: {', '.join(allowed)}"
                raise self.fail(f"{where}{k}", "unknown key", hint=hint)

    def table(self, parent: dict[str, Any], key: str, where: str) -> dict[str, Any]:
        v = parent.get(key, {})
        if not isinstance(v, dict):
            raise self.fail(f"{where}{key}", f"must be a table ([{where}{key}]), got {type(v).__name__}")
        return v

    def table_array(self, parent: dict[str, Any], key: str, allowed: tuple[str, ...], required: tuple[str, ...],
                    what: str, entry: str, hint: str | None = None):
        """Each table of an array of tables ``[[key]]``, with its key prefix, after checking keys."""
        items = parent.get(key, [])
        if not isinstance(items, list):
            raise self.fail(key, f"must be an array of tables ({what})")
        for n, item in enumerate(items):
            where = f"{key}[{n}]."
            if not isinstance(item, dict):
                raise self.fail(f"{key}[{n}]", entry)
            self.check_keys(item, allowed, where)
            for req in required:
                if req not in item:
                    raise self.fail(f"{where}{req}", "missing", hint=hint)
            yield where, item

    def number(self, t: dict[str, Any], key: str, where: str, default: float, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, hi_open: bool = False) -> float:
        full = f"{where}{key}"
        if key not in t:
            return default
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(full, f"must be a number, got {v!r}")
        try:
            v = float(v)
        except OverflowError:  # an integer beyond any float (TOML integers have no size limit)
            digits = int(v.bit_length() * math.log10(2)) + 1
            raise self.fail(full, f"must be finite, got an integer of about {digits} digits") from None
        if not math.isfinite(v):
            raise self.fail(full, f"must be finite, got {v}")
        rng = ""
        if lo is not None and hi is not None:
            rng = f" (range {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'})"
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise self.fail(full, f"must be {'>' if lo_open else '>='} {lo:g}{rng}, got {v:g}")
        if hi is not None and (v > hi or (hi_open and v == hi)):
            raise self.fail(full, f"must be {'<' if hi_open else '<='} {hi:g}{rng}, got {v:g}")
        return v

    def integer(self, t: dict[str, Any], key: str, where: str, default: int, lo: int, hi: int) -> int:
        full = f"{where}{key}"
        if key not in t:
            return default
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(full, f"must be an integer, got {v!r}")
        if not lo <= v <= hi:
            raise self.fail(full, f"must be between {lo} and {hi}, got {v}")
        return v

    def string(self, t: dict[str, Any], key: str, where: str, default: str) -> str:
        if key not in t:
            return default
        v = t[key]
        if not isinstance(v, str):
            raise self.fail(f"{where}{key}", f"must be a string, got {v!r}")
        return v

    def boolean(self, t: dict[str, Any], key: str, where: str, default: bool) -> bool:
        if key not in t:
            return default
        v = t[key]
        if not isinstance(v, bool):
            raise self.fail(f"{where}{key}", f"must be true or false, got {v!r}")
        return v

    def material(self, name: Any, key: str) -> str:
        if not isinstance(name, str):
            raise self.fail(key, f"must be a material name (string), got {name!r}")
        if name not in ROCK_MATERIALS:
            close = difflib.get_close_matches(name, ROCK_MATERIALS, n=1)
            raise self.fail(key, f"unknown material '{name}'; known: {', '.join(ROCK_MATERIALS)}",
                            hint=f"did you mean '{close[0]}'?" if close else None)
        return name


TOP_KEYS = ("terrain", "site", "rocks", "soil", "keep_clear", "rock")
TERRAIN_KEYS = ("name", "description")
SITE_KEYS = ("width", "length", "resolution")
ROCKS_KEYS = ("model", "k", "d_min", "d_max", "random", "min_gap", "height_ratio_mean", "height_ratio_sd",
              "height_ratio_min", "height_ratio_max", "burial_min", "burial_max", "shape_points", "shape_jitter",
              "materials", "albedo_sd")
SOIL_KEYS = ("material", "albedo", "albedo_texture", "albedo_texture_wavelength", "dust_coating", "relief")
RELIEF_KEYS = ("wavelength", "rms")
KEEP_KEYS = ("lander_radius", "start_radius")
ROCK_KEYS = ("x", "y", "diameter", "height", "material", "burial")
MODELS = ("golombek_rapp", "none")


MAX_KEY_PARTS = 32  # dotted parts of one TOML key, at most (a terrain file's keys have three: project choice)
_KEY_PART = r"""(?:[A-Za-z0-9_-]+|"[^"\n]*"|'[^'\n]*')"""
# a key's first part (not preceded by a key character or a dot), then MAX_KEY_PARTS more after dots: a match
# starts only at a key's first part, so the search is linear in the file
_LONG_DOTTED_KEY = re.compile(rf"(?<![A-Za-z0-9_.\-\"']){_KEY_PART}(?:[ \t]*\.[ \t]*{_KEY_PART}){{{MAX_KEY_PARTS}}}")


def read_terrain_file(path: Path, *, budget: bool = True) -> TerrainSettings:
    """Parse and validate one terrain file; raises UserError naming the file and key on any problem.

    ``budget=False`` leaves out :func:`check_budget` (its rock count needs scipy.special, about 0.3 s to
    import): ``load_terrain`` checks the budget itself, and only when the terrain is not in the terrain
    cache - an entry there was generated, so it passed."""
    from rocky7.safe_io import MAX_TERRAIN_FILE_BYTES, UnsafeFile, read_bytes_capped

    try:  # a regular file, read under its byte cap (never a FIFO, a device or a huge file)
        raw = read_bytes_capped(path, MAX_TERRAIN_FILE_BYTES, "terrain")
    except UnsafeFile as err:
        raise UserError(f"{path}: {err.message}", hint=err.hint) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise UserError(f"{path}: not UTF-8 text (byte {err.start})") from None
    long_key = _LONG_DOTTED_KEY.search(text)
    if long_key is not None:  # tomllib's time grows with the square of a key's parts: 20,000 parts take 9 s
        line = text.count("\n", 0, long_key.start()) + 1
        raise UserError(f"{path}:{line}: a dotted key of more than {MAX_KEY_PARTS} parts",
                        hint="terrain keys have at most three parts (rocks.materials.basalt); "
                        "see terrains/README.md for the format")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise UserError(f"{path}: not valid TOML: {err}", hint="see terrains/README.md for the format") from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise UserError(f"{path}: not valid TOML: arrays or inline tables nested too deeply",
                        hint="see terrains/README.md for the format") from None
    r = _Reader(path)
    r.check_keys(doc, TOP_KEYS, "")
    d = TerrainSettings(name=safe_name(path.stem))

    t = r.table(doc, "terrain", "")
    r.check_keys(t, TERRAIN_KEYS, "terrain.")
    name = r.string(t, "name", "terrain.", d.name)
    why = name_problem(name)
    if why:
        raise r.fail("terrain.name", f"{why}; got {name[:80]!r}", hint="e.g. name = \"my_yard\"")
    description = r.string(t, "description", "terrain.", "")

    s = r.table(doc, "site", "")
    r.check_keys(s, SITE_KEYS, "site.")
    width = r.number(s, "width", "site.", d.width, lo=MIN_SITE, hi=1000.0)
    length = r.number(s, "length", "site.", d.length, lo=MIN_SITE, hi=1000.0)
    resolution = r.number(s, "resolution", "site.", d.resolution, lo=0.001,
                          hi=min(1.0, min(width, length) / MIN_CELLS_ACROSS))

    k = r.table(doc, "rocks", "")
    r.check_keys(k, ROCKS_KEYS, "rocks.")
    model = r.string(k, "model", "rocks.", d.model)
    if model not in MODELS:
        raise r.fail("rocks.model", f"unknown model '{model}'; known: {', '.join(MODELS)}")
    kk = r.number(k, "k", "rocks.", d.k, lo=MIN_K, hi=1.0, hi_open=True)
    d_min = r.number(k, "d_min", "rocks.", d.d_min, lo=MIN_ROCK, hi=10.0)
    d_max = r.number(k, "d_max", "rocks.", d.d_max, lo=MIN_ROCK, hi=10.0)
    if d_max <= d_min:
        raise r.fail("rocks.d_max", f"must be larger than rocks.d_min ({d_min:g} m), got {d_max:g}")
    random_rocks = r.boolean(k, "random", "rocks.", d.random_rocks) and model != "none"
    min_gap = r.number(k, "min_gap", "rocks.", d.min_gap, lo=0.0, hi=1.0)
    hr_mean = r.number(k, "height_ratio_mean", "rocks.", d.height_ratio_mean, lo=MIN_HEIGHT_RATIO, hi=2.0)
    hr_sd = r.number(k, "height_ratio_sd", "rocks.", d.height_ratio_sd, lo=0.0, hi=1.0)
    hr_min = r.number(k, "height_ratio_min", "rocks.", d.height_ratio_min, lo=MIN_HEIGHT_RATIO, hi=2.0)
    hr_max = r.number(k, "height_ratio_max", "rocks.", d.height_ratio_max, lo=MIN_HEIGHT_RATIO, hi=2.0)
    if not hr_min <= hr_mean <= hr_max:
        raise r.fail("rocks.height_ratio_mean", f"must lie between height_ratio_min ({hr_min:g}) and "
                     f"height_ratio_max ({hr_max:g}), got {hr_mean:g}")
    b_min = r.number(k, "burial_min", "rocks.", d.burial_min, lo=0.0, hi=0.9)
    b_max = r.number(k, "burial_max", "rocks.", d.burial_max, lo=0.0, hi=0.9)
    if b_max < b_min:
        raise r.fail("rocks.burial_max", f"must be >= rocks.burial_min ({b_min:g}), got {b_max:g}")
    points = r.integer(k, "shape_points", "rocks.", d.shape_points, 8, 200)
    jitter = r.number(k, "shape_jitter", "rocks.", d.shape_jitter, lo=0.0, hi=0.8)
    albedo_sd = r.number(k, "albedo_sd", "rocks.", d.rock_albedo_sd, lo=0.0, hi=1.0)
    materials = d.materials
    if "materials" in k:
        m = k["materials"]
        if not isinstance(m, dict) or not m:
            raise r.fail("rocks.materials", "must be a non-empty table of material = weight, e.g. {basalt = 0.9}")
        pairs = []
        for name_m, wgt in m.items():
            r.material(name_m, f"rocks.materials.{name_m}")
            pairs.append((name_m, r.number(m, name_m, "rocks.materials.", 0.0, lo=0.0, hi=MAX_MATERIAL_WEIGHT)))
        if sum(w for _, w in pairs) <= 0:
            raise r.fail("rocks.materials", "the weights must not all be zero")
        materials = tuple(pairs)

    so = r.table(doc, "soil", "")
    r.check_keys(so, SOIL_KEYS, "soil.")
    soil_material = r.string(so, "material", "soil.", d.soil_material)
    if soil_material not in SOIL_MATERIALS:
        close = difflib.get_close_matches(soil_material, SOIL_MATERIALS, n=1)
        raise r.fail("soil.material", f"unknown material {soil_material[:80]!r}; known: {', '.join(SOIL_MATERIALS)}",
                     hint=f"did you mean '{close[0]}'?" if close else None)
    soil_albedo = r.number(so, "albedo", "soil.", d.soil_albedo, lo=0.0, hi=1.0)
    texture = r.number(so, "albedo_texture", "soil.", d.albedo_texture, lo=0.0, hi=1.0)
    texture_wl = r.number(so, "albedo_texture_wavelength", "soil.", d.albedo_texture_wavelength, lo=MIN_ROCK,
                          hi=10.0)
    dust = r.number(so, "dust_coating", "soil.", d.dust_coating, lo=0.0, hi=1.0)
    relief: list[ReliefOctave] = []
    for where, octave in r.table_array({"soil.relief": so.get("relief", [])}, "soil.relief", RELIEF_KEYS, RELIEF_KEYS,
                                       "[[soil.relief]] with wavelength and rms",
                                       "must be a table with wavelength and rms"):
        relief.append(ReliefOctave(
            wavelength=r.number(octave, "wavelength", where, 1.0, lo=MIN_ROCK, hi=1000.0),
            rms=r.number(octave, "rms", where, 0.0, lo=0.0, hi=10.0),
        ))

    kc = r.table(doc, "keep_clear", "")
    r.check_keys(kc, KEEP_KEYS, "keep_clear.")
    lander_radius = r.number(kc, "lander_radius", "keep_clear.", d.lander_radius, lo=0.0, hi=MAX_KEEP_CLEAR)
    start_radius = r.number(kc, "start_radius", "keep_clear.", d.start_radius, lo=0.0, hi=MAX_KEEP_CLEAR)

    explicit: list[ExplicitRock] = []
    n_rock_tables = len(doc.get("rock", [])) if isinstance(doc.get("rock", []), list) else 0
    if n_rock_tables > MAX_EXPLICIT_ROCKS:
        raise r.fail("rock", f"{n_rock_tables:,} explicit rocks; at most {MAX_EXPLICIT_ROCKS:,}",
                     hint="a population that large is the rock model's job: [rocks] k, d_min, d_max")
    for where, rk in r.table_array(doc, "rock", ROCK_KEYS, ("x", "y", "diameter"),
                                   "[[rock]] with x, y, diameter, height, material", "must be a table",
                                   hint="an explicit rock needs x, y and diameter"):
        dia = r.number(rk, "diameter", where, 0.0, lo=MIN_ROCK, hi=10.0)
        x = r.number(rk, "x", where, 0.0, lo=0.0, hi=width)
        y = r.number(rk, "y", where, 0.0, lo=0.0, hi=length)
        if x - dia / 2 < 0 or x + dia / 2 > width or y - dia / 2 < 0 or y + dia / 2 > length:
            raise r.fail(f"{where}x", f"the rock (diameter {dia:g} m at {x:g}, {y:g}) does not fit inside the "
                         f"{width:g} x {length:g} m site")
        h = r.number(rk, "height", where, max(hr_mean * dia, MIN_ROCK), lo=MIN_ROCK, hi=10.0)
        mat = r.material(rk.get("material", materials[0][0]), f"{where}material")
        bur = r.number(rk, "burial", where, 0.5 * (b_min + b_max), lo=0.0, hi=0.9) if "burial" in rk else None
        explicit.append(ExplicitRock(x=x, y=y, diameter=dia, height=h, material=mat, burial=bur))
    pair = _first_overlap(explicit)
    if pair is not None:
        raise r.fail(f"rock[{pair[0]}]", f"overlaps rock[{pair[1]}]", hint="explicit rocks must not overlap")

    settings = TerrainSettings(
        name=name, description=description, source=str(path), width=width, length=length,
        resolution=resolution, model=model, k=kk, d_min=d_min, d_max=d_max, random_rocks=random_rocks,
        min_gap=min_gap, height_ratio_mean=hr_mean, height_ratio_sd=hr_sd, height_ratio_min=hr_min,
        height_ratio_max=hr_max, burial_min=b_min, burial_max=b_max, shape_points=points, shape_jitter=jitter,
        materials=materials, rock_albedo_sd=albedo_sd, soil_material=soil_material, soil_albedo=soil_albedo,
        albedo_texture=texture, albedo_texture_wavelength=texture_wl, dust_coating=dust, relief=tuple(relief),
        lander_radius=lander_radius, start_radius=start_radius, explicit_rocks=tuple(explicit),
    )
    if budget:
        check_budget(settings, width, length, resolution, path)
    return settings


def _first_overlap(rocks: list[ExplicitRock]) -> tuple[int, int] | None:
    """(a, b), b < a, of the overlapping pair of explicit rocks with the smallest a (then b), or None.
    Candidate pairs from a k-d tree (within the largest diameter), so thousands of rocks cost milliseconds."""
    if len(rocks) < 2:
        return None
    import numpy as np
    from scipy.spatial import cKDTree

    xy = np.array([[rk.x, rk.y] for rk in rocks], dtype=float)
    rad = np.array([rk.diameter / 2 for rk in rocks], dtype=float)
    pairs = cKDTree(xy).query_pairs(2.0 * float(rad.max()), output_type="ndarray")
    if not len(pairs):
        return None
    i, j = pairs[:, 0], pairs[:, 1]
    hit = np.hypot(*(xy[i] - xy[j]).T) < rad[i] + rad[j]
    if not hit.any():
        return None
    a, b = np.maximum(i, j)[hit], np.minimum(i, j)[hit]
    k = np.lexsort((b, a))[0]
    return int(a[k]), int(b[k])


def _lattice_cells(width: float, length: float, wavelength: float) -> int:
    """Cells of the noise lattice ``_smooth_noise`` (rocky7/world/terrain.py) makes for a wavelength."""
    s = wavelength / 4.0
    return (math.ceil(width / s) + 6) * (math.ceil(length / s) + 6)


def expected_rocks(st: TerrainSettings, width: float, length: float) -> float:
    """Rocks a terrain will hold at most on average: the model's mean count over the whole site
    (the generator draws over the site less the keep-clear discs) plus the explicit rocks."""
    n = float(len(st.explicit_rocks))
    if st.model == "golombek_rapp" and st.random_rocks:
        from rocky7.world.rocks import RockModel

        n += RockModel(st.k, st.d_min, st.d_max).density * width * length
    return n


def check_budget(st: TerrainSettings, width: float, length: float, resolution: float, path: Path | str,
                 resolution_key: str = "site.resolution") -> None:
    """Refuse a terrain whose generation would pass the stated bounds (MAX_CELLS, MAX_ROCKS; their
    shares add up: cells / MAX_CELLS + rocks / MAX_ROCKS <= 1), naming the key to change and its range."""
    def fail(key: str, msg: str, hint: str) -> UserError:
        return UserError(f"{path}: key '{key}': {msg}", hint=hint)

    site = f"{width:g} x {length:g} m site"
    nx = max(int(round(width / resolution)), 2)
    ny = max(int(round(length / resolution)), 2)
    cells = nx * ny
    rocks = expected_rocks(st, width, length) * max(1.0, st.shape_points / ROCK_POINTS_UNIT)
    if not math.isfinite(rocks):  # the model's N(>=D) overflowed
        raise fail("rocks.k", f"the rock model gives no finite rock count for k = {st.k:g}, d_min = {st.d_min:g} m",
                   hint="use the model within its range: k 0.01-0.5, d_min of centimetres")
    cell_share, rock_share = cells / MAX_CELLS, rocks / MAX_ROCKS
    if cell_share + rock_share <= 1.0:
        for key, wl in [(f"soil.relief[{n}].wavelength", o.wavelength) for n, o in enumerate(st.relief) if o.rms > 0] + \
                ([("soil.albedo_texture_wavelength", st.albedo_texture_wavelength)] if st.albedo_texture > 0 else []):
            if _lattice_cells(width, length, wl) > MAX_LATTICE:
                lo = 4.0 * math.sqrt(width * length / MAX_LATTICE) * 1.01
                raise fail(key, f"must be >= {lo:.3g} m on the {site}, got {wl:g}",
                           hint=f"its noise lattice (a quarter wavelength apart) would pass {MAX_LATTICE:,} points")
        return
    budget = (f"a terrain may use cells / {MAX_CELLS:,} + rocks / {MAX_ROCKS:,} <= 1 "
              f"(about 30 s and 2 GB; terrains/README.md, Limits)")
    if cell_share >= rock_share:
        room = max(1.0 - rock_share, 1e-9) * MAX_CELLS
        lo = math.sqrt(width * length / room) * 1.001
        raise fail(resolution_key, f"a {resolution:g} m grid on the {site} is {cells:,} cells; "
                   f"it must be >= {lo:.3g} m here", hint=budget + "; or make the site smaller")
    room = max(1.0 - cell_share, 0.0) * MAX_ROCKS
    raise fail("rocks.d_min", f"the rock model would put about {rocks:,.0f} rocks (shape points counted) on the "
               f"{site}; this grid leaves room for {room:,.0f}", hint=budget + "; raise rocks.d_min, lower rocks.k, "
               "or use a coarser grid or a smaller site")


def check_positions(st: TerrainSettings, path: Path | str, lander: tuple[float, float],
                    start: tuple[float, float]) -> None:
    """An explicit rock on the lander or the rover start (its disc reaching into their keep-clear
    discs, or covering the point itself when the radius is 0) is an error naming the rock."""
    for n, rk in enumerate(st.explicit_rocks):
        for what, (px, py), radius, key in (("lander", lander, st.lander_radius, "keep_clear.lander_radius"),
                                            ("rover start", start, st.start_radius, "keep_clear.start_radius")):
            gap = math.hypot(rk.x - px, rk.y - py) - rk.diameter / 2 - radius
            if gap < -1e-9:  # a rock whose rim just touches the disc is clear (rounding of the decimal inputs)
                raise UserError(f"{path}: key 'rock[{n}]': the rock (diameter {rk.diameter:g} m at {rk.x:g}, "
                                f"{rk.y:g}) lies on the {what} at ({px:g}, {py:g}) m ({key} {radius:g} m)",
                                hint=f"move the rock at least {max(-gap, 0.001):.3g} m further away, or the {what}")
