"""Cameras: lens model, mounting, renderer against analytic values."""

import math

import numpy as np
import pytest

from rocky7 import constants as C
from rocky7.world import camera as cam


class Flat:
    """A 15 x 25 m level site at z = 0 with a textured albedo (analytic ground truth)."""

    width, length, resolution = 15.0, 25.0, 0.02

    def __init__(self):
        ny, nx = int(self.length / self.resolution), int(self.width / self.resolution)
        self.heights = np.zeros((ny, nx), np.float32)
        self.albedo = np.random.default_rng(0).uniform(0.2, 0.4, (ny, nx)).astype(np.float32)
        self.rock_id = -np.ones((ny, nx), np.int32)
        self.rocks = []

    def height_at(self, x, y):
        return np.zeros_like(np.asarray(x, float))


def test_lens_field_of_view_is_120_degrees():
    for pair in cam.TRUE_PAIRS.values():
        for c in (pair.left, pair.right):
            assert math.degrees(c.horizontal_fov()) == pytest.approx(120.0, abs=1.5)


def test_project_unproject_round_trip():
    c = cam.TRUE_PAIRS["front"].left
    rng = np.random.default_rng(1)
    uv = np.stack([rng.uniform(0, c.width - 1, 500), rng.uniform(0, c.height - 1, 500)], axis=-1)
    rays = c.unproject(uv)
    assert np.allclose(np.linalg.norm(rays, axis=-1), 1.0)
    assert np.allclose(c.project(rays * 2.7), uv, atol=1e-6)


def test_equidistant_radius_without_distortion():
    c = cam.FisheyeCamera(320, 240, 150.0, 150.0, 160.0, 120.0, (0.0, 0.0, 0.0, 0.0))
    th = math.radians(50.0)  # a ray 50 deg off the axis lands f * theta from the centre
    uv = c.project(np.array([math.sin(th), 0.0, math.cos(th)]))
    assert uv[0] - 160.0 == pytest.approx(150.0 * th, rel=1e-9)


def test_mounting_baseline_height_and_tilt():
    for end in ("front", "rear"):
        left, right = cam.camera_mount(end, "left"), cam.camera_mount(end, "right")
        assert np.linalg.norm(left[:3, 3] - right[:3, 3]) == pytest.approx(C.STEREO_BASELINE)
        assert left[2, 3] == pytest.approx(cam.CAMERA_HEIGHT)
        axis = left[:3, 2]
        assert math.degrees(math.asin(-axis[2])) == pytest.approx(40.0)
        assert np.sign(axis[0]) == (1 if end == "front" else -1)
        # the left camera is on the left when looking that way: x_cam points from left to right camera
        assert np.dot(right[:3, 3] - left[:3, 3], left[:3, 0]) > 0
    assert cam.TRUE_PAIRS["front"].baseline == pytest.approx(C.STEREO_BASELINE, abs=0.001)


def test_camera_world_pose_from_the_rover_pose():
    # rover at (2, 3, 0.1) heading north, pitched 10 deg nose-down: the front-left camera sits
    # 0.28 m ahead along the pitched body axis, 2.5 cm to its left (west), 0.30 m up the body's z
    p = math.radians(10.0)
    wfr = cam.rover_pose(2.0, 3.0, math.pi / 2, 0.1) @ cam.transform(cam.rot_y(p), np.zeros(3))
    T = cam.camera_pose(wfr, "front", "left")
    fwd = np.array([0.0, math.cos(p), -math.sin(p)])  # body x in the site frame
    up = np.array([0.0, math.sin(p), math.cos(p)])  # body z
    expect = np.array([2.0, 3.0, 0.1]) + cam.CAMERA_X * fwd + 0.025 * np.array([-1.0, 0.0, 0.0]) \
        + cam.CAMERA_HEIGHT * up
    assert T[:3, 3] == pytest.approx(expect, abs=1e-9)
    # optical axis: 40 deg below the body's forward direction, i.e. 50 deg below the horizon here
    assert math.degrees(math.asin(-T[2, 2])) == pytest.approx(50.0, abs=1e-6)


