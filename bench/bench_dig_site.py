"""The dig's look at its hole against ground truth (issue 13, digging): how often the look sees a rock the scoop
cannot take where the scoop would meet one, and how often it calls a rock the scoop takes "in the way".

The rover looks at a planned hole with its front cameras before the arm is set (``manipulation.dig_site``): a
blob of its elevation map is a rock, its mass the blob's height integral times the rock density times
``mass_factor``, and the scoop's own rule (``obstacles.scoop_action``: lifted, pushed aside or too big) judges
it.  The look sees only a rock's exposed part, through 4 cm cells whose heights average its top down, while the
scoop meets the whole rock (``world.science.scoop_can_take``: its hull's volume, buried part included).  This
benchmark measures that on generated terrains.

Views: per terrain and seed, up to ``--rocks`` rocks wider than the scoop's mouth (4 cm) and at most 40 cm
across (half of them rocks the scoop cannot take, half rocks it takes), each seen from the front cameras with the rover standing level on the terrain (``camera.rover_pose_on_terrain``)
so that the rock lies 0.36-0.70 m ahead of the vehicle centre and up to 10 cm to either side (the dig's two
looks: from before the positioning and from its stance), the planned hole on the rock (up to 3 cm off its
centre).  Per ``mass_factor``: **caught** = a rock the scoop cannot take judged in the way (the dig would move
its hole); **false** = a rock the scoop takes judged in the way (a hole moved for nothing, at most 15 cm);
**unseen** = the look did not see the hole's disc (the dig goes ahead as planned).

    .venv/bin/python bench/bench_dig_site.py --seeds 100-119     # the seeds the factor was chosen on
    .venv/bin/python bench/bench_dig_site.py --seeds 200-219     # held out

Results: bench/RESULTS-science.md ("The dig's look at its hole").
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TERRAINS = ("mars_nominal", "vl1", "vl2")
FACTORS = (1.0, 1.5, 2.0, 2.5, 3.0)


def _seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def measure(terrains, seeds, rocks_per_seed: int, soil_per_seed: int, factors=FACTORS) -> dict:
    from rocky7.obstacles import ROCK_DENSITY, SCOOP_MOUTH
    from rocky7.rover.manipulation import dig_site
    from rocky7.rover.vision.pipeline import StereoPipeline
    from rocky7.world import camera as cam
    from rocky7.world.science import scoop_can_take
    from rocky7.world.terrain import hull_volume, load_terrain

    pipe = StereoPipeline("front")
    out: dict = {}
    for name in terrains:
        st = {f: dict(big=0, caught=0, small=0, false=0, unseen=0) for f in factors}
        ratios: list[float] = []
        soil = {f: dict(soil=0, soil_false=0) for f in factors}
        for seed in seeds:
            t = load_terrain(name, seed)
            rng = np.random.default_rng(7000 + seed)
            pool = [r for r in t.rocks if SCOOP_MOUTH < r.diameter <= 0.40
                    and 1.0 < r.x < t.width - 1.0 and 1.0 < r.y < t.length - 1.0]
            fates = [scoop_can_take(r) is None for r in pool]
            # as many rocks the scoop cannot take as rocks it takes (most rocks are small), in a random order
            picks = [[i for i in rng.permutation(len(pool)).tolist() if fates[i] == want][:rocks_per_seed // 2]
                     for want in (True, False)]
            for i in picks[0] + picks[1]:
                r = pool[i]
                big = fates[i]
                travel = float(rng.uniform(-math.pi, math.pi))
                ahead, side = float(rng.uniform(0.36, 0.70)), float(rng.uniform(-0.10, 0.10))
                c, s = math.cos(travel), math.sin(travel)
                x, y = r.x - c * ahead + s * side, r.y - s * ahead - c * side
                off = rng.uniform(-0.03, 0.03, size=2)
                near = (ahead + float(off[0]), side + float(off[1]))
                cap = cam.capture_stereo(t, cam.rover_pose_on_terrain(t, x, y, travel), end="front", rng=rng)
                elev = pipe.process(cap.left, cap.right).elevation
                for f in factors:
                    site = dig_site(elev, near, 0.15, mass_factor=f)
                    k = st[f]
                    k["big" if big else "small"] += 1
                    if site is None:
                        k["unseen"] += 1
                    elif site.rock is not None:
                        k["caught" if big else "false"] += 1
                seen = dig_site(elev, near, 0.15, mass_factor=1e9)  # any solid blob wider than the mouth
                if big and seen is not None and seen.rock is not None:
                    true_mass = ROCK_DENSITY * float(hull_volume(r.vertices, r.faces))
                    ratios.append(true_mass / (seen.rock[2] / 1e9))
            # soil: points whose hole and clearance hold no rock wider than the scoop's mouth
            wide = [r for r in t.rocks if r.diameter > SCOOP_MOUTH]
            xy = np.array([(r.x, r.y, r.diameter / 2) for r in wide]) if wide else np.zeros((0, 3))
            made = 0
            while made < soil_per_seed:
                px, py = rng.uniform(1.0, t.width - 1.0), rng.uniform(1.0, t.length - 1.0)
                if len(xy) and np.min(np.hypot(xy[:, 0] - px, xy[:, 1] - py) - xy[:, 2]) < 0.15:
                    continue
                made += 1
                travel = float(rng.uniform(-math.pi, math.pi))
                ahead, side = float(rng.uniform(0.36, 0.70)), float(rng.uniform(-0.10, 0.10))
                c, s = math.cos(travel), math.sin(travel)
                x, y = px - c * ahead + s * side, py - s * ahead - c * side
                cap = cam.capture_stereo(t, cam.rover_pose_on_terrain(t, x, y, travel), end="front", rng=rng)
                elev = pipe.process(cap.left, cap.right).elevation
                for f in factors:
                    site = dig_site(elev, (ahead, side), 0.15, mass_factor=f)
                    soil[f]["soil"] += 1
                    soil[f]["soil_false"] += site is not None and site.rock is not None
        out[name] = dict(by_factor=st, ratios=ratios, soil=soil)
    return out


def table(res: dict, factors=FACTORS) -> str:
    lines = ["| terrain | mass factor | rocks the scoop cannot take | caught | rocks it takes | judged in the way "
             "| hole unseen | soil | soil judged a rock in the way |", "|---|---|---|---|---|---|---|---|---|"]
    for name, r in res.items():
        for f in factors:
            k, q = r["by_factor"][f], r["soil"][f]
            lines.append(f"| {name} | {f:g} | {k['big']} | {k['caught']} ({k['caught'] / max(k['big'], 1):.0%}) "
                         f"| {k['small']} | {k['false']} ({k['false'] / max(k['small'], 1):.0%}) | {k['unseen']} "
                         f"| {q['soil']} | {q['soil_false']} ({q['soil_false'] / max(q['soil'], 1):.0%}) |")
    lines.append("")
    lines.append("| terrain | rocks too big, seen as a solid blob | true / seen mass: median | 75th | 90th |")
    lines.append("|---|---|---|---|---|")
    for name, r in res.items():
        q = np.percentile(r["ratios"], [50, 75, 90]) if r["ratios"] else [float("nan")] * 3
        lines.append(f"| {name} | {len(r['ratios'])} | {q[0]:.2f} | {q[1]:.2f} | {q[2]:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="100-119")
    ap.add_argument("--terrains", default=",".join(TERRAINS))
    ap.add_argument("--rocks", type=int, default=20, help="rocks per terrain and seed")
    ap.add_argument("--soil", type=int, default=10, help="soil points per terrain and seed")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = measure(a.terrains.split(","), _seeds(a.seeds), a.rocks, a.soil)
    print(table(res))
    print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
