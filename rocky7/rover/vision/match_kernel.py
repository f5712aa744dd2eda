"""The stereo matcher's compiled kernel (rocky7/rover/vision/match.py describes the algorithm; this
module imports numba, so match.py imports it only when the first pair is matched).

``sad_kernel`` is a ``numba.njit(signature, cache=True)`` function (rocky7/cache_files.kernel): numba
compiles it once per machine (a few seconds) and keeps the machine code in its cache
(``NUMBA_CACHE_DIR``); later processes load it from there.  The arithmetic is exact: fast-math only as
'nnan', 'ninf' and 'nsz' (they let min() vectorise), never 'contract' (a fused t * s + 128 would round
differently from match.quantise), 'arcp', 'reassoc' or 'afn': every float here is an exact integer or
rounds as NumPy's does, so the results are the same bits whatever the CPU's vector width.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types

from rocky7.cache_files import kernel

FLAGS = {"nnan", "ninf", "nsz"}

_F2 = types.Array(types.float32, 2, "C")
_F2R = types.Array(types.float32, 2, "C", readonly=True)  # a writable array is accepted too
_I2 = types.Array(types.int16, 2, "C")
_I1R = types.Array(types.int64, 1, "C", readonly=True)
_I = types.int64
SIGNATURE = types.void(_F2R, _F2R, types.float32, _I, _I, _I, _I, _I1R, _I1R, _I, types.float32, _I2, _F2, _F2, _F2,
                       _F2, _I2, _F2, types.Array(types.float32, 1, "C"))


@numba.njit(inline="always", fastmath=FLAGS)
def _q8(t):  # pragma: no cover - inlined into the kernel
    """One band-passed value times the scale to 0..255, as ``quantise``: 0 below -4 std, else
    cv2.convertScaleAbs(t + 128): round half to even, saturate at 255."""
    if t < np.float32(-128.0):
        return np.float32(0.0)
    return min(np.float32(np.rint(t + np.float32(128.0))), np.float32(255.0))


@kernel("the stereo matcher's kernel", SIGNATURE, boundscheck=False, fastmath=FLAGS, nogil=True)
def sad_kernel(L, R, scale, D, w, r0, r1, tsz, toff, nlev, big, disp, best, second, cm, cp, dright, vx, work):  # pragma: no cover
    """The fused matcher (rocky7/rover/vision/match.py's module docstring): fills rows r0 .. r1 - 1 of the (H, W) outputs
    disparity, best, second, cost at d - 1, cost at d + 1, right disparity and the parabola's vertex
    (see ``MatchResult``; the vertex as ``subpixel.parabola_vertex``, the same float32 operations in the
    same order, and the kernel's fastmath flags allow no reordering).
    L, R: (H, W) float32, band-passed images quantised here with ``scale`` (> 0), or 8-bit values
    used as they are (``scale`` 0).  Calls on disjoint row ranges may run at once (nogil).

    Flat arrays indexed with unsigned offsets (no slice objects in the inner loops, no
    negative-index checks), so that LLVM vectorises every loop over x."""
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
    # float copies of the rows the windows touch, one zero row at the end (the "leaving row"
    # before the window is full); local row j = image row y0 - h + j
    nr = y1 - y0 + 2 * h
    # every buffer is a piece of ``work`` (the caller's, kept between calls: no allocation, no page faults)
    nf = (nr + 1) * W
    Lf = work[0:nf]
    Rf = work[nf : 2 * nf]
    for i in range(nr * W, nf):  # the zero row
        Lf[i] = np.float32(0.0)
        Rf[i] = np.float32(0.0)
    for j in range(nr):
        lrow = L[y0 - h + j]
        rrow = R[y0 - h + j]
        if scale > 0:  # quantise as ``quantise`` does (bit for bit: no fused multiply-add here)
            for x in range(W):
                Lf[j * W + x] = _q8(lrow[x] * scale)
                Rf[j * W + x] = _q8(rrow[x] * scale)
        else:
            for x in range(W):
                Lf[j * W + x] = lrow[x]
                Rf[j * W + x] = rrow[x]
    uW = np.uint64(W)
    # buf[d * W + x], d < D: col, the sum over the window's rows of |L(x) - R(x - d)|; then 6 rows of
    # block sums: row D + p (p = 1..4) sums 2**p neighbouring col, row D + 5 stays zero
    at = 2 * nf
    buf = work[at : at + (D + 6) * W]
    at += (D + 6) * W
    S = work[at : at + D * W]  # this row's window sums, S[d * W + x]
    at += D * W
    for i in range(at - (2 * D + 6) * W, at):
        work[i] = np.float32(0.0)
    kb = work[at : at + W]
    rk = work[at + W : at + 2 * W]
    sec = work[at + 2 * W : at + 3 * W]
    bf = work[at + 3 * W : at + 4 * W]
    for yy in range(y0 - h, y1 + h):  # the row entering the window
        ya = np.uint64(yy - (y0 - h)) * uW
        yl = np.uint64(yy - w - (y0 - h)) * uW if yy - w >= y0 - h else np.uint64(nr) * uW
        y = yy - h  # the window's centre row
        out = y >= y0
        kb[:] = BIG
        rk[:] = BIG
        for d in range(min(D, W)):
            ud = np.uint64(d)
            m = uW - ud
            cb = ud * uW + ud
            la = ya + ud
            ll = yl + ud
            for i in range(m):
                buf[cb + i] += abs(Lf[la + i] - Rf[ya + i]) - abs(Lf[ll + i] - Rf[yl + i])
            n = W - 2 * h - d
            if not out or n <= 0:
                continue
            un = np.uint64(n)
            bb = np.uint64(D) * uW  # the block rows
            uW1 = bb + uW
            for i in range(m - np.uint64(1)):
                buf[uW1 + i] = buf[cb + i] + buf[cb + i + np.uint64(1)]
            for p in range(2, nlev + 1):
                hs = np.uint64(1 << (p - 1))
                cnt = m - np.uint64(1 << p) + np.uint64(1)
                dst = bb + np.uint64(p) * uW
                src = bb + np.uint64(p - 1) * uW
                for i in range(cnt):
                    buf[dst + i] = buf[src + i] + buf[src + hs + i]
            # the window sum of x = d + h + i is the sum of 4 blocks starting at col index d + i + toff
            o0 = (bb + np.uint64(tsz[0]) * uW if tsz[0] > 0 else cb) + np.uint64(toff[0])
            o1 = (bb + np.uint64(tsz[1]) * uW if tsz[1] > 0 else cb) + np.uint64(toff[1])
            o2 = (bb + np.uint64(tsz[2]) * uW if tsz[2] > 0 else cb) + np.uint64(toff[2])
            o3 = (bb + np.uint64(tsz[3]) * uW if tsz[3] > 0 else cb) + np.uint64(toff[3])
            sb = ud * uW + ud + np.uint64(h)
            xb = ud + np.uint64(h)
            fd = np.float32(d)
            for i in range(un):
                v = buf[o0 + i] + buf[o1 + i] + buf[o2 + i] + buf[o3 + i]
                S[sb + i] = v
                k = v * np.float32(128.0) + fd
                kb[xb + i] = min(kb[xb + i], k)
                rk[np.uint64(h) + i] = min(rk[np.uint64(h) + i], k)
        if not out:
            continue
        # decode the packed keys (every x in h .. W - h - 1 has d = 0 at least, so a key)
        dy = disp[y]
        by = best[y]
        dr = dright[y]
        for x in range(h, W - h):
            q = np.floor(kb[x] * np.float32(1.0 / 128.0))
            b = kb[x] - q * np.float32(128.0)
            by[x] = q
            bf[x] = b
            dy[x] = np.int16(b)
            sec[x] = BIG
            qr = np.floor(rk[x] * np.float32(1.0 / 128.0))
            dr[x] = np.int16(rk[x] - qr * np.float32(128.0))
        for d in range(min(D, W)):
            n = W - 2 * h - d
            if n <= 0:
                break
            ud = np.uint64(d)
            sb = ud * uW + ud + np.uint64(h)
            xb = ud + np.uint64(h)
            fd = np.float32(d)
            for i in range(np.uint64(n)):
                v = S[sb + i] if abs(bf[xb + i] - fd) > np.float32(1.5) else BIG
                sec[xb + i] = min(sec[xb + i], v)
        sy = second[y]
        cmy = cm[y]
        cpy = cp[y]
        vy = vx[y]
        for x in range(h, W - h):
            sy[x] = sec[x]
        for x in range(h, W - h):
            b = int(dy[x])
            m1 = S[(b - 1) * W + x] if b > 0 else BIG
            p1 = S[(b + 1) * W + x] if (b + 1 < D and x - h >= b + 1) else BIG
            cmy[x] = m1
            cpy[x] = p1
            delta = np.float32(0.0)
            if b > 0 and m1 < BIG and p1 < BIG:
                den = (m1 - np.float32(2.0) * by[x]) + p1
                if den > np.float32(0.0):
                    delta = (np.float32(0.5) * (m1 - p1)) / den
                    delta = min(max(delta, np.float32(-0.5)), np.float32(0.5))
            vy[x] = np.float32(b) + delta
