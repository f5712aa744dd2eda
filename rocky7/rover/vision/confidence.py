"""Stage 5: which integer disparities to trust.

Three tests, each a function (thresholds are project choices, in ``PipelineConfig``):

* left-right consistency: matching the right image against the left must give the
  same disparity within ``tol`` px (occlusions and mismatches fail);
* texture: the band-passed left image's variance over the window must reach
  ``min_var`` [DN^2] (flat sky, black or saturated areas fail);
* uniqueness: the best cost must beat the best cost outside d +- 1 by the factor
  ``ratio`` (repetitive texture fails).

The matcher (``match.match``) computes the right image's winners, the best cost and the
best cost outside d +- 1 in its one pass over the costs; these tests only compare them.
"""

from __future__ import annotations

import cv2
import numpy as np

from rocky7.rover.vision.match import MatchResult


def left_right_check(disp_left: np.ndarray, disp_right: np.ndarray, tol: int = 1) -> np.ndarray:
    """(H, W) bool: |d_L(x) - d_R(x - d_L(x))| <= tol (both (H, W) int, -1 = none)."""
    H, W = disp_left.shape
    d = disp_left.astype(np.int32)
    ok = (d >= 0) & (d <= np.arange(W, dtype=np.int32))  # a match x - d inside the image
    idx = np.arange(H * W, dtype=np.int32).reshape(H, W) - d  # flat index of (y, x - d)
    back = np.take(np.asarray(disp_right).ravel(), np.where(ok, idx, 0)).astype(np.int32)
    return ok & (back >= 0) & (np.abs(back - d) <= tol)


def texture_mask(img: np.ndarray, window: int, min_var: float) -> np.ndarray:
    """(H, W) bool: local variance of ``img`` over the window >= ``min_var``."""
    f = np.asarray(img, np.float32)
    m = cv2.boxFilter(f, -1, (window, window))
    m2 = cv2.boxFilter(f * f, -1, (window, window))
    return (m2 - m * m) >= min_var


def uniqueness_mask(best: np.ndarray, second: np.ndarray, disp: np.ndarray, ratio: float) -> np.ndarray:
    """(H, W) bool: best * ratio < second, the lowest cost over |d - disp| > 1 (True when there is no
    competitor: ``second`` = INVALID_COST)."""
    return (disp >= 0) & (np.asarray(best, np.float32) * np.float32(ratio) < second)


def confident(m: MatchResult, left_bp: np.ndarray, *, window: int, min_var: float, ratio: float,
              lr_tol: int = 1) -> np.ndarray:
    """All three tests on a match: (H, W) bool."""
    return (left_right_check(m.disparity, m.disparity_right, lr_tol) & texture_mask(left_bp, window, min_var)
            & uniqueness_mask(m.best, m.second, m.disparity, ratio))
