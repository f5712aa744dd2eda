"""The compiled kernels through numba's own cache (rocky7/cache_files.py): the first process compiles
them into ``<cache root>/numba``, a second one loads them from there without compiling (numba's cache
statistics, ``dispatcher.stats``) and computes the same bits; a cache folder that cannot be written
still gives correct results."""

from __future__ import annotations

import json
import math
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# one process: each kernel on a hand-made case, numba's cache statistics of each, a digest of the outputs
_CHILD = r"""
import hashlib, json, os, sys
import numpy as np
from rocky7.rover.vision.match import match
from rocky7.world import rocks as R
from rocky7.world.overlap import overlapping
from rocky7.cache_files import kernels_compiled_here, _KERNELS
rng = np.random.default_rng(7)
left = rng.random((60, 90), dtype=np.float32)
r = match(left, np.roll(left, -5, axis=1), 16, 7)  # a shifted copy: every interior pixel finds d = 5
h = hashlib.sha256()
for f in ("disparity", "best", "second", "cost_minus", "cost_plus", "disparity_right", "vertex"):
    h.update(np.ascontiguousarray(getattr(r, f)).tobytes())
# two discs of radius 0.25 whose centres are 0.4 m apart overlap; 0.5 m apart they touch, which is no overlap
bad = overlapping(np.array([[1.0, 1.0], [1.4, 1.0], [2.0, 1.0], [2.5, 1.0]]), np.full(4, 0.25), np.empty((0, 2)),
                  np.empty(0), np.empty((0, 2)), np.empty(0), 0.0)
# a box 0.1 x 0.1 x 0.05 m over cells of 0.02 m: the 5 x 5 cells whose centres are inside, top 0.05 m
box = np.array([[x, y, z] for x in (0.001, 0.099) for y in (0.001, 0.099) for z in (0.0, 0.05)])
cells, rock, top = R.rasterise_hulls([R.convex_hull(box)], 0.02, 10, 10)
# the renderer: a camera 0.5 m above level ground, its axis 18 deg from the vertical, sees the ground
# 0.5 / cos(18 deg) = 0.5257 m away along its axis
from rocky7.world import camera as cam
class Level:
    width = length = 2.0
    resolution = 0.02
    heights = np.zeros((100, 100), np.float32)
    albedo = np.full((100, 100), 0.3, np.float32)
lens = cam.TRUE_PAIRS["front"].left
shot = cam.render(Level(), lens, cam.transform(cam.rot_x(0.9 * np.pi), np.array([1.0, 1.0, 0.5])), rng=None)
h.update(shot.image.tobytes())
h.update(shot.depth.tobytes())
centre_depth = float(shot.depth[int(round(lens.cy)), int(round(lens.cx))])
stats = {k.title: [sum(k.dispatcher.stats.cache_hits.values()), sum(k.dispatcher.stats.cache_misses.values()),
                   k.dispatcher.stats.cache_path] for k in _KERNELS}
print(json.dumps({"digest": h.hexdigest(), "true_disparity_share": float(np.mean(r.disparity[3:-3, 24:87] == 5)),
                  "overlap": bad.tolist(), "centre_depth": centre_depth, "cells": sorted(cells.tolist()), "top": sorted(set(np.round(top, 6).tolist())),
                  "stats": stats, "compiled": sorted(k.title for k in kernels_compiled_here()),
                  "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR")}))
"""
_TITLES = ["the renderer's lens kernel", "the renderer's ray caster", "the renderer's row ranges",
           "the renderer's sunlit shading",
           "the rock placement's kernel", "the rock rasteriser's kernel", "the stereo matcher's kernel"]
_CELLS = sorted(j * 10 + i for j in range(5) for i in range(5))


def _child(env: dict[str, str], path: str = str(ROOT)) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"} | {"PYTHONPATH": path} | env
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, timeout=600,
                         cwd=path)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    got["stderr"] = out.stderr
    return got


def _correct(got: dict) -> None:
    """The hand-worked answers of _CHILD's cases."""
    assert got["true_disparity_share"] == 1.0
    assert got["overlap"] == [False, True, False, False]
    assert got["cells"] == _CELLS and got["top"] == [0.05]
    assert abs(got["centre_depth"] - 0.5 / math.cos(math.radians(18.0))) < 0.003  # the panorama's cell: 0.15 %


