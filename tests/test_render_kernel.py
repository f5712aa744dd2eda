"""The compiled renderer (rocky7/world/render_kernel.py) against the NumPy formulation it replaced
(``camera.render_reference``) and against analytic values.

The two are not bit for bit the same (cv2.remap rounds its sampling coordinates to 1/32 cell, the
kernel interpolates in float64): the images are compared by per-pixel statistics with the
tolerances stated in each test, on the real terrains and poses the simulator renders."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.world import camera as cam
from rocky7.world.terrain import load_terrain

PAIR = cam.TRUE_PAIRS["front"]


def _views(t, n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        wfr = cam.rover_pose_on_terrain(t, rng.uniform(1.0, t.width - 1.0), rng.uniform(1.0, t.length - 1.0),
                                        rng.uniform(-math.pi, math.pi))
        out += [(PAIR.left, cam.camera_pose(wfr, "front", "left")), (PAIR.right, cam.camera_pose(wfr, "front", "right"))]
    return out


def _compare(t, views, noisy):
    """Per-pixel differences of the two renderers over views: (image differences, depth relative
    differences where both see terrain, pixels seeing terrain in one only)."""
    diffs, rels, flips = [], [], 0
    for lens, wfc in views:
        a = cam.render(t, lens, wfc, rng=np.random.default_rng(11) if noisy else None)
        b = cam.render_reference(t, lens, wfc, rng=np.random.default_rng(11) if noisy else None)
        assert a.image.dtype == np.uint8 and a.image.shape == b.image.shape
        assert a.depth.dtype == np.float32 and a.depth.shape == b.depth.shape
        diffs.append((a.image.astype(np.int16) - b.image).ravel())
        both = np.isfinite(a.depth) & np.isfinite(b.depth)
        rels.append((np.abs(a.depth[both] - b.depth[both]) / b.depth[both]).ravel())
        flips += int(np.count_nonzero(np.isfinite(a.depth) != np.isfinite(b.depth)))
    return np.concatenate(diffs), np.concatenate(rels), flips


@pytest.mark.parametrize("name", ["mars_nominal", "vl2"])
@pytest.mark.parametrize("noisy", [False, True])
def test_images_statistically_the_same_as_the_numpy_renderers(name, noisy):
    t = load_terrain(name, seed=3)
    views = _views(t, 4, seed=21)
    d, rel, flips = _compare(t, views, noisy)
    n = d.size
    # the same picture: no bias, almost every pixel the same DN, the rest one DN apart (rounding of
    # a value within float error of a half DN); a few pixels on a rock's silhouette may see the rock
    # in one and the ground behind it in the other (a sub-cell difference of where the edge falls)
    assert abs(d.mean()) < 0.005
    assert np.mean(np.abs(d)) < 0.01
    assert np.mean(np.abs(d) > 1) < 1e-4
    assert flips <= 1e-4 * n
    # depth: the same hits, to float32 rounding and the 1/32-cell rounding of cv2's coordinates
    assert np.median(rel) < 1e-5 and np.percentile(rel, 99) < 1e-3


def test_a_camera_outside_the_site_looking_in_and_at_its_edge():
    t = load_terrain("vl2", seed=1)
    views = []
    for x, y, heading in ((-1.5, 12.0, 0.0), (7.5, 26.0, -math.pi / 2), (0.3, 0.3, -2.4), (14.6, 24.7, 0.9)):
        wfr = cam.rover_pose(x, y, heading, 0.2)
        views.append((PAIR.left, cam.camera_pose(wfr, "front", "left")))
    d, rel, flips = _compare(t, views, noisy=False)
    assert np.mean(np.abs(d)) < 0.01 and np.mean(np.abs(d) > 1) < 1e-4
    assert flips <= 1e-4 * d.size
    assert np.median(rel) < 1e-5


class _Plane:
    """A level 6 x 8 m site at z = 0, uniform albedo."""

    width, length, resolution = 6.0, 8.0, 0.02

    def __init__(self):
        ny, nx = int(round(self.length / self.resolution)), int(round(self.width / self.resolution))
        self.heights = np.zeros((ny, nx), np.float32)
        self.albedo = np.full((ny, nx), 0.3, np.float32)


def test_bare_caster_ranges_on_a_plane_are_analytic():
    # camera 0.5 m above level ground: the ray of elevation el < 0 meets it at horizontal range
    # 0.5 / tan(-el); the caster interpolates linearly between range samples, exact on a plane
    t = _Plane()
    wfc = cam.rover_pose(3.0, 4.0, 0.4, 0.2) @ PAIR.rover_from_left
    p = cam._panorama_rays(t, PAIR.left, wfc, None)
    got = cam.cast_ranges(t, PAIR.left, wfc)
    assert got.shape == (p.ca.size, p.row_el.size)
    h = wfc[2, 3]
    el = p.row_el[None, :] + 0 * p.ca[:, None]
    with np.errstate(divide="ignore"):
        expect = np.where(el < 0, h / np.tan(-el), np.inf)
    # the ground point must lie on the site, a cell and a range step (at most 2.5 cells of angle) inside
    # its edge: a sample whose cells leave the grid blends in the world outside, far below
    gx = wfc[0, 3] + p.ca[:, None] * expect
    gy = wfc[1, 3] + p.sa[:, None] * expect
    m = 2 * t.resolution + 2.5 * p.ang * expect
    rows = np.arange(p.row_el.size)[None, :]
    need = (rows >= p.lo[:, None]) & (rows <= p.hi[:, None])  # the rows the lens resampling reads
    assert 0.5 < need.mean() < 0.9  # the image's outline in the panorama: most of its bounding box, not all
    assert np.all(got[~need] == 0)  # the others are not cast
    on = need & (el < math.radians(-1.0)) & (gx > m) & (gx < t.width - m) & (gy > m) & (gy < t.length - m)
    assert on.sum() > 10000
    assert np.allclose(got[on], expect[on], rtol=1e-5, atol=1e-6)
    # above the horizon: no hit
    sky = need & (el > 0.01)
    assert sky.any() and np.all(np.isinf(got[sky]))


def test_lens_kernel_against_the_numpy_formulas():
    t = _Plane()
    rng = np.random.default_rng(4)
    for _ in range(5):
        wfr = cam.rover_pose(3.0, 4.0, rng.uniform(-math.pi, math.pi)) @ cam.transform(
            cam.rot_y(rng.uniform(-0.3, 0.3)) @ cam.rot_x(rng.uniform(-0.3, 0.3)), np.zeros(3))
        wfc = wfr @ PAIR.rover_from_left
        p = cam._panorama_rays(t, PAIR.left, wfc, None)
        rays = PAIR.left.rays() @ wfc[:3, :3].T  # float64 throughout
        axis = wfc[:3, 2]
        el = np.arcsin(np.clip(rays[..., 2], -1, 1))
        daz = np.angle(np.exp(1j * (np.arctan2(rays[..., 1], rays[..., 0]) - math.atan2(axis[1], axis[0]))))
        assert np.max(np.abs(p.el - el)) < 2e-5  # float32 rays and atan2f / asinf: 1/300 of a pixel (6.5 mrad)
        ok = el > math.radians(-87.0)  # near the nadir the azimuth is meaningless
        assert np.max(np.abs(p.daz[ok] - daz[ok])) < 2e-5


def test_a_camera_looking_near_and_at_the_nadir_sees_the_ground():
    # the panorama's lowest rows lie below -90 deg under such a camera: they must not hide the others
    t = _Plane()
    for tilt in (0.9 * math.pi, math.pi):
        wfc = cam.transform(cam.rot_x(tilt), np.array([3.0, 4.0, 0.5]))
        a = cam.render(t, PAIR.left, wfc, rng=None)
        b = cam.render_reference(t, PAIR.left, wfc, rng=None)
        assert np.isfinite(a.depth).mean() > 0.9
        assert np.array_equal(np.isfinite(a.depth), np.isfinite(b.depth))
        assert np.mean(np.abs(a.image.astype(np.int16) - b.image)) < 0.01
    # 18 deg from the vertical: the axis meets the ground 0.5 / cos(18 deg) away
    shot = cam.render(t, PAIR.left, cam.transform(cam.rot_x(0.9 * math.pi), np.array([3.0, 4.0, 0.5])), rng=None)
    centre = shot.depth[int(round(PAIR.left.cy)), int(round(PAIR.left.cx))]
    assert centre == pytest.approx(0.5 / math.cos(math.radians(18.0)), rel=3e-3)


def _shading_by_the_formula(t, sun):
    """camera._radiance_grid's docstring formula, from the terrain's current heights and albedo."""
    import cv2

    h = np.asarray(t.heights, dtype=np.float32)
    gy, gx = np.gradient(h, float(t.resolution))
    cos_i = (-gx * sun[0] - gy * sun[1] + sun[2]) / np.sqrt(gx * gx + gy * gy + 1.0)
    light = cam.AMBIENT + (1.0 - cam.AMBIENT) * np.clip(cos_i, 0.0, None) / max(sun[2], 0.2) * 0.9
    if sun[2] <= 0:  # night: the sky's glow
        light = np.full_like(h, cam.AMBIENT * 0.2)
    albedo = np.asarray(t.albedo, dtype=np.float32)
    smooth = cv2.GaussianBlur(albedo, (0, 0), 1.5)
    detail = np.clip(albedo / np.maximum(smooth, 1e-3) - 1.0, -0.8, 0.8).astype(np.float32)
    return (smooth * light).astype(np.float32), detail


def test_shading_keeps_its_sunless_half_only_while_the_ground_is_unchanged():
    """The gradient, normal and albedo texture are kept between suns (the sun moves every minute), and made
    again when the ground changes (digging): the grids are the formula's, bit for bit, every time."""
    t = load_terrain("mars_nominal", seed=4)
    cam.invalidate_render_cache()
    rng = np.random.default_rng(5)
    suns = [np.array([0.3, 0.2, 0.93]), np.array([-0.5, 0.1, 0.86]), np.array([0.6, -0.6, 0.53]),
            np.array([0.9, 0.3, 0.1]), np.array([0.2, 0.9, -0.3])] + [rng.normal(size=3) for _ in range(4)]
    for k, sun in enumerate(suns):
        if k == 3:
            t.deposit_soil(7.5, 6.0, 0.3, 0.01)  # the heights change, and with them the gradient
        base, detail = cam._radiance_grid(t, sun / np.linalg.norm(sun))
        want_base, want_detail = _shading_by_the_formula(t, sun / np.linalg.norm(sun))
        assert np.array_equal(base, want_base) and np.array_equal(detail, want_detail)
