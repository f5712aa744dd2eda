"""The spectral library: real laboratory reflectance spectra resampled to Rocky 7's spectrometer.

Rocky 7 carries an Ocean Optics S1000 point spectrometer, 360-850 nm (Table 3;
section 5 says "sensitive from 350 to 800 nm" -- the code follows Table 3).
The paper matched measured spectra "from a set of geologically interesting
rock types" against a library (section 5, Fig. 11); this module is that library.

Two stages, kept apart on purpose:

* **build** (``python -m rocky7.science.library build [--source DIR] [--out DIR]``)
  reads the raw files in ``../shared/data/spectra`` (RELAB ``c1bf01.tab`` and the
  USGS splib07 rows in ``rf77_splib07_1nm.npz``), resamples every spectrum onto
  the instrument grid and writes ``rocky7/data/spectra/library.npz`` plus
  ``SOURCES.md`` (provenance copied from the shared folder's SOURCES.md).
* **load** (:func:`load_library`) reads only the shipped ``library.npz``; the
  simulator never needs the raw data.

Instrument grid (project choice, documented): 360-850 nm in 5 nm steps, 99 bands,
each band a Gaussian spectral response of 10 nm FWHM.  An S1000 has a
1024-pixel linear CCD over roughly 350-1000 nm (~0.6 nm per pixel) but its
optical resolution with a ~100-200 um fibre/slit is of order 10 nm FWHM; the
RELAB basalt is only sampled every 10 nm, so finer bands would invent detail.
5 nm sampling is Nyquist for a 10 nm FWHM response.

Library keys (the terrain engineer uses them as rock material names):
``basalt`` (RELAB c1bf01), ``calcite``, ``dolomite``, ``siderite``,
``chalcedony``, ``chlorite``, ``antigorite``, ``chrysotile``, ``illite``
(USGS splib07 rows, see :data:`SPLIB_ROWS`) and ``soil``, a **synthetic project
stand-in** (there is no Mars soil spectrum in the data; see :func:`synthetic_soil`).
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from rocky7.constants import SPECTROMETER_MAX_WAVELENGTH, SPECTROMETER_MIN_WAVELENGTH
from rocky7.errors import UserError

# --- instrument grid (project choice, see module docstring) -------------------------------
BAND_STEP_NM = 5.0  # [nm] sampling step of the instrument grid (project choice: Nyquist for 10 nm FWHM)
BAND_FWHM_NM = 10.0  # [nm] Gaussian spectral response of one band (project choice, S1000-like resolution)
GRID_MIN_NM = SPECTROMETER_MIN_WAVELENGTH * 1e9  # [nm] Table 3
GRID_MAX_NM = SPECTROMETER_MAX_WAVELENGTH * 1e9  # [nm] Table 3


def instrument_grid() -> np.ndarray:
    """Band centres, shape (99,) float [nm], 360..850 nm in 5 nm steps."""
    n = int(round((GRID_MAX_NM - GRID_MIN_NM) / BAND_STEP_NM)) + 1
    return GRID_MIN_NM + BAND_STEP_NM * np.arange(n, dtype=float)


# splib07 record names in rf77_splib07_1nm.npz (the rows SOURCES.md names as complete over 350-850 nm;
# chalcedony lacks 350-353 nm, which is outside the 360-850 nm instrument range).
SPLIB_ROWS: dict[str, str] = {
    "calcite": "Calcite_WS272_BECKa_AREF",
    "dolomite": "Dolomite_HS102.3B_BECKb_AREF",
    "siderite": "Siderite_HS271.3B_BECKa_AREF",
    "chalcedony": "Chalcedony_CU91-6A_BECKa_AREF",
    "chlorite": "Chlorite_SMR-13.a_104-150um_BECKa_AREF",
    "antigorite": "Antigorite_NMNH96917.a_gt250_BECKb_AREF",
    "chrysotile": "Chrysotile_HS323.1B_BECKa_AREF",
    "illite": "Illite_IMt-1.b_lt2um_BECKa_AREF",
}
RELAB_FILE = "c1bf01.tab"
SPLIB_FILE = "rf77_splib07_1nm.npz"
MATERIALS: tuple[str, ...] = ("basalt", *SPLIB_ROWS, "soil")

# --- synthetic soil (project stand-in, see synthetic_soil) --------------------------------
SOIL_MIX = {"basalt": 0.6, "illite": 0.2, "chlorite": 0.2}  # linear mixing weights (project choice)
SOIL_FERRIC_EDGE_NM = 530.0  # [nm] centre of the imitated Fe3+ absorption edge (project choice)
SOIL_FERRIC_WIDTH_NM = 45.0  # [nm] logistic width of that edge (project choice)
SOIL_BLUE_FACTOR = 0.30  # darkening factor far below the edge (project choice)
SOIL_DARKENING = 0.85  # overall darkening (fine-grained dust over dark basalt, project choice)

DEFAULT_SOURCE = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "spectra"
PACKAGE_DIR = Path(__file__).resolve().parents[1] / "data" / "spectra"
LIBRARY_FILE = "library.npz"


@dataclass(frozen=True)
class SpectralLibrary:
    """Reflectance spectra on the instrument grid.

    wavelengths : (n_bands,) float [nm]
    reflectance : (n_materials, n_bands) float [0..1], row i is ``names[i]``
    """

    names: tuple[str, ...]
    wavelengths: np.ndarray
    reflectance: np.ndarray
    provenance: tuple[str, ...]  # one line per material: where its row came from

    def __post_init__(self) -> None:
        if self.reflectance.shape != (len(self.names), self.wavelengths.size):
            raise ValueError(f"library shape {self.reflectance.shape} does not match "
                             f"{len(self.names)} names x {self.wavelengths.size} bands")

    def spectrum(self, name: str) -> np.ndarray:
        """Reflectance (n_bands,) of material ``name``; a clear error for an unknown name."""
        try:
            return self.reflectance[self.names.index(name)]
        except ValueError:
            import difflib

            close = difflib.get_close_matches(name, self.names, n=1)
            raise UserError(f"unknown spectral material {name!r}; the library has: {', '.join(self.names)}",
                            hint=f"did you mean {close[0]!r}?" if close else None) from None

    def index(self, name: str) -> int:
        self.spectrum(name)
        return self.names.index(name)


# ----------------------------------------------------------------------------------------------
# resampling
# ----------------------------------------------------------------------------------------------
def resample(wl_nm: np.ndarray, refl: np.ndarray, grid_nm: np.ndarray, fwhm_nm: float = BAND_FWHM_NM) -> np.ndarray:
    """Band-average a spectrum with Gaussian band responses.

    wl_nm : (n,) float [nm], increasing; refl : (..., n) float, NaN where not measured.
    The spectrum is first linearly interpolated onto a 1 nm grid covering each band's +-3 sigma
    (only between measured samples), then each band is the response-weighted mean over the
    measured part of its kernel (the kernel is renormalised where it runs off the data, e.g.
    below 350 nm).  Returns (..., len(grid_nm)).
    """
    sigma = fwhm_nm / (2.0 * np.sqrt(2.0 * np.log(2.0)))
    fine = np.arange(np.floor(grid_nm[0] - 3 * sigma), np.ceil(grid_nm[-1] + 3 * sigma) + 1.0, 1.0)
    refl = np.atleast_2d(np.asarray(refl, dtype=float))
    out = np.empty((refl.shape[0], grid_nm.size))
    w = np.exp(-0.5 * ((fine[None, :] - grid_nm[:, None]) / sigma) ** 2)  # (bands, fine)
    w[np.abs(fine[None, :] - grid_nm[:, None]) > 3 * sigma] = 0.0
    for i, row in enumerate(refl):  # a handful of library rows, not a hot path
        ok = np.isfinite(row)
        val = np.interp(fine, wl_nm[ok], row[ok], left=np.nan, right=np.nan)
        have = np.isfinite(val)
        wi = w * have[None, :]
        out[i] = (wi @ np.where(have, val, 0.0)) / wi.sum(axis=1)
    return out.reshape(np.asarray(refl).shape[:-1] + (grid_nm.size,)) if out.shape[0] > 1 else out[0]


def synthetic_soil(basalt: np.ndarray, illite: np.ndarray, chlorite: np.ndarray, grid_nm: np.ndarray) -> np.ndarray:
    """The project's stand-in for Mars soil (NOT a measured spectrum).

    No Mars soil, palagonite, hematite or goethite spectrum is in the data, so soil is
    derived honestly from what exists: a linear mixture 0.6 basalt + 0.2 illite +
    0.2 chlorite (weathered basaltic material with clay minerals), multiplied by a
    smooth logistic "ferric edge" that darkens the blue (factor 0.30 far below 530 nm,
    rising to 1 above ~650 nm) to imitate the Fe3+ charge-transfer absorption that makes
    Mars soil red, and darkened overall by 0.85.  The result is dark and red
    (~0.05 at 400 nm, ~0.23 at 750 nm), the general shape of Mars bright soil,
    but it carries no real ferric band structure.  All constants are SOIL_* above.
    """
    mix = SOIL_MIX["basalt"] * basalt + SOIL_MIX["illite"] * illite + SOIL_MIX["chlorite"] * chlorite
    edge = 1.0 / (1.0 + np.exp(-(grid_nm - SOIL_FERRIC_EDGE_NM) / SOIL_FERRIC_WIDTH_NM))
    ferric = SOIL_BLUE_FACTOR + (1.0 - SOIL_BLUE_FACTOR) * edge
    return SOIL_DARKENING * mix * ferric


# ----------------------------------------------------------------------------------------------
# build (from the shared raw data) and load (the shipped file)
# ----------------------------------------------------------------------------------------------
def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def build_library(source: Path = DEFAULT_SOURCE) -> SpectralLibrary:
    """Read the raw RELAB / USGS files in ``source`` and return the resampled library."""
    source = Path(source)
    relab, splib = source / RELAB_FILE, source / SPLIB_FILE
    for f in (relab, splib):
        if not f.is_file():
            raise UserError(f"spectral source file {f} not found",
                            hint="pass --source DIR, the folder holding c1bf01.tab and rf77_splib07_1nm.npz")
    grid = instrument_grid()
    wl_b, r_b = np.loadtxt(relab, unpack=True)
    rows: dict[str, np.ndarray] = {"basalt": resample(wl_b, r_b, grid)}
    prov = {"basalt": f"RELAB c1bf01 (Terrestrial Sample, Igneous, Basaltic), {RELAB_FILE} sha256 {_sha256(relab)[:16]}"}
    with np.load(splib) as z:
        wl = z["grid"] * 1000.0  # [um] -> [nm]
        labels = [str(s) for s in z["label"]]
        spectra = z["spectra"]
    for key, label in SPLIB_ROWS.items():
        if label not in labels:
            raise UserError(f"{splib}: splib07 record {label!r} (library key {key!r}) not found")
        row = spectra[labels.index(label)]
        inside = (wl >= grid[0]) & (wl <= grid[-1])
        if not np.isfinite(row[inside]).all():
            raise UserError(f"{splib}: record {label!r} does not cover {grid[0]:.0f}-{grid[-1]:.0f} nm")
        rows[key] = resample(wl, row, grid)
        prov[key] = f"USGS splib07a {label} (first row of that name in {SPLIB_FILE}, sha256 {_sha256(splib)[:16]})"
    rows["soil"] = synthetic_soil(rows["basalt"], rows["illite"], rows["chlorite"], grid)
    prov["soil"] = ("SYNTHETIC project stand-in, not a measurement: 0.85 * (0.6 basalt + 0.2 illite + 0.2 chlorite)"
                    " * ferric-edge factor (0.30 -> 1, logistic at 530 nm, width 45 nm)")
    names = MATERIALS
    refl = np.round(np.vstack([rows[n] for n in names]), 6)  # 6 decimals: stable across platforms
    return SpectralLibrary(names=names, wavelengths=grid, reflectance=refl, provenance=tuple(prov[n] for n in names))


def save_library(lib: SpectralLibrary, out_dir: Path, source: Path = DEFAULT_SOURCE) -> list[Path]:
    """Write ``library.npz`` and ``SOURCES.md`` into ``out_dir``; returns the paths written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    npz = out_dir / LIBRARY_FILE
    np.savez(npz, names=np.array(lib.names), wavelengths_nm=lib.wavelengths, reflectance=lib.reflectance,
             provenance=np.array(lib.provenance), band_fwhm_nm=np.array(BAND_FWHM_NM))
    md = out_dir / "SOURCES.md"
    shared_md = Path(source) / "SOURCES.md"
    shared_text = shared_md.read_text() if shared_md.is_file() else "(shared SOURCES.md not found at build time)\n"
    lines = [
        "# Rocky 7 spectral library — sources",
        "",
        "`library.npz` is DERIVED data, written by `python -m rocky7.science.library build`",
        "from the raw files listed below (kept outside the repository in `../shared/data/spectra/`).",
        "Do not edit it by hand; rebuild it.  The test `tests/test_science_library.py` rebuilds it",
        "from the shared data (when present) and checks it equals the shipped file.",
        "",
        f"Instrument grid: {lib.wavelengths[0]:.0f}–{lib.wavelengths[-1]:.0f} nm, {BAND_STEP_NM:g} nm steps "
        f"({lib.wavelengths.size} bands), each band a Gaussian response of {BAND_FWHM_NM:g} nm FWHM "
        "(Ocean Optics S1000-like, Table 3 range; project choice). Reflectance rounded to 6 decimals.",
        "",
        "Keys of `library.npz`: `names` (materials), `wavelengths_nm` (bands), `reflectance` (materials × bands),",
        "`provenance` (one line per material), `band_fwhm_nm`.",
        "",
        "| key | origin |",
        "| --- | --- |",
        *[f"| `{n}` | {p} |" for n, p in zip(lib.names, lib.provenance)],
        "",
        "## `soil` is synthetic",
        "",
        "There is **no Mars soil spectrum** (nor palagonite, hematite, goethite or JSC Mars-1) in the",
        "available data. `soil` is a clearly labelled project stand-in: a linear mixture",
        "0.6 basalt (RELAB c1bf01) + 0.2 illite + 0.2 chlorite (splib07), multiplied by a smooth",
        "logistic factor rising from 0.30 (blue) to 1.0 (red) around 530 nm that imitates the ferric",
        "(Fe³⁺) absorption edge which makes Mars soil red, and darkened by 0.85 overall.",
        "It has the general dark-red shape of Mars bright soil but no real ferric band structure;",
        "results that depend on the soil spectrum's detail must not be read as Mars science.",
        "",
        "## Licences and citations",
        "",
        "- RELAB Spectral Library Bundle (PDS Geosciences Node), doi:10.17189/1519032.",
        "- USGS Spectral Library Version 7, Kokaly et al. 2017, USGS Data Series 1035,",
        "  doi:10.5066/F7RR1WDJ (public domain); values as resampled to 1 nm by the `cramm` package (MIT).",
        "",
        "## Provenance of the raw files (copied from `../shared/data/spectra/SOURCES.md`)",
        "",
        *["> " + line if line else ">" for line in shared_text.rstrip("\n").split("\n")],
        "",
    ]
    md.write_text("\n".join(lines))
    return [npz, md]


