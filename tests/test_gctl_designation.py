"""Designation by stereo correlation of the lander's images (rocky7/gctl/designate.py, issue 16).

The truth is independent of the designation: the renderer's true depth through the TRUE lenses and
mounts (the designation sees only the images and the calibrated model file), and on the flat terrain
the analytic intersection of the pixel's true ray with the ground plane.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.gctl.designate import Designation, LanderStereo, Refusal
from rocky7.world import lander_camera as L
from rocky7.world.camera import depth_to_points
from rocky7.world.terrain import load_terrain


@pytest.fixture(scope="module")
def stereo() -> LanderStereo:
    return LanderStereo()


@pytest.fixture(scope="module")
def yard():
    return load_terrain("mars_nominal", 3)


def _truth_points(frame: L.LanderFrame) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) site points of the left image from the renderer's true depth, and the eye's position."""
    pair = L.TRUE_LANDER_PAIR
    P = depth_to_points(pair.left, frame.depth_left)
    T = frame.site_from_head @ pair.rover_from_left
    return P @ T[:3, :3].T.astype(np.float32) + T[:3, 3].astype(np.float32), T[:3, 3]


def test_the_camera_is_the_stated_imp_model():
    pair = L.TRUE_LANDER_PAIR
    assert pair.baseline == pytest.approx(0.15, abs=0.001)  # 15 cm (IMP)
    assert math.degrees(pair.left.horizontal_fov()) == pytest.approx(14.4, abs=0.1)
    assert (pair.left.width, pair.left.height) == (256, 248)
    t = load_terrain("flat", 0)
    H = L.site_from_head(L.lander_ground(t), 0.0, 0.0)
    assert H[2, 3] - float(t.height_at(*t.lander)) == pytest.approx(1.5)  # the mast


def test_pointing_turns_the_view(yard):
    """Azimuth and elevation move the optical axis as stated: azimuth from +x counter-clockwise."""
    pair = L.TRUE_LANDER_PAIR
    for az, el in ((0.0, 0.0), (math.pi / 2, -0.3), (2.0, 0.4)):
        axis = (L.site_from_head(L.lander_ground(yard), az, el) @ pair.rover_from_left)[:3, 2]
        want = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        assert np.allclose(axis, want, atol=2e-3)


def test_textured_clicks_land_within_the_stated_error(yard, stereo):
    """Random clicks over frames at every tier, against the renderer's true depth: at least 90 % within
    the stated (2 sigma, ~95 %) error, at most 2 % beyond three times it (a window straddling a rock's
    edge matches the nearer surface: stereo's foreground fattening); the error grows with range."""
    rng = np.random.default_rng(11)
    within, total, ratios, by_range = 0, 0, [], []
    for el in L.PANO_TIERS:
        for az in np.radians([60.0, 115.0]):
            f = L.capture(yard, float(az), el, rng=np.random.default_rng(int(az * 100) + 7))
            truth, eye = _truth_points(f)
            for _ in range(30):
                u, v = int(rng.integers(12, 244)), int(rng.integers(12, 236))
                if not np.all(np.isfinite(truth[v, u])):
                    continue
                d = stereo.designate(f.left, f.right, f.site_from_head, float(u), float(v))
                if isinstance(d, Refusal):
                    continue
                err = float(np.linalg.norm(np.array([d.x, d.y, d.z]) - truth[v, u]))
                total += 1
                within += err <= d.error_m
                ratios.append(err / d.error_m)
                by_range.append((float(np.linalg.norm(truth[v, u] - eye)), d.error_m))
    assert total >= 100
    assert within / total >= 0.9, f"{within}/{total} within the stated error"
    ratios_a = np.array(ratios)
    assert np.mean(ratios_a > 3.0) <= 0.02
    assert np.median(ratios_a) < 0.5
    r = np.array(by_range)
    near, far = r[r[:, 0] < 3.0, 1], r[r[:, 0] > 8.0, 1]
    assert near.size and far.size and np.median(far) > 5 * np.median(near)


def test_flat_ground_analytic():
    """On the flat terrain the true point is the pixel's TRUE ray meeting the ground plane: computed here
    from the true lens and mount, not from the renderer."""
    t = load_terrain("flat", 0)
    stereo = LanderStereo()
    pair = L.TRUE_LANDER_PAIR
    f = L.capture(t, math.radians(80.0), math.radians(-20.0), rng=np.random.default_rng(1))
    T = f.site_from_head @ pair.rover_from_left
    z0 = float(np.median(t.heights))
    checked = 0
    for u, v in ((128, 124), (40, 200), (220, 60), (128, 20), (60, 120)):
        ray = T[:3, :3] @ pair.left.unproject(np.array([u, v], float))
        lam = (z0 - T[2, 3]) / ray[2]
        truth = T[:3, 3] + lam * ray
        d = stereo.designate(f.left, f.right, f.site_from_head, float(u), float(v))
        if isinstance(d, Refusal):  # the flat terrain's albedo texture is faint in places
            assert "texture" in d.reason or "match" in d.reason
            continue
        checked += 1
        assert np.linalg.norm(np.array([d.x, d.y, d.z]) - truth) <= d.error_m + 0.01
    assert checked >= 3


def test_sky_is_refused_for_want_of_texture(yard, stereo):
    f = L.capture(yard, math.radians(90.0), math.radians(5.0), rng=np.random.default_rng(2))
    d = stereo.designate(f.left, f.right, f.site_from_head, 128.0, 20.0)
    assert isinstance(d, Refusal)
    assert "texture" in d.reason


@pytest.mark.parametrize("u, v", [(-3.0, 100.0), (300.0, 100.0), (100.0, 260.0), (float("nan"), 10.0)])
def test_outside_the_image_is_refused(yard, stereo, u, v):
    f = L.capture(yard, math.radians(90.0), math.radians(-22.0), rng=None)
    d = stereo.designate(f.left, f.right, f.site_from_head, u, v)
    assert isinstance(d, Refusal)
    assert "outside" in d.reason


def test_image_edge_is_refused(yard, stereo):
    f = L.capture(yard, math.radians(90.0), math.radians(-22.0), rng=None)
    d = stereo.designate(f.left, f.right, f.site_from_head, 1.0, 124.0)
    assert isinstance(d, Refusal)
    assert "edge" in d.reason


def test_expected_error_follows_the_disparity():
    """error = 2 sqrt(s_r^2 + 2 s_lat^2), s_r = r sqrt((sigma_d / d)^2 + sigma_s^2),
    s_lat = r sqrt((sigma_px / f)^2 + sigma_p^2) (hand-worked)."""
    from rocky7.gctl import designate as D

    t = load_terrain("mars_nominal", 3)
    stereo = LanderStereo()
    f = L.capture(t, math.radians(90.0), math.radians(-22.0), rng=np.random.default_rng(4))
    d = stereo.designate(f.left, f.right, f.site_from_head, 128.0, 124.0)
    assert isinstance(d, Designation)
    s_r = d.range_m * math.sqrt((D.SIGMA_DISPARITY / d.disparity_px) ** 2 + D.SIGMA_SCALE**2)
    s_l = d.range_m * math.sqrt((D.SIGMA_PIXEL / stereo.f) ** 2 + D.SIGMA_POINTING**2)
    assert d.sigma_range_m == pytest.approx(s_r)
    assert d.error_m == pytest.approx(2 * math.sqrt(s_r**2 + 2 * s_l**2))
    # Z = f B / d: the disparity of a point at the stated range (the centre pixel looks along the axis)
    assert d.disparity_px == pytest.approx(stereo.f * stereo.baseline / d.range_m, rel=0.01)
