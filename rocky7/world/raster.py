"""The rocks' top surfaces on the grid (rocks.rasterise_hulls) as one compiled kernel.

For each rock, over the square window of cells its footprint's bounding box covers: z_top is the
minimum over its upward facets (n_z > EPS_NZ) of z = -(n_x x + n_y y + d) / n_z, and a cell is under
the rock when it is inside every vertical facet (n_x x + n_y y + d <= 1e-7).  The arithmetic is the
NumPy formulation's (tests/test_terrain_kernels.py keeps that as the reference and compares bit for
bit): the planes moved to the window's origin in float64, then everything in float32 in the same order,
which the kernel's compile options (no fast-math, no fused multiply-add) keep.  9-24 times as fast as
that NumPy formulation on the MarsYard's rocks (bench/bench_terrain_kernels.py).  A numba kernel, compiled
once per machine and kept in numba's cache (rocky7/cache_files.py).
"""

from __future__ import annotations

import numpy as np
from numba import types

from rocky7.cache_files import kernel

from rocky7.world.rocks import _EPS_NZ as EPS_NZ  # |n_z| below this: a vertical wall

INSIDE = 1e-7  # [m] a cell centre this far outside a vertical wall still counts as under the rock


_F1 = types.Array(types.float32, 1, "C")
_I1 = types.Array(types.int64, 1, "C")
_I1R = types.Array(types.int64, 1, "C", readonly=True)  # a writable array is accepted too
_SIGNATURE = types.void(types.Array(types.float64, 2, "C", readonly=True), _I1R,
                        types.Array(types.int64, 2, "C", readonly=True), _I1R, _I1R, types.int64,
                        types.Array(types.float32, 1, "C", readonly=True), types.float64, types.int64, types.int64,
                        types.float64, _I1, _I1, _F1, _I1, _F1, _F1, _F1, _F1, _F1, _F1, _F1)


# no fast-math: every float32 operation rounds as NumPy's does, in the same order
@kernel("the rock rasteriser's kernel", _SIGNATURE, boundscheck=False, nogil=True, error_model="numpy")
def _raster_kernel(planes, pstart, i0, w, order, nrocks, xs, res, nx, ny, eps_nz, cells, rock, top, count,
                   ua, ub, uc, ud, va, vb, vd):  # pragma: no cover
    """Fill cells / rock / top with every covered cell, rocks in ``order``, each window row by row;
    count[0] = how many.  eps_nz: rocks._EPS_NZ (an argument, so that a change to it cannot meet stale
    machine code in numba's cache).  ua .. vd: work space for one rock's planes (float32)."""
    k = 0
    inside_tol = np.float32(INSIDE)
    for q in range(nrocks):
        g = order[q]
        ox = (i0[g, 0] + 0.5) * res
        oy = (i0[g, 1] + 0.5) * res
        nu = 0
        nv = 0
        for p in range(pstart[g], pstart[g + 1]):
            a = planes[p, 0]
            b = planes[p, 1]
            c = planes[p, 2]
            d = planes[p, 3]
            if c > eps_nz:
                ua[nu] = np.float32(a)
                ub[nu] = np.float32(b)
                uc[nu] = np.float32(c)
                ud[nu] = np.float32(d + a * ox + b * oy)
                nu += 1
            elif abs(c) <= eps_nz:
                va[nv] = np.float32(a)
                vb[nv] = np.float32(b)
                vd[nv] = np.float32(d + a * ox + b * oy)
                nv += 1
        wv = w[g]
        for j in range(wv):
            jj = i0[g, 1] + j
            y = xs[j]
            for i in range(wv):
                ii = i0[g, 0] + i
                if ii < 0 or ii >= nx or jj < 0 or jj >= ny:
                    continue
                x = xs[i]
                vs = np.float32(-1.0)
                for t in range(nv):
                    s = va[t] * x + vb[t] * y + vd[t]
                    if s > vs:
                        vs = s
                if not vs <= inside_tol:
                    continue
                zt = np.float32(1e9)
                for t in range(nu):
                    z = -(ua[t] * x + ub[t] * y + ud[t]) / uc[t]
                    if z < zt:
                        zt = z
                cells[k] = jj * nx + ii
                rock[k] = g
                top[k] = zt
                k += 1
    count[0] = k


def rasterise(planes: list[np.ndarray], lo: np.ndarray, hi: np.ndarray, resolution: float, nx: int,
              ny: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rocks.rasterise_hulls's work: ``planes`` of each rock ((f, 4) outward unit planes), ``lo``, ``hi``
    (r, 2) [m] its footprint's bounding box.  Returns (flat cell index, rock index, z_top [m] float64)."""
    r = len(planes)
    i0 = np.floor(lo / resolution - 0.5).astype(np.int64)  # first cell whose centre may be inside
    i1 = np.ceil(hi / resolution - 0.5).astype(np.int64)
    w = np.ascontiguousarray(np.maximum(i1[:, 0] - i0[:, 0] + 1, i1[:, 1] - i0[:, 1] + 1), np.int64)
    order = np.argsort(w, kind="stable").astype(np.int64)
    nplanes = np.array([len(p) for p in planes], np.int64)
    pstart = np.zeros(r + 1, np.int64)
    np.cumsum(nplanes, out=pstart[1:])
    P = np.ascontiguousarray(np.concatenate(planes), np.float64)
    wmax = int(w.max())
    xs = (np.arange(wmax) * resolution).astype(np.float32)
    cap = int(np.sum(w * w))
    cells = np.empty(cap, np.int64)
    rock = np.empty(cap, np.int64)
    top = np.empty(cap, np.float32)
    count = np.zeros(1, np.int64)
    fmax = int(nplanes.max())
    work = [np.empty(fmax, np.float32) for _ in range(7)]
    i0c = np.ascontiguousarray(i0)
    _raster_kernel(P, pstart, i0c, w, order, r, xs, float(resolution), int(nx), int(ny), EPS_NZ, cells, rock, top,
                   count, *work)
    k = int(count[0])
    return cells[:k].copy(), rock[:k].copy(), top[:k].astype(np.float64)
