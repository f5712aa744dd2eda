"""Rasterised rocks against their trimesh meshes; explicit rocks; ground-truth queries.

The heights are checked against trimesh's own ray casting
(``mesh.ray.intersects_location``), and the rasterised volume against the
mesh's volume above the ground computed by clipping the mesh at the soil
plane (scipy ConvexHull of the clipped vertices), not against the facet
planes the rasteriser uses.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from rocky7.world.terrain import load_terrain

FLAT_ROCKY = """
[site]
width = 6.0
length = 5.0
resolution = 0.01
[rocks]
k = 0.16
d_max = 0.8
random = {random}
[soil]
albedo = 0.25
[[rock]]
x = 1.0
y = 1.0
diameter = 0.50
height = 0.30
material = "calcite"
[[rock]]
x = 3.0
y = 3.5
diameter = 0.20
height = 0.08
material = "basalt"
burial = 0.8
[[rock]]
x = 5.2
y = 4.3
diameter = 0.35
height = 0.20
material = "illite"
"""


def write(tmp_path: Path, text: str, name: str = "yard.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def flat_rocky(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    p = write(tmp_path_factory.mktemp("t"), FLAT_ROCKY.format(random="true"))
    return load_terrain(p, 4, lander=(0.5, 4.5), start=(1.5, 4.5))


@pytest.fixture(scope="module")
def vl2_1cm():  # noqa: ANN201
    return load_terrain("vl2", 11, resolution=0.01, site=(5.0, 5.0), lander=(2.5, 0.8), start=(2.5, 1.8))


def ray_heights(mesh, x: np.ndarray, y: np.ndarray) -> np.ndarray:  # noqa: ANN001
    """First hit z of vertical rays from 10 m down; NaN where the ray misses."""
    origins = np.stack([x, y, np.full_like(x, 10.0)], axis=1)
    dirs = np.tile([0.0, 0.0, -1.0], (x.size, 1))
    loc, ray, _tri = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
    z = np.full(x.size, np.nan)
    z[ray] = loc[:, 2]
    return z


def test_rock_cells_equal_the_mesh_top_by_ray_casting(vl2_1cm) -> None:  # noqa: ANN001
    """On a VL2 patch at 1 cm (with soil micro-relief): at 40 random cells of each of 40 rocks, the height
    equals the ray-cast mesh top to 1e-5 m (float32 rounding of heights below 1 m is < 1e-7 m)."""
    t = vl2_1cm
    rng = np.random.default_rng(0)
    rocks = sorted(t.rocks, key=lambda r: -r.diameter)[:20] + list(rng.choice(t.rocks, 20, replace=False))
    for r in rocks:
        j, i = np.nonzero(t.rock_id == r.id)
        assert j.size > 0, r
        pick = rng.choice(j.size, min(40, j.size), replace=False)
        j, i = j[pick], i[pick]
        z = ray_heights(r.mesh, (i + 0.5) * t.resolution, (j + 0.5) * t.resolution)
        assert not np.isnan(z).any(), f"rock {r.id}: cell marked rock but the ray misses the mesh"
        np.testing.assert_allclose(t.heights[j, i], z, atol=1e-5)


def test_soil_cells_beside_a_rock_are_not_under_its_exposed_top(vl2_1cm) -> None:  # noqa: ANN001
    """Cells of a rock's bounding box marked soil: a ray hits the mesh, if at all, at or below the soil."""
    t = vl2_1cm
    for r in sorted(t.rocks, key=lambda r: -r.diameter)[:15]:
        (x0, y0, _), (x1, y1, _) = r.mesh.bounds
        i0, i1 = int(x0 / t.resolution), int(x1 / t.resolution) + 1
        j0, j1 = int(y0 / t.resolution), int(y1 / t.resolution) + 1
        jj, ii = np.mgrid[j0:j1, i0:i1]
        sel = t.rock_id[jj, ii] == -1
        jj, ii = jj[sel], ii[sel]
        z = ray_heights(r.mesh, (ii + 0.5) * t.resolution, (jj + 0.5) * t.resolution)
        hit = ~np.isnan(z)
        assert np.all(z[hit] <= t.soil[jj[hit], ii[hit]] + 1e-5)


def mesh_volume_above(mesh, z0: float = 0.0) -> tuple[float, float, float]:  # noqa: ANN001
    """Volume of a convex mesh above the plane z = z0, the perimeter of its outline on the plane, and the
    steepest slope of its faces (from the mesh's vertices, edges and face normals)."""
    v = mesh.vertices
    e = mesh.edges_unique
    za, zb = v[e[:, 0], 2] - z0, v[e[:, 1], 2] - z0
    cross = (za < 0) != (zb < 0)
    t = za[cross] / (za[cross] - zb[cross])
    p_cut = v[e[cross, 0]] + t[:, None] * (v[e[cross, 1]] - v[e[cross, 0]])
    pts = np.vstack([v[v[:, 2] >= z0], p_cut])
    vol = ConvexHull(pts).volume
    outline = ConvexHull(p_cut[:, :2])
    perimeter = outline.area  # in 2D, ConvexHull.area is the perimeter
    n = mesh.face_normals
    up = n[:, 2] > 1e-6
    slope = float(np.max(np.hypot(n[up, 0], n[up, 1]) / n[up, 2]))
    return vol, perimeter, slope


