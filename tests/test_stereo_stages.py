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


def test_elevation_map_bins_median_height():
    g = Grid(x_min=0.0, x_max=1.0, y_half=0.5, cell=0.1)
    pts = np.array([[0.05, -0.45, 0.1], [0.06, -0.44, 0.3], [0.95, 0.45, -0.2], [5.0, 0.0, 1.0],
                    [np.nan, 0.0, 0.0],
                    # cell (5, 5): three good points and one mismatch 40 cm below: the median is the middle
                    [0.55, 0.05, 0.02], [0.52, 0.01, 0.03], [0.58, 0.08, 0.01], [0.51, 0.02, -0.40]])
    e = elevation_map(pts, g)
    assert e.height.shape == (10, 10)
    assert e.height[0, 0] == pytest.approx(0.2)  # two points: the mean of the two middle values
    assert e.height[9, 9] == pytest.approx(-0.2)
    assert e.height[5, 5] == pytest.approx(0.015)  # sorted -0.40, 0.01, 0.02, 0.03: (0.01 + 0.02) / 2
    assert e.count[5, 5] == 4 and e.count[0, 0] == 2
    assert np.isnan(e.height).sum() == 97
    assert np.isnan(elevation_map(np.full((3, 3), np.nan), g).height).all()


def make_elev(h):
    g = Grid(x_min=0.0, x_max=2.0, y_half=1.0, cell=0.04)
    return ElevationMap(g, h.astype(np.float32), np.ones(h.shape, np.int32))


def test_unsupported_cells_are_dropped_and_a_rock_is_kept():
    from rocky7.rover.vision.elevation import drop_unsupported

    g = Grid(x_min=0.0, x_max=2.0, y_half=1.0, cell=0.04)
    x, y = g.centres()
    ground = 0.005 * np.sin(7 * x) * np.cos(5 * y)  # soil relief: neighbours agree within a few mm
    h = ground.copy()
    h[20, 10] = -0.30  # one mismatched cell 30 cm below the soil
    h[30, 20] = h[30, 21] = 0.25  # a streak of two cells 25 cm up: each confirmed by the other only
    rock = (np.abs(x - 1.2) <= 0.10) & (np.abs(y) <= 0.10)  # a 20 cm square rock, 22 cm high, its top sloping
    h[rock] = 0.22 - 0.3 * np.abs(x[rock] - 1.2)
    h[0, 0] = 0.5  # a corner cell with known neighbours, none agreeing: dropped
    h[8:13, 39:44] = np.nan  # a cell 40 cm up whose only known neighbour disagrees: too few to judge, kept
    h[10, 41], h[10, 42] = 0.4, 0.0
    # a rock seen in one row of cells at the edge of the view (the rows beyond unknown), its face below it
    h[41:, 30:40] = np.nan
    h[40, 32:37] = 0.22
    h[39, 32:37] = 0.11
    e = make_elev(h)
    out = drop_unsupported(e, tolerance=0.08, needed=2, reach=2).height
    dropped = np.isfinite(h) & ~np.isfinite(out)
    expect = np.zeros(h.shape, bool)
    expect[20, 10] = expect[30, 20] = expect[30, 21] = expect[0, 0] = True
    assert (dropped == expect).all(), np.argwhere(dropped != expect)
    assert out[rock] == pytest.approx(h[rock])  # every cell of the rock kept: its heights agree cell to cell
    assert out[10, 41] == pytest.approx(0.4)
    assert np.isfinite(out[40, 32:37]).all()
    # within one cell (3 x 3) the row's end cells have one confirming neighbour only: dropped
    narrow = drop_unsupported(e, tolerance=0.08, needed=2, reach=1).height
    assert np.isnan(narrow[40, 32]) and np.isnan(narrow[40, 36]) and np.isfinite(narrow[40, 33:36]).all()
    # nothing to drop: the same map back
    assert np.array_equal(drop_unsupported(make_elev(ground)).height, make_elev(ground).height)
    # the hazards of the mismatches are gone, the rock's stay
    hz_before, hz_after = hazard_map(e), hazard_map(drop_unsupported(e))
    assert hz_before.hazard[18:23, 8:13].any() and not hz_after.hazard[18:23, 8:13].any()
    assert hz_after.hazard[rock].any()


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


