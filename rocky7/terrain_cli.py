"""``rocky7 terrain``: generate a terrain, draw its rock map and relief, write its rock table.

Nothing heavy is imported at module level (``rocky7 check`` must start fast):
numpy, trimesh and matplotlib are imported inside :func:`run`.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from rocky7.errors import UserError

EXAMPLES = """\
examples:
  rocky7 terrain mars_nominal                 seed 0, files in reports/terrain/mars_nominal-seed0/
  rocky7 terrain vl2 --seed 7 -o /tmp/vl2     rockiest type, seed 7
  rocky7 terrain my_yard.toml --resolution 0.01
  rocky7 terrain vl1 --lander 5 3 --start 5 4

writes rockmap.png (rocks by size bin on a 1 m grid, like the paper's Fig. 12),
relief.png (shaded relief with a colour bar) and rocks.csv (one row per rock),
and prints, per size bin, the rocks generated beside the count the model predicts.
Terrain names are the files in the repository's terrains/ folder ($ROCKY7_TERRAINS overrides it).
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "terrain",
        help="generate a terrain type with a seed: rock map, relief map, rock table",
        description="Generate a MarsYard terrain (a name from terrains/ or a terrain file's path) with a seed, "
        "draw it and compare its rock counts with the rock population model.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("terrain", metavar="NAME|PATH", help="terrain name (mars_nominal, vl1, vl2, flat, ...) or file")
    p.add_argument("--seed", default="0", metavar="N", help="random seed, a non-negative integer (default 0)")
    p.add_argument("--resolution", default=None, metavar="R",
                   help="grid cell size in metres (default: the terrain file's, 0.02 in the shipped files)")
    p.add_argument("--lander", nargs=2, default=None, metavar=("X", "Y"),
                   help="lander centre in metres (default 7.5 1.5, as in the mission language)")
    p.add_argument("--start", nargs=2, default=None, metavar=("X", "Y"),
                   help="rover start in metres (default 7.5 2.5)")
    p.add_argument("-o", "--out", default=None, metavar="DIR",
                   help="output folder (default reports/terrain/NAME-seedN)")
    p.set_defaults(func=run)


def _float(text: str, flag: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UserError(f"{flag}: expected a number, got '{text}'") from None
    if not math.isfinite(v):
        raise UserError(f"{flag}: expected a finite number, got '{text}'")
    return v


def bin_table(terrain) -> list[dict[str, float | str]]:  # noqa: ANN001 (Terrain, imported lazily)
    """Per size bin: random rocks generated, the model's expected count over the free area, its
    Poisson 95 % interval, and explicit rocks.  Bins outside [d_min, d_max] are clipped."""
    import numpy as np
    from scipy.stats import poisson

    from rocky7.draw.terrain_maps import bin_label, size_bins

    st = terrain.settings
    d = terrain.rock_diameter
    explicit = np.array([r.explicit for r in terrain.rocks], dtype=bool).reshape(d.shape)
    rows: list[dict[str, float | str]] = []
    d_top = st.d_max if terrain.model is not None else (float(d.max()) if d.size else C_MAX)
    bins = size_bins(max(d_top, C_MAX))
    for n, (lo, hi) in enumerate(bins):
        last = n == len(bins) - 1
        sel = (d >= lo) & ((d < hi) if not last else np.ones_like(d, dtype=bool))
        if terrain.model is not None and st.random_rocks:
            a, b = max(lo, st.d_min), min(hi, st.d_max)
            mu = float(terrain.model.number_between(a, b)) * terrain.free_area() if b > a else 0.0
        else:
            mu = 0.0
        lo95, hi95 = (poisson.interval(0.95, mu) if mu > 0 else (0.0, 0.0))
        rows.append({"bin": bin_label(lo, hi), "lo_m": lo, "hi_m": hi,
                     "generated": int((sel & ~explicit).sum()), "model": mu,
                     "model_lo95": float(lo95), "model_hi95": float(hi95), "explicit": int((sel & explicit).sum())})
    return rows


C_MAX = 0.60  # [m] top of the paper's largest size bin (Fig. 12)


def write_rock_csv(terrain, path: Path) -> None:  # noqa: ANN001
    """One row per rock: id, x_m, y_m, diameter_m, height_m, material, explicit, size_bin."""
    import csv

    from rocky7.draw.terrain_maps import bin_label, size_bins

    bins = size_bins(max(float(terrain.rock_diameter.max()) if terrain.rocks else 0.0, C_MAX))
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["id", "x_m", "y_m", "diameter_m", "height_m", "material", "explicit", "size_bin"])
        for r in terrain.rocks:
            label = next((bin_label(lo, hi) for n, (lo, hi) in enumerate(bins)
                          if lo <= r.diameter and (r.diameter < hi or n == len(bins) - 1)), "")
            w.writerow([r.id, f"{r.x:.4f}", f"{r.y:.4f}", f"{r.diameter:.4f}", f"{r.height:.4f}", r.material,
                        int(r.explicit), label])


def run(args: argparse.Namespace) -> int:
    from rocky7.cli_args import parse_seed

    seed = parse_seed(args.seed, "--seed")
    resolution = _float(args.resolution, "--resolution") if args.resolution is not None else None
    if resolution is not None and not 0.001 <= resolution <= 1.0:
        raise UserError(f"--resolution: expected a cell size between 0.001 and 1 m, got {resolution:g}")
    kw = {}
    if args.lander is not None:
        kw["lander"] = (_float(args.lander[0], "--lander"), _float(args.lander[1], "--lander"))
    if args.start is not None:
        kw["start"] = (_float(args.start[0], "--start"), _float(args.start[1], "--start"))

    from rocky7.safe_io import MAX_TERRAIN_FILE_BYTES, read_input
    from rocky7.world.terrain_file import resolve_terrain

    read_input(resolve_terrain(args.terrain), MAX_TERRAIN_FILE_BYTES, "terrain")  # no device, FIFO or giant file

    from rocky7.draw.terrain_maps import draw_relief, draw_rock_map
    from rocky7.world.terrain import DEFAULT_LANDER, DEFAULT_START, load_terrain
    from rocky7.world.terrain_file import read_terrain_file, resolve_terrain, safe_name

    st = read_terrain_file(resolve_terrain(args.terrain))
    for what, flag, default in (("lander", "--lander", DEFAULT_LANDER), ("start", "--start", DEFAULT_START)):
        if what not in kw and not (0 <= default[0] <= st.width and 0 <= default[1] <= st.length):
            raise UserError(f"{st.source}: the default {what} ({default[0]:g}, {default[1]:g}) m lies outside its "
                            f"{st.width:g} x {st.length:g} m site", hint=f"give {flag} X Y inside the site")
    terrain = load_terrain(args.terrain, seed, resolution=resolution, **kw)
    out = Path(args.out) if args.out else Path("reports") / "terrain" / f"{safe_name(terrain.name)}-seed{seed}"
    from rocky7.cli_args import check_output_folder

    check_output_folder(out, "-o")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"-o {out}: cannot create the output folder: {err.strerror or err}") from None
    if not out.is_dir():
        raise UserError(f"-o {out}: not a folder")
    try:
        draw_rock_map(terrain, out / "rockmap.png")
        draw_relief(terrain, out / "relief.png")
        write_rock_csv(terrain, out / "rocks.csv")
    except OSError as err:
        raise UserError(f"{out}: cannot write: {err.strerror or err}") from None

    st = terrain.settings
    print(f"terrain {terrain.name} (seed {seed}): {terrain.width:g} x {terrain.length:g} m, "
          f"{terrain.resolution * 100:g} cm grid, {len(terrain.rocks)} rocks")
    if terrain.model is not None and st.random_rocks:
        print(f"rock model: Golombek & Rapp (1997), k = {st.k:g}, q = {terrain.model.q:.3f} /m, "
              f"D = {st.d_min * 100:g}-{st.d_max * 100:g} cm, over {terrain.free_area():.1f} m^2 outside the "
              f"keep-clear zones")
    else:
        print("rock model: none (explicit rocks only)")
    rows = bin_table(terrain)
    print(f"{'size bin':>12}  {'generated':>9}  {'model':>8}  {'model 95% (Poisson)':>19}  {'explicit':>8}")
    for r in rows:
        print(f"{r['bin']:>12}  {r['generated']:>9d}  {r['model']:>8.1f}  "
              f"{int(r['model_lo95']):>9d}-{int(r['model_hi95']):<9d}  {r['explicit']:>8d}")
    tot_g = sum(int(r["generated"]) for r in rows)
    tot_m = sum(float(r["model"]) for r in rows)
    tot_e = sum(int(r["explicit"]) for r in rows)
    print(f"{'total':>12}  {tot_g:>9d}  {tot_m:>8.1f}  {'':>19}  {tot_e:>8d}")
    if terrain.stats.get("unplaced_random_rocks", 0):
        print(f"note: {int(terrain.stats['unplaced_random_rocks'])} drawn rocks found no free place and were left out")
    if terrain.model is not None and st.random_rocks and terrain.rocks and terrain.free_area() > 0:
        import numpy as np

        d = terrain.rock_diameter[[not r.explicit for r in terrain.rocks]]
        cover = float(np.sum(np.pi * d ** 2 / 4)) / terrain.free_area()
        print(f"rock cover (pi D^2/4 per rock): {cover * 100:.2f} % generated, "
              f"{float(terrain.model.area_between(st.d_min, st.d_max)) * 100:.2f} % model "
              f"(k = {st.k * 100:g} % over all sizes)")
    print(f"wrote {out / 'rockmap.png'}, {out / 'relief.png'}, {out / 'rocks.csv'}")
    sys.stdout.flush()
    return 0
