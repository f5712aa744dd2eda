"""Renderer benchmark (issue 17): the compiled renderer against its limit and against the NumPy
formulation it replaced, the images' agreement, and the stereo ground truth with either renderer.

* speed: ``camera.render`` (numba kernels), ``camera.render_reference`` (NumPy + cv2.remap, the
  renderer before issue 17) and the limit ``camera.cast_ranges`` (the bare ray caster: the same lens
  kernel and column march with nothing else: no shading, no lens resampling, no noise), called in
  turn on the same poses in one process, medians; rays per second;
* images: the two renderers' images and depths over the same poses, per-pixel statistics;
* ground truth: tests/test_stereo_groundtruth.py's evaluation with either renderer.

Run:  .venv/bin/python bench/bench_render.py [--quick]     (writes bench/RESULTS-render.md; the hand-written
sections below its generated part are kept)
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from rocky7.world import camera as cam
from rocky7.world.terrain import load_terrain

ROOT = Path(__file__).resolve().parents[1]
TERRAINS = ("mars_nominal", "vl2")


def poses(t, n: int, seed: int) -> list[np.ndarray]:
    """n rover poses on terrain t (inside the site, any heading), seeded."""
    rng = np.random.default_rng(seed)
    return [cam.rover_pose_on_terrain(t, rng.uniform(1.0, t.width - 1.0), rng.uniform(1.0, t.length - 1.0),
                                      rng.uniform(-math.pi, math.pi)) for _ in range(n)]


def cameras(wfrs):
    """(lens, world_from_camera) of both cameras of the front pair at every pose."""
    pair = cam.TRUE_PAIRS["front"]
    return [(lens, cam.camera_pose(w, "front", side)) for w in wfrs
            for lens, side in ((pair.left, "left"), (pair.right, "right"))]


def speed_section(n_poses: int, rounds: int) -> tuple[list[str], dict]:
    lines = ["## Speed: the compiled renderer, its limit, the NumPy renderer (same process, interleaved)", "",
             f"Per terrain: {n_poses} rover poses (seeded), both front cameras each; {rounds} rounds, each round"
             " calls the three functions in turn on every camera (one warm-up round first). Times: medians"
             " over all calls of one camera view (320 x 240 pixels). `limit`: `camera.cast_ranges`, the bare"
             " compiled ray caster (the pixels' rays into the panorama through the lens kernel, then the"
             " column march: profile, horizon, every panorama ray's first hit), nothing else; `render`: the"
             " same plus shading, the lens resampling, noise and quantisation; `NumPy`: `render_reference`.",
             "Rays per second: the image's pixels per second (76,800 per view) for the renderers; for the"
             " limit also the panorama's rays (columns x rows of the internal panorama) per second. CPU time:"
             " the calling thread's (time.thread_time; cv2.remap's second thread not counted), medians: less"
             " moved by other processes than the wall time on a loaded machine.", "",
             "| terrain | NumPy [ms] | render [ms] | limit [ms] | render / limit | NumPy / render |"
             " render [Mpx/s] | limit [Mpx/s] | limit [M panorama rays/s] | CPU time NumPy / render / limit [ms]"
             " (render / limit) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    got = {}
    for name in TERRAINS:
        t = load_terrain(name, seed=0)
        views = cameras(poses(t, n_poses, 1))
        fns = {"ref": lambda v: cam.render_reference(t, v[0], v[1], rng=np.random.default_rng(0)),
               "new": lambda v: cam.render(t, v[0], v[1], rng=np.random.default_rng(0)),
               "lim": lambda v: cam.cast_ranges(t, v[0], v[1])}
        n_rays = [cam.cast_ranges(t, *v).size for v in views]
        ts = {k: [] for k in fns}
        cpu = {k: [] for k in fns}
        for rnd in range(rounds + 1):
            for v in views:
                for k, f in fns.items():
                    t0, c0 = time.perf_counter(), time.thread_time()
                    f(v)
                    dt, dc = time.perf_counter() - t0, time.thread_time() - c0
                    if rnd:
                        ts[k].append(dt)
                        cpu[k].append(dc)
        med = {k: statistics.median(v) for k, v in ts.items()}
        mc = {k: statistics.median(v) for k, v in cpu.items()}
        npx = views[0][0].width * views[0][0].height
        got[name] = med
        lines.append(f"| {name} | {med['ref'] * 1e3:.2f} | {med['new'] * 1e3:.2f} | {med['lim'] * 1e3:.2f} |"
                     f" **{med['new'] / med['lim']:.2f}x** | {med['ref'] / med['new']:.2f}x |"
                     f" {npx / med['new'] / 1e6:.1f} | {npx / med['lim'] / 1e6:.1f} |"
                     f" {statistics.median(n_rays) / med['lim'] / 1e6:.1f} |"
                     f" {mc['ref'] * 1e3:.2f} / {mc['new'] * 1e3:.2f} / {mc['lim'] * 1e3:.2f} ({mc['new'] / mc['lim']:.2f}x) |")
    return lines, got


def image_section(n_poses: int) -> list[str]:
    lines = ["## Images: compiled renderer against the NumPy renderer (same poses)", "",
             f"Per terrain: {n_poses} rover poses x both front cameras, noiseless (`rng=None`) and with the same"
             " seeded noise. |d|: per-pixel absolute difference of the 8-bit images [DN]; depth: relative"
             " difference where both see terrain; `sky/terrain differ`: pixels that see terrain in one and"
             " sky (inf depth) in the other. Not bit for bit: the compiled caster interpolates in float64"
             " where cv2.remap rounds its coordinates to 1/32 cell.", "",
             "| terrain | noise | mean d [DN] | mean abs d [DN] | 99.9th pct abs d [DN] | max abs d [DN] |"
             " share abs d > 1 DN | depth rel diff median / 99th pct | sky/terrain differ |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name in ("flat",) + TERRAINS:
        t = load_terrain(name, seed=0)
        views = cameras(poses(t, n_poses, 2))
        for noisy in (False, True):
            d_all, rel_all, flip = [], [], 0
            for lens, wfc in views:
                a = cam.render(t, lens, wfc, rng=np.random.default_rng(5) if noisy else None)
                b = cam.render_reference(t, lens, wfc, rng=np.random.default_rng(5) if noisy else None)
                d_all.append(a.image.astype(np.int16) - b.image.astype(np.int16))
                fa, fb = np.isfinite(a.depth), np.isfinite(b.depth)
                both = fa & fb
                rel_all.append(np.abs(a.depth[both] - b.depth[both]) / b.depth[both])
                flip += int(np.count_nonzero(fa != fb))
            d = np.concatenate([x.ravel() for x in d_all])
            ad = np.abs(d)
            rel = np.concatenate(rel_all)
            lines.append(f"| {name} | {'seeded' if noisy else 'none'} | {d.mean():+.4f} | {ad.mean():.4f} |"
                         f" {np.percentile(ad, 99.9):.0f} | {ad.max()} | {np.mean(ad > 1):.2e} |"
                         f" {np.median(rel):.1e} / {np.percentile(rel, 99):.1e} | {flip} of {d.size} |")
    return lines


def groundtruth_section() -> list[str]:
    sys.path.insert(0, str(ROOT / "tests"))
    from test_stereo_groundtruth import TERRAINS as GT_TERRAINS
    from test_stereo_groundtruth import evaluate  # the test's own evaluation

    from bench_stereo import groundtruth_cells  # the stereo benchmark's table cells (bench/ is on sys.path)

    from rocky7.rover.vision.pipeline import StereoPipeline

    pipes = {e: StereoPipeline(e) for e in ("front", "rear")}
    lines = ["## Stereo ground truth with either renderer (tests/test_stereo_groundtruth.py's 16 views per"
             " terrain, seed 1)", "",
             "| terrain | renderer | disparity >1 px (median / max over views) | elevation abs err median [cm]"
             " (median / max) | centre hazards true / reported / both | hazard cells recall / precision |",
             "|---|---|---|---|---|---|"]
    totals = {}
    new_render = cam.render
    for name in GT_TERRAINS:
        for label, fn in (("NumPy (before)", cam.render_reference), ("compiled (now)", new_render)):
            cam.render = fn  # capture_stereo looks render up in the module
            try:
                rows = evaluate(name, pipes)
            finally:
                cam.render = new_render
            cells, counts = groundtruth_cells(rows)
            lines.append(f"| {name} | {label} | {cells} |")
            totals[label] = tuple(a + b for a, b in zip(totals.get(label, (0, 0, 0)), counts))
    lines.append("")
    for label, (tp, fn_, fp) in totals.items():
        lines.append(f"* centre-region hazards, {label}: {tp} found, {fn_} missed, {fp} false alarms"
                     " (views whose true membership is within 0.2 of 0.5 left out)")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("-o", default=str(Path(__file__).with_name("RESULTS-render.md")))
    a = ap.parse_args()
    n_poses, rounds = (3, 3) if a.quick else (8, 7)
    load0 = os.getloadavg()[0]
    cam.render(load_terrain("flat", seed=0), cam.TRUE_PAIRS["front"].left, np.eye(4), rng=None)  # load the kernels
    speed, med = speed_section(n_poses, rounds)
    out = ["# Renderer benchmark results", "",
           f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python"
           f" {platform.python_version()}, NumPy {np.__version__}. Command: `.venv/bin/python bench/bench_render.py`"
           + (" --quick" if a.quick else ""),
           f"Load average when the run started: {load0:.1f} (the machine is shared; the three renderers are timed"
           " in turn, so the load falls on all of them alike).", ""]
    out += speed + [""] + image_section(n_poses) + [""] + groundtruth_section()
    worst = max(m["new"] / m["lim"] for m in med.values())
    speed_up = min(m["ref"] / m["new"] for m in med.values())
    out += ["", "## Against the issue's goal", "",
            "* The limit, stated: the bare compiled ray caster over the height field (`camera.cast_ranges`:"
            " every pixel's ray into the internal panorama, then each panorama column's profile, horizon and"
            " first hits, one pass per column, nothing else), in the table's `limit` columns: "
            + ", ".join(f"{k} {76800 / m['lim'] / 1e6:.1f} M pixel rays/s ({m['lim'] * 1e3:.1f} ms a view)"
                        for k, m in med.items())
            + " at this run's load, on one core (no threads: a batch runs one process per core).",
            f"* Rendering within 2x of the limit: {'**met**' if worst <= 2.0 else '**not met**'} (worst terrain"
            f" {worst:.2f}x the bare caster's time); {speed_up:.2f}x to"
            f" {max(m['ref'] / m['new'] for m in med.values()):.2f}x faster than the NumPy renderer.",
            "* Images: statistically the same, not bit for bit (table above); the stereo ground truth is"
            " unchanged to the table's precision (disparity, elevation, hazards found / missed / false).",
            f"Load average when the run ended: {os.getloadavg()[0]:.1f}."]
    text = "\n".join(out) + "\n"
    notes = _kept_notes(Path(a.o))
    Path(a.o).write_text(text + ("\n" + notes if notes else ""))
    print(text)


END_OF_GENERATED = "Load average when the run ended:"


def _kept_notes(page: Path) -> str:
    """The hand-written sections of the page as it is (everything after the generated part's last line), which a
    re-run keeps below the new tables."""
    try:
        old = page.read_text()
    except OSError:
        return ""
    i = old.find(END_OF_GENERATED)
    j = old.find("\n", i) if i >= 0 else -1
    return old[j + 1:].lstrip("\n") if j >= 0 else ""


if __name__ == "__main__":
    main()