def test_render_flat_ground_depth_matches_analytic():
    t = Flat()
    pair = cam.TRUE_PAIRS["front"]
    wfc = cam.rover_pose(7.5, 5.0, 0.3) @ pair.rover_from_left
    r = cam.render(t, pair.left, wfc, rng=None)
    # every ground pixel: the ray hits z = 0 at s = -h / d_z; depth = s * (d . axis)
    rays = pair.left.rays() @ wfc[:3, :3].T
    h = wfc[2, 3]
    with np.errstate(divide="ignore"):
        s = np.where(rays[..., 2] < -0.02, -h / rays[..., 2], np.inf)
    depth = s * (rays @ wfc[:3, 2])
    ground = np.isfinite(depth) & (depth < 5.0)  # the site edge is > 7 m away in this view
    assert ground.mean() > 0.5
    rel = np.abs(r.depth[ground] - depth[ground]) / depth[ground]
    # depth is sampled from a panorama of one-pixel cells (nearest): at the grazing 3 deg of the
    # farthest ground here half a cell (0.19 deg) moves the range by ~5 %; near the rover far less
    assert np.median(rel) < 0.003 and np.percentile(rel, 99) < 0.06
    near = ground & (depth < 1.0)
    assert np.percentile(np.abs(r.depth[near] - depth[near]) / depth[near], 99) < 0.01
    # looking above the horizon: sky, infinite depth, sky brightness
    sky = rays[..., 2] > 0.05
    assert sky.any() and np.all(np.isinf(r.depth[sky]))
    assert np.all(np.abs(r.image[sky].astype(float) - cam.SKY_DN) <= 1)


def test_render_is_deterministic_and_noisy():
    t = Flat()
    wfr = cam.rover_pose(7.5, 5.0, 0.0)
    a = cam.capture_stereo(t, wfr, rng=np.random.default_rng(3))
    b = cam.capture_stereo(t, wfr, rng=np.random.default_rng(3))
    c = cam.capture_stereo(t, wfr, rng=np.random.default_rng(4))
    assert np.array_equal(a.left, b.left) and np.array_equal(a.right, b.right)
    assert not np.array_equal(a.left, c.left)
    assert a.left.dtype == np.uint8 and a.left.shape == (cam.IMAGE_HEIGHT, cam.IMAGE_WIDTH)


def test_outside_the_site_sees_no_terrain():
    t = Flat()
    r = cam.render(t, cam.TRUE_PAIRS["front"].left, cam.rover_pose(-30.0, -30.0, 3.9) @
                   cam.TRUE_PAIRS["front"].rover_from_left, rng=None)
    # facing away from the site: nothing but sky above and void (black) below the horizon
    assert np.all(np.isinf(r.depth))


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(
    f=st.floats(120.0, 200.0),
    k1=st.floats(-0.03, 0.03),
    k2=st.floats(-0.005, 0.005),
    theta=st.floats(0.0, math.radians(75.0)),
    phi=st.floats(-math.pi, math.pi),
    dist=st.floats(0.05, 30.0),
)
def test_world_camera_projection_round_trip(f, k1, k2, theta, phi, dist):
    """project(unproject(uv)) = uv and unproject(project(P)) = P / |P| for any lens in the family."""
    c = cam.FisheyeCamera(320, 240, f, f * 1.001, 159.5, 119.5, (k1, k2, 0.0, 0.0))
    P = dist * np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])
    uv = c.project(P)
    assert np.allclose(c.unproject(uv), P / dist, atol=1e-7)
    # and through a full pose: world -> camera -> pixel -> ray -> world line through the point
    wfc = cam.rover_pose(3.0, 4.0, phi) @ cam.camera_mount("front", "left")
    Pw = wfc[:3, :3] @ P + wfc[:3, 3]
    ray_w = wfc[:3, :3] @ c.unproject(c.project(cam.invert(wfc)[:3, :3] @ Pw + cam.invert(wfc)[:3, 3]))
    assert np.allclose(wfc[:3, 3] + ray_w * dist, Pw, atol=1e-5 * max(dist, 1.0))


class Ramp(Flat):
    """A plane z = a x + b y over the whole site, uniform albedo."""

    def __init__(self, a, b, albedo=0.3):
        super().__init__()
        ny, nx = self.heights.shape
        x = (np.arange(nx) + 0.5) * self.resolution
        y = (np.arange(ny) + 0.5) * self.resolution
        self.heights = (a * x[None, :] + b * y[:, None]).astype(np.float32)
        self.albedo = np.full((ny, nx), albedo, np.float32)


