"""Stage 4: integer disparity by correlation over a window.

Cost: sum of absolute differences (SAD) of the band-passed images over a
``window`` x ``window`` box.  The band-passed images are quantised to 8 bits
(``quantise``: +-4 standard deviations of the left image span 0..255, so a
difference saturates at 255 -- a truncated SAD, robust to outliers).  Disparity d
means x_right = x_left - d.

One fused, jitted loop (numba, ``_sad_kernel``) does all the work of this stage and
what the confidence and subpixel stages need from the costs, without ever holding
the (H, D, W) cost volume.  Going down a stripe of rows it quantises the rows it
reads and keeps the column sums col[x, d] of |L(x) - R(x - d)| over the window's
rows (add the entering row, subtract the leaving one); going along a row it keeps
the window sums S[d] of the current column as a running sum over x (add the
entering column's col, subtract the leaving one's): O(1) per pixel and disparity
whatever the window, like cv2.StereoBM.  Costs are laid out with d contiguous
(the loops run over d), so each pixel's D costs are at hand at once, and from them

* the left image's winner (ties to the smaller d) as the minimum of packed keys
  S * 128 + d (int32, exact: costs are integers below 2**17);
* the right image's winners: the key of (x, d) is a candidate of the right pixel
  x - d (a running minimum over a reversed row, again a forward loop over d);
* the best cost outside d +- 1 (uniqueness), the costs at d - 1 and d + 1 and the
  subpixel parabola's vertex.

Every inner loop runs over d (contiguous flat arrays, unsigned offsets: vectorised
by LLVM) with float32 arithmetic for the sums (numba widens int16/int32 arithmetic
to int64, which halves the SIMD width) and int32 for the keys (an integer min
reduction vectorises, a float one does not).  All sums are of integers below 2**24,
so the order of the additions cannot change a bit.  A cost whose window leaves the
image is never a candidate; ``valid_left`` / ``valid_right`` masks then remove
winners whose window, or whose match's window, touches an invalid pixel.  Large
images are split into row stripes matched on threads (the kernel releases the GIL);
the result does not depend on the split.  The outputs of a call are views of one
block of memory, which a later call of the same thread reuses once nothing holds
them any more (``buffers.recycled``: fresh memory's page faults cost a sixth of a match).

The kernel is rocky7/rover/vision/match_kernel.py (numba's ``njit(cache=True)``,
exact arithmetic: no fast-math reassociation, no contraction); numba is imported only
when the first pair is matched (not by ``rocky7 check``).  Its machine code is kept
in numba's cache (rocky7/cache_files.py), so only the first process on a machine
compiles it (a few seconds); later ones load it from there.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import cv2
import numpy as np

from rocky7.rover.vision.buffers import recycled
from rocky7.threads import pool

DISP_BITS = 7  # low bits of a packed key hold d: up to 128 disparities
MAX_DISP = 1 << DISP_BITS
MAX_WINDOW = 21  # 255 * 21 * 21 < 2**17: window sums exact in float32, keys cost * 128 + d below 2**24 in int32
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


_KERNEL = None


def _kernel():
    """The compiled kernel (rocky7/rover/vision/match_kernel.py: numba's, from its cache or compiled
    there once per machine), imported with numba on the first match of a process."""
    global _KERNEL
    if _KERNEL is None:
        from rocky7.rover.vision.match_kernel import sad_kernel

        _KERNEL = sad_kernel
    return _KERNEL


_WORK = threading.local()


def _work(n: int, ni: int) -> tuple[np.ndarray, np.ndarray]:
    """This thread's work spaces of at least n float32 and ni int32, kept between calls: a fresh one of
    the rover's size (200 kB) is new memory each time, and its page faults cost a quarter of a small
    match."""
    buf = getattr(_WORK, "buf", None)
    if buf is None or buf.size < n:
        buf = _WORK.buf = np.empty(n, np.float32)
    ibuf = getattr(_WORK, "ibuf", None)
    if ibuf is None or ibuf.size < ni:
        ibuf = _WORK.ibuf = np.empty(ni, np.int32)
    return buf, ibuf


def work_size(r0: int, r1: int, W: int, D: int, w: int) -> int:
    """float32 elements of work space the kernel needs for rows r0 .. r1 - 1 (an upper bound): the
    quantised rows of both images (and a zero row), the column sums col[x, d] and one column's S[d]."""
    nr = r1 - r0 + 2 * (w // 2)
    return 2 * (nr + 1) * W + W * D + D


def int_work_size(W: int, D: int) -> int:
    """int32 elements of work space the kernel needs: the disparities 0 .. D - 1, a row's right-image
    keys."""
    return D + W


def _outputs(H: int, W: int) -> list[np.ndarray]:
    """The kernel's seven (H, W) outputs (disparity, best, second, cost_minus, cost_plus,
    disparity_right, vertex) as views of one block of memory (``buffers.recycled``: a block of an earlier
    call once nothing holds any of its results; the kernel writes every element).  Five float32
    images first, then two int16 ones: every view 4-byte aligned."""
    n = H * W
    block = recycled("match", (24 * n,), np.uint8)
    f = block[: 20 * n].view(np.float32).reshape(5, H, W)
    i16 = block[20 * n :].view(np.int16).reshape(2, H, W)
    return [i16[0], f[0], f[1], f[2], f[3], i16[1], f[4]]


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
    jobs = [pool("stereo", len(cuts) - 2).submit(fn, cuts[i], cuts[i + 1]) for i in range(1, len(cuts) - 1)]
    fn(cuts[0], cuts[1])
    for j in jobs:
        j.result()


def on_pool(fn, *args):
    """A future of fn(*args) on the matcher's thread pool."""
    return pool("stereo").submit(fn, *args)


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
    out = _outputs(H, W)
    kern = _kernel()
    big = np.float32(INVALID_COST)

    def stripe(r0: int, r1: int) -> None:  # the kernel releases the GIL (nogil)
        kern(Lq, Rq, scale, D, w, r0, r1, big, *out, *_work(work_size(r0, r1, W, D, w), int_work_size(W, D)))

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
