"""Each pipeline stage alone, on arrays with hand-computed answers."""

import math

import cv2
import numpy as np
import pytest

from rocky7 import constants as C
from rocky7.rover.vision.bandpass import bandpass
from rocky7.rover.vision.classify import FRONT, region_masks
from rocky7.rover.vision.confidence import left_right_check, texture_mask, uniqueness_mask
from rocky7.rover.vision.elevation import ElevationMap, Grid, elevation_map
from rocky7.rover.vision.hazards import hazard_map
from rocky7.rover.vision.match import match
from rocky7.rover.vision.pyramid import pyramid
from rocky7.rover.vision.rectify import RectifiedGeometry
from rocky7.rover.vision.subpixel import subpixel
from rocky7.rover.vision.triangulate import triangulate


def texture(h=80, w=120, seed=0):
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur(rng.uniform(0, 255, (h, w)).astype(np.float32), (0, 0), 1.0) * 3 - 250


def shift(img, d):
    """Right image of a fronto-parallel plane at disparity d: R(x) = L(x + d) (subpixel: linear interp)."""
    h, w = img.shape
    mx = np.tile(np.arange(w, dtype=np.float32) + d, (h, 1))
    my = np.repeat(np.arange(h, dtype=np.float32)[:, None], w, 1)
    return cv2.remap(img, mx, my, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT)


def test_pyramid_halves():
    levels = pyramid(np.zeros((240, 320), np.uint8), 2)
    assert [lv.shape for lv in levels] == [(240, 320), (120, 160), (60, 80)]


def test_bandpass_removes_brightness_offset():
    img = texture()
    a, b = bandpass(img), bandpass(img + 40.0)
    assert np.allclose(a[10:-10, 10:-10], b[10:-10, 10:-10], atol=1e-3)
    assert abs(float(bandpass(np.full((50, 50), 200.0, np.float32)).mean())) < 1e-3


def test_integer_disparity_of_a_shifted_plane():
    L = texture()
    R = shift(L, 6.0)
    m = match(L, R, 16, 7)
    inner = m.disparity[5:-5, 30:-10]
    assert np.mean(inner == 6) > 0.99


def test_subpixel_recovers_fractional_shift():
    L = texture()
    for d in (4.25, 5.5, 7.8):
        R = shift(L, d)
        m = match(L, R, 16, 7)
        sub = subpixel(m, np.ones(L.shape, bool))[5:-5, 30:-10]
        assert np.median(np.abs(sub - d)) < 0.15


def test_confidence_tests():
    L = texture()
    R = shift(L, 5.0)
    m = match(L, R, 16, 7)
    lr = left_right_check(m.disparity, m.disparity_right)
    assert lr[5:-5, 30:-10].mean() > 0.98
    # an occluded strip: the right image has a foreign patch where the left one does not
    R2 = R.copy()
    R2[:, 60:75] = texture(seed=9)[:, 60:75]
    m2 = match(L, R2, 16, 7)
    # (two unrelated random textures still find mutually-best matches in places: LR rejects about half)
    assert left_right_check(m2.disparity, m2.disparity_right)[10:-10, 68:77].mean() < 0.6
    flat = np.zeros_like(L)
    assert not texture_mask(flat, 7, 1.0).any()
    assert texture_mask(L, 7, 1.0)[5:-5, 5:-5].all()
    # a periodic pattern (period 4 px) is ambiguous: uniqueness fails
    x = np.arange(L.shape[1])
    stripes = np.tile(np.where(x % 4 < 2, 50.0, -50.0).astype(np.float32), (L.shape[0], 1))
    ms = match(stripes, shift(stripes, 2.0), 16, 7)
    assert uniqueness_mask(ms.best, ms.second, ms.disparity, 1.03)[5:-5, 30:-10].mean() < 0.05