def test_lambert_shading_of_slopes():
    from rocky7.hardware.sun import SunModel

    s = SunModel().direction(cam.DEFAULT_SUN_TIME)
    pair = cam.TRUE_PAIRS["front"]
    for a, b in ((0.0, 0.0), (0.2, 0.0), (-0.2, 0.0), (0.0, 0.25)):
        t = Ramp(a, b)
        z = float(t.height_at(7.5, 5.0)) + a * 7.5 + b * 5.0
        wfc = cam.rover_pose(7.5, 5.0, 0.0, z) @ pair.rover_from_left
        img = cam.render(t, pair.left, wfc, rng=None).image
        n = np.array([-a, -b, 1.0]) / math.sqrt(a * a + b * b + 1)
        expect = cam.EXPOSURE * 0.3 * (cam.AMBIENT + (1 - cam.AMBIENT) * 0.9 * max(0.0, n @ s) / max(s[2], 0.2))
        centre = img[100:140, 140:180].astype(float)
        assert np.median(centre) == pytest.approx(expect, abs=1.0)


def test_night_gives_a_black_image_and_unknown():
    from rocky7.rover.vision.pipeline import StereoPipeline

    t = Flat()
    cap = cam.capture_stereo(t, cam.rover_pose(7.5, 5.0, 0.0), rng=np.random.default_rng(0), sun_time=0.0)
    cls = StereoPipeline("front").process(cap.left, cap.right).classification
    assert cls.centre.unknown == 1.0 and "black" in cls.reason


def test_shading_follows_changes_of_the_terrain():
    t = Flat()
    pair = cam.TRUE_PAIRS["front"]
    wfc = cam.rover_pose(7.5, 5.0, 0.0) @ pair.rover_from_left
    before = cam.render(t, pair.left, wfc, rng=None).image
    # dig a 2 cm deep, 40 cm wide pit 0.35 m in front of the lens (as the terrain's soil API does, in place)
    ny, nx = t.heights.shape
    x = (np.arange(nx) + 0.5) * t.resolution
    y = (np.arange(ny) + 0.5) * t.resolution
    pit = (np.abs(x[None, :] - (7.5 + cam.CAMERA_X + 0.35)) < 0.2) & (np.abs(y[:, None] - 5.0) < 0.2)
    t.heights[pit] = -0.02
    t.heights[pit & (x[None, :] > 7.5 + cam.CAMERA_X + 0.35)] = -0.06  # a slope inside the pit
    after = cam.render(t, pair.left, wfc, rng=None)
    assert not np.array_equal(before, after.image)
    # exactly what a fresh terrain object with those heights gives (no stale shading from the cache)
    fresh = Flat()
    fresh.heights = t.heights.copy()
    assert np.array_equal(after.image, cam.render(fresh, pair.left, wfc, rng=None).image)


def test_a_stereo_pair_is_the_same_bits_on_one_thread_or_two():
    """capture_stereo casts the right camera on a second thread when OpenCV allows more than one; the noise
    is drawn left first either way, so the images and depths must be equal bit for bit to one thread's,
    and to two separate renders drawing from one generator in that order."""
    import cv2

    from rocky7.world.terrain import load_terrain

    t = load_terrain("vl2", seed=0)
    wfr = cam.rover_pose_on_terrain(t, 7.5, 12.0, 1.2)
    before = cv2.getNumThreads()
    got = {}
    try:
        for n in (1, 2):
            cv2.setNumThreads(n)
            assert cv2.getNumThreads() == n
            got[n] = cam.capture_stereo(t, wfr, rng=np.random.default_rng(5))
    finally:
        cv2.setNumThreads(before)
    rng = np.random.default_rng(5)
    pair = cam.TRUE_PAIRS["front"]
    left = cam.render(t, pair.left, cam.camera_pose(wfr, "front", "left"), rng=rng)
    right = cam.render(t, pair.right, cam.camera_pose(wfr, "front", "right"), rng=rng)
    for c in (got[1], got[2]):
        assert np.array_equal(c.left, left.image) and np.array_equal(c.right, right.image)
        assert np.array_equal(c.depth_left, left.depth) and np.array_equal(c.depth_right, right.depth)
    assert not np.array_equal(got[2].left, got[2].right)  # two cameras, two images
