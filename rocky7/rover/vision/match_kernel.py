"""The stereo matcher's compiled kernel (rocky7/rover/vision/match.py describes the algorithm; this
module imports numba, so match.py imports it only when the first pair is matched).

``sad_kernel`` is a ``numba.njit(signature, cache=True)`` function (rocky7/cache_files.kernel): numba
compiles it once per machine (a few seconds) and keeps the machine code in its cache
(``NUMBA_CACHE_DIR``); later processes load it from there.  The arithmetic is exact: no fast-math flag
at all (numba's default), so no contraction (a fused t * s + 128 would round differently from
match.quantise) and no reordering: every float here is an exact integer or rounds as NumPy's does, so the
results are the same bits whatever the CPU's vector width.  The packed keys are int32 (LLVM vectorises an
integer min over d, not a float one: numba's float min is not recognised as a reduction).  The fast-math
flags 'nnan', 'ninf', 'nsz' the kernel once had were dropped with no change in speed or in any output bit
(session 8, in-process A/B on the rover pair, cones, teddy and their 2x enlargements, 1 and 2 threads).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types

from rocky7.cache_files import kernel

_F2 = types.Array(types.float32, 2, "C")
_F2R = types.Array(types.float32, 2, "C", readonly=True)  # a writable array is accepted too
_I2 = types.Array(types.int16, 2, "C")
_I = types.int64
SIGNATURE = types.void(_F2R, _F2R, types.float32, _I, _I, _I, _I, types.float32, _I2, _F2, _F2, _F2, _F2, _I2, _F2,
                       types.Array(types.float32, 1, "C"), types.Array(types.int32, 1, "C"))


@numba.njit(inline="always")
def _q8(t):  # pragma: no cover - inlined into the kernel
    """One band-passed value times the scale to 0..255, as ``quantise``: 0 below -4 std, else
    cv2.convertScaleAbs(t + 128): round half to even, saturate at 255."""
    if t < np.float32(-128.0):
        return np.float32(0.0)
    return min(np.float32(np.rint(t + np.float32(128.0))), np.float32(255.0))


@kernel("the stereo matcher's kernel", SIGNATURE, boundscheck=False, nogil=True)
def sad_kernel(L, R, scale, D, w, r0, r1, big, disp, best, second, cm, cp, dright, vx, work, iwork):  # pragma: no cover
    """The fused matcher (rocky7/rover/vision/match.py's module docstring): fills rows r0 .. r1 - 1 of the (H, W) outputs
    disparity, best, second, cost at d - 1, cost at d + 1, right disparity and the parabola's vertex
    (see ``MatchResult``; the vertex as ``subpixel.parabola_vertex``, the same float32 operations in the
    same order: with no fast-math flag nothing is reordered).
    L, R: (H, W) float32, band-passed images quantised here with ``scale`` (> 0), or 8-bit values
    used as they are (``scale`` 0).  ``work`` / ``iwork``: float32 / int32 work space of at least
    ``match.work_size`` / ``match.int_work_size`` elements.  Calls on disjoint row ranges may run at
    once (nogil).

    Flat arrays indexed with unsigned offsets (no slice objects in the inner loops, no negative-index
    checks), so that LLVM vectorises every loop over d."""
    H, W = L.shape
    h = w // 2
    BIG = big  # match.INVALID_COST: an argument, so that a change to it cannot meet stale machine code
    for y in range(r0, r1):  # borders, where no window fits (the rest is written row by row below)
        if h <= y < H - h and W - 2 * h > 0:
            spans = ((0, h), (W - h, W))  # the left and right margins of a row with windows
        else:
            spans = ((0, W), (0, 0))  # the whole row
        for x_lo, x_hi in spans:
            for x in range(x_lo, x_hi):
                disp[y, x] = -1
                dright[y, x] = -1
                best[y, x] = BIG
                second[y, x] = BIG
                cm[y, x] = BIG
                cp[y, x] = BIG
                vx[y, x] = BIG
    y0 = max(r0, h)  # window centre rows of this stripe
    y1 = min(r1, H - h)
    if y1 <= y0 or W - 2 * h <= 0:
        return
    # float copies of the rows the windows touch, one zero row at the end (the "leaving row" before
    # the window is full); local row j = image row y0 - h + j.  The right image's rows are stored
    # reversed (Rr[j * W + W - 1 - x] = R(x)), so that R(x - d) for d = 0, 1, ... is a forward run.
    nr = y1 - y0 + 2 * h
    # every buffer is a piece of ``work`` / ``iwork`` (the caller's, kept between calls: no page faults)
    nf = (nr + 1) * W
    Lf = work[0:nf]
    Rr = work[nf : 2 * nf]
    for i in range(nr * W, nf):  # the zero row
        Lf[i] = np.float32(0.0)
        Rr[i] = np.float32(0.0)
    for j in range(nr):
        lrow = L[y0 - h + j]
        rrow = R[y0 - h + j]
        if scale > 0:  # quantise as ``quantise`` does (bit for bit: no fused multiply-add here)
            for x in range(W):
                Lf[j * W + x] = _q8(lrow[x] * scale)
                Rr[j * W + (W - 1 - x)] = _q8(rrow[x] * scale)
        else:
            for x in range(W):
                Lf[j * W + x] = lrow[x]
                Rr[j * W + (W - 1 - x)] = rrow[x]
    uW = np.uint64(W)
    uD = np.uint64(D)
    one = np.uint64(1)
    # col[x * D + d]: the sum over the window's rows of |L(x) - R(x - d)| (d <= x; the others stay 0);
    # S[d]: its running sum over the window's columns, the window sum of the centre column x - h
    at = 2 * nf
    col = work[at : at + W * D]
    S = work[at + W * D : at + W * D + D]
    for i in range(W * D):
        col[i] = np.float32(0.0)
    # int32: DI[d] = d; RK[W - 1 - x_r] the right pixel x_r's least packed key S * 128 + d (exact: S < 2**17)
    # over the left pixels x_r + d that matched it
    DI = iwork[0:D]
    RK = iwork[D : D + W]
    KBIG = np.int32(1 << 30)  # above every key
    for d in range(D):
        DI[d] = np.int32(d)
    for yy in range(y0 - h, y1 + h):  # the row entering the window
        ya = np.uint64(yy - (y0 - h)) * uW
        yl = np.uint64(yy - w - (y0 - h)) * uW if yy - w >= y0 - h else np.uint64(nr) * uW
        y = yy - h  # the window's centre row
        if y < y0:  # the window's first rows: the column sums only
            for x in range(W):
                ux = np.uint64(x)
                cb = ux * uD
                lv = Lf[ya + ux]
                ll = Lf[yl + ux]
                ra = ya + uW - one - ux
                rl = yl + uW - one - ux
                for d in range(np.uint64(min(D, x + 1))):
                    col[cb + d] += abs(lv - Rr[ra + d]) - abs(ll - Rr[rl + d])
            continue
        for d in range(D):
            S[d] = np.float32(0.0)
        for i in range(W):
            RK[i] = KBIG
        dy = disp[y]
        by = best[y]
        sy = second[y]
        cmy = cm[y]
        cpy = cp[y]
        vy = vx[y]
        for x in range(W):  # the column entering the window: its column sums, then the window sums
            ux = np.uint64(x)
            nd = np.uint64(min(D, x + 1))
            cb = ux * uD
            lv = Lf[ya + ux]
            ll = Lf[yl + ux]
            ra = ya + uW - one - ux
            rl = yl + uW - one - ux
            if x >= w:  # minus the column leaving the window
                ob = (ux - np.uint64(w)) * uD
                for d in range(nd):
                    c = col[cb + d] + (abs(lv - Rr[ra + d]) - abs(ll - Rr[rl + d]))
                    col[cb + d] = c
                    S[d] += c - col[ob + d]
            else:
                for d in range(nd):
                    c = col[cb + d] + (abs(lv - Rr[ra + d]) - abs(ll - Rr[rl + d]))
                    col[cb + d] = c
                    S[d] += c
            if x < w - 1:
                continue
            xc = x - h  # the window's centre column; its candidates d <= xc - h (the window inside R)
            nc = min(D, xc - h + 1)
            rb = np.uint64(W - 1 - xc)
            kmin = KBIG
            for d in range(np.uint64(nc)):  # the left winner (ties to the smaller d) and the right ones
                k = np.int32(np.int32(S[d]) * np.int32(128) + DI[d])
                kmin = min(kmin, k)
                RK[rb + d] = min(RK[rb + d], k)
            b = int(kmin & np.int32(127))
            q = np.float32(kmin >> np.int32(7))
            dy[xc] = np.int16(b)
            by[xc] = q
            m1 = S[b - 1] if b > 0 else BIG
            p1 = S[b + 1] if b + 1 < nc else BIG
            sk = KBIG  # the best cost outside b +- 1 (int32: an integer min vectorises; d - (b - 1) unsigned > 2)
            bm1 = np.int32(b - 1)
            for d in range(np.uint64(nc)):
                v = np.int32(S[d])
                sk = min(sk, v if np.uint32(DI[d] - bm1) > np.uint32(2) else KBIG)
            sy[xc] = np.float32(sk) if sk < KBIG else BIG
            cmy[xc] = m1
            cpy[xc] = p1
            delta = np.float32(0.0)
            if b > 0 and m1 < BIG and p1 < BIG:
                den = (m1 - np.float32(2.0) * q) + p1
                if den > np.float32(0.0):
                    delta = (np.float32(0.5) * (m1 - p1)) / den
                    delta = min(max(delta, np.float32(-0.5)), np.float32(0.5))
            vy[xc] = np.float32(b) + delta
        dr = dright[y]
        for x in range(h, W - h):  # every x_r here has d = 0 at least, so a key
            dr[x] = np.int16(RK[W - 1 - x] & np.int32(127))
