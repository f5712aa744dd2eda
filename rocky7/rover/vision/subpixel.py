"""Stage 6: subpixel disparity for the confident pixels: a parabola through the costs at
d - 1, d, d + 1; its vertex (clamped to +- 0.5 px) refines d.  Elsewhere NaN."""

from __future__ import annotations

import numpy as np

from rocky7.rover.vision.match import INVALID_COST, costs, gather


def subpixel(vol: np.ndarray, disp: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(H, W) float32 [px]; NaN where ``mask`` is False.  At d = 0 or D - 1 the integer value stays."""
    H, D, W = vol.shape
    d = np.clip(disp.astype(np.intp), 0, D - 1)
    def at(k):
        return costs(gather(vol, k)).astype(np.float32)

    c0, cm, cp = at(d), at(np.clip(d - 1, 0, D - 1)), at(np.clip(d + 1, 0, D - 1))
    interior = (d > 0) & (d < D - 1) & (cm < INVALID_COST) & (cp < INVALID_COST)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        den = np.where(interior, cm - 2.0 * c0 + cp, 0.0)
        delta = np.where(interior & (den > 0), 0.5 * (cm - cp) / np.where(den > 0, den, 1.0), 0.0)
    out = d.astype(np.float32) + np.clip(delta, -0.5, 0.5).astype(np.float32)
    out[~mask] = np.nan
    return out
