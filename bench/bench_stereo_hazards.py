"""Stereo hazard error against ground truth as a function of range (issue 13): how far below the truth does
the pipeline put a rock's height, and how far from the true hazard cells does it put its hazard cells?

Views aimed at rocks 12-22 cm high (the ones near the 16 cm rule), the rock 0-1 m beyond the vehicle's front,
on the TUNING seeds only (0-9 by default).  For each view both the pipeline's elevation map and the truth's (the
renderer's true depth through the same elevation and hazard stages, ``harness.stereo_bench.ground_truth_view``)
give the rock's *relief*: the largest of the two heights the obstacle thresholds apply to
(``vision.hazards.relief``: step and height over the wheels' ground) over the cells within the rock's radius
plus one cell of its centre.  The height error is stereo relief - true relief; the position error is, for each
true hazard cell (the exact rule) of a rock the pipeline saw as a hazard (some hazard cell within 8 cm of the
rock), the distance to the nearest cell the pipeline called a hazard there (0 where it called that very cell).

    .venv/bin/python bench/bench_stereo_hazards.py --seeds 0-9

Results: bench/RESULTS-stereo.md ("Height and position error near the obstacle rule").
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rocky7.constants import OBSTACLE_HEIGHT, VEHICLE_LENGTH  # noqa: E402
from rocky7.harness.stereo_bench import ground_truth_view  # noqa: E402
from rocky7.rover.vision.hazards import hazard_map, relief  # noqa: E402
from rocky7.rover.vision.pipeline import StereoPipeline  # noqa: E402
from rocky7.world import camera as cam  # noqa: E402
from rocky7.world.terrain import load_terrain  # noqa: E402

BINS = ((0.30, 0.55), (0.55, 0.80), (0.80, 1.05), (1.05, 1.35))  # [m] rock centre ahead of the vehicle centre


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def _rock_relief(elev, cx: float, radius: float) -> float:
    step, belly = relief(elev)
    x, y = elev.grid.centres()
    near = np.hypot(x - cx, y) <= radius + elev.grid.cell
    q = np.fmax(step, belly)[near]
    q = q[np.isfinite(q)]
    return float(q.max()) if q.size else math.nan


def measure(terrains: list[str], seeds: list[int], views_per_seed: int) -> list[dict]:
    pipes = {e: StereoPipeline(e) for e in ("front", "rear")}
    rows = []
    for name in terrains:
        for seed in seeds:
            t = load_terrain(name, seed=seed)
            rng = np.random.default_rng([seed, 77])
            rocks = [r for r in t.rocks if 0.12 <= r.height <= 0.22 and 1 < r.x < t.width - 1
                     and 2 < r.y < t.length - 2]
            if not rocks:
                continue
            for i in range(views_per_seed):
                r = rocks[int(rng.integers(len(rocks)))]
                end = "front" if i % 2 == 0 else "rear"
                travel = rng.uniform(-math.pi, math.pi)
                dist = VEHICLE_LENGTH / 2 + r.diameter / 2 + rng.uniform(0.0, 1.0)
                x, y = r.x - math.cos(travel) * dist, r.y - math.sin(travel) * dist
                heading = travel if end == "front" else travel + math.pi
                wfr = cam.rover_pose_on_terrain(t, x, y, heading)
                p = pipes[end]
                c = cam.capture_stereo(t, wfr, end=end, rng=rng)
                res = p.process(c.left, c.right)
                if res.elevation is None:
                    continue
                gt = ground_truth_view(c, p)
                q_true = _rock_relief(gt.elevation, dist, r.diameter / 2)
                q_est = _rock_relief(res.elevation, dist, r.diameter / 2)
                # position: true hazard cells (exact rule) of this rock -> nearest stereo hazard cell
                xg, yg = p.config.grid.centres()
                mine = np.hypot(xg - dist, yg) <= r.diameter / 2 + 2 * p.config.grid.cell
                th = gt.hazards.hazard & mine
                est = res.hazards.hazard
                near = cv2.dilate(mine.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0  # 8 cm beyond
                pos = np.zeros(0)
                if th.any() and (est & near).any():  # the rock was seen as a hazard: how far off are its cells?
                    d = cv2.distanceTransform((~(est & near)).astype(np.uint8), cv2.DIST_L2, 5)
                    pos = d[th] * p.config.grid.cell
                rows.append(dict(terrain=name, seed=seed, rock=r.id, height=r.height, dist=dist,
                                 q_true=q_true, q_est=q_est, err=q_est - q_true, err_rock=q_est - r.height, err_truth=q_true - r.height, pos=pos))
    return rows


def report(rows: list[dict]) -> str:
    out = ["| rock centre ahead [m] | views | stereo relief - true map's: median [cm] | 10th pct | 5th pct | worst | "
           "stereo relief - rock height: median [cm] | 10th pct | 5th pct | true map's relief - rock height: median |"
           " "
           "true hazard cells | distance to a stereo hazard cell: median [cm] | 90th pct [cm] |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for a, b in BINS + ((0.30, 1.35),):
        sel = [r for r in rows if a <= r["dist"] < b and np.isfinite(r["err"]) and np.isfinite(r["q_true"])]
        if not sel:
            continue
        e = np.array([r["err"] for r in sel]) * 100
        er = np.array([r["err_rock"] for r in sel]) * 100
        et = np.array([r["err_truth"] for r in sel]) * 100
        pos = np.concatenate([r["pos"] for r in sel] + [np.zeros(0)]) * 100
        out.append(f"| {a:.2f}-{b:.2f} | {len(sel)} | {np.median(e):+.1f} | {np.percentile(e, 10):+.1f} | "
                   f"{np.percentile(e, 5):+.1f} | {e.min():+.1f} | {np.median(er):+.1f} | {np.percentile(er, 10):+.1f} | "
                   f"{np.percentile(er, 5):+.1f} | {np.median(et):+.1f} | {pos.size} | "
                   f"{np.median(pos) if pos.size else math.nan:.1f} | "
                   f"{np.percentile(pos, 90) if pos.size else math.nan:.1f} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--terrains", default="mars_nominal,vl1,vl2")
    ap.add_argument("--seeds", default="0-9", help="tuning seeds only (0-9, 100-129, 200-229)")
    ap.add_argument("--views", type=int, default=8, help="views per terrain and seed")
    a = ap.parse_args(argv)
    rows = measure(a.terrains.split(","), _seeds(a.seeds), a.views)
    print(report(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
