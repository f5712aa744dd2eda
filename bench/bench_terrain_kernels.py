"""Do the terrain's two compiled kernels still earn their place?  Each against the NumPy / scipy code it
replaced, side by side in one process, on the rocks of real terrains (issue 15).

    .venv/bin/python bench/bench_terrain_kernels.py [--repeats 7]

* the rasteriser (rocky7/world/raster.py) against its NumPy formulation (tests/test_terrain_kernels.py's
  ``_numpy_rasterise``, the code it replaced): ``rocks.rasterise_hulls`` on every rock of the terrain;
* the placement's overlap test (rocky7/world/overlap.py) against scipy's cKDTree queries
  (tests/test_terrain_kernels.py's ``_kdtree_overlapping``): the whole ``rocks.place_discs`` of the terrain,
  same draws (the two give the same placements: that test).
scipy.spatial is imported before either is timed (the rocks' hulls need it now in any case), and the
kernels are loaded from numba's cache first.  Calls alternate (kernel, reference, kernel, ...); medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402
import scipy.spatial  # noqa: E402, F401

import rocky7.world.overlap as O  # noqa: E402
from rocky7.world import rocks as R  # noqa: E402
from rocky7.world.terrain import load_terrain  # noqa: E402
from test_terrain_kernels import _kdtree_overlapping, _numpy_rasterise  # noqa: E402


def _placement(t, repeats: int) -> tuple[list[float], list[float], int]:
    """place_discs of terrain t's random rocks with each overlap test; the same draws each time."""
    st = t.settings
    ex = [r for r in t.rocks if r.explicit]
    ex_xy = np.array([[r.x, r.y] for r in ex]).reshape(-1, 2)
    ex_r = np.array([r.diameter / 2 for r in ex])
    rr = np.sort(np.array([r.diameter / 2 for r in t.rocks if not r.explicit]))[::-1]
    kern, ref = [], []
    real = O.overlapping
    for _ in range(repeats):
        for fn, into in ((real, kern), (_kdtree_overlapping, ref)):
            O.overlapping = fn
            rng = np.random.default_rng(0)
            t0 = time.perf_counter()
            R.place_discs(rng, rr, t.width, t.length, ex_xy, ex_r, [], gap=st.min_gap)
            into.append(time.perf_counter() - t0)
    O.overlapping = real
    return kern, ref, rr.size


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    os.environ["ROCKY7_TERRAIN_CACHE"] = "off"
    print(f"load average at start: {os.getloadavg()}")
    for name in ("mars_nominal", "vl2"):
        t = load_terrain(name, 0)
        hulls = t._hulls
        nx, ny = t._heights.shape[1], t._heights.shape[0]
        kern, ref = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            R.rasterise_hulls(hulls, t.resolution, nx, ny)
            kern.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            _numpy_rasterise(hulls, t.resolution, nx, ny)
            ref.append(time.perf_counter() - t0)
        k, r = statistics.median(kern), statistics.median(ref)
        print(f"{name} seed 0, {len(hulls)} rocks: rasterise kernel {1000 * k:.1f} ms, NumPy {1000 * r:.1f} ms "
              f"({r / k:.1f}x)")
        pk, pr, n = _placement(t, args.repeats)
        k, r = statistics.median(pk), statistics.median(pr)
        print(f"{name} seed 0, {n} random rocks: place_discs with the overlap kernel {1000 * k:.1f} ms, with "
              f"cKDTree queries {1000 * r:.1f} ms ({r / k:.1f}x)")
    print(f"load average at end: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
