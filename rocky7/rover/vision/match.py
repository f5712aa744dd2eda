"""Stage 4: integer disparity by correlation over a window.

Cost: sum of absolute differences (SAD) of the band-passed images over a
``window`` x ``window`` box.  The band-passed images are quantised to 8 bits
(``quantise``: +-4 standard deviations of the left image span 0..255, so a
difference saturates at 255 -- a truncated SAD, robust to outliers).  Disparity d
means x_right = x_left - d.

One fused, jitted loop (numba, ``_sad_kernel``) does all the work of this stage and
what the confidence and subpixel stages need from the costs, without ever holding
the (H, D, W) cost volume.  Going down a stripe of rows it quantises the rows it
reads, keeps the column sums col[d, x] of |L(x) - R(x - d)| over the window's rows
(add the entering row, subtract the leaving one), sums them across the window's
columns (sums of 2, 4, 8, ... neighbours: a 7-wide window is 4 additions), and from
each row's costs S[d, x] takes

* the left image's winner (ties to the smaller d) as the minimum of packed keys
  S * 128 + d (exact in float32: costs are integers below 2**17);
* the right image's winner for every right pixel x_r, min over d of the key at
  x_r + d, in the same pass;
* the best cost outside d +- 1 (uniqueness) and the costs at d - 1 and d + 1
  (subpixel parabola) in a second pass over the row.

Every loop runs over x (contiguous flat arrays, unsigned offsets: vectorised by
LLVM, at 512 bits on AVX-512 hosts) with float32 arithmetic (numba widens
int16/int32 arithmetic to int64, which halves the SIMD width).  A cost whose
window leaves the image is never a candidate; ``valid_left`` / ``valid_right``
masks then remove winners whose window, or whose match's window, touches an
invalid pixel.  Large images are split into row stripes matched on threads (the
kernel releases the GIL); the result does not depend on the split.

numba is imported only when the first pair is matched (not by ``rocky7 check``);
its compiled code is cached on disk (``cache=True``), so only the very first call
on a machine pays the compilation (about 2 s; later processes load it in about
0.3 s, plus 0.2 s to import numba: bench/RESULTS-stereo.md).
"""

from __future__ import annotations

import ctypes
import os
import threading
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

DISP_BITS = 7  # low bits of a packed key hold d: up to 128 disparities
MAX_DISP = 1 << DISP_BITS
MAX_WINDOW = 21  # 255 * 21 * 21 < 2**17: keys cost * 128 + d stay exact in float32
INVALID_COST = float(1 << 30)  # [cost units] "no such cost": above any window sum, exact in float32
# project choice: a stripe of rows handed to another thread must hold at least this many cost terms
# (H * W * D), else the hand-off costs more than it saves (measured: the rover's 160 x 120 x 32 pair
# was slower on two threads, Middlebury's 450 x 375 x 64 faster)
MIN_STRIPE_WORK = 2_000_000


@dataclass(frozen=True)
class MatchResult:
    """What the matcher gives the later stages; every array (H, W).  Costs are window sums of
    8-bit absolute differences (integers held in float32), meaningful where ``disparity >= 0``."""

    disparity: np.ndarray  # int16 [px] best integer disparity of the left image (-1: no valid match)
    best: np.ndarray  # float32 cost at ``disparity``
    second: np.ndarray  # float32 lowest cost over d outside disparity +- 1 (INVALID_COST: no competitor)
    cost_minus: np.ndarray  # float32 cost at disparity - 1 (INVALID_COST where d - 1 < 0)
    cost_plus: np.ndarray  # float32 cost at disparity + 1 (INVALID_COST where d + 1 >= D or its window leaves)
    disparity_right: np.ndarray  # int16 [px] best disparity of each RIGHT pixel x_r (x_l = x_r + d), -1 none
    max_disp: int  # D: disparities 0 .. D - 1 were searched
    # float32 [px] the parabola's vertex through the costs at d - 1, d, d + 1 (subpixel.parabola_vertex,
    # computed in the kernel's pass); None: the subpixel stage computes it from the costs
    vertex: np.ndarray | None = None


def quantise_scale(left: np.ndarray) -> np.float32:
    """The 8-bit scale of ``quantise``: 32 / std(left) (1 for a flat image)."""
    std = float(np.std(left))
    return np.float32(32.0 / std) if std > 1e-6 else np.float32(1.0)


