"""Convex hulls of the rocks' point clouds: one compiled incremental-hull kernel for all rocks at once.

The MarsYard's ~1,700 rocks each need the convex hull of their 72 points (rocks.shape_rock).  scipy's
Qhull took 0.14 ms a rock plus 0.08-0.25 s to import scipy.spatial, the largest part of generating a
terrain (bench/RESULTS-run.md); this kernel takes a few microseconds a rock.  It is compiled by numba
once per machine and loaded without numba afterwards (rocky7/native.py), like the stereo matcher.

The algorithm is the incremental hull: a first tetrahedron from extreme points, then each point in
turn; the faces it sees (signed distance above a tolerance, 1e-10 of the cloud's extent) are removed
and the horizon's edges joined to it.  Faces are wound counter-clockwise seen from outside; planes
(unit outward normal n, offset d, n.p + d <= 0 inside) are computed from each face's vertices.  A
point within the tolerance of the hull (coplanar with a face, as the vertical walls of a rock are)
adds nothing, so coplanar regions come out triangulated and the vertices are the extreme points.
After a cloud the kernel checks its hull (every point inside every face, every edge shared by two
faces, V - E + F = 2); a cloud it cannot do (fewer than 4 points, flat, or a failed check) goes to
scipy's Qhull instead, so the result is a hull whatever the input.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from rocky7.world.rocks import Hull, convex_hull

TOLERANCE = 1e-10  # [fraction of the cloud's extent] a point this near a face's plane does not see it


def _normal(Q, a, b, c):  # pragma: no cover - compiled into the kernel
    """(Q[b] - Q[a]) x (Q[c] - Q[a]): the normal of triangle (a, b, c), counter-clockwise seen from its tip."""
    ux = Q[b, 0] - Q[a, 0]
    uy = Q[b, 1] - Q[a, 1]
    uz = Q[b, 2] - Q[a, 2]
    vx = Q[c, 0] - Q[a, 0]
    vy = Q[c, 1] - Q[a, 1]
    vz = Q[c, 2] - Q[a, 2]
    return uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx


def _face_plane(Q, F, PL, s):  # pragma: no cover - compiled into the kernel
    """PL[s] = the unit outward plane of face s (F[s], counter-clockwise from outside); False when the
    face is degenerate (its plane then is set from a unit scale and must not be trusted)."""
    a = F[s, 0]
    nx, ny, nz = _normal(Q, a, F[s, 1], F[s, 2])
    nn = np.sqrt(nx * nx + ny * ny + nz * nz)
    good = nn > 0.0
    if not good:
        nn = 1.0
    PL[s, 0] = nx / nn
    PL[s, 1] = ny / nn
    PL[s, 2] = nz / nn
    PL[s, 3] = -(PL[s, 0] * Q[a, 0] + PL[s, 1] * Q[a, 1] + PL[s, 2] * Q[a, 2])
    return good


def _has_edge(F, g, a, b):  # pragma: no cover - compiled into the kernel
    """Whether face g holds the directed edge a -> b."""
    return (F[g, 0] == a and F[g, 1] == b) or (F[g, 1] == a and F[g, 2] == b) or (F[g, 2] == a and F[g, 0] == b)


_PY_HELPERS = {"_normal": _normal, "_face_plane": _face_plane, "_has_edge": _has_edge}  # ``_compile`` puts compiled ones in their place


def _hull_kernel(P, starts, nclouds, faces, counts, vidx, nverts, F, NB, FL, PL, HZ, SF, EF, Q, FREE, VIS, REM):  # pragma: no cover
    """For each cloud c (points P[starts[c]:starts[c + 1]]): its hull's vertices (sorted local indices)
    into vidx[starts[c]:], their count into nverts[c], its faces (indices into those vertices) into
    faces[2 starts[c]:], their count into counts[c]; counts[c] < 0 when the cloud failed (module
    docstring).  The other arguments are work space sized for the largest cloud (``convex_hulls``)."""
    cap = F.shape[0]
    for c in range(nclouds):
        s0 = starts[c]
        n = starts[c + 1] - s0
        counts[c] = -1
        nverts[c] = 0
        if n < 4:
            continue
        cx = 0.0
        cy = 0.0
        cz = 0.0
        for i in range(n):
            cx += P[s0 + i, 0]
            cy += P[s0 + i, 1]
            cz += P[s0 + i, 2]
        cx /= n
        cy /= n
        cz /= n
        ext = 0.0
        for i in range(n):
            Q[i, 0] = P[s0 + i, 0] - cx
            Q[i, 1] = P[s0 + i, 1] - cy
            Q[i, 2] = P[s0 + i, 2] - cz
            ext = max(ext, abs(Q[i, 0]), abs(Q[i, 1]), abs(Q[i, 2]))
        if ext == 0.0:
            continue
        eps = TOLERANCE * ext
        # --- the first tetrahedron: extreme in x, farthest from it, from their line, from their plane
        i0 = 0
        for i in range(n):
            if Q[i, 0] < Q[i0, 0]:
                i0 = i
        i1 = i0
        best = 0.0
        for i in range(n):
            dx = Q[i, 0] - Q[i0, 0]
            dy = Q[i, 1] - Q[i0, 1]
            dz = Q[i, 2] - Q[i0, 2]
            d = dx * dx + dy * dy + dz * dz
            if d > best:
                best = d
                i1 = i
        i2 = i0
        best = 0.0
        for i in range(n):
            ax, ay, az = _normal(Q, i0, i1, i)
            d = ax * ax + ay * ay + az * az
            if d > best:
                best = d
                i2 = i
        nx, ny, nz = _normal(Q, i0, i1, i2)
        nn = np.sqrt(nx * nx + ny * ny + nz * nz)
        if nn == 0.0:
            continue
        i3 = i0
        best = 0.0
        for i in range(n):
            d = abs(nx * (Q[i, 0] - Q[i0, 0]) + ny * (Q[i, 1] - Q[i0, 1]) + nz * (Q[i, 2] - Q[i0, 2])) / nn
            if d > best:
                best = d
                i3 = i
        if best <= eps:
            continue  # a flat cloud
        side = nx * (Q[i3, 0] - Q[i0, 0]) + ny * (Q[i3, 1] - Q[i0, 1]) + nz * (Q[i3, 2] - Q[i0, 2])
        if side > 0:  # i3 above (i0, i1, i2): that face looks the other way
            t = i1
            i1 = i2
            i2 = t
        # faces (i0, i1, i2) [outward: away from i3], (i0, i3, i1), (i1, i3, i2), (i2, i3, i0)
        F[0, 0], F[0, 1], F[0, 2] = i0, i1, i2
        F[1, 0], F[1, 1], F[1, 2] = i0, i3, i1
        F[2, 0], F[2, 1], F[2, 2] = i1, i3, i2
        F[3, 0], F[3, 1], F[3, 2] = i2, i3, i0
        used = 4
        nfree = 0
        for f in range(4):
            FL[f] = 1
        for f in range(4):  # neighbours: the face holding the reversed edge
            for k in range(3):
                a = F[f, k]
                b = F[f, (k + 1) % 3]
                for g in range(4):
                    if g != f and _has_edge(F, g, b, a):
                        NB[f, k] = g
        ok = True
        for f in range(4):
            ok = _face_plane(Q, F, PL, f) and ok
        # --- every other point in turn
        for i in range(n):
            if i == i0 or i == i1 or i == i2 or i == i3:
                continue
            nvis = 0
            for f in range(used):
                VIS[f] = 0
                if FL[f] == 1:
                    if PL[f, 0] * Q[i, 0] + PL[f, 1] * Q[i, 1] + PL[f, 2] * Q[i, 2] + PL[f, 3] > eps:
                        VIS[f] = 1
                        nvis += 1
            if nvis == 0:
                continue  # inside, or within the tolerance of the hull
            nh = 0
            for f in range(used):
                if VIS[f] == 1:
                    for k in range(3):
                        g = NB[f, k]
                        if VIS[g] == 0:
                            HZ[nh, 0] = F[f, k]
                            HZ[nh, 1] = F[f, (k + 1) % 3]
                            HZ[nh, 2] = g
                            HZ[nh, 3] = f
                            nh += 1
            if used + nh > cap:
                ok = False
                break
            for h in range(nh):
                if nfree > 0:
                    nfree -= 1
                    s = FREE[nfree]
                else:
                    s = used
                    used += 1
                a = HZ[h, 0]
                b = HZ[h, 1]
                g = HZ[h, 2]
                F[s, 0], F[s, 1], F[s, 2] = a, b, i
                FL[s] = 1
                VIS[s] = 0
                ok = _face_plane(Q, F, PL, s) and ok
                NB[s, 0] = g
                for k in range(3):
                    if NB[g, k] == HZ[h, 3]:
                        NB[g, k] = s
                SF[a] = s  # the new face whose horizon edge starts at a
                EF[b] = s  # ... and ends at b
                HZ[h, 3] = s
            for h in range(nh):  # face (a, b, i): across (b, i) the face starting at b, across (i, a) the one ending at a
                s = HZ[h, 3]
                NB[s, 1] = SF[HZ[h, 1]]
                NB[s, 2] = EF[HZ[h, 0]]
            for f in range(used):
                if VIS[f] == 1:
                    FL[f] = 0
                    VIS[f] = 0
                    FREE[nfree] = f
                    nfree += 1
        if not ok:
            counts[c] = -2
            continue
        # --- check the hull: edges paired, every point inside, Euler's V - E + F = 2
        nf = 0
        for i in range(n):
            REM[i] = -1
        for f in range(used):
            if FL[f] != 1:
                continue
            nf += 1
            for k in range(3):
                REM[F[f, k]] = 0
                g = NB[f, k]
                a = F[f, k]
                b = F[f, (k + 1) % 3]
                if FL[g] != 1 or not _has_edge(F, g, b, a):
                    ok = False
            for i in range(n):
                if PL[f, 0] * Q[i, 0] + PL[f, 1] * Q[i, 1] + PL[f, 2] * Q[i, 2] + PL[f, 3] > 100.0 * eps:
                    ok = False
        nv = 0
        for i in range(n):
            if REM[i] == 0:
                REM[i] = nv
                vidx[s0 + nv] = i
                nv += 1
        if not ok or nf % 2 != 0 or nv - (3 * nf) // 2 + nf != 2 or nf > 2 * n:
            counts[c] = -3
            continue
        j = 2 * s0
        for f in range(used):
            if FL[f] == 1:
                faces[j, 0] = REM[F[f, 0]]
                faces[j, 1] = REM[F[f, 1]]
                faces[j, 2] = REM[F[f, 2]]
                j += 1
        counts[c] = nf
        nverts[c] = nv


def _compile():  # pragma: no cover - runs once per machine (or kernel change)
    import numba
    from numba import carray, types

    for name, fn in _PY_HELPERS.items():
        globals()[name] = numba.njit(inline="always", error_model="numpy")(fn)
    # error_model "numpy": a division never raises (it cannot be by zero here), so the code needs nothing of numba
    kern = numba.njit(boundscheck=False, nogil=True, error_model="numpy", inline="always")(_hull_kernel)
    f64, i64 = types.CPointer(types.float64), types.CPointer(types.int64)
    sig = types.void(f64, types.int64, i64, types.int64, i64, i64, i64, i64, i64, i64, i64, f64, i64, i64, i64,
                     f64, i64, i64, i64, types.int64, types.int64)

    def entry(pp, ntot, sp, nclouds, fp, cp, vp, nvp, Fp, NBp, FLp, PLp, HZp, SFp, EFp, Qp, FREEp, VISp, REMp, cap,
              nmax):
        kern(carray(pp, (ntot, 3)), carray(sp, nclouds + 1), nclouds, carray(fp, (2 * ntot, 3)), carray(cp, nclouds),
             carray(vp, ntot), carray(nvp, nclouds), carray(Fp, (cap, 3)), carray(NBp, (cap, 3)), carray(FLp, cap),
             carray(PLp, (cap, 4)), carray(HZp, (cap, 4)), carray(SFp, nmax), carray(EFp, nmax), carray(Qp, (nmax, 3)),
             carray(FREEp, cap), carray(VISp, cap), carray(REMp, nmax))

    return numba.cfunc(sig, boundscheck=False, nogil=True, error_model="numpy")(entry)


_P, _I = ctypes.c_void_p, ctypes.c_int64
_ARGTYPES = (_P, _I, _P, _I, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _P, _I, _I)


def _spec():
    from rocky7.native import KernelSpec, host_target

    return KernelSpec(name="hull", compile=_compile, source=Path(__file__).read_text(encoding="utf-8"),
                      argtypes=_ARGTYPES, target=host_target, title="the rock hulls' kernel")


def convex_hulls(clouds: list[np.ndarray]) -> list[Hull]:
    """The convex hull of each (n, 3) point cloud [m]: ``Hull`` with the vertices in the order of the
    cloud's points, faces wound outward and unit outward planes (rocks.convex_hull's contract)."""
    if not clouds:
        return []
    from rocky7.native import kernel

    sizes = np.array([len(c) for c in clouds], np.int64)
    starts = np.zeros(len(clouds) + 1, np.int64)
    np.cumsum(sizes, out=starts[1:])
    P = np.ascontiguousarray(np.concatenate(clouds), np.float64)
    ntot, nmax = int(starts[-1]), int(sizes.max())
    cap = 8 * nmax + 16  # faces alive (at most 2 n - 4) plus one point's new faces, slots reused
    faces = np.empty((2 * ntot, 3), np.int64)
    counts = np.empty(len(clouds), np.int64)
    vidx = np.empty(ntot, np.int64)
    nverts = np.empty(len(clouds), np.int64)
    work = [np.zeros((cap, 3), np.int64), np.zeros((cap, 3), np.int64), np.zeros(cap, np.int64),
            np.zeros((cap, 4), np.float64), np.zeros((cap, 4), np.int64), np.zeros(nmax, np.int64),
            np.zeros(nmax, np.int64), np.zeros((nmax, 3), np.float64), np.zeros(cap, np.int64),
            np.zeros(cap, np.int64), np.zeros(nmax, np.int64)]
    fn = kernel("hull", _spec)
    fn(P.ctypes.data, ntot, starts.ctypes.data, len(clouds), faces.ctypes.data, counts.ctypes.data,
       vidx.ctypes.data, nverts.ctypes.data, *[w.ctypes.data for w in work], cap, nmax)
    # every rock's vertices, faces and planes at once, then a view of them per rock
    out: list[Hull | None] = [None] * len(clouds)
    ok = counts > 0
    idx = np.flatnonzero(ok)
    nv, nf = nverts[idx], counts[idx]
    vstart = np.zeros(idx.size + 1, np.int64)
    np.cumsum(nv, out=vstart[1:])
    fstart = np.zeros(idx.size + 1, np.int64)
    np.cumsum(nf, out=fstart[1:])
    vsel = np.arange(vstart[-1]) + np.repeat(starts[idx] - vstart[:-1], nv)  # into vidx: each cloud's first nv
    verts_all = P[np.repeat(starts[idx], nv) + vidx[vsel]]
    fsel = np.arange(fstart[-1]) + np.repeat(2 * starts[idx] - fstart[:-1], nf)  # into faces: each cloud's first nf
    faces_all = faces[fsel]
    fg = faces_all + np.repeat(vstart[:-1], nf)[:, None]  # into verts_all
    a, b, e = verts_all[fg[:, 0]], verts_all[fg[:, 1]], verts_all[fg[:, 2]]
    nrm = np.cross(b - a, e - a)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    planes = np.concatenate([nrm, -np.einsum("ij,ij->i", nrm, a)[:, None]], axis=1)
    for r, c in enumerate(idx.tolist()):
        v0, v1, f0, f1 = int(vstart[r]), int(vstart[r + 1]), int(fstart[r]), int(fstart[r + 1])
        out[c] = Hull(vertices=verts_all[v0:v1], faces=faces_all[f0:f1], planes=planes[f0:f1])
    for c in np.flatnonzero(~ok):  # what the kernel could not do: Qhull (or its error for a flat cloud)
        out[c] = convex_hull(clouds[c])
    return out  # type: ignore[return-value]
