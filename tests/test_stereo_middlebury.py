"""The matcher on real images: Middlebury 2003 cones and teddy (quarter size), 64 disparities,
beside cv2.StereoBM (block 9) and cv2.StereoSGBM on the same images.

Bounds: over the pixels with ground truth, counting pixels without a disparity as bad,
the >1 px rate stays below 0.30 (cones) / 0.33 (teddy) (measured 0.255 / 0.292) and is no
worse than StereoBM's (the issue's goal); over the pixels that got a disparity the
>1 px rate stays below 0.10 / 0.16 (measured 0.080 / 0.135: we keep 81 % of the pixels
where BM keeps 71-75 %, and pay for the extra ones near depth edges)."""

import numpy as np
import pytest

from rocky7.rover.vision import middlebury as mb

BOUND_ALL = {"cones": 0.30, "teddy": 0.33}
BOUND_MATCHED = {"cones": 0.10, "teddy": 0.16}


def test_data_is_in_the_repository():
    for name in mb.SCENES:
        p = mb.load_pair(name)
        assert p.left.shape == (375, 450) and p.gt.shape == (375, 450)
        assert np.nanmax(p.gt) == pytest.approx({"cones": 55.0, "teddy": 52.75}[name])
    assert (mb.DATA / "SOURCES.md").exists()


def test_bad_rates_on_a_hand_made_case():
    gt = np.array([[1.0, 2.0, np.nan, 4.0]])
    disp = np.array([[1.5, 4.0, 3.0, np.nan]])
    r = mb.bad_rates(disp, gt)
    assert r["bad1_all"] == pytest.approx(2 / 3) and r["bad1_matched"] == pytest.approx(1 / 2)
    assert r["bad2_all"] == pytest.approx(1 / 3)


@pytest.mark.slow
@pytest.mark.parametrize("name", mb.SCENES)
def test_matcher_against_ground_truth_and_stereobm(name):
    p = mb.load_pair(name)
    ours = mb.bad_rates(mb.our_matcher(p.left, p.right, 64), p.gt)
    bm = mb.bad_rates(mb.opencv_bm(p.left, p.right, 64), p.gt)
    assert ours["bad1_all"] < BOUND_ALL[name]
    assert ours["bad1_matched"] < BOUND_MATCHED[name]
    assert ours["bad1_all"] <= bm["bad1_all"] and ours["bad2_all"] <= bm["bad2_all"]
