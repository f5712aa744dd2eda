"""The rocks' top surfaces on the grid (rocks.rasterise_hulls) as one compiled kernel.

For each rock, over the square window of cells its footprint's bounding box covers: z_top is the
minimum over its upward facets (n_z > EPS_NZ) of z = -(n_x x + n_y y + d) / n_z, and a cell is under
the rock when it is inside every vertical facet (n_x x + n_y y + d <= 1e-7).  The arithmetic is the
NumPy formulation's (tests/test_terrain_kernels.py keeps that as the reference and compares bit for
bit): the planes moved to the window's origin in float64, then everything in float32 in the same order,
which the kernel's compile options (no fast-math, no fused multiply-add) keep.  Compiled once per
machine and loaded without numba (rocky7/native.py).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from rocky7.world.rocks import _EPS_NZ as EPS_NZ  # |n_z| below this: a vertical wall

INSIDE = 1e-7  # [m] a cell centre this far outside a vertical wall still counts as under the rock


def _raster_kernel(planes, pstart, i0, w, order, nrocks, xs, res, nx, ny, cells, rock, top, count,
                   ua, ub, uc, ud, va, vb, vd):  # pragma: no cover
    """Fill cells / rock / top with every covered cell, rocks in ``order``, each window row by row;
    count[0] = how many.  ua .. vd: work space for one rock's planes (float32)."""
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
            if c > EPS_NZ:
                ua[nu] = np.float32(a)
                ub[nu] = np.float32(b)
                uc[nu] = np.float32(c)
                ud[nu] = np.float32(d + a * ox + b * oy)
                nu += 1
            elif abs(c) <= EPS_NZ:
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


def _compile():  # pragma: no cover - runs once per machine (or kernel change)
    import numba
    from numba import carray, types

    # no fast-math: every float32 operation rounds as NumPy's does, in the same order
    kern = numba.njit(boundscheck=False, nogil=True, error_model="numpy", inline="always")(_raster_kernel)
    f64, f32, i64 = types.CPointer(types.float64), types.CPointer(types.float32), types.CPointer(types.int64)
    n = types.int64
    sig = types.void(f64, n, i64, i64, i64, i64, n, f32, n, types.float64, n, n, i64, i64, f32, n, i64, n,
                     f32, f32, f32, f32, f32, f32, f32)

    def entry(pp, nplanes, psp, i0p, wp, op, nrocks, xsp, nxs, res, nx, ny, cp, rp, tp, cap, cnt, fmax,
              uap, ubp, ucp, udp, vap, vbp, vdp):
        kern(carray(pp, (nplanes, 4)), carray(psp, nrocks + 1), carray(i0p, (nrocks, 2)), carray(wp, nrocks),
             carray(op, nrocks), nrocks, carray(xsp, nxs), res, nx, ny, carray(cp, cap), carray(rp, cap),
             carray(tp, cap), carray(cnt, 1), carray(uap, fmax), carray(ubp, fmax), carray(ucp, fmax),
             carray(udp, fmax), carray(vap, fmax), carray(vbp, fmax), carray(vdp, fmax))

    return numba.cfunc(sig, boundscheck=False, nogil=True, error_model="numpy")(entry)


_P, _I = ctypes.c_void_p, ctypes.c_int64
_ARGTYPES = (_P, _I, _P, _P, _P, _P, _I, _P, _I, ctypes.c_double, _I, _I, _P, _P, _P, _I, _P, _I,
             _P, _P, _P, _P, _P, _P, _P)


def _spec():
    from rocky7.native import KernelSpec, host_target

    return KernelSpec(name="raster", compile=_compile, source=Path(__file__).read_text(encoding="utf-8"),
                      argtypes=_ARGTYPES, target=host_target, title="the rock rasteriser's kernel")


def rasterise(planes: list[np.ndarray], lo: np.ndarray, hi: np.ndarray, resolution: float, nx: int,
              ny: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """rocks.rasterise_hulls's work: ``planes`` of each rock ((f, 4) outward unit planes), ``lo``, ``hi``
    (r, 2) [m] its footprint's bounding box.  Returns (flat cell index, rock index, z_top [m] float64)."""
    from rocky7.native import kernel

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
    kernel("raster", _spec)(P.ctypes.data, int(pstart[-1]), pstart.ctypes.data, i0c.ctypes.data, w.ctypes.data,
                     order.ctypes.data, r, xs.ctypes.data, wmax, float(resolution), int(nx), int(ny), cells.ctypes.data,
                     rock.ctypes.data, top.ctypes.data, cap, count.ctypes.data, fmax, *[a.ctypes.data for a in work])
    k = int(count[0])
    return cells[:k].copy(), rock[:k].copy(), top[:k].astype(np.float64)