def test_hazard_grows_over_its_rocks_rim():
    """A hazard is the whole rock the vehicle cannot cross, not only its part above the rule (vision/hazards.py,
    "Rim"): hand-worked on the 17 cm dome, 30 cm across, centred between four 4 cm cells."""
    g = Grid(x_min=0.0, x_max=2.0, y_half=1.0, cell=0.04)
    x, y = g.centres()
    u, v = x - 1.0, y
    r2 = (u**2 + v**2) / 0.15**2
    dome = 0.17 * np.clip(1 - r2, 0, None)
    # without the rim: the four cells 2.8 cm from the top (17 x (1 - 0.035) = 16.4 cm, over the belly clearance)
    core = (np.abs(u) < 0.03) & (np.abs(v) < 0.03)
    bare = hazard_map(make_elev(dome), rim_reach=0)
    assert bare.rim is None and (bare.hazard == core).all()
    # with it: two cells further over cells whose step stands above 5 cm - the 6 x 6 block of centres within
    # 10 cm, less its four corners (14.1 cm out: 17 x (1 - 0.889) = 1.9 cm high, soil to the wheels)
    hz = hazard_map(make_elev(dome), rim_height=0.05, rim_reach=2)
    block = (np.abs(u) < 0.11) & (np.abs(v) < 0.11)
    corners = block & (np.abs(u) > 0.09) & (np.abs(v) > 0.09)
    assert (hz.hazard == (block & ~corners)).all(), np.argwhere(hz.hazard != (block & ~corners))
    assert (hz.rim == (block & ~corners & ~core)).all() and not hz.hazard[r2 > 1].any()  # never past the outline
    # one cell of reach: the 4 x 4 block, whose corners (8.5 cm out) stand 11 cm high
    one = hazard_map(make_elev(dome), rim_height=0.05, rim_reach=1)
    assert (one.hazard == ((np.abs(u) < 0.07) & (np.abs(v) < 0.07))).all()
    # a crossable 10 cm rock 40 cm away is raised ground, but no hazard's: it does not grow into a hazard
    small = dome + 0.10 * np.clip(1 - ((x - 1.0) ** 2 + (y - 0.4) ** 2) / 0.1**2, 0, None)
    hs = hazard_map(make_elev(small), rim_height=0.05, rim_reach=2)
    assert (hs.hazard == hz.hazard).all()
    # a hazard of two cells (a stray mismatch's size, under the 0.005 m^2 the rover remembers) on raised ground
    # does not grow: a spike 30 cm high on an 8 cm plinth 30 cm across
    plinth = np.where((np.abs(u) < 0.15) & (np.abs(v) < 0.15), 0.08, 0.0)
    spike = (np.abs(u) < 0.03) & (np.abs(v - 0.02) < 0.02)  # two cells, side by side
    hp = hazard_map(make_elev(np.where(spike, 0.30, plinth)), rim_height=0.05, rim_reach=2)
    assert (hp.hazard == spike).all() and not hp.rim.any()
    from rocky7.rover.motion_check import MIN_BLOB
    from rocky7.rover.vision.hazards import RIM_SEED_AREA

    assert RIM_SEED_AREA == MIN_BLOB  # the smallest hazard the rover remembers is the smallest that grows


def test_regions_geometry():
    g = Grid()
    reg = region_masks(g, np.ones(g.shape, bool))
    area = reg.centre.sum() * g.cell**2
    assert area == pytest.approx(C.VEHICLE_WIDTH * C.OBSTACLE_CENTRE_RANGE, rel=0.1)
    x, y = g.centres()
    assert x[reg.centre].min() >= FRONT and x[reg.centre].max() <= FRONT + 0.5
    assert (y[reg.left] > C.VEHICLE_WIDTH / 2).all() and (y[reg.right] < -C.VEHICLE_WIDTH / 2).all()
    assert not (reg.left & reg.centre).any()