def test_triangulation_is_f_b_over_d():
    g = RectifiedGeometry(160, 120, 67.0, 79.5, 59.5, 0.05, np.eye(3), np.eye(4))
    disp = np.full((120, 160), np.nan, np.float32)
    disp[59, 79] = 5.0
    disp[10, 20] = 2.0
    P = triangulate(disp, g, np.eye(4))
    assert P[59, 79] == pytest.approx([-0.5 * 0.67 / 67.0, -0.5 * 0.67 / 67.0, 0.67], abs=1e-6)
    Z = 67.0 * 0.05 / 2.0
    assert P[10, 20] == pytest.approx([(20 - 79.5) * Z / 67.0, (10 - 59.5) * Z / 67.0, Z], rel=1e-5)
    assert np.isnan(P[0, 0]).all()


def test_elevation_map_bins_mean_height():
    g = Grid(x_min=0.0, x_max=1.0, y_half=0.5, cell=0.1)
    pts = np.array([[0.05, -0.45, 0.1], [0.06, -0.44, 0.3], [0.95, 0.45, -0.2], [5.0, 0.0, 1.0],
                    [np.nan, 0.0, 0.0]])
    e = elevation_map(pts, g)
    assert e.height.shape == (10, 10)
    assert e.height[0, 0] == pytest.approx(0.2)
    assert e.height[9, 9] == pytest.approx(-0.2)
    assert np.isnan(e.height).sum() == 98


def make_elev(h):
    g = Grid(x_min=0.0, x_max=2.0, y_half=1.0, cell=0.04)
    return ElevationMap(g, h.astype(np.float32), np.ones(h.shape, np.int32))


def test_step_and_high_centre_hazards():
    g = Grid(x_min=0.0, x_max=2.0, y_half=1.0, cell=0.04)
    x, y = g.centres()
    # flat with a 1 cm ripple: nothing
    hz = hazard_map(make_elev(0.01 * np.sin(x * 20)))
    assert not hz.hazard.any()
    # a 25 cm box (above the 19.5 cm step limit, 1.5 wheel diameters): a step
    box = np.where((np.abs(x - 1.0) < 0.12) & (np.abs(y) < 0.12), 0.25, 0.0)
    hz = hazard_map(make_elev(box))
    inside = (np.abs(x - 1.0) < 0.12) & (np.abs(y) < 0.12)
    edge = inside & ((np.abs(x - 1.0) > 0.07) | (np.abs(y) > 0.07))
    assert hz.step[edge].all() and not hz.step[~inside].any()  # the jump is at the box's rim
    assert hz.hazard[inside].all()  # and the whole box stands above the clearance
    # a smooth 17 cm dome, 30 cm across, between the wheels (0.21 m to each side, on flat ground):
    # no step a wheel cannot climb, but 1 cm above the 16 cm belly clearance
    r2 = ((x - 1.0) ** 2 + y**2) / 0.15**2
    dome = 0.17 * np.clip(1 - r2, 0, None)
    hz = hazard_map(make_elev(dome))
    assert not hz.step.any()
    assert hz.high_centre.any() and hz.high_centre[r2 < 0.02].all()
    assert not hz.high_centre[r2 > 0.1].any()
    # an 80 cm wide 17 cm dome: the wheels ride up its flanks and the belly clears it
    wide = 0.17 * np.clip(1 - ((x - 1.0) ** 2 + y**2) / 0.4**2, 0, None)
    assert not hazard_map(make_elev(wide)).hazard.any()
    # a 14 cm dome is below both limits
    assert not hazard_map(make_elev(dome * 14 / 17)).hazard.any()
    # unknown cells are not hazards
    assert not hazard_map(make_elev(np.full(x.shape, np.nan))).hazard.any()


def test_regions_geometry():
    g = Grid()
    reg = region_masks(g, np.ones(g.shape, bool))
    area = reg.centre.sum() * g.cell**2
    assert area == pytest.approx(C.VEHICLE_WIDTH * C.OBSTACLE_CENTRE_RANGE, rel=0.1)
    x, y = g.centres()
    assert x[reg.centre].min() >= FRONT and x[reg.centre].max() <= FRONT + 0.5
    assert (y[reg.left] > C.VEHICLE_WIDTH / 2).all() and (y[reg.right] < -C.VEHICLE_WIDTH / 2).all()
    assert not (reg.left & reg.centre).any()
