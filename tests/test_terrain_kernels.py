"""The terrain's geometry: the rocks' convex hulls (Qhull, rocks.convex_hull) against analytic solids, the
compiled rasteriser against its NumPy formulation, the compiled overlap test against KD-tree queries."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from rocky7.world import rocks as R


def _rock_clouds(n: int, points: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    unit = R.unit_rock_points(rng, n, points, 0.3)
    out = []
    for k in range(n):
        burial = (0.0, 0.1, 0.3, 0.5)[k % 4]  # 0: no buried base, the ground points alone below
        p = R.shape_rock(unit[k], rng.uniform(0.05, 0.6), rng.uniform(0.02, 0.3), burial)
        p[:, 0] += rng.uniform(0, 15)
        p[:, 1] += rng.uniform(0, 25)
        p[:, 2] += 0.01 * rng.standard_normal()
        out.append(p)
    return out


def _check_solid(h: R.Hull, cloud: np.ndarray) -> trimesh.Trimesh:
    m = trimesh.Trimesh(h.vertices, h.faces, process=False)
    assert m.is_watertight and m.volume > 0  # closed, wound outward
    assert np.allclose(np.linalg.norm(h.planes[:, :3], axis=1), 1.0)
    assert (cloud @ h.planes[:, :3].T + h.planes[:, 3]).max() <= 1e-9  # every point inside every face
    # each plane is its face's: the face's vertices lie on it
    for k in range(3):
        assert np.abs(np.einsum("ij,ij->i", h.vertices[h.faces[:, k]], h.planes[:, :3]) + h.planes[:, 3]).max() < 1e-12
    return m


def test_a_cube_with_points_inside_is_its_eight_corners() -> None:
    rng = np.random.default_rng(1)
    corners = np.array([[x, y, z] for x in (0.0, 2.0) for y in (0.0, 3.0) for z in (0.0, 0.5)])
    cloud = np.vstack([rng.uniform([0.1, 0.1, 0.1], [1.9, 2.9, 0.4], (40, 3)), corners])
    h = R.convex_hull(cloud)
    assert np.array_equal(h.vertices, corners)  # the corners, in the cloud's order
    assert len(h.faces) == 12
    m = _check_solid(h, cloud)
    assert m.volume == pytest.approx(2.0 * 3.0 * 0.5, rel=1e-12)
    # planes: the six faces x = 0, x = 2, y = 0, y = 3, z = 0, z = 0.5, two triangles each
    got = {tuple(np.round(p, 12)) for p in h.planes}
    want = {(-1, 0, 0, 0), (1, 0, 0, -2), (0, -1, 0, 0), (0, 1, 0, -3), (0, 0, -1, 0), (0, 0, 1, -0.5)}
    assert {tuple(float(v) + 0.0 for v in p) for p in got} == {tuple(float(v) for v in p) for p in want}


def test_a_tetrahedron() -> None:
    cloud = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    h = R.convex_hull(cloud)
    assert len(h.faces) == 4 and np.array_equal(h.vertices, cloud)
    assert _check_solid(h, cloud).volume == pytest.approx(1 / 6, rel=1e-12)


def test_many_hulls_at_once_are_each_clouds_own() -> None:
    # convex_hulls (one call for a terrain's rocks): clouds of different sizes end to end, each hull in its
    # own cloud's numbering - a tetrahedron (volume 1/6), a cube with points inside (its eight corners,
    # volume 3) and a rock between them
    rng = np.random.default_rng(2)
    tetra = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    corners = np.array([[x, y, z] for x in (0.0, 2.0) for y in (0.0, 3.0) for z in (0.0, 0.5)])
    cube = np.vstack([rng.uniform([0.1, 0.1, 0.1], [1.9, 2.9, 0.4], (40, 3)), corners])
    rock = _rock_clouds(1, 24, seed=3)[0]
    hs = R.convex_hulls([tetra, rock, cube, tetra + 5.0])
    assert len(hs) == 4
    assert np.array_equal(hs[0].vertices, tetra) and len(hs[0].faces) == 4
    assert _check_solid(hs[0], tetra).volume == pytest.approx(1 / 6, rel=1e-12)
    assert _check_solid(hs[1], rock).is_convex
    assert np.array_equal(hs[2].vertices, corners) and len(hs[2].faces) == 12
    assert _check_solid(hs[2], cube).volume == pytest.approx(3.0, rel=1e-12)
    assert np.array_equal(hs[3].vertices, tetra + 5.0)
    assert _check_solid(hs[3], tetra + 5.0).volume == pytest.approx(1 / 6, rel=1e-12)
    assert R.convex_hulls([]) == []


def test_the_rocks_hulls_are_closed_outward_solids() -> None:
    # rock clouds of 24 points, and of 200 (a rock's buried base and ground points fall on 7 depth
    # levels each, so its bottom is a flat polygon of ~30 coplanar points)
    for n, points, seed in ((400, 24, 0), (30, 200, 5)):
        for c in _rock_clouds(n, points, seed=seed):
            h = R.convex_hull(c)
            m = _check_solid(h, c)
            # a closed solid inside whose every face plane all points lie, with vertices from the cloud: the
            # convex hull of the cloud (it holds the cloud and is held by the cloud's hull)
            assert (h.vertices[:, None, :] == c[None, :, :]).all(axis=2).any(axis=1).all()
            assert m.is_convex


def _numpy_rasterise(
    hulls: list[Hull],
    resolution: float,
    nx: int,
    ny: int,
    max_elements: int = 4_000_000,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The NumPy formulation the compiled rasteriser replaced (rocks.rasterise_hulls before it), kept
    as the reference: rocks with the same window size stacked, every (rock, facet, cell) at once."""
    if not hulls:
        e = np.empty(0)
        return e.astype(np.int64), e.astype(np.int64), e
    lo = np.array([h.vertices[:, :2].min(axis=0) for h in hulls])
    hi = np.array([h.vertices[:, :2].max(axis=0) for h in hulls])
    i0 = np.floor(lo / resolution - 0.5).astype(np.int64)  # first cell whose centre may be inside
    i1 = np.ceil(hi / resolution - 0.5).astype(np.int64)
    wx = i1[:, 0] - i0[:, 0] + 1
    wy = i1[:, 1] - i0[:, 1] + 1
    w = np.maximum(wx, wy)
    order = np.argsort(w, kind="stable")
    cells_out, rock_out, top_out, bot_out = [], [], [], []
    start = 0
    while start < order.size:
        wv = int(w[order[start]])
        end = start
        while end < order.size and w[order[end]] == wv:
            end += 1
        group = order[start:end]
        fmax = max(hulls[g].planes.shape[0] for g in group)
        step = max(1, max_elements // (fmax * wv * wv))
        for s0 in range(0, group.size, step):
            sub = group[s0 : s0 + step]
            m = sub.size
            f32 = np.float32
            up = np.zeros((m, fmax, 3))
            up[:, :, 2] = 1.0
            up_d = np.full((m, fmax), -1e9)  # z <= 1e9: never binds
            vt = np.zeros((m, fmax, 2))
            vt_d = np.full((m, fmax), -1.0)  # 0 x + 0 y - 1 <= 0: never binds
            for r, g in enumerate(sub):
                p = hulls[g].planes
                nz = p[:, 2]
                u = p[nz > R._EPS_NZ]
                v = p[np.abs(nz) <= R._EPS_NZ]
                up[r, : len(u)] = u[:, :3]
                up_d[r, : len(u)] = u[:, 3]
                vt[r, : len(v)] = v[:, :2]
                vt_d[r, : len(v)] = v[:, 3]
            ii = i0[sub, 0, None] + np.arange(wv)[None]  # (m, wv)
            jj = i0[sub, 1, None] + np.arange(wv)[None]
            # planes moved to each rock's window origin (float64), then the work in float32:
            # window coordinates are below a few metres, so float32 keeps ~0.1 um
            ox = (i0[sub, 0] + 0.5) * resolution
            oy = (i0[sub, 1] + 0.5) * resolution
            d_up = (up_d + up[:, :, 0] * ox[:, None] + up[:, :, 1] * oy[:, None]).astype(f32)
            d_vt = (vt_d + vt[:, :, 0] * ox[:, None] + vt[:, :, 1] * oy[:, None]).astype(f32)
            up = up.astype(f32)
            vt = vt.astype(f32)
            xs = (np.arange(wv) * resolution)[None, :].astype(f32)
            ys = xs
            # z over each (rock, facet, j, i)
            zt = -(up[:, :, 0, None, None] * xs[:, None, None, :] + up[:, :, 1, None, None] * ys[:, None, :, None]
                   + d_up[:, :, None, None]) / up[:, :, 2, None, None]
            ztop = zt.min(axis=1)
            del zt
            vside = (vt[:, :, 0, None, None] * xs[:, None, None, :] + vt[:, :, 1, None, None] * ys[:, None, :, None]
                     + d_vt[:, :, None, None]).max(axis=1)
            jj_b = np.broadcast_to(jj[:, :, None], (m, wv, wv))
            ii_b = np.broadcast_to(ii[:, None, :], (m, wv, wv))
            inside = (vside <= 1e-7) & (ii_b >= 0) & (ii_b < nx) & (jj_b >= 0) & (jj_b < ny)
            rr = np.broadcast_to(sub[:, None, None], (m, wv, wv))
            cells_out.append((jj_b[inside] * nx + ii_b[inside]).astype(np.int64))
            rock_out.append(rr[inside].astype(np.int64))
            top_out.append(ztop[inside])
        start = end
    return np.concatenate(cells_out), np.concatenate(rock_out), np.concatenate(top_out).astype(np.float64)


def test_the_rasteriser_is_the_numpy_formulation_bit_for_bit() -> None:
    for seed, points in ((11, 24), (12, 8), (13, 60)):
        clouds = _rock_clouds(300, points, seed=seed)
        hs = [R.convex_hull(c) for c in clouds]
        got = R.rasterise_hulls(hs, 0.02, 750, 1250)
        want = _numpy_rasterise(hs, 0.02, 750, 1250)
        for g, w in zip(got, want, strict=True):
            assert g.dtype == w.dtype and np.array_equal(g, w)
    # rocks over the site's edges keep only their cells inside it
    edge = [c - c.mean(axis=0) + (0.0, 0.0, 0.0) for c in _rock_clouds(4, 24, seed=14)]
    hs = [R.convex_hull(c) for c in edge]
    got, want = R.rasterise_hulls(hs, 0.02, 40, 40), _numpy_rasterise(hs, 0.02, 40, 40)
    assert all(np.array_equal(g, w) for g, w in zip(got, want, strict=True)) and got[0].size > 0


def _kdtree_overlapping(cand, r, a_xy, a_r, b_xy, b_r, gap):
    """The reference: the KD-tree queries place_discs made before the compiled test (scipy's cKDTree)."""
    from scipy.spatial import cKDTree

    bad = np.zeros(r.size, bool)
    ctree = cKDTree(cand)
    for xy, orr in ((a_xy, a_r), (b_xy, b_r)):
        if not orr.size:
            continue
        m = ctree.sparse_distance_matrix(cKDTree(xy), float(r.max() + orr.max() + gap), output_type="ndarray")
        if m.size:
            hit = m["v"] < r[m["i"]] + orr[m["j"]] + gap
            bad[m["i"][hit]] = True
    m = ctree.sparse_distance_matrix(ctree, float(2 * r.max() + gap), output_type="ndarray")
    if m.size:
        i, j = m["i"], m["j"]
        hit = (i < j) & (m["v"] < r[i] + r[j] + gap)
        bad[j[hit]] = True
    return bad


@pytest.mark.parametrize("gap", [0.0, 0.02])
def test_overlap_test_is_the_kdtree_queries(gap: float) -> None:
    from rocky7.world.overlap import overlapping

    rng = np.random.default_rng(4)
    for trial in range(30):
        m, ka, kb = rng.integers(1, 300), rng.integers(0, 800), rng.integers(0, 50)
        r = np.sort(rng.uniform(0.01, 0.4, m))[::-1]
        cand = rng.uniform(0, [4.0, 6.0], (m, 2))
        a_xy, a_r = rng.uniform(0, [4.0, 6.0], (ka, 2)), rng.uniform(0.01, 0.3, ka)
        b_xy, b_r = rng.uniform(0, [4.0, 6.0], (kb, 2)), rng.uniform(0.01, 0.3, kb)
        if trial == 0:  # exact contacts: discs that touch do not overlap
            cand = np.array([[1.0, 1.0], [1.5, 1.0]])
            r = np.array([0.25, 0.25 - gap])
            a_xy, a_r, b_xy, b_r = np.array([[1.0, 1.75]]), np.array([0.5 - gap]), np.empty((0, 2)), np.empty(0)
        got = overlapping(cand, r, a_xy, a_r, b_xy, b_r, gap)
        assert np.array_equal(got, _kdtree_overlapping(cand, r, a_xy, a_r, b_xy, b_r, gap))
    assert not overlapping(np.array([[1.0, 1.0], [1.5, 1.0]]), np.array([0.25, 0.25]), np.empty((0, 2)),
                           np.empty(0), np.empty((0, 2)), np.empty(0), 0.0).any()  # touching, hand-worked
    assert overlapping(np.array([[1.0, 1.0], [1.4, 1.0]]), np.array([0.25, 0.25]), np.empty((0, 2)),
                       np.empty(0), np.empty((0, 2)), np.empty(0), 0.0).tolist() == [False, True]


def test_the_overlap_test_does_not_import_scipy_spatial() -> None:
    import subprocess
    import sys

    code = ("import sys, numpy as np; from rocky7.world.overlap import overlapping;"
            " e = np.empty((0, 2)); print(overlapping(np.zeros((2, 2)), np.ones(2), e, e[:, 0], e, e[:, 0], 0.0).tolist(),"
            " 'scipy.spatial' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[False, True] False"  # two discs at one place: the second waits
