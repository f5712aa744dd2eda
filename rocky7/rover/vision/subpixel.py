"""Stage 6: subpixel disparity for the confident pixels: a parabola through the costs at
d - 1, d, d + 1; its vertex (clamped to +- 0.5 px) refines d.  Elsewhere NaN."""

from __future__ import annotations

import numpy as np

from rocky7.rover.vision.confidence import STAGE_WORK
from rocky7.rover.vision.match import INVALID_COST, MatchResult, in_stripes, row_stripes


def subpixel(m: MatchResult, mask: np.ndarray) -> np.ndarray:
    """(H, W) float32 [px]; NaN where ``mask`` is False or there is no match.  Where d - 1 or d + 1
    has no cost (d = 0, d = D - 1, or d + 1's window leaves the image) the integer value stays.
    A large image is done in row stripes on threads (``match.row_stripes``)."""
    H, W = m.disparity.shape
    out = np.empty((H, W), np.float32)

    def rows(r0: int, r1: int) -> None:
        out[r0:r1] = _parabola(m.disparity[r0:r1], m.best[r0:r1], m.cost_minus[r0:r1], m.cost_plus[r0:r1],
                               mask[r0:r1])

    in_stripes(rows, row_stripes(H, H * W * STAGE_WORK))
    return out


def _parabola(d: np.ndarray, c0: np.ndarray, cm: np.ndarray, cp: np.ndarray, mask: np.ndarray) -> np.ndarray:
    c0 = np.asarray(c0, np.float32)
    cm = np.asarray(cm, np.float32)
    cp = np.asarray(cp, np.float32)
    interior = (d > 0) & (cm < INVALID_COST) & (cp < INVALID_COST)
    den = cm - 2.0 * c0 + cp
    ok = interior & (den > 0)
    delta = np.zeros(d.shape, np.float32)
    np.divide(0.5 * (cm - cp), den, out=delta, where=ok)
    np.clip(delta, -0.5, 0.5, out=delta)
    out = d.astype(np.float32) + delta
    out[~(mask & (d >= 0))] = np.nan
    return out
