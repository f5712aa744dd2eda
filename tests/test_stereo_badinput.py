"""Bad input gives 'unknown' with a reason: never a crash, never clear."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rocky7.harness.stereo_bench import perception_step
from rocky7.rover.vision.pipeline import StereoPipeline, _percentile_below
from rocky7.world import camera as cam
from rocky7.world.terrain import load_terrain


@pytest.fixture(scope="module")
def pipe():
    return StereoPipeline("front")


@pytest.fixture(scope="module")
def terrain():
    return load_terrain("mars_nominal", seed=0)


def assert_unknown(cls, word):
    for r in (cls.left, cls.centre, cls.right):
        assert r.unknown == 1.0 and r.blocked()
    assert cls.reason and word in cls.reason


def test_black_image(pipe):
    z = np.zeros((240, 320), np.uint8)
    assert_unknown(pipe.process(z, z).classification, "black")


def test_saturated_image(pipe, terrain):
    c = cam.capture_stereo(terrain, cam.rover_pose_on_terrain(terrain, 7.5, 5.0, 1.0), rng=np.random.default_rng(0),
                           exposure=cam.EXPOSURE * 20)
    assert_unknown(pipe.process(c.left, c.right).classification, "saturated")


def test_wrong_shape_or_type(pipe):
    ok = np.full((240, 320), 100, np.uint8)
    assert_unknown(pipe.process(np.zeros((10, 10), np.uint8), ok).classification, "not a 240 x 320")
    assert_unknown(pipe.process(ok.astype(float), ok).classification, "not a 240 x 320")
    assert_unknown(pipe.process(None, ok).classification, "not a 240 x 320")


def pitched(terrain, deg):
    pitch = cam.rot_y(-math.radians(deg))  # nose up
    return cam.rover_pose_on_terrain(terrain, 7.5, 5.0, 0.5) @ cam.transform(pitch, np.zeros(3)), pitch


def test_camera_facing_the_sky_from_the_images_alone(pipe, terrain):
    # pitched 90 deg nose-up: the cameras see nothing but sky; no attitude is given to the pipeline
    wfr, _ = pitched(terrain, 90)
    c = cam.capture_stereo(terrain, wfr, rng=np.random.default_rng(1))
    assert_unknown(pipe.process(c.left, c.right).classification, "confident")


def test_camera_facing_the_sky_from_the_attitude(pipe, terrain):
    # pitched 60 deg: distant ground still shows at the bottom, but with the attitude from the
    # accelerometers the pipeline knows the optical axis points above the horizon
    wfr, pitch = pitched(terrain, 60)
    c = cam.capture_stereo(terrain, wfr, rng=np.random.default_rng(1))
    assert_unknown(pipe.process(c.left, c.right, level_from_rover=pitch).classification, "sky")


@pytest.mark.parametrize("pose", [(-5.0, 3.0, 0.0), (20.0, 30.0, 2.0), (7.5, -40.0, -1.57)])
def test_pose_outside_the_site(pipe, terrain, pose):
    x, y, h = pose
    assert not cam.in_site(terrain, x, y)
    capture, res = perception_step(terrain, cam.rover_pose(x, y, h), pipe, rng=np.random.default_rng(2))
    assert capture is None
    assert_unknown(res.classification, "outside the site")


def test_perception_step_inside_the_site_runs(pipe, terrain):
    capture, res = perception_step(terrain, cam.rover_pose_on_terrain(terrain, 7.5, 5.0, 0.5), pipe,
                                       rng=np.random.default_rng(2))
    assert capture is not None and res.ok and res.classification.reason is None


def test_rear_pipeline_rejects_bad_end():
    with pytest.raises(ValueError):
        StereoPipeline("sideways")


def test_same_seed_same_result(pipe, terrain):
    wfr = cam.rover_pose_on_terrain(terrain, 7.5, 5.0, 0.5)
    a = perception_step(terrain, wfr, pipe, rng=np.random.default_rng(9))[1]
    b = perception_step(terrain, wfr, pipe, rng=np.random.default_rng(9))[1]
    assert a.classification == b.classification
    assert np.array_equal(a.disparity, b.disparity, equal_nan=True)


# The dark check reads the 99th percentile from the image's histogram (pipeline._percentile_below): its
# decision must be np.percentile's on every image, above all on images whose percentile is near the limit.
@given(st.integers(0, 255), st.integers(0, 40), st.floats(0.0, 1.0), st.integers(0, 2**32 - 1),
       st.floats(1.0, 30.0))
@settings(max_examples=300, deadline=None)
def test_dark_check_is_numpys_percentile(low, spread, bright_share, seed, limit):
    rng = np.random.default_rng(seed)
    n = 240 * 320
    img = np.clip(low + rng.integers(-spread, spread + 1, n), 0, 255).astype(np.uint8)
    k = int(bright_share * 0.03 * n)  # up to 3 % of the pixels bright: the 99th percentile on either side
    img[rng.choice(n, k, replace=False)] = rng.integers(0, 256, k).astype(np.uint8)
    img = img.reshape(240, 320)
    hist = np.bincount(img.ravel(), minlength=256).astype(np.float32)
    assert _percentile_below(img, hist, 99.0, limit) == (float(np.percentile(img, 99)) < limit)


def test_dark_check_by_hand():
    img = np.full((240, 320), 11, np.uint8)
    hist = np.bincount(img.ravel(), minlength=256).astype(np.float32)
    assert _percentile_below(img, hist, 99.0, 12.0)  # every pixel 11 < 12
    img.ravel()[: 240 * 320 // 50] = 200  # 2 % bright: the 99th percentile is 200
    hist = np.bincount(img.ravel(), minlength=256).astype(np.float32)
    assert not _percentile_below(img, hist, 99.0, 12.0)
