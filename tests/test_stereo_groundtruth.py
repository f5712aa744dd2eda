"""The pipeline against ground truth on every terrain type.

Views: per terrain 16 (front and rear pairs alternating): 10 aimed at a rock at least 12 cm
high placed 0-40 cm beyond the vehicle's front (hazards to find), 6 at random poses.  Truth
comes from the renderer's true depth through the TRUE lens and mount, binned and analysed
by the same elevation / hazard / classification stages (``camera.ground_truth_view``).

Bounds (measured values on seed 1 in bench/RESULTS-stereo.md, about half the bound):
* disparity: fraction of confident pixels off by > 1 px below 0.12 (median over views)
  and below 0.25 in every view: rock edges and the occlusion shadows behind rocks
  are where a 7 px window fails; most views measure 0.02-0.06.
* elevation: median |error| over cells known in both maps within 1.5 m below 2 cm,
  the depth resolution of a 5 cm baseline at 1 m and a quarter pixel (1.5 cm).
* centre-region hazards (obstacle >= 0.5) over all rocky views: recall >= 0.75 and
  precision >= 0.75; the threshold sits on a fuzzy membership, so a view whose true
  membership is within 0.2 of 0.5 may fall either side and is not counted.
"""

import math

import cv2
import numpy as np
import pytest

from rocky7.harness.stereo_bench import ground_truth_view
from rocky7.rover.vision.pipeline import StereoPipeline
from rocky7.world import camera as cam
from rocky7.world.terrain import load_terrain

TERRAINS = ("flat", "mars_nominal", "vl1", "vl2")


@pytest.fixture(scope="module")
def pipes():
    return {e: StereoPipeline(e) for e in ("front", "rear")}


def views(t, rng, n=16):
    big = [r for r in t.rocks if r.height > 0.12 and 1 < r.x < t.width - 1 and 2 < r.y < t.length - 2]
    for i in range(n):
        end = "front" if i % 2 == 0 else "rear"
        if big and i < 10:
            r = big[int(rng.integers(len(big)))]
            travel = rng.uniform(-math.pi, math.pi)
            dist = 0.305 + r.diameter / 2 + rng.uniform(0.0, 0.4)
            x, y = r.x - math.cos(travel) * dist, r.y - math.sin(travel) * dist
        else:
            x, y, travel = rng.uniform(1, t.width - 1), rng.uniform(2, t.length - 2), rng.uniform(-math.pi, math.pi)
        heading = travel if end == "front" else travel + math.pi
        yield end, cam.rover_pose_on_terrain(t, x, y, heading)


def evaluate(name, pipes):
    t = load_terrain(name, seed=1)
    rng = np.random.default_rng(5)
    rows = []
    for end, wfr in views(t, rng):
        p = pipes[end]
        c = cam.capture_stereo(t, wfr, end=end, rng=rng)
        res = p.process(c.left, c.right)
        gt = ground_truth_view(c, p)
        ok = np.isfinite(res.disparity) & np.isfinite(gt.disparity)
        bad = float((np.abs(res.disparity - gt.disparity)[ok] > 1).mean())
        e, g = res.elevation.height, gt.elevation.height
        x, _ = p.config.grid.centres()
        both = np.isfinite(e) & np.isfinite(g) & (x < 1.5)
        # cell level, over the three regions, 1 cell tolerance (a hazard edge may fall either side)
        reg = p.regions.centre | p.regions.left | p.regions.right
        k3 = np.ones((3, 3), np.uint8)
        he, hg = res.hazards.hazard & reg, gt.hazards.hazard & reg
        near_e = cv2.dilate(he.astype(np.uint8), k3) > 0
        near_g = cv2.dilate(hg.astype(np.uint8), k3) > 0
        rows.append(dict(bad=bad, elev=float(np.median(np.abs(e - g)[both])),
                         rep=res.classification.centre.obstacle, true=gt.classification.centre.obstacle,
                         unk=res.classification.centre.unknown,
                         cells_true=int(hg.sum()), cells_found=int((hg & near_e).sum()),
                         cells_rep=int(he.sum()), cells_right=int((he & near_g).sum())))
    return rows


@pytest.fixture(scope="module")
def results(pipes):
    return {name: evaluate(name, pipes) for name in TERRAINS}


@pytest.mark.slow
@pytest.mark.parametrize("name", TERRAINS)
def test_disparity_and_elevation_error(results, name):
    rows = results[name]
    bad = [r["bad"] for r in rows]
    assert np.median(bad) < 0.12 and max(bad) < 0.25, bad
    elev = [r["elev"] for r in rows]
    assert np.median(elev) < 0.02 and max(elev) < 0.03, elev


@pytest.mark.slow
def test_flat_terrain_is_clear_and_known(results):
    """Flat ground (no rock): every view known, and at most one of the 16 with a false centre obstacle.  Measured:
    none before session 23's rock rims (vision/hazards.py, "Rim"); since, one view (0.64), where a 5-cell
    mismatch 0.4 m ahead grows over the raised cells of its own mismatched heights."""
    rows = results["flat"]
    assert all(r["unk"] < 0.2 for r in rows)
    assert sum(r["rep"] >= 0.5 for r in rows) <= 1, [r["rep"] for r in rows]


@pytest.mark.slow
def test_centre_hazard_recall_and_precision(results):
    tp = fn = fp = 0
    for name in TERRAINS:
        for r in results[name]:
            if abs(r["true"] - 0.5) < 0.2:
                continue  # borderline membership: either answer is right
            t, p = r["true"] >= 0.5, r["rep"] >= 0.5
            tp += t and p
            fn += t and not p
            fp += p and not t
    assert tp + fn >= 6, "the rock-aimed views must contain true hazards"
    assert tp / (tp + fn) >= 0.75
    assert tp / max(tp + fp, 1) >= 0.75


@pytest.mark.slow
def test_hazard_cells_recall_and_precision(results):
    """Cell level over the three regions, with one cell (4 cm) of tolerance: at least 75 % of the
    true hazard cells have a reported one next to them, and 75 % of the reported ones a true one
    (measured 0.74-1.0 recall and 0.90-0.93 precision per terrain on seed 1, bench/RESULTS-stereo.md)."""
    rows = [r for name in TERRAINS for r in results[name]]
    ct, cf = sum(r["cells_true"] for r in rows), sum(r["cells_found"] for r in rows)
    cr, cc = sum(r["cells_rep"] for r in rows), sum(r["cells_right"] for r in rows)
    assert ct > 50 and cr > 50
    assert cf / ct >= 0.75 and cc / cr >= 0.75
