"""The planner's tests share one small site: a few frames of the lander's panorama (the whole one takes
tens of seconds on a loaded machine), built once per test process."""

from __future__ import annotations

import math
from functools import lru_cache

TERRAIN, SEED = "mars_nominal", 0
# (azimuth, elevation) of the frames: north of the lander, at the near and middle tiers
POINTINGS = [(math.radians(a), math.radians(e)) for e in (-22.0, -35.0) for a in (77.0, 90.0, 103.0)]


@lru_cache(maxsize=1)
def small_site():
    from rocky7.gctl.site import PlannerSite, SiteInfo
    from rocky7.world.terrain import load_terrain

    t = load_terrain(TERRAIN, SEED)
    info = SiteInfo(TERRAIN, SEED, float(t.width), float(t.length), (float(t.lander[0]), float(t.lander[1])),
                    (7.5, 2.5))
    return PlannerSite(t, info, seed=SEED, pointings=POINTINGS)


def good_clicks(site, n: int, *, r_min: float = 2.5, r_max: float = 6.0, spacing: float = 0.8):
    """``n`` (frame, u, v, designation) whose designation is accepted, in range, at least ``spacing`` m
    apart (found by trying a grid of pixels: what an operator does by eye)."""
    from rocky7.gctl.designate import Refusal

    out = []
    for f in site.frames:
        for v in range(40, 220, 24):
            for u in range(30, 230, 24):
                d = site.designate(f.index, float(u), float(v))
                if isinstance(d, Refusal) or not r_min <= d.range_m <= r_max:
                    continue
                if all(math.hypot(d.x - o[3].x, d.y - o[3].y) >= spacing for o in out):
                    out.append((f.index, float(u), float(v), d))
                if len(out) == n:
                    return out
    return out