@pytest.mark.slow
def test_compiled_once_then_loaded_from_numbas_cache(tmp_path: Path) -> None:
    first = _child({"ROCKY7_CACHE_DIR": str(tmp_path)})
    _correct(first)
    assert first["numba_cache_dir"] == str(tmp_path / "numba")  # rocky7's cache root, set before numba's import
    assert sorted(first["stats"]) == _TITLES and first["compiled"] == _TITLES
    for hits, misses, path in first["stats"].values():
        assert (hits, misses) == (0, 1) and Path(path).is_relative_to(tmp_path / "numba")
    assert list((tmp_path / "numba").rglob("*.nbc"))  # numba's own cache files

    second = _child({"ROCKY7_CACHE_DIR": str(tmp_path)})
    assert second["digest"] == first["digest"]  # the same bits
    _correct(second)
    assert second["compiled"] == []  # nothing compiled: every kernel a hit in numba's cache
    for title, (hits, misses, path) in second["stats"].items():
        assert (hits, misses) == (1, 0) and path == first["stats"][title][2]


@pytest.mark.slow
def test_the_users_numba_cache_dir_wins_and_an_unwritable_one_still_gives_correct_results(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder should be")
    # NUMBA_CACHE_DIR of the user's, which cannot be made: numba's documented fallback (the __pycache__
    # beside the source, then the user's own cache folder) takes over
    got = _child({"ROCKY7_CACHE_DIR": str(tmp_path / "unused"), "NUMBA_CACHE_DIR": str(blocker / "numba")})
    assert got["numba_cache_dir"] == str(blocker / "numba")
    _correct(got)
    for _hits, _misses, path in got["stats"].values():
        assert not Path(path).is_relative_to(blocker) and not Path(path).is_relative_to(tmp_path / "unused")


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="needs POSIX permissions that bind (root writes into read-only folders)")
def test_no_writable_cache_anywhere_compiles_in_every_process(tmp_path: Path) -> None:
    # no folder numba may cache in: no writable NUMBA_CACHE_DIR, no home cache folder, and a copy of the
    # package in read-only folders (no __pycache__ beside the source).  The kernels are compiled in the
    # process, it says so, and the results are still right.
    blocker = tmp_path / "file"
    blocker.write_text("no folder here")
    env = {"ROCKY7_CACHE_DIR": str(blocker), "HOME": str(blocker), "XDG_CACHE_HOME": str(blocker),
           "PYTHONDONTWRITEBYTECODE": "1"}
    tree = tmp_path / "tree"
    for pkg in ("rocky7", "dsl"):
        shutil.copytree(ROOT / pkg, tree / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    dirs = [d for d in tree.rglob("*") if d.is_dir()] + [tree]
    for d in dirs:
        d.chmod(stat.S_IRUSR | stat.S_IXUSR)
    try:
        got = _child(env, str(tree))
    finally:
        for d in dirs:
            d.chmod(stat.S_IRWXU)
    _correct(got)
    assert got["compiled"] == _TITLES
    assert got["stderr"].count("numba cannot cache") == len(_TITLES)


def test_numba_cache_dir_is_the_cache_roots_unless_the_user_set_it(monkeypatch: pytest.MonkeyPatch,
                                                                     tmp_path: Path) -> None:
    from rocky7.cache_files import use_numba_cache_dir

    monkeypatch.setenv("ROCKY7_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    use_numba_cache_dir()
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "numba")
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/somewhere/of/the/users")
    use_numba_cache_dir()
    assert os.environ["NUMBA_CACHE_DIR"] == "/somewhere/of/the/users"


def test_no_kernel_is_compiled_with_fast_math() -> None:
    """Issue 15's exactness contract: every kernel (and the matcher's inlined helper) compiles with
    numba's default, no fast-math flag (no contraction, no reassociation); the matcher's outputs are then
    the same bits on every CPU (tests/test_stereo_stages.py checks them against a NumPy reference)."""
    from rocky7.cache_files import load_kernels, _KERNELS
    from rocky7.rover.vision import match_kernel

    load_kernels()
    assert sorted(k.title for k in _KERNELS) == _TITLES
    for k in _KERNELS:
        assert not k.dispatcher.targetoptions.get("fastmath"), (k.title, k.dispatcher.targetoptions)
    assert not match_kernel._q8.targetoptions.get("fastmath")
