"""Stage 4: integer disparity by correlation over a window.

Cost: sum of absolute differences (SAD) of the band-passed images over a
``window`` x ``window`` box.  The band-passed images are quantised to 8 bits
(``quantise``: +-4 standard deviations of the left image span 0..255, so a
difference saturates at 255 — a truncated SAD, robust to outliers), the absolute
differences of every shift come from one ``cv2.absdiff`` per disparity, laid out
(H, D, W + D) so that a single ``cv2.boxFilter`` over the (H, D * (W + D)) image sums
every window of every disparity (running sums, O(1) per pixel whatever the window;
its horizontal pass mixes neighbouring disparities only inside the padding and
within window/2 of the image edges, entries that are marked invalid anyway).

The volume holds int32 *keys*: cost << DISP_BITS | d.  A plain ``min`` over the
disparity axis then gives the best cost and its disparity at once (NumPy's min
reduction is several times faster than argmin along a middle axis), for the left
image and, through a zero-copy sheared view (C_R(d, x) = C(d, x + d), possible
because of the padding), for the right image.  Disparity d means x_right = x_left - d.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

DISP_BITS = 7  # low bits of a key hold d: up to 128 disparities
DISP_MASK = (1 << DISP_BITS) - 1
MAX_DISP = 1 << DISP_BITS
INVALID_COST = 1 << 22  # [cost units] above any window sum (255 * 15 * 15 < 2**16)
INVALID_KEY = np.int32(INVALID_COST << DISP_BITS)


@dataclass(frozen=True)
class MatchResult:
    disparity: np.ndarray  # (H, W) int16 [px] best integer disparity (-1 where no valid match)
    volume: np.ndarray  # (H, D, W) int32 keys: aggregated SAD << DISP_BITS | d (see module docstring)
    best: np.ndarray  # (H, W) int32 cost at the best disparity


def quantise(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both band-passed images to uint8 with one common scale: 128 + 32 * value / std(left)."""
    std = float(np.std(left))
    s = np.float32(32.0 / std) if std > 1e-6 else np.float32(1.0)
    q = [cv2.convertScaleAbs(np.asarray(img, np.float32) * s + np.float32(128.0)) for img in (left, right)]
    # convertScaleAbs takes |x|; values are >= 0 after +128 except beyond -4 std: clip those to 0
    for img, out in zip((left, right), q):
        out[np.asarray(img, np.float32) * s < -128.0] = 0
    return q[0], q[1]


