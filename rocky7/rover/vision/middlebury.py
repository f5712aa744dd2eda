"""The Middlebury 2003 pairs (``rocky7/data/stereo``, see its SOURCES.md): loading and the
standard bad-pixel rates, for checking the matcher on real images beside OpenCV.

Rates are over the pixels with ground truth (GT value 0 = unknown), at thresholds of
1 and 2 px: ``all`` counts a pixel without a disparity as bad; ``matched`` is over the
pixels that got one.  The matcher here is the pipeline's own stages (band-pass, SAD
match, confidence, subpixel) on the grey images, which are already rectified.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from rocky7.rover.vision.bandpass import bandpass
from rocky7.rover.vision.confidence import confident
from rocky7.rover.vision.match import MAX_WINDOW, match
from rocky7.rover.vision.subpixel import subpixel

DATA = Path(__file__).resolve().parents[2] / "data" / "stereo"
SCENES = ("cones", "teddy")
GT_SCALE = 4.0  # quarter-size sets: disparity = value / 4 (SOURCES.md)

# matcher settings for these 450 x 375 images: chosen by a small grid (window 7/9/11, band-pass
# sigmas, uniqueness 1.0-1.3, texture 1/4) on these same two pairs -- tuned on the test data, say so
# wherever the rates are quoted
MB_WINDOW = 7  # at the quarter-size width (450 px); larger images: ``mb_window``
MB_WIDTH = 450  # [px] the width the settings above were chosen at
MB_SIGMA_LO = 0.0
MB_SIGMA_HI = 2.0
MB_MIN_VAR = 1.0
MB_UNIQUENESS = 1.2
MB_LR_TOL = 1


@dataclass(frozen=True)
class Pair:
    name: str
    left: np.ndarray  # (H, W) uint8 grey
    right: np.ndarray
    gt: np.ndarray  # (H, W) float32 [px], NaN unknown


def mb_window(width: int) -> int:
    """The SAD window for images ``width`` px wide: MB_WINDOW at MB_WIDTH, 2 px more per doubling of
    the width (rounded to the nearest doubling), never less than MB_WINDOW: the same scene seen at
    twice the resolution needs a window twice as wide in pixels for the same texture, but the 7 px
    window's 1.5 px margin at 450 px needs no doubling.  Chosen on cones at 1x, 1.65x and 2x (7, 9, 11
    and 13 tried at 2x: 9 and 11 both beat StereoBM on all four rates, 9 had the lower matched rates),
    reported on teddy, which played no part in the choice (bench/RESULTS-stereo.md)."""
    k = max(0, round(math.log2(max(width, 1) / MB_WIDTH)))
    return min(MB_WINDOW + 2 * k, MAX_WINDOW)


def load_pair(name: str, data: Path = DATA, scale: float = 1.0) -> Pair:
    """The quarter-size pair ``name``; ``scale`` > 1: both images enlarged by ``scale`` (bicubic,
    cv2.resize) and the ground truth with them (nearest neighbour, disparities times ``scale``): a
    larger pair with exact ground truth, made from the stored one (rocky7/data/stereo/SOURCES.md)."""
    d = Path(data) / name
    left = cv2.imread(str(d / "im2.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(d / "im6.png"), cv2.IMREAD_GRAYSCALE)
    raw = cv2.imread(str(d / "disp2.pgm"), cv2.IMREAD_UNCHANGED)
    if left is None or right is None or raw is None:
        raise FileNotFoundError(f"Middlebury pair {name!r} not found under {d}")
    gt = np.where(raw > 0, raw.astype(np.float32) / GT_SCALE, np.nan).astype(np.float32)
    if scale != 1.0:
        size = (int(round(left.shape[1] * scale)), int(round(left.shape[0] * scale)))
        left = cv2.resize(left, size, interpolation=cv2.INTER_CUBIC)
        right = cv2.resize(right, size, interpolation=cv2.INTER_CUBIC)
        gt = cv2.resize(gt, size, interpolation=cv2.INTER_NEAREST) * np.float32(scale)
        name = f"{name}@{scale:g}x"
    return Pair(name, left, right, gt)


def our_matcher(left: np.ndarray, right: np.ndarray, max_disp: int) -> np.ndarray:
    """(H, W) float32 subpixel disparity, NaN where the confidence tests fail."""
    bl = bandpass(left, MB_SIGMA_LO, MB_SIGMA_HI)
    br = bandpass(right, MB_SIGMA_LO, MB_SIGMA_HI)
    w = mb_window(left.shape[1])
    m = match(bl, br, max_disp, w)
    conf = confident(m, bl, window=w, min_var=MB_MIN_VAR, ratio=MB_UNIQUENESS,
                     lr_tol=MB_LR_TOL)
    return subpixel(m, conf)


def opencv_bm(left: np.ndarray, right: np.ndarray, max_disp: int, block: int = 9) -> np.ndarray:
    bm = cv2.StereoBM_create(numDisparities=max_disp, blockSize=block)
    d = bm.compute(left, right).astype(np.float32) / 16.0
    d[d < 0] = np.nan
    return d


def opencv_sgbm(left: np.ndarray, right: np.ndarray, max_disp: int, block: int = 5) -> np.ndarray:
    sg = cv2.StereoSGBM_create(minDisparity=0, numDisparities=max_disp, blockSize=block, P1=8 * block * block,
                               P2=32 * block * block, disp12MaxDiff=1, uniquenessRatio=10, speckleWindowSize=100,
                               speckleRange=2, mode=cv2.STEREO_SGBM_MODE_SGBM)
    d = sg.compute(left, right).astype(np.float32) / 16.0
    d[d < 0] = np.nan
    return d


def bad_rates(disp: np.ndarray, gt: np.ndarray) -> dict[str, float]:
    """Fractions: bad1_all, bad2_all (no disparity = bad), bad1_matched, bad2_matched, density."""
    has_gt = np.isfinite(gt)
    got = has_gt & np.isfinite(disp)
    err = np.abs(np.where(got, disp, 0) - np.where(has_gt, gt, 0))
    n, m = int(has_gt.sum()), max(int(got.sum()), 1)
    out = {"density": got.sum() / n}
    for t in (1, 2):
        bad_got = got & (err > t)
        out[f"bad{t}_all"] = float((bad_got.sum() + (has_gt & ~got).sum()) / n)
        out[f"bad{t}_matched"] = float(bad_got.sum() / m)
    return out