def load_library(path: Path | None = None) -> SpectralLibrary:
    """Load the shipped library (``rocky7/data/spectra/library.npz``) or the file at ``path``."""
    if path is None:
        ref = resources.files("rocky7").joinpath("data", "spectra", LIBRARY_FILE)
        with resources.as_file(ref) as p:
            return load_library(Path(p))
    path = Path(path)
    if not path.is_file():
        raise UserError(f"spectral library {path} not found",
                        hint="rebuild it with: python -m rocky7.science.library build")
    try:
        with np.load(path) as z:
            return SpectralLibrary(names=tuple(str(s) for s in z["names"]),
                                   wavelengths=np.asarray(z["wavelengths_nm"], dtype=float),
                                   reflectance=np.asarray(z["reflectance"], dtype=float),
                                   provenance=tuple(str(s) for s in z["provenance"]))
    except (KeyError, ValueError, OSError) as err:
        raise UserError(f"spectral library {path} is unreadable: {err}",
                        hint="rebuild it with: python -m rocky7.science.library build") from None


def camera_albedo(lib: SpectralLibrary, band_nm: tuple[float, float] = (400.0, 700.0)) -> dict[str, float]:
    """Band-averaged reflectance per material over ``band_nm`` (the black-and-white cameras' visible band,
    project choice): the one number a grey-scale renderer needs, from the same library."""
    m = (lib.wavelengths >= band_nm[0]) & (lib.wavelengths <= band_nm[1])
    return {n: float(np.round(lib.reflectance[i, m].mean(), 4)) for i, n in enumerate(lib.names)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rocky7.science.library",
        description="Build the shipped spectral library from the raw RELAB / USGS files.",
        epilog="example:\n  python -m rocky7.science.library build --source ../shared/data/spectra",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="resample the raw spectra and write library.npz + SOURCES.md")
    b.add_argument("--source", type=Path, default=DEFAULT_SOURCE, help=f"raw data folder (default {DEFAULT_SOURCE})")
    b.add_argument("--out", type=Path, default=PACKAGE_DIR, help=f"output folder (default {PACKAGE_DIR})")
    args = parser.parse_args(argv)
    try:
        lib = build_library(args.source)
        for p in save_library(lib, args.out, args.source):
            print(f"wrote {p}")
    except UserError as err:
        print(f"rocky7: error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