# --- the fused matcher against a brute-force cost volume ------------------------------------

BIG = np.inf


def cost_volume_by_pixel(L, R, D, w):
    """(D, H, W) float: every window's SAD, one pixel and disparity at a time (inf: the window leaves)."""
    Li, Ri = L.astype(np.int64), R.astype(np.int64)
    H, W = L.shape
    h = w // 2
    vol = np.full((D, H, W), BIG)
    for d in range(D):
        for y in range(h, H - h):
            for x in range(d + h, W - h):
                vol[d, y, x] = np.abs(Li[y - h:y + h + 1, x - h:x + h + 1]
                                      - Ri[y - h:y + h + 1, x - d - h:x - d + h + 1]).sum()
    return vol


def cost_volume(L, R, D, w):
    """The same volume, one disparity at a time: |L(x) - R(x - d)| summed over every w x w window."""
    from numpy.lib.stride_tricks import sliding_window_view as windows

    Li, Ri = L.astype(np.int64), R.astype(np.int64)
    H, W = L.shape
    h = w // 2
    vol = np.full((D, H, W), BIG)
    for d in range(min(D, W - 2 * h)):
        if H >= w:
            diff = np.abs(Li[:, d:] - Ri[:, : W - d])  # column j: x = j + d
            vol[d, h : H - h, d + h : W - h] = windows(diff, (w, w)).sum(axis=(-1, -2))
    return vol


def brute_force(L, R, D, w, valid_left=None, valid_right=None, vectorised=False):
    """The slow obvious way: every window sum of every disparity as a (D, H, W) volume."""
    from numpy.lib.stride_tricks import sliding_window_view as windows

    H, W = L.shape
    h = w // 2
    vol = cost_volume(L, R, D, w) if vectorised else cost_volume_by_pixel(L, R, D, w)
    finite = np.isfinite(vol).any(axis=0)
    disp = np.where(finite, np.argmin(vol, axis=0), -1)  # argmin: the first (smallest) d on ties
    best = np.where(finite, vol.min(axis=0), BIG)
    dd = np.arange(D)[:, None, None]
    second = np.where(np.abs(dd - disp[None]) > 1, vol, BIG).min(axis=0)
    at = lambda k: np.where((k >= 0) & (k < D), np.take_along_axis(vol, np.clip(k, 0, D - 1)[None], 0)[0], BIG)
    cm, cp = at(disp - 1), at(disp + 1)
    volr = np.full((D, H, W), BIG)  # right image: C_R(d, x_r) = C(d, x_r + d)
    for d in range(min(D, W)):
        volr[d, :, : W - d] = vol[d, :, d:]
    fr = np.isfinite(volr).any(axis=0)
    dright = np.where(fr, np.argmin(volr, axis=0), -1)
    if valid_left is not None or valid_right is not None:
        vl = np.ones((H, W), bool) if valid_left is None else valid_left
        vr = np.ones((H, W), bool) if valid_right is None else valid_right
        okl = np.zeros((H, W), bool)
        okr = np.zeros((H, W), bool)
        if H >= w and W >= w:
            okl[h:H - h, h:W - h] = windows(vl, (w, w)).all(axis=(-1, -2))
            okr[h:H - h, h:W - h] = windows(vr, (w, w)).all(axis=(-1, -2))
        xr = np.arange(W)[None, :] - np.maximum(disp, 0)
        keep = okl & np.take_along_axis(okr, np.clip(xr, 0, W - 1), axis=1)
        disp = np.where(keep, disp, -1)
    return disp, best, second, cm, cp, dright


def assert_same_as_brute_force(L, R, D, w, vectorised=False, **masks):
    m = match(L, R, D, w, **masks)
    if L.dtype != np.uint8:  # float images: the matcher quantises them (match.quantise, tested below)
        from rocky7.rover.vision.match import quantise

        L, R = quantise(L, R)
    disp, best, second, cm, cp, dright = brute_force(L, R, D, w, vectorised=vectorised, **masks)
    np.testing.assert_array_equal(m.disparity, disp)
    np.testing.assert_array_equal(m.disparity_right, dright)
    ok = disp >= 0
    from rocky7.rover.vision.match import INVALID_COST

    def finite(a):
        return np.where(a >= INVALID_COST, BIG, a)

    for got, want in ((m.best, best), (m.second, second), (m.cost_minus, cm), (m.cost_plus, cp)):
        np.testing.assert_array_equal(finite(got)[ok], want[ok])
    return m