def quantise(left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both band-passed images to uint8 with one common scale: 128 + 32 * value / std(left).
    (The matcher does the same inside its kernel; this is the reference, and tested equal.)"""
    s = quantise_scale(left)
    out = []
    for img in (left, right):
        t = np.asarray(img, np.float32) * s
        q = cv2.convertScaleAbs(t + np.float32(128.0))
        # convertScaleAbs takes |x|; values are >= 0 after +128 except beyond -4 std: those are 0
        q[t < -128.0] = 0
        out.append(q)
    return out[0], out[1]


def window_plan(window: int) -> tuple[np.ndarray, np.ndarray, int]:
    """How the kernel sums ``window`` neighbouring column sums: up to 4 blocks, each a sum of
    2**k neighbours.  Returns (log2 size of each block, 5 = unused; offset of each block; the
    largest k needed).  The largest block is the largest power of two <= (window - 1) / 2 (so
    that few block images are made), doubled while more than 4 blocks would be needed:
    7 = 2 + 2 + 2 + 1 (one image of pair sums), 9 = 4 + 4 + 1, 15 = 8 + 4 + 2 + 1."""
    big = 1
    while big * 2 <= max(1, (window - 1) // 2):
        big *= 2
    while True:
        sizes, rest, size = [], window, big
        while rest > 0:
            while size > rest:
                size //= 2
            sizes.append(size)
            rest -= size
        if len(sizes) <= 4:
            break
        big *= 2
    log2 = np.full(4, 5, np.int64)
    offset = np.zeros(4, np.int64)
    at = 0
    for j, size in enumerate(sizes):
        log2[j] = size.bit_length() - 1
        offset[j] = at
        at += size
    return log2, offset, big.bit_length() - 1


def _q8(t):  # pragma: no cover - inlined into the kernel
    """One band-passed value times the scale to 0..255, as ``quantise``: 0 below -4 std, else
    cv2.convertScaleAbs(t + 128): round half to even, saturate at 255."""
    if t < np.float32(-128.0):
        return np.float32(0.0)
    return min(np.float32(np.rint(t + np.float32(128.0))), np.float32(255.0))


_Q8_PY = _q8  # the Python function (``_compile`` puts its compiled version in ``_q8``'s place)


def _sad_kernel(L, R, scale, D, w, r0, r1, tsz, toff, nlev, disp, best, second, cm, cp, dright, vx, work):  # pragma: no cover
    """The fused matcher (compiled by ``_kernel``): fills rows r0 .. r1 - 1 of the (H, W) outputs
    disparity, best, second, cost at d - 1, cost at d + 1, right disparity and the parabola's vertex
    (see ``MatchResult``; the vertex as ``subpixel.parabola_vertex``, the same float32 operations in the
    same order, and the kernel's fastmath flags allow no reordering).
    L, R: (H, W) float32, band-passed images quantised here with ``scale`` (> 0), or 8-bit values
    used as they are (``scale`` 0).  Calls on disjoint row ranges may run at once (nogil).

    Flat arrays indexed with unsigned offsets (no slice objects in the inner loops, no
    negative-index checks), so that LLVM vectorises every loop over x."""
    H, W = L.shape
    h = w // 2
    BIG = np.float32(INVALID_COST)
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
    # every buffer is a piece of ``work`` (the kernel allocates nothing: see rocky7/native.py)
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


_POOL = None  # threads for the row stripes (the kernel releases the GIL)
_FLAGS = ("nnan", "ninf", "nsz")


def _compile():  # pragma: no cover - runs once per machine (or kernel change), in whichever process needs it
    """The kernel as a numba cfunc (numba imported here): ``_sad_kernel`` behind a C signature of
    pointers and sizes (argument order as ``_ARGTYPES``)."""
    import numba
    from numba import carray, types

    # fastmath without 'contract' (a fused t * s + 128 would round differently from quantise)
    # and without 'arcp' / 'reassoc' / 'afn': every float here is an exact integer or must round
    # as NumPy does; 'nnan' / 'ninf' / 'nsz' let min() vectorise
    flags = set(_FLAGS)
    globals()["_q8"] = numba.njit(inline="always", fastmath=flags)(_Q8_PY)  # what the kernel calls
    # inlined into the C entry point, so that LLVM sees that no error status comes back (the wrapper's
    # error path, with numba's exception helpers, is then dropped: rocky7/native.py)
    kern = numba.njit(boundscheck=False, fastmath=flags, nogil=True, inline="always")(_sad_kernel)
    f32, i16, i64 = types.CPointer(types.float32), types.CPointer(types.int16), types.CPointer(types.int64)
    sig = types.void(f32, f32, types.int64, types.int64, types.float32, types.int64, types.int64, types.int64,
                     types.int64, i64, i64, types.int64, i16, f32, f32, f32, f32, i16, f32, f32, types.int64)

    def entry(lp, rp, H, W, scale, D, w, r0, r1, tszp, toffp, nlev, dp, bp, sp, cmp_, cpp, drp, vxp, wp, nw):
        hw = (H, W)
        kern(carray(lp, hw), carray(rp, hw), scale, D, w, r0, r1, carray(tszp, 4), carray(toffp, 4), nlev,
             carray(dp, hw), carray(bp, hw), carray(sp, hw), carray(cmp_, hw), carray(cpp, hw), carray(drp, hw),
             carray(vxp, hw), carray(wp, nw))

    return numba.cfunc(sig, boundscheck=False, fastmath=flags, nogil=True)(entry)


_P, _I, _F = ctypes.c_void_p, ctypes.c_int64, ctypes.c_float
_ARGTYPES = (_P, _P, _I, _I, _F, _I, _I, _I, _I, _P, _P, _I, _P, _P, _P, _P, _P, _P, _P, _P, _I)


def _spec():
    from rocky7.native import KernelSpec, host_target

    return KernelSpec(name="sad", compile=_compile, source=Path(__file__).read_text(encoding="utf-8"),
                      argtypes=_ARGTYPES, target=host_target, title="the stereo matcher's kernel")


def _kernel():
    """The compiled kernel's ctypes function (rocky7/native.py: loaded from the kernel cache, or
    compiled by numba, once per process)."""
    from rocky7.native import kernel

    return kernel("sad", _spec)


_WORK = threading.local()


def _work(n: int) -> int:
    """The address of this thread's work space of at least n float32, kept between calls: a fresh one
    of the rover's size (200 kB) is new memory each time, and its page faults cost a quarter of a
    small match."""
    buf = getattr(_WORK, "buf", None)
    if buf is None or buf.size < n:
        buf = _WORK.buf = np.empty(n, np.float32)
        _WORK.addr = buf.ctypes.data
    return _WORK.addr


_PLANS: dict[int, tuple[int, int, int, tuple[np.ndarray, np.ndarray]]] = {}


def _plan(window: int) -> tuple[int, int, int]:
    """``window_plan`` as the kernel takes it: the addresses of its two arrays, and nlev (cached,
    with the arrays, which must outlive their addresses)."""
    got = _PLANS.get(window)
    if got is None:
        tsz, toff, nlev = window_plan(window)
        got = _PLANS[window] = (tsz.ctypes.data, toff.ctypes.data, nlev, (tsz, toff))
    return got[:3]


def work_size(r0: int, r1: int, W: int, D: int, w: int) -> int:
    """float32 elements of work space the kernel needs for rows r0 .. r1 - 1 (an upper bound)."""
    nr = r1 - r0 + 2 * (w // 2)
    return 2 * (nr + 1) * W + (2 * D + 6) * W + 4 * W


def _forget_pool() -> None:  # a forked child has none of the parent's threads: make a new pool there
    global _POOL
    _POOL = None


os.register_at_fork(after_in_child=_forget_pool)


def _pool(n: int):
    global _POOL
    if _POOL is None or _POOL._max_workers < n:
        from concurrent.futures import ThreadPoolExecutor

        _POOL = ThreadPoolExecutor(max_workers=n, thread_name_prefix="rocky7-stereo")
    return _POOL


def row_stripes(H: int, work: int, threads: int | None = None) -> list[int]:
    """Row boundaries [0, ..., H] of the stripes to process at once: ``threads`` (default
    cv2.getNumThreads()) stripes when ``work`` >= MIN_STRIPE_WORK per stripe, else one."""
    n = max(1, int(threads if threads is not None else cv2.getNumThreads()))
    n = min(n, max(1, work // MIN_STRIPE_WORK), max(1, H))
    return [H * i // n for i in range(n + 1)]


def in_stripes(fn, cuts: list[int]) -> None:
    """fn(r0, r1) for every stripe of ``cuts``: the first on this thread, the others on the pool
    (fn must release the GIL to gain anything: a numba nogil kernel, large NumPy / OpenCV calls)."""
    if len(cuts) <= 2:
        fn(cuts[0], cuts[-1])
        return
    jobs = [_pool(len(cuts) - 2).submit(fn, cuts[i], cuts[i + 1]) for i in range(1, len(cuts) - 1)]
    fn(cuts[0], cuts[1])
    for j in jobs:
        j.result()


def on_pool(fn, *args):
    """A future of fn(*args) on the matcher's thread pool."""
    return _pool(1).submit(fn, *args)


def match(left: np.ndarray, right: np.ndarray, max_disp: int, window: int = 7,
          valid_left: np.ndarray | None = None, valid_right: np.ndarray | None = None,
          threads: int | None = None) -> MatchResult:
    """Integer disparity of the left image (x_right = x_left - d) and the costs the confidence and
    subpixel stages need.

    ``left``, ``right`` : (H, W) float32 band-passed images (quantised here), or uint8 (used as
    they are).  ``window`` : odd, 1 .. MAX_WINDOW.  A pixel whose window leaves the image gets
    disparity -1; so does one whose window, or whose match's window in the right image,
    touches a False pixel of ``valid_left`` / ``valid_right`` ((H, W) bool).  Images smaller
    than the window give -1 everywhere.  ``threads``: row stripes matched at once (default
    ``cv2.getNumThreads()``, OpenCV's own setting); the result does not depend on it."""
    left = np.asarray(left)
    right = np.asarray(right)
    if left.ndim != 2 or left.shape != right.shape:
        raise ValueError(f"left and right must be 2-D images of one shape, not {left.shape} and {right.shape}")
    D = int(max_disp)
    if not 1 <= D <= MAX_DISP:
        raise ValueError(f"max_disp must be 1..{MAX_DISP}, not {D}")
    w = int(window)
    if w % 2 != 1 or not 1 <= w <= MAX_WINDOW:
        raise ValueError(f"window must be odd, 1..{MAX_WINDOW}, not {window}")
    if left.dtype == np.uint8 and right.dtype == np.uint8:
        Lq, Rq, scale = np.ascontiguousarray(left, np.float32), np.ascontiguousarray(right, np.float32), np.float32(0.0)
    else:
        Lq, Rq = np.ascontiguousarray(left, np.float32), np.ascontiguousarray(right, np.float32)
        scale = quantise_scale(Lq)
    H, W = Lq.shape
    tsz_p, toff_p, nlev = _plan(w)
    out = [np.empty((H, W), dt) for dt in (np.int16, np.float32, np.float32, np.float32, np.float32, np.int16,
                                            np.float32)]
    ptrs = [a.ctypes.data for a in out]
    kern = _kernel()
    lp, rp, sc = Lq.ctypes.data, Rq.ctypes.data, float(scale)

    def stripe(r0: int, r1: int) -> None:  # ctypes releases the GIL for the call
        n = work_size(r0, r1, W, D, w)
        kern(lp, rp, H, W, sc, D, w, r0, r1, tsz_p, toff_p, nlev, *ptrs, _work(n), n)

    in_stripes(stripe, row_stripes(H, H * W * D, threads))
    disp, best, second, cm, cp, dright, vertex = out
    k = np.ones((w, w), np.uint8)
    if valid_left is not None:
        okl = cv2.erode(valid_left.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
        disp[~okl] = -1
    if valid_right is not None:
        okr = cv2.erode(valid_right.astype(np.uint8), k, borderType=cv2.BORDER_CONSTANT, borderValue=0) > 0
        xr = np.arange(W)[None, :] - np.maximum(disp, 0)
        disp[~np.take_along_axis(okr, np.clip(xr, 0, W - 1), axis=1)] = -1
    return MatchResult(disp, best, second, cm, cp, dright, D, vertex)
