"""Stereo hazard cells against ground truth where the rover keeps them (issue 13): how many lie far from any
obstacle (false hazards), and how many obstacles the pipeline finds.

The navigation's hazard memory (``rocky7/rover/motion_check.py``) keeps a look's hazard cells out to
``MAX_RANGE`` (1.3 m ahead of the vehicle centre); a false one there refuses motions and can box the rover
in ("12 motions refused without progress").  This benchmark renders views on generated terrains and runs the
onboard pipeline on them.  Per view it scores every hazard cell within ``MAX_RANGE`` against the outlines of
the rocks the vehicle cannot cross (``obstacles.obstacles_from_rocks``, the one rule), rasterised at 1 cm:

* **on** an obstacle (the cell centre within 4 cm of an outline), **near** (4-10 cm), **far** (10 cm or more:
  a false hazard; the motion check's margin is 8 cm);
* an obstacle is **seen** when at least 3 known cells of the look lie inside its outline, and **found** when
  one of them is a hazard cell; "tall" obstacles stand 20 cm or more above the soil (well above the 16 cm rule).

Views per terrain and seed: half of them aimed at an obstacle 0.3-1.3 m ahead of the vehicle centre (to either
side by up to 0.6 m), half at random poses; the front and rear pairs alternate; the rover stands level on the
terrain (``camera.rover_pose_on_terrain``).

    .venv/bin/python bench/bench_stereo_false.py --seeds 0-9                 # this tree
    .venv/bin/python bench/bench_stereo_false.py --seeds 0-9 --old /work/wt/base   # and another tree, same views

``--old TREE`` runs the same views through the pipeline of another checkout (a ``git worktree`` of an older
commit) in a child process and prints both.  Results: bench/RESULTS-stereo.md ("False hazards where the rover
keeps them").
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

RANGE = 1.3  # [m] motion_check.MAX_RANGE: the hazard cells a look adds to the memory
RES = 0.01  # [m] raster of the obstacle outlines
TERRAINS = ("mars_nominal", "vl1", "vl2")


def _truth(t, obstacles_from_rocks):
    import cv2

    nx, ny = int(math.ceil(t.width / RES)), int(math.ceil(t.length / RES))
    inside = np.zeros((ny, nx), np.uint8)
    label = np.zeros((ny, nx), np.int32)
    obs = obstacles_from_rocks(t.rocks)
    for n, o in enumerate(obs):
        poly = np.round(np.asarray(o.outline) / RES - 0.5).astype(np.int32).reshape(-1, 1, 2)
        cv2.fillPoly(inside, [poly], 1)
        cv2.fillPoly(label, [poly], n + 1)
    dist = cv2.distanceTransform((1 - inside).astype(np.uint8), cv2.DIST_L2, 5) * RES
    heights = np.array([0.0] + [o.height for o in obs])
    return obs, dist, label, heights


def _views(t, obs, rng, n):
    from rocky7.world import camera as cam

    for k in range(n):
        end = "front" if k % 2 == 0 else "rear"
        travel = float(rng.uniform(-math.pi, math.pi))
        if k < n // 2 and obs:
            o = obs[int(rng.integers(len(obs)))]
            cx, cy = np.asarray(o.outline).mean(axis=0)
            ahead, side = float(rng.uniform(0.3, 1.3)), float(rng.uniform(-0.6, 0.6))
            x = cx - math.cos(travel) * ahead + math.sin(travel) * side
            y = cy - math.sin(travel) * ahead - math.cos(travel) * side
        else:
            x, y = float(rng.uniform(1.0, t.width - 1.0)), float(rng.uniform(1.0, t.length - 1.0))
        if not (0.5 < x < t.width - 0.5 and 0.5 < y < t.length - 0.5):
            continue
        heading = travel if end == "front" else travel + math.pi
        yield end, travel, x, y, cam.rover_pose_on_terrain(t, x, y, heading)


def measure(terrains, seeds, per_seed: int) -> dict:
    from rocky7.obstacles import obstacles_from_rocks
    from rocky7.rover.vision.pipeline import StereoPipeline
    from rocky7.world import camera as cam
    from rocky7.world.terrain import load_terrain

    pipes = {e: StereoPipeline(e) for e in ("front", "rear")}
    out: dict = {}
    for name in terrains:
        st = dict(views=0, on=0, near=0, far=0, views_with_far=0, seen=0, found=0, seen_tall=0, found_tall=0,
                  seconds=0.0)
        for seed in seeds:
            t = load_terrain(name, seed)
            obs, dist, label, heights = _truth(t, obstacles_from_rocks)
            rng = np.random.default_rng(1000 + seed)
            for end, travel, x, y, wfr in _views(t, obs, rng, per_seed):
                cap = cam.capture_stereo(t, wfr, end=end, rng=rng)
                t0 = time.perf_counter()
                res = pipes[end].process(cap.left, cap.right)
                st["seconds"] += time.perf_counter() - t0
                if res.hazards is None:
                    continue
                g = res.elevation.grid
                u, v = g.centres()
                c, s = math.cos(travel), math.sin(travel)
                sx, sy = x + c * u - s * v, y + s * u + c * v
                ii = np.clip((sx / RES).astype(int), 0, dist.shape[1] - 1)
                jj = np.clip((sy / RES).astype(int), 0, dist.shape[0] - 1)
                d, lab = dist[jj, ii], label[jj, ii]
                inr = (u < RANGE) & (sx >= 0) & (sy >= 0) & (sx < t.width) & (sy < t.length)
                known = res.hazards.known & inr
                hz = res.hazards.hazard & known
                st["views"] += 1
                st["on"] += int((hz & (d < 0.04)).sum())
                st["near"] += int((hz & (d >= 0.04) & (d < 0.10)).sum())
                far = int((hz & (d >= 0.10)).sum())
                st["far"] += far
                st["views_with_far"] += far > 0
                ids, cnt = np.unique(lab[known & (lab > 0)], return_counts=True)
                for o in ids[cnt >= 3]:
                    hit = bool((hz & (lab == o)).any())
                    st["seen"] += 1
                    st["found"] += hit
                    if heights[o] >= 0.20:
                        st["seen_tall"] += 1
                        st["found_tall"] += hit
        out[name] = st
    return out


def table(results: dict[str, dict]) -> str:
    lines = ["| tree | terrain | views | hazard cells on / near / far | far per view | views with a far cell | "
             "obstacles found / seen | tall (>= 20 cm) found / seen | pipeline [ms / view] |",
             "|---|---|---|---|---|---|---|---|---|"]
    def share(k: int, n: int) -> str:
        return f"{k} / {n} ({k / max(n, 1):.0%})"

    for tree, res in results.items():
        for name, st in res.items():
            n = max(st["views"], 1)
            cells = [tree, name, str(st["views"]), f"{st['on']} / {st['near']} / {st['far']}", f"{st['far'] / n:.2f}",
                     f"{st['views_with_far'] / n:.0%}", share(st["found"], st["seen"]),
                     share(st["found_tall"], st["seen_tall"]), f"{1000 * st['seconds'] / n:.1f}"]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="0-9", help="terrain seeds: N, A-B or commas (default 0-9, the report set)")
    ap.add_argument("--terrains", default=",".join(TERRAINS))
    ap.add_argument("--views", type=int, default=30, help="views per terrain and seed (default 30)")
    ap.add_argument("--old", metavar="TREE", help="also run the same views through this checkout's pipeline")
    ap.add_argument("--tree", metavar="TREE", help=argparse.SUPPRESS)  # the child of --old
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    root = Path(a.tree).resolve() if a.tree else Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root))
    from rocky7.harness.batch import parse_seeds  # `rocky7 batch`'s seed lists: N, A-B, commas

    seeds, terrains = parse_seeds(a.seeds), a.terrains.split(",")
    results: dict[str, dict] = {}
    if a.old:
        child = subprocess.run([sys.executable, __file__, "--tree", a.old, "--json", "--seeds", a.seeds,
                                "--terrains", a.terrains, "--views", str(a.views)],
                               capture_output=True, text=True, check=True)
        results[f"old ({a.old})"] = json.loads(child.stdout.strip().splitlines()[-1])
    res = measure(terrains, seeds, a.views)
    if a.json:
        print(json.dumps(res))
        return 0
    results["this tree" if a.old else str(root)] = res
    print(f"Command: .venv/bin/python bench/bench_stereo_false.py --seeds {a.seeds} --views {a.views}"
          + (f" --old {a.old}" if a.old else ""))
    print()
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