@pytest.mark.parametrize("w", [3, 7, 9])
@pytest.mark.parametrize("D", [5, 13, 24])
def test_matcher_equals_brute_force_on_random_images(w, D):
    rng = np.random.default_rng(w * 100 + D)
    L = rng.integers(0, 256, (19, 41)).astype(np.uint8)
    R = np.roll(L, -3, axis=1) // 2 + rng.integers(0, 128, L.shape).astype(np.uint8)
    assert_same_as_brute_force(L, R, D, w)
    # small integers: many equal costs, so the tie rules are exercised
    Ls = rng.integers(0, 3, (15, 33)).astype(np.uint8)
    Rs = rng.integers(0, 3, (15, 33)).astype(np.uint8)
    assert_same_as_brute_force(Ls, Rs, D, w)


def test_the_two_reference_volumes_agree():
    rng = np.random.default_rng(17)
    for H, W, D, w in ((13, 27, 9, 5), (7, 12, 20, 7), (5, 9, 3, 3), (9, 9, 4, 9)):
        L, R = (rng.integers(0, 256, (H, W)).astype(np.uint8) for _ in range(2))
        np.testing.assert_array_equal(cost_volume(L, R, D, w), cost_volume_by_pixel(L, R, D, w))


@pytest.mark.parametrize("H, W, D, w", [(17, 29, 1, 1), (17, 29, 7, 1), (23, 41, 40, 3), (25, 31, 13, 21),
                                        (21, 21, 3, 21), (22, 23, 50, 21), (19, 139, 128, 5), (31, 57, 33, 11),
                                        (11, 160, 24, 7), (8, 9, 2, 7)])
def test_matcher_equals_the_reference_on_odd_sizes_and_edge_windows(H, W, D, w):
    """The whole optimised kernel (running sums over rows and columns, packed int32 keys, row stripes)
    against the volume of NumPy window sums: every output, exactly, on random texture of odd sizes, the
    smallest and largest windows, one disparity, all 128, more disparities than the row has."""
    rng = np.random.default_rng(H * 10000 + W * 100 + D + w)
    L = cv2.GaussianBlur(rng.integers(0, 256, (H, W)).astype(np.uint8), (0, 0), 0.8)
    R = np.roll(L, -5, axis=1) // 2 + rng.integers(0, 128, (H, W)).astype(np.uint8)
    m = assert_same_as_brute_force(L, R, D, w, vectorised=True)
    from rocky7.rover.vision.subpixel import parabola_vertex

    ok = m.disparity >= 0
    want = parabola_vertex(m.disparity, m.best, m.cost_minus, m.cost_plus)
    assert want[ok].view(np.uint32).tolist() == m.vertex[ok].view(np.uint32).tolist()
    # float images (band-passed texture), quantised by the kernel, and masks of invalid pixels
    Lf = rng.normal(0, 5, (H, W)).astype(np.float32)
    Rf = np.roll(Lf, -3, axis=1) + rng.normal(0, 1, (H, W)).astype(np.float32)
    assert_same_as_brute_force(Lf, Rf, D, w, vectorised=True)
    vl, vr = rng.random((H, W)) > 0.03, rng.random((H, W)) > 0.03
    assert_same_as_brute_force(L, R, D, w, vectorised=True, valid_left=vl, valid_right=vr)


