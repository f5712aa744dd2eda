"""Which candidate discs overlap discs already placed, or an earlier candidate: the test of the rock
placement (rocks.place_discs), as one compiled kernel.

Disc i of the candidates and disc j of a placed set overlap when their centres are nearer than
r_i + r_j + gap: ``sqrt(dx * dx + dy * dy) < (r_i + r_j) + gap`` in float64, the distance as scipy's
cKDTree reports it, so the placements are the ones its KD-tree queries gave (tests/test_terrain_kernels.py
compares the two).  All pairs are tested (a few hundred candidates against at most a few thousand placed
discs per round); a KD-tree saved less than it cost, with scipy.spatial's import (0.07-0.25 s) on top.
Compiled once per machine and loaded without numba (rocky7/native.py).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np


def _hits(xi, yi, ri, X, Y, Rr, k, gap):  # pragma: no cover - compiled into the kernel
    """Whether the disc (xi, yi, ri) overlaps one of the k discs (X, Y, Rr)."""
    for j in range(k):
        dx = xi - X[j]
        dy = yi - Y[j]
        if np.sqrt(dx * dx + dy * dy) < ri + Rr[j] + gap:
            return True
    return False


_HITS_PY = _hits  # ``_compile`` puts the compiled one in its place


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


def _compile():  # pragma: no cover - runs once per machine (or kernel change)
    import numba
    from numba import carray, types

    globals()["_hits"] = numba.njit(inline="always", error_model="numpy")(_HITS_PY)
    kern = numba.njit(boundscheck=False, nogil=True, error_model="numpy", inline="always")(_overlap_kernel)
    f64, i8 = types.CPointer(types.float64), types.CPointer(types.int8)
    n = types.int64
    sig = types.void(f64, f64, f64, n, f64, f64, f64, n, f64, f64, f64, n, types.float64, i8)

    def entry(cx, cy, cr, m, ax, ay, ar, ka, bx, by, br, kb, gap, bad):
        kern(carray(cx, m), carray(cy, m), carray(cr, m), m, carray(ax, ka), carray(ay, ka), carray(ar, ka), ka,
             carray(bx, kb), carray(by, kb), carray(br, kb), kb, gap, carray(bad, m))

    return numba.cfunc(sig, boundscheck=False, nogil=True, error_model="numpy")(entry)


_P, _I = ctypes.c_void_p, ctypes.c_int64
_ARGTYPES = (_P, _P, _P, _I, _P, _P, _P, _I, _P, _P, _P, _I, ctypes.c_double, _P)


def _spec():
    from rocky7.native import KernelSpec, host_target

    return KernelSpec(name="overlap", compile=_compile, source=Path(__file__).read_text(encoding="utf-8"),
                      argtypes=_ARGTYPES, target=host_target, title="the rock placement's kernel")


_EMPTY = np.zeros(1)


def overlapping(cand: np.ndarray, r: np.ndarray, a_xy: np.ndarray, a_r: np.ndarray, b_xy: np.ndarray,
                b_r: np.ndarray, gap: float) -> np.ndarray:
    """(m,) bool: candidate i (centres ``cand`` (m, 2) [m], radii ``r`` (m,)) overlaps a disc of set a
    or b ((k, 2) centres, (k,) radii), or an earlier candidate (module docstring)."""
    from rocky7.native import kernel

    fn = kernel("overlap", _spec)
    m = int(r.size)
    cols = [np.ascontiguousarray(v, np.float64) for v in (cand[:, 0], cand[:, 1], r, a_xy[:, 0], a_xy[:, 1], a_r,
                                                          b_xy[:, 0], b_xy[:, 1], b_r)]
    cols = [c if c.size else _EMPTY for c in cols]  # a valid address, never read
    bad = np.zeros(max(m, 1), np.int8)
    if m:
        fn(cols[0].ctypes.data, cols[1].ctypes.data, cols[2].ctypes.data, m, cols[3].ctypes.data, cols[4].ctypes.data,
           cols[5].ctypes.data, int(a_r.size), cols[6].ctypes.data, cols[7].ctypes.data, cols[8].ctypes.data,
           int(b_r.size), float(gap), bad.ctypes.data)
    return bad[:m].astype(bool)
