"""Which candidate discs overlap discs already placed, or an earlier candidate: the test of the rock
placement (rocks.place_discs), as one compiled kernel.

Disc i of the candidates and disc j of a placed set overlap when their centres are nearer than
r_i + r_j + gap: ``sqrt(dx * dx + dy * dy) < (r_i + r_j) + gap`` in float64, the distance as scipy's
cKDTree reports it, so the placements are the ones its KD-tree queries gave (tests/test_terrain_kernels.py
compares the two).  All pairs are tested (a few hundred candidates against at most a few thousand placed
discs per round); the whole placement takes half to two thirds of the time it took with cKDTree queries
(bench/bench_terrain_kernels.py, bench/RESULTS-terrain.md).  A numba kernel, compiled once per machine
and kept in numba's cache (rocky7/cache_files.py).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types

from rocky7.cache_files import kernel

_F1 = types.Array(types.float64, 1, "C", readonly=True)  # a writable array is accepted too
_SIGNATURE = types.void(_F1, _F1, _F1, types.int64, _F1, _F1, _F1, types.int64, _F1, _F1, _F1, types.int64,
                        types.float64, types.Array(types.int8, 1, "C"))


@numba.njit(inline="always", error_model="numpy")
def _hits(xi, yi, ri, X, Y, Rr, k, gap):  # pragma: no cover - compiled into the kernel
    """Whether the disc (xi, yi, ri) overlaps one of the k discs (X, Y, Rr)."""
    for j in range(k):
        dx = xi - X[j]
        dy = yi - Y[j]
        if np.sqrt(dx * dx + dy * dy) < ri + Rr[j] + gap:
            return True
    return False


@kernel("the rock placement's kernel", _SIGNATURE, boundscheck=False, nogil=True, error_model="numpy")
def _overlap_kernel(cx, cy, cr, m, ax, ay, ar, ka, bx, by, br, kb, gap, bad):  # pragma: no cover
    """bad[i] = 1 for every candidate i (centre cx, cy, radius cr; m of them) that overlaps a disc of set
    a or set b, or an earlier candidate j < i that overlaps it (the later, smaller one waits)."""
    for i in range(m):
        xi = cx[i]
        yi = cy[i]
        ri = cr[i]
        hit = _hits(xi, yi, ri, ax, ay, ar, ka, gap) or _hits(xi, yi, ri, bx, by, br, kb, gap)
        if not hit:  # an earlier candidate: ri + r_j is r_j + ri, the KD-tree's order for this pair
            hit = _hits(xi, yi, ri, cx, cy, cr, i, gap)
        if hit:
            bad[i] = 1


def overlapping(cand: np.ndarray, r: np.ndarray, a_xy: np.ndarray, a_r: np.ndarray, b_xy: np.ndarray,
                b_r: np.ndarray, gap: float) -> np.ndarray:
    """(m,) bool: candidate i (centres ``cand`` (m, 2) [m], radii ``r`` (m,)) overlaps a disc of set a
    or b ((k, 2) centres, (k,) radii), or an earlier candidate (module docstring)."""
    m = int(r.size)
    c = [np.ascontiguousarray(v, np.float64) for v in (cand[:, 0], cand[:, 1], r, a_xy[:, 0], a_xy[:, 1], a_r,
                                                       b_xy[:, 0], b_xy[:, 1], b_r)]
    bad = np.zeros(m, np.int8)
    if m:
        _overlap_kernel(c[0], c[1], c[2], m, c[3], c[4], c[5], int(a_r.size), c[6], c[7], c[8], int(b_r.size),
                        float(gap), bad)
    return bad.astype(bool)
