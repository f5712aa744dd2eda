"""Stage 6: subpixel disparity for the confident pixels: a parabola through the costs at
d - 1, d, d + 1; its vertex (clamped to +- 0.5 px) refines d.  Elsewhere NaN.

``parabola_vertex`` is the definition.  The matcher's kernel computes the same vertex, with the same
float32 operations in the same order, while it has the three costs at hand (``MatchResult.vertex``;
tests/test_stereo_stages.py checks the two equal bit for bit): this stage then only keeps the
confident pixels, where a pass of NumPy over five arrays cost about as much as the whole match."""

from __future__ import annotations

import numpy as np

from rocky7.rover.vision.match import INVALID_COST, MatchResult


def subpixel(m: MatchResult, mask: np.ndarray) -> np.ndarray:
    """(H, W) float32 [px]; NaN where ``mask`` is False or there is no match.  Where d - 1 or d + 1
    has no cost (d = 0, d = D - 1, or d + 1's window leaves the image) the integer value stays."""
    vertex = m.vertex
    if vertex is None:
        vertex = parabola_vertex(m.disparity, m.best, m.cost_minus, m.cost_plus)
    keep = np.asarray(mask, bool) & (m.disparity >= 0)
    return np.where(keep, vertex, np.float32(np.nan)).astype(np.float32, copy=False)


def parabola_vertex(d: np.ndarray, c0: np.ndarray, cm: np.ndarray, cp: np.ndarray) -> np.ndarray:
    """(H, W) float32 [px]: d + the vertex offset of the parabola through (d - 1, cm), (d, c0),
    (d + 1, cp), clamped to +- 0.5; d itself where d <= 0, a neighbour's cost is INVALID_COST or the
    parabola does not open upward."""
    c0 = np.asarray(c0, np.float32)
    cm = np.asarray(cm, np.float32)
    cp = np.asarray(cp, np.float32)
    interior = (d > 0) & (cm < INVALID_COST) & (cp < INVALID_COST)
    den = cm - 2.0 * c0 + cp
    ok = interior & (den > 0)
    delta = np.zeros(d.shape, np.float32)
    np.divide(0.5 * (cm - cp), den, out=delta, where=ok)
    np.clip(delta, -0.5, 0.5, out=delta)
    return d.astype(np.float32) + delta
