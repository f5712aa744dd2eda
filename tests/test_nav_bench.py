"""A small version of the navigation benchmark (bench/bench_nav.py): two goals per Viking terrain type,
ORACLE perception, each a one-goto mission to a goal that a wide corridor leads to (the benchmark's own
grid search on the ground truth).  Every goal is reached, and nothing is hit: with oracle perception the
hazards are exactly the rocks the contact model stops (rocky7/obstacles.py), so a collision would be a
navigation defect.  (Seeds 0 and 2: of the tuning set, bench/RESULTS-nav.md.)"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import bench_nav  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("terrain", ["mars_nominal", "vl1", "vl2"])
@pytest.mark.parametrize("seed", [0, 2])
def test_goal_reached_without_collision(tmp_path, terrain, seed):
    case = bench_nav.make_case(terrain, seed)
    assert case is not None
    # the benchmark's goal: 4-9 m from the start, its grid path no shorter than the straight line (less a cell)
    assert bench_nav.MIN_GOAL <= case.straight <= bench_nav.MAX_GOAL
    assert case.grid_path >= case.straight - bench_nav.CELL
    r = bench_nav.run_case((case, "oracle", str(tmp_path)))
    assert r["status"] == "success", r["reason"]
    assert r["collisions"] == 0
    assert math.isfinite(r["distance"]) and r["distance"] >= case.straight - 0.25 - 0.1