def cost_volume(left: np.ndarray, right: np.ndarray, max_disp: int, window: int,
                valid_left: np.ndarray | None = None, valid_right: np.ndarray | None = None) -> np.ndarray:
    """(H, D, W) int32 keys of the window-summed |L(x) - R(x - d)| for d = 0 .. max_disp - 1.

    ``left``, ``right`` : (H, W) float32 band-passed images (or uint8, used as they are).
    Entries whose window leaves the image, or whose pixel is invalid in either image
    (``valid_*`` masks, (H, W) bool), hold INVALID_COST.  The returned array is a view of
    a padded buffer (see ``right_disparity``).
    """
    H, W = left.shape
    D = int(max_disp)
    if not 1 <= D <= MAX_DISP:
        raise ValueError(f"max_disp must be 1..{MAX_DISP}, not {D}")
    if left.dtype == np.uint8 and right.dtype == np.uint8:
        Lq, Rq = left, right
    else:
        Lq, Rq = quantise(left, right)
    ad = np.zeros((H, D, W + D), np.uint8)
    for d in range(D):
        ad[:, d, d:W] = cv2.absdiff(Lq[:, d:], Rq[:, : W - d])
    buf = cv2.boxFilter(ad.reshape(H, D * (W + D)), cv2.CV_32S, (window, window), normalize=False,
                        borderType=cv2.BORDER_CONSTANT).reshape(H, D, W + D)
    buf <<= DISP_BITS
    buf |= np.arange(D, dtype=np.int32)[None, :, None]
    half = window // 2
    inv = INVALID_KEY
    buf[:, :, W - half:] |= inv  # right edge and the padding
    for d in range(D):
        buf[:, d, : d + half] |= inv  # the right window would leave the image
    buf[:half] |= inv
    buf[H - half:] |= inv
    vol = buf[:, :, :W]
    k = np.ones((window, window), np.uint8)
    if valid_left is not None:
        okl = cv2.erode(valid_left.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
        vt = vol.transpose(0, 2, 1)
        vt[~okl] |= inv
    if valid_right is not None:
        okr = cv2.erode(valid_right.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
        sheared = _sheared(vol, writeable=True).transpose(0, 2, 1)
        sheared[~okr] |= inv
    return vol


def _sheared(vol: np.ndarray, writeable: bool = False) -> np.ndarray | None:
    """The right image's view C_R(d, x) = C(d, x + d) of a padded volume, or None if not padded."""
    H, D, W = vol.shape
    s0, s1, s2 = vol.strides
    if s2 == vol.itemsize and s1 >= (W + D) * s2 and vol.base is not None:
        return np.lib.stride_tricks.as_strided(vol, shape=(H, D, W), strides=(s0, s1 + s2, s2), writeable=writeable)
    return None


def costs(keys: np.ndarray) -> np.ndarray:
    """The aggregated SAD of keys (any shape)."""
    return keys >> DISP_BITS


def _decode(kmin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    disp = (kmin & DISP_MASK).astype(np.int16)
    best = kmin >> DISP_BITS
    disp[best >= INVALID_COST] = -1
    return disp, best


def winner_take_all(vol: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Best disparity (H, W) int16 (ties: the smaller d) and its cost; -1 where all are invalid."""
    return _decode(vol.min(axis=1))


def match(left: np.ndarray, right: np.ndarray, max_disp: int, window: int = 7,
          valid_left: np.ndarray | None = None, valid_right: np.ndarray | None = None) -> MatchResult:
    """Integer disparity of the left image (x_right = x_left - d), with the cost volume kept for the
    confidence and subpixel stages.

    The validity masks are applied to the winners (a pixel whose window, or whose match's window,
    touches an invalid pixel gets no disparity): the same answer as masking the volume where the
    winner was valid, and much cheaper than masking every disparity of the volume."""
    vol = cost_volume(left, right, max_disp, window)
    disp, best = winner_take_all(vol)
    H, W = disp.shape
    k = np.ones((window, window), np.uint8)
    if valid_left is not None:
        okl = cv2.erode(valid_left.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
        disp[~okl] = -1
    if valid_right is not None:
        okr = cv2.erode(valid_right.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
        xr = np.arange(W)[None, :] - np.maximum(disp, 0)
        disp[~np.take_along_axis(okr, np.clip(xr, 0, W - 1), axis=1)] = -1
    return MatchResult(disp, vol, best)


def right_disparity(vol: np.ndarray) -> np.ndarray:
    """Best disparity of every RIGHT image pixel from the same volume: C_R(d, x_r) = C(d, x_r + d)."""
    volr = _sheared(vol)
    if volr is None:
        H, D, W = vol.shape
        x = np.arange(W)[None, :] + np.arange(D)[:, None]
        volr = np.take_along_axis(vol, np.broadcast_to(np.minimum(x, W - 1)[None], (H, D, W)), axis=2)
        volr = np.where((x < W)[None], volr, INVALID_KEY | np.arange(D, dtype=np.int32)[None, :, None])
    return _decode(volr.min(axis=1))[0]


def _flat_index(vol: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """A 1-D view of ``vol``'s memory and the element index of vol[y, d[y, x], x], if vol is a padded
    C-ordered view as made by cost_volume (else None)."""
    H, D, W = vol.shape
    s0, s1, s2 = (s // vol.itemsize for s in vol.strides)
    if s2 != 1 or vol.base is None or s1 < W + D or s0 < D * s1:
        return None
    n = (H - 1) * s0 + (D - 1) * s1 + W
    flat = np.lib.stride_tricks.as_strided(vol, shape=(n,), strides=(vol.itemsize,))
    idx = (np.arange(H, dtype=np.intp)[:, None] * s0 + np.asarray(d, np.intp) * s1
           + np.arange(W, dtype=np.intp)[None, :])
    return flat, idx


def gather(vol: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(H, W) vol[y, d[y, x], x] (d already clipped to 0..D-1)."""
    fi = _flat_index(vol, d)
    if fi is None:
        return np.take_along_axis(vol, np.asarray(d, np.intp)[:, None, :], axis=1)[:, 0, :]
    flat, idx = fi
    return flat[idx]


def scatter(vol: np.ndarray, d: np.ndarray, values) -> None:
    """vol[y, d[y, x], x] = values, in place."""
    fi = _flat_index(vol, d)
    if fi is None:
        np.put_along_axis(vol, np.asarray(d, np.intp)[:, None, :], values if np.isscalar(values) else
                          np.asarray(values)[:, None, :], axis=1)
        return
    flat, idx = fi
    flat.flags.writeable  # noqa: B018  (as_strided views of a writeable array are writeable)
    flat[idx] = values
