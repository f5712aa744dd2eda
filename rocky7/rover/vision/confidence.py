"""Stage 5: which integer disparities to trust.

Three tests, each a function (thresholds are project choices, in ``PipelineConfig``):

* left-right consistency: matching the right image against the left must give the
  same disparity within ``tol`` px (occlusions and mismatches fail);
* texture: the band-passed left image's variance over the window must reach
  ``min_var`` [DN^2] (flat sky, black or saturated areas fail);
* uniqueness: the best cost must beat the best cost outside d +- 1 by the factor
  ``ratio`` (repetitive texture fails).
"""

from __future__ import annotations

import cv2
import numpy as np

from rocky7.rover.vision.match import INVALID_KEY, costs, gather, right_disparity, scatter


def left_right_check(disp_left: np.ndarray, vol: np.ndarray, tol: int = 1) -> np.ndarray:
    """(H, W) bool: |d_L(x) - d_R(x - d_L(x))| <= tol."""
    dr = right_disparity(vol)
    H, W = disp_left.shape
    xr = np.arange(W)[None, :] - disp_left.astype(np.intp)
    ok = (disp_left >= 0) & (xr >= 0)
    back = np.take_along_axis(dr, np.clip(xr, 0, W - 1), axis=1)
    return ok & (back >= 0) & (np.abs(back - disp_left) <= tol)


def texture_mask(img: np.ndarray, window: int, min_var: float) -> np.ndarray:
    """(H, W) bool: local variance of ``img`` over the window >= ``min_var``."""
    f = img.astype(np.float32)
    m = cv2.boxFilter(f, -1, (window, window))
    m2 = cv2.boxFilter(f * f, -1, (window, window))
    return (m2 - m * m) >= min_var


def uniqueness_mask(vol: np.ndarray, disp: np.ndarray, ratio: float) -> np.ndarray:
    """(H, W) bool: best * ratio < min cost over |d - best| > 1 (or no competitor at all)."""
    H, D, W = vol.shape
    d = np.clip(disp.astype(np.intp), 0, D - 1)
    best = costs(gather(vol, d))
    # mask d - 1, d, d + 1 in place (no copy of the volume), take the min, put them back
    idx = [np.clip(d + k, 0, D - 1) for k in (-1, 0, 1)]
    saved = [gather(vol, i) for i in idx]
    for i in idx:
        scatter(vol, i, INVALID_KEY)
    second = costs(vol.min(axis=1))
    for i, v in zip(idx[::-1], saved[::-1]):
        scatter(vol, i, v)
    return (disp >= 0) & (best.astype(np.float32) * np.float32(ratio) < second)


def confident(disp: np.ndarray, vol: np.ndarray, left_bp: np.ndarray, *, window: int, min_var: float,
              ratio: float, lr_tol: int = 1) -> np.ndarray:
    """All three tests: (H, W) bool."""
    return (left_right_check(disp, vol, lr_tol) & texture_mask(left_bp, window, min_var)
            & uniqueness_mask(vol, disp, ratio))
