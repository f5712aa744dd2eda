"""How far the rim of a rock the vehicle cannot cross lies from the stereo hazard cells, and what growing a hazard
over its rock's rim (``vision.hazards``, "Rim": ``RIM_HEIGHT``, ``RIM_REACH``) does to that and to the false
hazard area.

The contact model stops the vehicle at the outline of an obstacle rock's whole part above the soil
(``rocky7/obstacles.py``); the motion check keeps ``motion_check.MARGIN`` = 8 cm about every remembered hazard
cell, of which 3 cm are for a rock's rim beyond the cell (the rest the estimate's drift).  Views aimed at obstacle
rocks (16-30 cm high, 0-1 m beyond the vehicle's front, up to 30 cm to either side), front and rear pairs.  Per
view where the pipeline called the aimed rock a hazard (a hazard cell within 8 cm of its outline and 10 cm of its
radius): for every point of the rim half that faces the vehicle, in a known cell, the distance from its cell to
the nearest hazard cell [cm, in 4 cm cells: 0 when its own cell is one].  False area: hazard cells within the
motion check's 1.3 m whose centre lies more than 8 cm from every obstacle outline (a crossable rock's or the
soil's).  The hazard variants are computed from each view's one elevation map (the rule less the stereo
allowance, as the pipeline does).

    .venv/bin/python bench/bench_stereo_rim.py --seeds 6-11

The rim's settings were chosen on vl1 and vl2 seeds 0-5 (12 views a seed); report on other seeds.
Results: bench/RESULTS-stereo.md ("The rock's rim").
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_stereo_hazards import _seeds  # noqa: E402
from rocky7 import constants as C  # noqa: E402
from rocky7.obstacles import obstacles_from_rocks  # noqa: E402
from rocky7.rover.vision.hazards import hazard_map  # noqa: E402
from rocky7.rover.vision.pipeline import PipelineConfig, StereoPipeline  # noqa: E402
from rocky7.world import camera as cam  # noqa: E402
from rocky7.world.terrain import load_terrain  # noqa: E402

VARIANTS = ((0.05, 0), (0.03, 2), (0.05, 1), (0.05, 2), (0.05, 4), (0.08, 2))  # (rim height [m], reach [cells])
NEAR = 0.08  # [m] a hazard cell this near an obstacle's outline is that obstacle's


def _rim_points(q: np.ndarray, spacing: float = 0.01) -> np.ndarray:
    """Points every ``spacing`` [m] along the closed outline ``q`` (k, 2)."""
    pts = []
    for a, b in zip(q, np.roll(q, -1, axis=0)):
        n = max(1, int(np.linalg.norm(b - a) / spacing))
        pts.append(a + (b - a) * np.arange(n)[:, None] / n)
    return np.vstack(pts)


def measure(terrains: list[str], seeds: list[int], views: int) -> dict:
    cfg = replace(PipelineConfig(), rim_reach=0)
    pipes = {e: StereoPipeline(e, config=cfg) for e in ("front", "rear")}
    rule = C.OBSTACLE_HEIGHT - cfg.height_allowance
    out: dict = {v: {"rim": [], "false": [], "seen": 0} for v in VARIANTS}
    n_views = 0
    for name in terrains:
        for seed in seeds:
            t = load_terrain(name, seed=seed)
            obs = obstacles_from_rocks(t.rocks)
            by_id = {o.rock_id: o for o in obs}
            rng = np.random.default_rng([seed, 78])
            rocks = [r for r in t.rocks if C.OBSTACLE_HEIGHT < r.height <= 0.30 and 1 < r.x < t.width - 1
                     and 2 < r.y < t.length - 2]
            for i in range(views if rocks else 0):
                r = rocks[int(rng.integers(len(rocks)))]
                end = "front" if i % 2 == 0 else "rear"
                travel = rng.uniform(-math.pi, math.pi)
                dist = C.VEHICLE_LENGTH / 2 + r.diameter / 2 + rng.uniform(0.0, 1.0)
                side = rng.uniform(-0.3, 0.3)
                c0, s0 = math.cos(travel), math.sin(travel)
                x, y = r.x - c0 * dist + s0 * side, r.y - s0 * dist - c0 * side
                heading = travel if end == "front" else travel + math.pi
                p = pipes[end]
                cap = cam.capture_stereo(t, cam.rover_pose_on_terrain(t, x, y, heading), end=end, rng=rng)
                res = p.process(cap.left, cap.right)
                if res.elevation is None:
                    continue
                n_views += 1
                g = res.elevation.grid
                X, Y = g.centres()
                known = np.isfinite(res.elevation.height)

                def to_grid(o: np.ndarray) -> np.ndarray:  # site -> the look's travel frame
                    dx, dy = o[:, 0] - x, o[:, 1] - y
                    return np.column_stack([c0 * dx + s0 * dy, -s0 * dx + c0 * dy])

                truth = np.zeros(X.shape, np.uint8)
                for o in obs:
                    q = to_grid(o.outline)
                    if q[:, 0].max() < g.x_min or q[:, 0].min() > g.x_max or np.abs(q[:, 1]).min() > g.y_half:
                        continue
                    ij = np.column_stack([(q[:, 0] - g.x_min) / g.cell, (q[:, 1] + g.y_half) / g.cell]) - 0.5
                    cv2.fillConvexPoly(truth, np.round(ij * 16).astype(np.int32), 1, shift=4)
                off_truth = cv2.distanceTransform((1 - truth).astype(np.uint8), cv2.DIST_L2, 5) * g.cell
                pts = _rim_points(to_grid(by_id[r.id].outline))
                ii = np.floor((pts[:, 0] - g.x_min) / g.cell).astype(int)
                jj = np.floor((pts[:, 1] + g.y_half) / g.cell).astype(int)
                vis = (ii >= 0) & (ii < X.shape[1]) & (jj >= 0) & (jj < X.shape[0]) & (pts[:, 0] <= dist)
                vis[vis] = known[jj[vis], ii[vis]]
                for v in VARIANTS:
                    hz = hazard_map(res.elevation, step_climb=rule, clearance=rule, rim_height=v[0],
                                    rim_reach=v[1]).hazard
                    mine = hz & (off_truth <= NEAR) & (np.hypot(X - dist, Y - side) <= r.diameter / 2 + 0.1)
                    if mine.any() and vis.any():
                        out[v]["seen"] += 1
                        d = cv2.distanceTransform((~hz).astype(np.uint8), cv2.DIST_L2, 5) * g.cell
                        out[v]["rim"].append(d[jj[vis], ii[vis]])
                    false = hz & (off_truth > NEAR) & (X <= 1.3)
                    out[v]["false"].append(float(false.sum()) * g.cell * g.cell)
    out["views"] = n_views
    return out


def report(res: dict, label: str) -> str:
    if not res["views"]:
        return f"{label}: no rock of 16-30 cm to aim a view at"
    lines = [f"{label}: {res['views']} views",
             "| rim height [cm] | reach [cells] | rock seen as a hazard (views) | rim to a hazard cell: median [cm] |"
             " 90th pct [cm] | rim points beyond 3 cm | beyond 7 cm | false area per view: mean [cm^2] |"
             " views with false area |",
             "|---|---|---|---|---|---|---|---|---|"]
    for v in VARIANTS:
        d = np.concatenate(res[v]["rim"]) if res[v]["rim"] else np.zeros(1)
        f = np.array(res[v]["false"])
        lines.append(f"| {v[0] * 100:.0f} | {v[1]} | {res[v]['seen']} | {np.median(d) * 100:.1f} | "
                     f"{np.percentile(d, 90) * 100:.1f} | {np.mean(d > 0.03) * 100:.0f} % | "
                     f"{np.mean(d > 0.07) * 100:.0f} % | {f.mean() * 1e4:.0f} | {np.mean(f > 0) * 100:.0f} % |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="6-11", help="seeds (the settings were chosen on vl1, vl2 seeds 0-5)")
    ap.add_argument("--views", type=int, default=12, help="views per terrain and seed")
    ap.add_argument("--terrains", default="mars_nominal,vl1,vl2", help="one table each")
    a = ap.parse_args(argv)
    seeds = _seeds(a.seeds)
    print("\n\n".join(report(measure([t], seeds, a.views), f"{t}, seeds {a.seeds}") for t in a.terrains.split(",")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