def test_rasterised_volume_matches_the_mesh_volume_above_ground(flat_rocky) -> None:  # noqa: ANN001
    """Level soil (z = 0): sum of (height x cell area) over a rock's cells vs its clipped-mesh volume.

    The grid's error: the midpoint rule is exact over each planar facet, so the
    error comes from the cells that straddle the rock's outline, about
    1.5 P / res of them for an outline of perimeter P, each wrong by at most
    res^2 x (the height there) <= res^2 x h.  Per rock (worst case, no
    cancellation): |dV| <= 1.5 P res h.  Over all rocks together the
    straddling cells' errors are independent and of either sign (a cell centre
    falls inside or outside the outline), each with variance at most
    (res^2 h)^2 / 3: the sum must lie within 4 such standard deviations.
    """
    t = flat_rocky
    assert np.all(t.soil == 0)
    total, var = 0.0, 0.0
    for r in t.rocks:
        sel = t.rock_id == r.id
        v_raster = float(t.heights[sel].astype(float).sum()) * t.resolution ** 2
        v_mesh, perim, _slope = mesh_volume_above(r.mesh)
        n_edge = 1.5 * perim / t.resolution
        assert abs(v_raster - v_mesh) <= n_edge * t.resolution ** 2 * r.height + 1e-9, (r, v_raster, v_mesh)
        total += v_raster - v_mesh
        var += n_edge * (t.resolution ** 2 * r.height) ** 2 / 3
    assert len(t.rocks) > 100
    assert abs(total) <= 4 * math.sqrt(var)
    # the big explicit rock (50 cm) within 0.5 % of its mesh volume
    r = t.rocks[0]
    v_raster = float(t.heights[t.rock_id == r.id].astype(float).sum()) * t.resolution ** 2
    assert v_raster == pytest.approx(mesh_volume_above(r.mesh)[0], rel=0.005)


def test_explicit_rocks_appear_where_the_file_puts_them(flat_rocky) -> None:  # noqa: ANN001
    t = flat_rocky
    ex = [r for r in t.rocks if r.explicit]
    want = [(1.0, 1.0, 0.50, 0.30, "calcite"), (3.0, 3.5, 0.20, 0.08, "basalt"), (5.2, 4.3, 0.35, 0.20, "illite")]
    assert [(r.x, r.y, r.diameter, r.height, r.material) for r in ex] == want
    for r in ex:
        # the cell under the centre belongs to the rock, and its top is the file's height above the soil
        i, j = int(r.x / t.resolution), int(r.y / t.resolution)
        assert t.rock_id[j, i] == r.id
        cells = t.rock_id == r.id
        # cell centres miss the top vertex by up to res / sqrt(2): allow the steepest face at that vertex
        top = int(np.argmax(r.mesh.vertices[:, 2]))
        faces = np.flatnonzero((r.mesh.faces == top).any(axis=1))
        fn = r.mesh.face_normals[faces]
        slope = float(np.max(np.hypot(fn[:, 0], fn[:, 1]) / np.maximum(fn[:, 2], 1e-3)))
        hmax = float(t.heights[cells].max())
        assert r.height - slope * t.resolution / math.sqrt(2) - 1e-6 <= hmax <= r.height + 1e-6
        assert r.mesh.bounds[1, 2] == pytest.approx(r.height, abs=1e-9)
        # its footprint spans (nearly) the diameter: the largest horizontal radius is diameter / 2
        jj, ii = np.nonzero(cells)
        rad = np.hypot((ii + 0.5) * t.resolution - r.x, (jj + 0.5) * t.resolution - r.y).max()
        assert rad <= r.diameter / 2 + 1e-9
        assert rad >= r.diameter / 2 * 0.8
        # random rocks keep off it
        others = [o for o in t.rocks if not o.explicit]
        gap = np.hypot([o.x - r.x for o in others], [o.y - r.y for o in others]) - r.diameter / 2 - \
            np.array([o.diameter / 2 for o in others])
        assert gap.min() >= 0
    # burial 0.8: a rock mostly under the soil, reaching 0.08 / 0.2 * 0.8 = 0.32 m below
    r = ex[1]
    assert r.mesh.bounds[0, 2] == pytest.approx(-0.08 / 0.2 * 0.8, abs=1e-9)


def test_explicit_rocks_only_when_random_is_false(tmp_path: Path) -> None:
    t = load_terrain(write(tmp_path, FLAT_ROCKY.format(random="false")), 0, resolution=0.02,
                     lander=(0.5, 4.5), start=(1.5, 4.5))
    assert [r.explicit for r in t.rocks] == [True, True, True]