def test_matcher_equals_brute_force_with_invalid_pixels():
    rng = np.random.default_rng(7)
    L = rng.integers(0, 256, (23, 47)).astype(np.uint8)
    R = np.roll(L, -4, axis=1)
    vl = np.ones(L.shape, bool)
    vr = np.ones(L.shape, bool)
    vl[5, 10] = vl[17, 30:33] = False
    vr[8:10, 20] = vr[:, 44:] = False
    m = assert_same_as_brute_force(L, R, 11, 5, valid_left=vl, valid_right=vr)
    # hand-checked consequences: a window touching (5, 10) has no disparity; x_r = 20 +- 2 on rows 6..11
    assert (m.disparity[3:8, 8:13] == -1).all()
    assert m.disparity[8, 24] == -1 and m.disparity[8, 30] == 4  # 24 - 4 = 20 (invalid), 30 - 4 = 26 (fine)


def test_shifted_texture_has_its_known_disparity():
    rng = np.random.default_rng(3)
    L = cv2.GaussianBlur(rng.integers(0, 256, (40, 90)).astype(np.uint8), (0, 0), 0.7)
    d0, w, D = 9, 7, 20
    R = np.zeros_like(L)
    R[:, : 90 - d0] = L[:, d0:]  # R(x) = L(x + d0): x_right = x_left - d0
    m = match(L, R, D, w)
    h = w // 2
    inner = (slice(h, 40 - h), slice(D - 1 + h, 90 - h))  # every disparity's window inside both images
    assert (m.disparity[inner] == d0).all()
    assert (m.best[inner] == 0).all() and (m.second[inner] > 0).all()
    assert (m.cost_minus[inner] > 0).all() and (m.cost_plus[inner] > 0).all()
    assert (m.disparity_right[h:40 - h, h:90 - h - d0 - h] == d0).all()
    # borders: no window leaves the image
    assert (m.disparity[:h] == -1).all() and (m.disparity[:, :h] == -1).all() and (m.disparity[:, -h:] == -1).all()
    # near the left edge only d <= x - h can be searched
    assert m.disparity[20, h + 2] <= 2
    # a constant pair: every cost is 0, the tie goes to d = 0, nothing is unique
    flat = np.full((20, 30), 100, np.uint8)
    mf = match(flat, flat, 8, 5)
    assert (mf.disparity[2:-2, 2:-2] == 0).all() and (mf.disparity_right[2:-2, 2:-2] == 0).all()
    u = uniqueness_mask(mf.best, mf.second, mf.disparity, 1.1)
    assert not u[:, 4:].any()  # where d = 2 can be searched (x >= h + 2), a competitor as good exists
    assert u[2:-2, 2:4].all()  # x = h, h + 1: only d = 0, 1 fit, no competitor outside d +- 1


@pytest.mark.parametrize("shape", [(3, 50), (50, 4), (6, 6), (1, 1), (12, 10)])
def test_tiny_images_have_no_disparity(shape):
    img = np.random.default_rng(0).integers(0, 256, shape).astype(np.uint8)
    m = match(img, img, 24, 7)
    if min(shape) < 7:
        assert (m.disparity == -1).all() and (m.disparity_right == -1).all()
    else:  # 12 x 10: a few pixels, fewer disparities than D fit
        assert_same_as_brute_force(img, img, 24, 7)


