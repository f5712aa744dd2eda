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

import threading
from functools import lru_cache

import cv2
import numpy as np

from rocky7.rover.vision.buffers import recycled, scratch
from rocky7.rover.vision.match import MatchResult, on_pool, row_stripes

# project choice: weight of one pixel of these stages against one cost term of the matcher's kernel
# (measured ~30 ns per pixel against ~0.8 ns per cost term), for deciding when threads pay off
STAGE_WORK = 40


@lru_cache(maxsize=8)
def _flat_index(H: int, W: int) -> np.ndarray:
    """(H, W) int32 flat index of every pixel (read-only, shared)."""
    idx = np.arange(H * W, dtype=np.int32).reshape(H, W)
    idx.flags.writeable = False
    return idx


def left_right_check(disp_left: np.ndarray, disp_right: np.ndarray, tol: int = 1) -> np.ndarray:
    """(H, W) bool: |d_L(x) - d_R(x - d_L(x))| <= tol (both (H, W) int16, -1 = none).  The temporaries
    are this thread's scratch and the result a recycled array (buffers.py: fresh ones cost ~300 page
    faults a call on a 450 x 375 image, more than the test itself)."""
    H, W = disp_left.shape
    dl = np.asarray(disp_left, np.int16)
    # d_R at (y, x - d_L): a flat gather; where x - d_L < 0 the index is wrong but the pixel fails anyway
    idx = np.subtract(_flat_index(H, W), dl, out=scratch("lr.index", (H, W), np.int32))
    back = np.take(np.asarray(disp_right, np.int16).ravel(), idx, mode="clip",
                   out=scratch("lr.back", (H, W), np.int16))
    ok = np.greater_equal(dl, 0, out=recycled("lr.ok", (H, W), np.bool_))
    t = scratch("lr.test", (H, W), np.bool_)
    ok &= np.less_equal(dl, np.arange(W, dtype=np.int16), out=t)
    ok &= np.greater_equal(back, 0, out=t)
    diff = np.subtract(back, dl, out=back)
    np.abs(diff, out=diff)
    ok &= np.less_equal(diff, tol, out=t)
    return ok


_BUFFERS = threading.local()


def _buffers(shape: tuple[int, ...]) -> list[np.ndarray]:
    """Three float32 images of ``shape``, this thread's, kept between calls: on a large image fresh
    temporaries are fresh pages each time, and their page faults took a third of the texture test."""
    got = getattr(_BUFFERS, "arrays", None)
    if got is None or got[0].shape != shape:
        got = _BUFFERS.arrays = [np.empty(shape, np.float32) for _ in range(3)]
    return got


def texture_mask(img: np.ndarray, window: int, min_var: float) -> np.ndarray:
    """(H, W) bool: local variance of ``img`` over the window >= ``min_var``, i.e.
    box(f * f) - box(f)^2 >= min_var (box: the window's mean, cv2.boxFilter)."""
    f = np.asarray(img, np.float32)
    sq, m, m2 = _buffers(f.shape)
    np.multiply(f, f, out=sq)
    cv2.boxFilter(f, -1, (window, window), dst=m)
    cv2.boxFilter(sq, -1, (window, window), dst=m2)
    np.multiply(m, m, out=sq)
    np.subtract(m2, sq, out=sq)
    return sq >= min_var


def uniqueness_mask(best: np.ndarray, second: np.ndarray, disp: np.ndarray, ratio: float) -> np.ndarray:
    """(H, W) bool: best * ratio < second, the lowest cost over |d - disp| > 1 (True when there is no
    competitor: ``second`` = INVALID_COST)."""
    return (disp >= 0) & (np.asarray(best, np.float32) * np.float32(ratio) < second)


def confident(m: MatchResult, left_bp: np.ndarray, *, window: int, min_var: float, ratio: float,
              lr_tol: int = 1) -> np.ndarray:
    """All three tests on a match: (H, W) bool.  On a large image (see ``match.row_stripes``) the
    texture test runs on another thread while this one does the other two."""
    H, W = m.disparity.shape
    if len(row_stripes(H, H * W * STAGE_WORK)) > 2:
        tex = on_pool(texture_mask, left_bp, window, min_var)
        ok = left_right_check(m.disparity, m.disparity_right, lr_tol)
        ok &= uniqueness_mask(m.best, m.second, m.disparity, ratio)
        ok &= tex.result()
        return ok
    return (left_right_check(m.disparity, m.disparity_right, lr_tol) & texture_mask(left_bp, window, min_var)
            & uniqueness_mask(m.best, m.second, m.disparity, ratio))
