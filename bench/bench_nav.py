"""Navigation benchmark (issue 13): does Rocky 3 navigation reach goals that a wide corridor leads to?

For each terrain type and seed the benchmark, on the ground truth, and by itself (the rover never sees
any of it):

1. generates the terrain with the shipped missions' lander (7.5, 1.5) m and start (7.5, 2.5) m;
2. rasterises the rocks the vehicle cannot cross (``rocky7/obstacles.py``: taller than 16 cm) on a 5 cm
   grid and inflates them by half the vehicle's width plus ``MARGIN`` (24.5 + 10 cm): a cell left free is
   a place the vehicle centre can pass with at least 10 cm to spare on each side;
3. finds the shortest path from the start to every free cell (Dijkstra on the 16-connected grid, scipy),
   and draws a goal among the cells 4-9 m from the start (straight line) that the path reaches, that are
   at least ``GOAL_CLEAR`` from every obstacle (the goal's surroundings are clear) and at least 0.5 m
   inside the site;
4. writes a one-``goto`` mission (start facing the goal, Table 5's 25 cm tolerance) and runs it with
   ORACLE and with stereo perception.

It reports per terrain and perception: success rate with its 95 % Wilson interval, runs with a collision,
the ratio of the driven path to the grid's shortest path (successful runs), simulated time, and each
failure's category (``rocky7/failures.py``).  Runs go on ``--jobs`` processes (default 2).

    .venv/bin/python bench/bench_nav.py --seeds 100-129 --terrains mars_nominal,vl1,vl2 --perception oracle,stereo

Results and the exact commands: bench/RESULTS-nav.md.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rocky7.constants import VEHICLE_WIDTH  # noqa: E402

LANDER = (7.5, 1.5)  # [m] the shipped missions' lander and start (LANGUAGE.md defaults)
START = (7.5, 2.5)
CELL = 0.05  # [m] grid of the corridor search
MARGIN = 0.10  # [m] beyond half the vehicle's width: the corridor is at least 69 cm wide
GOAL_CLEAR = 0.75  # [m] no obstacle this near the goal (its surroundings are clear)
EDGE = 0.5  # [m] the goal at least this far inside the site
MIN_GOAL, MAX_GOAL = 4.0, 9.0  # [m] straight-line distance from the start
GOAL_STREAM = 1313  # the benchmark's own random stream for the goal, apart from the run's


@dataclass(frozen=True)
class Case:
    terrain: str
    seed: int
    goal: tuple[float, float]
    heading_deg: float
    grid_path: float  # [m] shortest path on the inflated grid
    straight: float  # [m] straight line start-goal


def _graph(free: np.ndarray, cell: float):
    """The 16-connected graph of the free cells (scipy sparse, symmetric), edge weights in metres.  A knight's
    move (1, 2) also needs the two cells it passes free."""
    from scipy.sparse import coo_matrix

    ny, nx = free.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    pad = np.zeros((ny + 4, nx + 4), bool)
    pad[2:-2, 2:-2] = free

    def at(dy: int, dx: int) -> np.ndarray:  # free[y + dy, x + dx] for every (y, x), False off the grid
        return pad[2 + dy:2 + dy + ny, 2 + dx:2 + dx + nx]

    knights = {(1, 2): ((0, 1), (1, 1)), (1, -2): ((0, -1), (1, -1)), (2, 1): ((1, 0), (1, 1)),
               (2, -1): ((1, 0), (1, -1))}
    rows, cols, w = [], [], []
    for dy, dx in [(0, 1), (1, 0), (1, 1), (1, -1), *knights]:
        ok = free & at(dy, dx)
        for py, px in knights.get((dy, dx), ()):
            ok = ok & at(py, px)
        ys, xs = np.nonzero(ok)
        rows.append(idx[ys, xs])
        cols.append(idx[ys + dy, xs + dx])
        w.append(np.full(len(ys), cell * math.hypot(dx, dy)))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    n = ny * nx
    return coo_matrix((np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                      shape=(n, n)).tocsr()


def make_case(terrain_name: str, seed: int) -> Case | None:
    """The benchmark's goal on this terrain and seed (module docstring), or None when no cell qualifies."""
    import cv2
    from scipy.sparse.csgraph import dijkstra

    from rocky7.obstacles import obstacles_from_rocks
    from rocky7.world.terrain import load_terrain

    T = load_terrain(terrain_name, seed, lander=LANDER, start=START)
    nx, ny = int(round(T.width / CELL)), int(round(T.length / CELL))
    occ = np.zeros((ny, nx), np.uint8)
    for ob in obstacles_from_rocks(T.rocks):
        cv2.fillConvexPoly(occ, np.rint(ob.outline / CELL - 0.5).astype(np.int32), 1)
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * CELL, (np.arange(ny) + 0.5) * CELL)
    clear = cv2.distanceTransform((1 - occ).astype(np.uint8), cv2.DIST_L2, 5) * CELL  # [m] to the nearest obstacle
    free = clear > VEHICLE_WIDTH / 2.0 + MARGIN
    s = (int(START[1] / CELL), int(START[0] / CELL))
    if not free[s]:
        return None
    dist = dijkstra(_graph(free, CELL), indices=s[0] * nx + s[1]).reshape(ny, nx)
    d0 = np.hypot(gx - START[0], gy - START[1])
    ok = (np.isfinite(dist) & free & (clear >= GOAL_CLEAR) & (d0 >= MIN_GOAL) & (d0 <= MAX_GOAL)
          & (gx >= EDGE) & (gx <= T.width - EDGE) & (gy >= EDGE) & (gy <= T.length - EDGE))
    cand = np.flatnonzero(ok.ravel())
    if not cand.size:
        return None
    rng = np.random.default_rng([seed, GOAL_STREAM])
    k = int(cand[rng.integers(cand.size)])
    g = (round(float(gx.ravel()[k]), 2), round(float(gy.ravel()[k]), 2))
    heading = math.degrees(math.atan2(g[1] - START[1], g[0] - START[0]))
    return Case(terrain_name, seed, g, round(heading, 1), float(dist.ravel()[k]), float(d0.ravel()[k]))


