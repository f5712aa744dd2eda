"""Where an obstacle is reported: left / centre / right, front and rear pairs, on a level
site with one box-shaped rock placed by hand (the answer is known by construction)."""

import math

import numpy as np
import pytest

from rocky7.rover.vision.pipeline import StereoPipeline
from rocky7.world import camera as cam


class BoxSite:
    """Level 15 x 25 m site, 1 cm cells, textured albedo, one 30 x 30 x 25 cm box rock."""

    width, length, resolution = 15.0, 25.0, 0.01

    def __init__(self, bx, by, size=0.30, height=0.25):
        ny, nx = int(self.length / self.resolution), int(self.width / self.resolution)
        rng = np.random.default_rng(0)
        import cv2

        noise = rng.standard_normal((ny, nx)).astype(np.float32)
        self.albedo = np.clip(0.25 + 0.25 * cv2.GaussianBlur(noise, (0, 0), 1.5), 0.05, 0.6).astype(np.float32)
        x = (np.arange(nx) + 0.5) * self.resolution
        y = (np.arange(ny) + 0.5) * self.resolution
        inside = (np.abs(x[None, :] - bx) < size / 2) & (np.abs(y[:, None] - by) < size / 2)
        self.heights = np.where(inside, height, 0.0).astype(np.float32)
        self.rock_id = np.where(inside, 0, -1).astype(np.int32)
        self.rocks = []

    def height_at(self, x, y):
        i = np.clip((np.asarray(x) / self.resolution).astype(int), 0, self.heights.shape[1] - 1)
        j = np.clip((np.asarray(y) / self.resolution).astype(int), 0, self.heights.shape[0] - 1)
        return self.heights[j, i]


@pytest.fixture(scope="module")
def pipes():
    return {e: StereoPipeline(e) for e in ("front", "rear")}


# rover at (7.5, 10) heading north (+y); rover-frame offsets (ahead, left) of the rock centre
# (the box spans 15 cm either side of its centre: 0.72 m ahead puts it 0.57-0.87 m from the vehicle
# centre, i.e. 0.27 m and more from the lens; much nearer, a 25 cm box fills half the view)
CASES = [
    ("front", (0.72, 0.0), "centre"),
    ("front", (0.70, 0.45), "left"),
    ("front", (0.70, -0.45), "right"),
    ("rear", (-0.72, 0.0), "centre"),  # behind the rover: ahead when driving backwards
    ("rear", (-0.70, -0.45), "left"),  # driving backwards, the rover's right is the left of travel
    ("rear", (-0.70, 0.45), "right"),
]


@pytest.mark.parametrize("end,offset,region", CASES)
def test_obstacle_in_the_right_region(pipes, end, offset, region):
    heading = math.pi / 2
    ahead, left = offset
    x0, y0 = 7.5, 10.0
    bx = x0 + math.cos(heading) * ahead - math.sin(heading) * left
    by = y0 + math.sin(heading) * ahead + math.cos(heading) * left
    site = BoxSite(bx, by)
    cap = cam.capture_stereo(site, cam.rover_pose(x0, y0, heading), end=end, rng=np.random.default_rng(1))
    cls = pipes[end].process(cap.left, cap.right).classification
    for name in ("left", "centre", "right"):
        r = getattr(cls, name)
        if name == region:
            assert r.obstacle >= 0.5, (name, cls)
        else:
            assert r.obstacle < 0.5, (name, cls)


def test_the_other_end_sees_nothing(pipes):
    site = BoxSite(7.5, 10.72)  # ahead of the front pair, behind the rear pair
    cap = cam.capture_stereo(site, cam.rover_pose(7.5, 10.0, math.pi / 2), end="rear", rng=np.random.default_rng(1))
    cls = pipes["rear"].process(cap.left, cap.right).classification
    assert all(getattr(cls, n).obstacle < 0.5 and getattr(cls, n).unknown < 0.3 for n in ("left", "centre", "right"))