def test_matcher_does_not_depend_on_threads(monkeypatch):
    import rocky7.rover.vision.match as match_module

    monkeypatch.setattr(match_module, "MIN_STRIPE_WORK", 1000)
    rng = np.random.default_rng(5)
    L = rng.integers(0, 256, (61, 80)).astype(np.uint8)
    R = np.roll(L, -6, axis=1)
    a = match(L, R, 16, 7, threads=1)
    for n in (2, 3):  # row stripes 0-30 / 30-61 and 0-20 / 20-40 / 40-61 (MIN_STRIPE_WORK lowered)
        b = match(L, R, 16, 7, threads=n)
        for f in ("disparity", "best", "second", "cost_minus", "cost_plus", "disparity_right"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert_same_as_brute_force(L[:40, :50], R[:40, :50], 16, 7)


def test_quantise_and_bad_arguments():
    from rocky7.rover.vision.match import quantise

    left = np.tile(np.array([-1.0, 1.0], np.float32), (4, 4))  # std 1: scale 32
    right = np.array([[-5.0, 0.0, 1.0, 4.1]], np.float32)
    ql, qr = quantise(left, right)
    assert set(ql.ravel()) == {96, 160}
    assert qr.tolist() == [[0, 128, 160, 255]]
    img = np.zeros((20, 20), np.uint8)
    for kw in ({"max_disp": 0}, {"max_disp": 129}, {"window": 4}, {"window": 23}):
        args = {"max_disp": 8, "window": 7} | kw
        with pytest.raises(ValueError):
            match(img, img, **args)
    with pytest.raises(ValueError):
        match(img, img[:, :10], 8)


def test_matcher_quantises_as_quantise_does():
    from rocky7.rover.vision.match import quantise

    rng = np.random.default_rng(11)
    L = rng.normal(0, 6, (30, 60)).astype(np.float32)
    L[3, :8] = [-24.0, -24.01, 12.0, 12.0625, 2.0e9, -3.0e9, 0.0, 96.0]  # -4 std, halves, huge values
    L = np.round(L * 16) / 16  # many values land exactly on .5 after scaling: round half to even
    R = np.roll(L, -5, axis=1) + rng.normal(0, 1, L.shape).astype(np.float32)
    a = match(L, R, 12, 5)  # quantised inside the kernel
    b = match(*quantise(L, R), 12, 5)  # quantised by OpenCV, used as 8-bit values
    for f in ("disparity", "best", "second", "cost_minus", "cost_plus", "disparity_right"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_confidence_and_subpixel_stages_on_hand_made_matches():
    from rocky7.rover.vision.match import INVALID_COST, MatchResult

    inv = INVALID_COST
    # one row of 6 pixels
    disp = np.array([[-1, 0, 2, 3, 3, 1]], np.int16)
    right = np.array([[0, 1, 2, 2, 3, -1]], np.int16)  # the right image's winners
    # pixel x: match at x - d; LR compares d with right[x - d]
    # x=1: d 0 -> right[1] = 1, |1-0| <= 1 ok; x=2: d 2 -> right[0] = 0 fails; x=3: d 3 -> right[0] fails
    # x=4: d 3 -> right[1] = 1 fails; x=5: d 1 -> right[4] = 3 fails; x=0 no match.  With tol 2, x=2, 4, 5 pass
    assert left_right_check(disp, right, 1).tolist() == [[False, True, False, False, False, False]]
    assert left_right_check(disp, right, 2).tolist() == [[False, True, True, False, True, True]]
    best = np.array([[inv, 10, 10, 10, 0, 5]], np.float32)
    second = np.array([[inv, 11, 13, inv, 0, 6.5]], np.float32)
    # best * 1.2 < second: 12 < 11 no, 12 < 13 yes, no competitor yes, 0 < 0 no, 6 < 6.5 yes
    assert uniqueness_mask(best, second, disp, 1.2).tolist() == [[False, False, True, True, False, True]]
    cm = np.array([[inv, inv, 10, 14, 2, 11]], np.float32)
    cp = np.array([[inv, 12, 6, inv, 2, 6]], np.float32)
    m = MatchResult(disp, np.array([[inv, 10, 4, 10, 0, 5]], np.float32), second, cm, cp, right, 8)
    sub = subpixel(m, np.array([[True, True, True, True, True, False]]))
    # x=2: parabola through 10, 4, 6 at d = 1, 2, 3: vertex 2 + 0.5 (10 - 6) / (10 - 8 + 6) = 2.25
    # x=1 (no d - 1) and x=3 (no d + 1) keep the integer value; x=4: flat 2, 0, 2 -> vertex at 3
    # x=0: no match -> NaN; x=5: masked -> NaN
    assert np.isnan(sub[0, 0]) and np.isnan(sub[0, 5])
    assert sub[0, 1:5].tolist() == [0.0, 2.25, 3.0, 3.0]


def test_matcher_threads_in_a_forked_child(monkeypatch):
    """A process forked after the matcher used its threads gets a fresh thread pool (no hang)."""
    import multiprocessing as mp

    import rocky7.rover.vision.match as match_module

    monkeypatch.setattr(match_module, "MIN_STRIPE_WORK", 1000)
    rng = np.random.default_rng(2)
    L = rng.integers(0, 256, (40, 60)).astype(np.uint8)
    want = match(L, np.roll(L, -4, axis=1), 12, 5, threads=2).disparity
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        got = pool.apply_async(_match_two_threads, (L,)).get(timeout=60)
    np.testing.assert_array_equal(got, want)


def _match_two_threads(L):
    import rocky7.rover.vision.match as match_module

    match_module.MIN_STRIPE_WORK = 1000
    return match(L, np.roll(L, -4, axis=1), 12, 5, threads=2).disparity


def test_stages_in_stripes_equal_the_whole_image(monkeypatch):
    import rocky7.rover.vision.match as match_module
    from rocky7.rover.vision.confidence import confident

    L = texture(61, 90, seed=4)
    R = shift(L, 4.5)
    m = match(L, R, 16, 7)
    whole = confident(m, L, window=7, min_var=1.0, ratio=1.1), subpixel(m, m.disparity >= 0)
    monkeypatch.setattr(match_module, "MIN_STRIPE_WORK", 1000)
    monkeypatch.setattr(cv2, "getNumThreads", lambda: 3)
    striped = confident(m, L, window=7, min_var=1.0, ratio=1.1), subpixel(m, m.disparity >= 0)
    assert match_module.row_stripes(61, 61 * 90 * 40) == [0, 20, 40, 61]
    np.testing.assert_array_equal(whole[0], striped[0])
    np.testing.assert_array_equal(whole[1], striped[1])
    assert whole[0].mean() > 0.5 and np.isfinite(whole[1]).mean() > 0.8


@pytest.mark.parametrize("D, w", [(5, 3), (13, 7), (24, 9)])
def test_the_kernels_parabola_vertex_is_parabola_vertex_bit_for_bit(D, w):
    from rocky7.rover.vision.subpixel import parabola_vertex

    rng = np.random.default_rng(D * 100 + w)
    L = rng.integers(0, 256, (37, 64)).astype(np.uint8)
    R = np.roll(L, -3, axis=1)
    R[:, 40:] = rng.integers(0, 256, (37, 24))  # a part without a true match: flat and odd parabolas
    m = match(L, R, D, w)
    inner = m.disparity >= 0
    assert inner.mean() > 0.5
    want = parabola_vertex(m.disparity, m.best, m.cost_minus, m.cost_plus)
    assert want[inner].view(np.uint32).tolist() == m.vertex[inner].view(np.uint32).tolist()
    # and the stage gives the same from either
    mask = rng.random(L.shape) < 0.7
    from dataclasses import replace

    a, b = subpixel(m, mask), subpixel(replace(m, vertex=None), mask)
    assert a.view(np.uint32).tolist() == b.view(np.uint32).tolist()
    assert np.isnan(a[~mask]).all() and np.isnan(a[~inner]).all()


def test_texture_variance_by_hand_and_across_shapes_and_threads() -> None:
    # a 3 x 3 window's variance, worked by hand: a checkerboard of +-2 has mean +-2/9 and mean square 4,
    # variance 4 - (2/9)^2 = 3.95...; a constant image has none
    board = np.where((np.add.outer(np.arange(9), np.arange(11)) % 2) == 0, 2.0, -2.0).astype(np.float32)
    assert texture_mask(board, 3, 3.9)[1:-1, 1:-1].all() and not texture_mask(board, 3, 4.0)[1:-1, 1:-1].any()
    # the kept buffers follow the image's shape, and each thread has its own
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(8)
    imgs = [rng.standard_normal(s).astype(np.float32) for s in ((30, 40), (12, 17), (30, 40), (50, 20))]

    def ref(f: np.ndarray) -> np.ndarray:
        m = cv2.boxFilter(f, -1, (5, 5))
        return (cv2.boxFilter(f * f, -1, (5, 5)) - m * m) >= 0.8

    with ThreadPoolExecutor(2) as pool:
        got = list(pool.map(lambda f: texture_mask(f, 5, 0.8), imgs * 5))
    for f, g in zip(imgs * 5, got, strict=True):
        assert np.array_equal(g, ref(f))