def mission_text(c: Case) -> str:
    return (f'mission "navigation benchmark: {c.terrain} seed {c.seed}"\n'
            f"terrain {c.terrain} seed {c.seed}\n"
            f"lander at ({LANDER[0]} m, {LANDER[1]} m)\n"
            f"start at ({START[0]} m, {START[1]} m) heading {c.heading_deg} deg\n"
            f"goto ({c.goal[0]} m, {c.goal[1]} m)\n")


def category_of(summary) -> str | None:
    """The run's failure category: the summary's own when it has one, else read from the reason."""
    cat = getattr(summary, "failure_category", None)
    if cat or summary.status == "success":
        return cat
    r = summary.failure_reason or ""
    if "collision" in r:
        return "nav.collision"
    if "high-centre" in r or "step" in r:
        return "nav.high_centre"
    if "budget" in r or "limit" in r:
        return "budget.time"
    if "no way to the goal" in r or "refused" in r or "dead-end" in r:
        return "nav.no_path"
    return "unclassified"


def run_case(args: tuple[Case, str, str]) -> dict:
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    c, perception, tmp = args
    folder = Path(tmp) / f"{c.terrain}-{c.seed}-{perception}"
    folder.mkdir(parents=True, exist_ok=True)
    m = folder / "nav.r7"
    m.write_text(mission_text(c), encoding="utf-8")
    s = run_mission(RunSpec(str(m), perception=perception, wall_time_limit=900.0), None)
    return dict(terrain=c.terrain, seed=c.seed, perception=perception, status=s.status, reason=s.failure_reason,
                category=category_of(s), collisions=s.collisions, distance=s.distance_m, sim_time=s.sim_time_s,
                grid_path=c.grid_path, straight=c.straight, wall=s.wall_time_s)


def parse_seeds(text: str) -> list[int]:
    """``--seeds`` as ``rocky7 batch`` reads it (N, A-B or a comma list); a clear message when malformed."""
    from rocky7.harness.batch import parse_seeds as batch_seeds

    try:
        return batch_seeds(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{err}; write seeds as N, A-B or a comma list such as 0-9,20") from None


def wilson(k: int, n: int) -> tuple[float, float]:
    from rocky7.harness.stats import wilson_interval

    return wilson_interval(k, n)


def table(rows: list[dict]) -> str:
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["terrain"], r["perception"])].append(r)
    out = ["| terrain | perception | goals | success | 95 % Wilson | runs with a collision | median path ratio "
           "| median sim time [s] | failures by category |",
           "|---|---|---|---|---|---|---|---|---|"]
    for (t, p), rr in sorted(groups.items()):
        n = len(rr)
        k = sum(r["status"] == "success" for r in rr)
        lo, hi = wilson(k, n)
        coll = sum(r["collisions"] > 0 for r in rr)
        ratios = [r["distance"] / r["grid_path"] for r in rr if r["status"] == "success" and r["grid_path"] > 0]
        med = f"{statistics.median(ratios):.2f}" if ratios else "-"
        tmed = statistics.median(r["sim_time"] for r in rr)
        cats = Counter(r["category"] for r in rr if r["status"] != "success")
        cat = ", ".join(f"{c} {v}" for c, v in cats.most_common()) or "-"
        out.append(f"| {t} | {p} | {n} | {k / n:.1%} | {lo:.1%}-{hi:.1%} | {coll} | {med} | {tmed:.0f} | {cat} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--terrains", default="mars_nominal,vl1,vl2")
    ap.add_argument("--seeds", type=parse_seeds, default="100-129", help="N, A-B or a comma list")
    ap.add_argument("--perception", default="oracle,stereo")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--failures", action="store_true", help="list every failed run with its reason")
    a = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    t0 = time.perf_counter()
    cases = []
    skipped = []
    for t in a.terrains.split(","):
        for s in a.seeds:
            c = make_case(t, s)
            (cases.append(c) if c is not None else skipped.append((t, s)))
    jobs = [(c, p) for p in a.perception.split(",") for c in cases]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        with ProcessPoolExecutor(max_workers=a.jobs) as pool:
            for r in pool.map(run_case, [(c, p, tmp) for c, p in jobs]):
                rows.append(r)
                print(f"{r['terrain']:>12} {r['seed']:4d} {r['perception']:6} {r['status']:7} "
                      f"{r['category'] or '':16} {r['distance']:5.1f} m / grid {r['grid_path']:4.1f} m "
                      f"collisions {r['collisions']} sim {r['sim_time']:.0f} s", flush=True)
    print()
    print(table(rows))
    if skipped:
        print(f"\nno qualifying goal (skipped): {skipped}")
    if a.failures:
        print()
        for r in rows:
            if r["status"] != "success":
                print(f"- {r['terrain']} seed {r['seed']} {r['perception']}: {r['category']}: {r['reason']}")
    print(f"\n{len(rows)} runs in {time.perf_counter() - t0:.0f} s wall on {a.jobs} processes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
