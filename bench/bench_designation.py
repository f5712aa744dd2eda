"""Designation benchmark (issue 16): accuracy of the lander stereo's designation against ground truth per
range (2, 5, 10, 15 m), its refusals, the correlation window's choice, and the planner's start-up cost.

Truth: the renderer's true depth through the TRUE lenses and mounts (rocky7.world.lander_camera); the
designation sees only the images and the calibrated model (rocky7/data/lander_camera_model.json).

Run:  .venv/bin/python bench/bench_designation.py [--seeds 0-2] [--quick]   (writes bench/RESULTS-designation.md)
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_model  # noqa: E402

from rocky7.gctl import designate as D  # noqa: E402
from rocky7.world import lander_camera as L  # noqa: E402
from rocky7.world.camera import depth_to_points  # noqa: E402
from rocky7.world.terrain import load_terrain  # noqa: E402

RANGES = (2.0, 5.0, 10.0, 15.0)  # [m] the bins; a click counts for a bin within +-15 % of it
BIN = 0.15
TERRAINS = ("mars_nominal", "vl2")
# frames that see each range from the lander at 1.5 m: elevation of the ground at that range, three azimuths
AZIMUTHS = (60.0, 90.0, 120.0)


def seeds_arg(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def clicks(terrain, seed: int, per_frame: int):
    """(range bin, frame, u, v, truth point, true range) for random pixels of frames aimed at each bin."""
    rng = np.random.default_rng(seed)
    pair = L.TRUE_LANDER_PAIR
    for r in RANGES:
        el = -math.atan2(L.LANDER_MAST_HEIGHT, r)
        for az in AZIMUTHS:
            f = L.capture(terrain, math.radians(az), el, rng=np.random.default_rng([seed, int(r), int(az)]))
            P = depth_to_points(pair.left, f.depth_left)
            T = f.site_from_head @ pair.rover_from_left
            got = 0
            for _ in range(per_frame * 20):
                u, v = int(rng.integers(8, 248)), int(rng.integers(8, 240))
                p = P[v, u]
                if not np.all(np.isfinite(p)):
                    continue
                rr = float(np.linalg.norm(p))
                if abs(rr - r) > BIN * r:
                    continue
                yield r, f, u, v, T[:3, :3] @ p + T[:3, 3], rr
                got += 1
                if got == per_frame:
                    break


def measure(seeds: list[int], per_frame: int, stereo: D.LanderStereo) -> dict:
    rows: dict[float, list] = {r: [] for r in RANGES}
    refused: dict[float, Counter] = {r: Counter() for r in RANGES}
    times: list[float] = []
    for name in TERRAINS:
        for seed in seeds:
            t = load_terrain(name, seed)
            for r, f, u, v, truth, rr in clicks(t, seed, per_frame):
                t0 = time.perf_counter()
                d = stereo.designate(f.left, f.right, f.site_from_head, float(u), float(v))
                times.append(time.perf_counter() - t0)
                if isinstance(d, D.Refusal):
                    refused[r][d.reason.split(":")[0].split(" (")[0]] += 1
                    continue
                err = float(np.linalg.norm(np.array([d.x, d.y, d.z]) - truth))
                rows[r].append((err, d.error_m, abs(rr - d.range_m)))
    return {"rows": rows, "refused": refused, "times": times}


def window_sweep(seeds: list[int], per_frame: int, stereo: D.LanderStereo) -> list[tuple[int, float, float, float]]:
    """The median and 90th percentile of the disparity error [px] (range error * d / r) per window."""
    out = []
    keep = D.WINDOW
    try:
        for w in (7, 9, 11, 13, 15):
            D.WINDOW, D.HALF = w, w // 2
            errs, n, acc = [], 0, 0
            t = load_terrain("mars_nominal", seeds[0])
            for r, f, u, v, truth, rr in clicks(t, seeds[0], per_frame):
                n += 1
                d = stereo.designate(f.left, f.right, f.site_from_head, float(u), float(v))
                if isinstance(d, D.Refusal):
                    continue
                acc += 1
                errs.append(abs(rr - d.range_m) * d.disparity_px / rr)
            out.append((w, float(np.median(errs)), float(np.percentile(errs, 90)), acc / max(n, 1)))
    finally:
        D.WINDOW, D.HALF = keep, keep // 2
    return out


def startup(seed: int) -> dict:
    from rocky7.gctl.site import PlannerSite, SiteInfo

    t = load_terrain("mars_nominal", seed)
    t0 = time.perf_counter()
    frames = L.capture_panorama(t, rng=np.random.default_rng(seed))
    t1 = time.perf_counter()
    D.reconstruct(D.LanderStereo(), frames, t.width, t.length)
    t2 = time.perf_counter()
    info = SiteInfo("mars_nominal", seed, t.width, t.length, tuple(t.lander), (7.5, 2.5))
    t3 = time.perf_counter()
    PlannerSite(t, info, seed=seed)
    t4 = time.perf_counter()
    return {"frames": len(frames), "render_s": t1 - t0, "reconstruct_s": t2 - t1, "site_s": t4 - t3}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--per-frame", type=int, default=40, help="clicks per frame (3 frames per range bin)")
    ap.add_argument("--quick", action="store_true", help="one seed, 10 clicks per frame, no start-up timing")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "RESULTS-designation.md"))
    a = ap.parse_args(argv)
    seeds = [0] if a.quick else seeds_arg(a.seeds)
    per = 10 if a.quick else a.per_frame
    stereo = D.LanderStereo()
    t0 = time.perf_counter()
    m = measure(seeds, per, stereo)
    sweep = window_sweep(seeds, per, stereo)
    st = None if a.quick else startup(seeds[0])
    lines = ["# Designation by lander stereo (issue 16)", "",
             f"Command: `.venv/bin/python bench/bench_designation.py --seeds {a.seeds} --per-frame {per}`"
             f"{' --quick' if a.quick else ''}; machine: {cpu_model()}, 2 cores, shared (other jobs running); "
             f"{time.strftime('%Y-%m-%d')}; {time.perf_counter() - t0:.0f} s in all.", "",
             f"Terrains {', '.join(TERRAINS)}, seeds {seeds}; for each range r, three frames aimed at the ground r "
             f"away (azimuths {', '.join(f'{x:g}' for x in AZIMUTHS)} deg), random pixels whose TRUE point (the "
             f"renderer's depth) lies within ±{BIN:.0%} of r. Error = distance from the designated point to the "
             f"true one; 'stated' = the designation's expected error (2 sigma, sigma_d = {D.SIGMA_DISPARITY} px, "
             f"window {D.WINDOW} px).", "",
             "| range | clicks | designated | median error | 90th pct error | median stated | within stated | "
             "median range error | refused: reasons |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in RANGES:
        rows, ref = m["rows"][r], m["refused"][r]
        n = len(rows) + sum(ref.values())
        if rows:
            e = np.array([x[0] for x in rows])
            s = np.array([x[1] for x in rows])
            re_ = np.array([x[2] for x in rows])
            lines.append(f"| {r:g} m | {n} | {len(rows) / n:.0%} | {np.median(e) * 100:.1f} cm | "
                         f"{np.percentile(e, 90) * 100:.1f} cm | {np.median(s) * 100:.1f} cm | {np.mean(e <= s):.0%} | "
                         f"{np.median(re_) * 100:.1f} cm | "
                         f"{'; '.join(f'{k} {v}' for k, v in ref.most_common(3)) or '—'} |")
        else:
            lines.append(f"| {r:g} m | {n} | 0 | — | — | — | — | — | {dict(ref)} |")
    lines += ["", f"Designation time: median {statistics.median(m['times']) * 1000:.1f} ms per click "
                  f"(rectify with the click's own principal point, band-pass, match a strip of rows, confidence, "
                  f"sub-pixel, triangulate).", "",
              "## The correlation window", "",
              f"mars_nominal seed {seeds[0]}, the same clicks for every window: the disparity error "
              "|range error| x d / r [px], and the fraction designated.", "",
              "| window | median [px] | 90th pct [px] | designated |", "|---|---|---|---|"]
    lines += [f"| {w} | {md:.3f} | {p9:.3f} | {acc:.0%} |" for w, md, p9, acc in sweep]
    if st:
        lines += ["", "## The planner's start-up", "",
                  f"mars_nominal seed {seeds[0]}: the panorama's {st['frames']} stereo frames rendered in "
                  f"{st['render_s']:.1f} s, matched and binned into the top view in {st['reconstruct_s']:.1f} s; "
                  f"`PlannerSite` (both, as `rocky7 plan` does before printing its URL) {st['site_s']:.1f} s."]
    text = "\n".join(lines) + "\n"
    Path(a.out).write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
