"""Where the matcher's time goes: each stage of the whole matcher (band-pass, SAD match, left-right,
texture, uniqueness, subpixel) beside cv2.StereoBM on the same pair, called in turn in one process on one
thread (cv2.setNumThreads(1), the matcher's ``threads=1``), thread CPU time and wall time, medians.

``--old REV``: also the band-pass and match stages of git revision REV (its match.py and match_kernel.py,
loaded from `git show` as modules of their own, their kernel compiled here without a cache), for a
before / after profile in one process; both give the same disparities (checked here).

    .venv/bin/python bench/bench_stereo_stages.py [--old REV] [--rounds 15]

Results: bench/RESULTS-stereo.md ("Session 7").
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from rocky7.rover.vision import middlebury as mb
from rocky7.rover.vision.bandpass import bandpass
from rocky7.rover.vision.confidence import left_right_check, texture_mask, uniqueness_mask
from rocky7.rover.vision.match import match
from rocky7.rover.vision.subpixel import subpixel

ROOT = Path(__file__).resolve().parents[1]
CASES = (("rover", 1.0, 32), ("cones", 1.0, 64), ("cones", 2.0, 128))  # rover: bench_stereo.rover_pair


def old_stages(rev: str, folder: Path):
    """(bandpass, match) of revision ``rev``: its files as modules ``old_match_kernel`` / ``old_match``."""
    def show(path: str) -> str:
        return subprocess.run(["git", "show", f"{rev}:{path}"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout

    kern = show("rocky7/rover/vision/match_kernel.py").replace(
        "@kernel(\"the stereo matcher's kernel\", SIGNATURE, ", "@numba.njit(SIGNATURE, ")
    (folder / "old_match_kernel.py").write_text(kern)
    (folder / "old_match.py").write_text(show("rocky7/rover/vision/match.py").replace(
        "from rocky7.rover.vision.match_kernel import", "from old_match_kernel import"))
    (folder / "old_bandpass.py").write_text(show("rocky7/rover/vision/bandpass.py"))
    sys.path.insert(0, str(folder))
    mods = []
    for name in ("old_match", "old_bandpass"):
        spec = importlib.util.spec_from_file_location(name, folder / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
        mods.append(mod)
    return mods[1].bandpass, mods[0].match


def profile(name: str, scale: float, D: int, rounds: int, old) -> list[str]:
    if name == "rover":  # the pipeline's own pair and settings (bench_stereo's speed table), StereoBM block 7
        from bench_stereo import rover_pair

        pipe, L, R = rover_pair()
        c = pipe.config
        label, w, lo, hi, min_var, ratio, tol, block = ("rover pair", c.window, c.sigma_lo, c.sigma_hi, c.min_var,
                                                         c.uniqueness, c.lr_tol, 7)
    else:
        p = mb.load_pair(name, scale=scale)
        L, R = p.left, p.right
        label, w, lo, hi = p.name, mb.mb_window(L.shape[1]), mb.MB_SIGMA_LO, mb.MB_SIGMA_HI
        min_var, ratio, tol, block = mb.MB_MIN_VAR, mb.MB_UNIQUENESS, mb.MB_LR_TOL, 9
    bm = cv2.StereoBM_create(numDisparities=D, blockSize=block)
    bl, br = bandpass(L, lo, hi), bandpass(R, lo, hi)
    m = match(bl, br, D, w, threads=1)
    ok = np.ones(L.shape, bool)

    def whole(bp, mt):
        a, b = bp(L, lo, hi), bp(R, lo, hi)
        mm = mt(a, b, D, w, threads=1)
        c = (left_right_check(mm.disparity, mm.disparity_right, tol) & texture_mask(a, w, min_var)
             & uniqueness_mask(mm.best, mm.second, mm.disparity, ratio))
        return subpixel(mm, c)

    fns = {f"cv2.StereoBM (block {block}, its prefilter)": lambda: bm.compute(L, R)}
    if old:
        obp, omt = old
        if not np.array_equal(omt(bl, br, D, w, threads=1).disparity, m.disparity):
            raise SystemExit("the old revision's disparities differ from this tree's")
        fns["band-pass x2, before"] = lambda: (obp(L, lo, hi), obp(R, lo, hi))
    fns["band-pass x2"] = lambda: (bandpass(L, lo, hi), bandpass(R, lo, hi))
    if old:
        fns["match, before"] = lambda: old[1](bl, br, D, w, threads=1)
    fns.update({"match": lambda: match(bl, br, D, w, threads=1),
                "left-right": lambda: left_right_check(m.disparity, m.disparity_right, tol),
                "texture": lambda: texture_mask(bl, w, min_var),
                "uniqueness": lambda: uniqueness_mask(m.best, m.second, m.disparity, ratio),
                "subpixel": lambda: subpixel(m, ok)})
    if old:
        fns["whole matcher, before"] = lambda: whole(old[0], old[1])
    fns["whole matcher"] = lambda: whole(bandpass, match)
    cpu = {k: [] for k in fns}
    wall = {k: [] for k in fns}
    for f in fns.values():
        f()
    for _ in range(rounds):
        for k, f in fns.items():
            c0, t0 = time.thread_time(), time.perf_counter()
            f()
            wall[k].append(time.perf_counter() - t0)
            cpu[k].append(time.thread_time() - c0)
    lines = [f"{label} {L.shape[1]} x {L.shape[0]}, {D} disparities, window {w}, 1 thread, {rounds} rounds"
             f" (load {os.getloadavg()[0]:.1f})", "", "| stage | CPU [ms] | wall [ms] |", "|---|---|---|"]
    lines += [f"| {k} | {statistics.median(cpu[k]) * 1e3:.2f} | {statistics.median(wall[k]) * 1e3:.2f} |" for k in fns]
    return lines + [""]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", metavar="REV", help="also profile this git revision's band-pass and match")
    ap.add_argument("--rounds", type=int, default=15)
    a = ap.parse_args(argv)
    cv2.setNumThreads(1)
    with tempfile.TemporaryDirectory() as tmp:
        old = old_stages(a.old, Path(tmp)) if a.old else None
        for name, scale, D in CASES:
            n = a.rounds * 10 if name == "rover" else a.rounds if scale == 1.0 else max(3, a.rounds // 3)
            print("\n".join(profile(name, scale, D, n, old)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