def test_height_at_is_bilinear_between_cell_centres(flat_rocky) -> None:  # noqa: ANN001
    t = flat_rocky
    r = t.rocks[0]
    res = t.resolution
    i, j = int(r.x / res), int(r.y / res)
    h = t.heights
    # at a cell centre: the cell; halfway between two centres: their mean; at the middle of four: the mean
    assert float(t.height_at((i + 0.5) * res, (j + 0.5) * res)) == pytest.approx(float(h[j, i]), abs=1e-7)
    assert float(t.height_at((i + 1.0) * res, (j + 0.5) * res)) == pytest.approx(
        (float(h[j, i]) + float(h[j, i + 1])) / 2, abs=1e-7)
    assert float(t.height_at((i + 1.0) * res, (j + 1.0) * res)) == pytest.approx(
        float(h[j:j + 2, i:i + 2].astype(float).mean()), abs=1e-7)
    # vectorised: any broadcastable shapes
    xs = np.array([[0.3, 2.0], [4.0, 5.9]])
    assert t.height_at(xs, 0.2).shape == (2, 2)
    # far from rocks on level soil: zero
    assert float(t.height_at(0.3, 3.0)) == 0.0


def test_normal_on_a_rock_facet_is_the_facet_normal(flat_rocky) -> None:  # noqa: ANN001
    """Well inside a large upward facet of the calcite rock, normal_at equals trimesh's face normal."""
    t = flat_rocky
    m = t.rocks[0].mesh
    n = m.face_normals
    up = np.flatnonzero(n[:, 2] > 0.3)
    tri = up[np.argmax(m.area_faces[up])]
    c = m.triangles_center[tri]
    got = t.normal_at(c[0], c[1])
    assert np.dot(got, n[tri]) > math.cos(math.radians(3.0))
    # level soil: straight up
    np.testing.assert_allclose(t.normal_at(np.array([0.3, 0.4]), 3.0), [[0, 0, 1], [0, 0, 1]], atol=1e-12)


def test_nearest_rock_and_rocks_in_region_against_brute_force(flat_rocky) -> None:  # noqa: ANN001
    t = flat_rocky
    rng = np.random.default_rng(1)
    for x, y in rng.uniform([0, 0], [6, 5], size=(30, 2)):
        edge = [max(math.hypot(r.x - x, r.y - y) - r.diameter / 2, 0.0) for r in t.rocks]
        best = int(np.argmin(edge))
        assert t.nearest_rock(x, y).id == t.rocks[best].id
        assert t.nearest_rock(x, y, within=edge[best] - 1e-6 if edge[best] > 1e-6 else -1.0) is None
    got = {r.id for r in t.rocks_in_region(1.0, 1.0, 3.0, 4.0, touching=False)}
    assert got == {r.id for r in t.rocks if 1.0 <= r.x <= 3.0 and 1.0 <= r.y <= 4.0}
    touching = {r.id for r in t.rocks_in_region(2.0, 2.0, 2.5, 2.5)}
    want = set()
    for r in t.rocks:
        cx, cy = min(max(r.x, 2.0), 2.5), min(max(r.y, 2.0), 2.5)
        if math.hypot(r.x - cx, r.y - cy) <= r.diameter / 2:
            want.add(r.id)
    assert touching == want
    # the explicit calcite rock centred at (1, 1) is found from its centre with distance 0
    assert t.nearest_rock(1.0, 1.0, within=0.0).material == "calcite"


def test_arrays_are_read_only(flat_rocky) -> None:  # noqa: ANN001
    t = flat_rocky
    for a in (t.heights, t.rock_id, t.albedo, t.soil):
        with pytest.raises(ValueError):
            a[0, 0] = 1


def test_albedo_rocks_by_material_and_textured_soil(flat_rocky) -> None:  # noqa: ANN001
    """Calcite (bright) above the soil's 0.25 mean, basalt below; soil has texture (rms > 0.02)."""
    t = flat_rocky
    soil = t.albedo[t.rock_id == -1]
    assert soil.mean() == pytest.approx(0.25, abs=0.02)
    assert soil.std() > 0.02
    calc = t.albedo[t.rock_id == t.rocks[0].id]
    assert calc.mean() > 0.4
    basalt_ids = [r.id for r in t.rocks if r.material == "basalt" and not r.explicit][:50]
    assert t.albedo[np.isin(t.rock_id, basalt_ids)].mean() < 0.2
    assert 0.0 <= t.albedo.min() and t.albedo.max() <= 1.0


def test_rock_meshes_are_closed_convex_and_fit_their_disc(vl2_1cm) -> None:  # noqa: ANN001
    """Every mesh: watertight, outward wound (positive volume), convex, top at the rock's height above
    the soil at its centre, and its horizontal extent exactly diameter / 2 from the centre."""
    t = vl2_1cm
    for r in t.rocks[:300]:
        m = r.mesh
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0 and m.is_convex
        soil = float(t.soil[int(r.y / t.resolution - 0.5), int(r.x / t.resolution - 0.5)])
        assert m.bounds[1, 2] - r.height == pytest.approx(soil, abs=0.005)  # soil varies within a cell
        rad = np.hypot(m.vertices[:, 0] - r.x, m.vertices[:, 1] - r.y).max()
        assert rad == pytest.approx(r.diameter / 2, rel=1e-9)
