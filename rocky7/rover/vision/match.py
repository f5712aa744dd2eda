"""Stage 4: integer disparity by correlation over a window.

Cost: sum of absolute differences (SAD) of the band-passed images over a
``window`` x ``window`` box.  The whole cost volume is built at once: a strided
view of the right image gives every shift x - d for all d (no copy), one NumPy
subtraction gives all absolute differences, laid out (H, D, W) so that a single
``cv2.boxFilter`` over the (H, D * W) image sums every window of every disparity
(running sums, O(1) per pixel whatever the window; its horizontal pass mixes
neighbouring disparities only within window/2 of the image's left and right edges,
pixels that are marked invalid anyway).  Disparity d means x_right = x_left - d.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

INVALID_COST = np.float32(3.0e38)


@dataclass(frozen=True)
class MatchResult:
    disparity: np.ndarray  # (H, W) int16 [px] best integer disparity (-1 where no valid match)
    volume: np.ndarray  # (H, D, W) float32 aggregated SAD cost (INVALID_COST where undefined)
    best: np.ndarray  # (H, W) float32 cost at the best disparity


def cost_volume(left: np.ndarray, right: np.ndarray, max_disp: int, window: int,
                valid_left: np.ndarray | None = None, valid_right: np.ndarray | None = None) -> np.ndarray:
    """(H, D, W) float32 window-summed |L(x) - R(x - d)| for d = 0 .. max_disp - 1.

    ``left``, ``right`` : (H, W) float32 (band-passed) images.  Entries whose window
    leaves the image, or touches an invalid pixel (``valid_*`` masks), are INVALID_COST.
    """
    H, W = left.shape
    D = int(max_disp)
    L = np.ascontiguousarray(left, dtype=np.float32)
    Rpad = np.zeros((H, W + D), np.float32)
    Rpad[:, D:] = right
    view = np.lib.stride_tricks.sliding_window_view(Rpad, W, axis=1)  # (H, D + 1, W): start s -> Rpad[:, s:s+W]
    shifted = view[:, D:0:-1, :]  # d = 0..D-1 -> start D - d
    # each disparity's row is padded with D columns, so that the right image's view of the volume
    # (C_R(d, x) = C(d, x + d)) is a zero-copy sheared view (see right_disparity)
    ad = np.zeros((H, D, W + D), np.float32)
    np.abs(np.subtract(L[:, None, :], shifted, out=ad[:, :, :W]), out=ad[:, :, :W])
    buf = cv2.boxFilter(ad.reshape(H, D * (W + D)), -1, (window, window), normalize=False,
                        borderType=cv2.BORDER_CONSTANT).reshape(H, D, W + D)
    buf[:, :, W:] = INVALID_COST
    vol = buf[:, :, :W]
    half = window // 2
    x = np.arange(W)[None, :]
    d = np.arange(D)[:, None]
    bad = (x < d + half) | (x >= W - half)  # (D, W)
    bad_rows = np.zeros(H, bool)
    bad_rows[:half] = True
    bad_rows[H - half:] = True
    vol[:, bad] = INVALID_COST
    vol[bad_rows] = INVALID_COST
    if valid_left is not None or valid_right is not None:
        inv = np.zeros((H, D, W), bool)
        k = np.ones((window, window), np.uint8)
        if valid_left is not None:
            okl = cv2.erode(valid_left.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
            inv |= ~okl[:, None, :]
        if valid_right is not None:
            okr = cv2.erode(valid_right.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
            okr_pad = np.zeros((H, W + D), bool)
            okr_pad[:, D:] = okr
            inv |= ~np.lib.stride_tricks.sliding_window_view(okr_pad, W, axis=1)[:, D:0:-1, :]
        vol[inv] = INVALID_COST
    return vol


def winner_take_all(vol: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best disparity (H, W) int16 and its cost; -1 where every disparity is invalid."""
    d = np.argmin(vol, axis=1)
    best = np.take_along_axis(vol, d[:, None, :], axis=1)[:, 0, :]
    disp = d.astype(np.int16)
    disp[best >= INVALID_COST] = -1
    return disp, best


def match(left: np.ndarray, right: np.ndarray, max_disp: int, window: int = 7,
          valid_left: np.ndarray | None = None, valid_right: np.ndarray | None = None) -> MatchResult:
    """Integer disparity of the left image (x_right = x_left - d), with the cost volume kept for the
    confidence and subpixel stages."""
    vol = cost_volume(left, right, max_disp, window, valid_left, valid_right)
    disp, best = winner_take_all(vol)
    return MatchResult(disp, vol, best)


def right_disparity(vol: np.ndarray) -> np.ndarray:
    """Best disparity of every RIGHT image pixel from the same volume: C_R(d, x_r) = C(d, x_r + d)."""
    H, D, W = vol.shape
    s0, s1, s2 = vol.strides
    if s2 == vol.itemsize and s1 >= (W + D) * s2 and vol.base is not None:
        # padded layout of cost_volume: a sheared view, no copy; columns beyond W read the padding
        volr = np.lib.stride_tricks.as_strided(vol, shape=(H, D, W), strides=(s0, s1 + s2, s2), writeable=False)
    else:
        x = np.arange(W)[None, :] + np.arange(D)[:, None]  # (D, W) left column of right pixel x_r at d
        xc = np.minimum(x, W - 1)
        volr = np.take_along_axis(vol, np.broadcast_to(xc[None], (H, D, W)), axis=2)
        volr = np.where((x < W)[None], volr, INVALID_COST)
    d = np.argmin(volr, axis=1).astype(np.int16)
    best = np.take_along_axis(volr, d[:, None, :].astype(np.intp), axis=1)[:, 0, :]
    d[best >= INVALID_COST] = -1
    return d
