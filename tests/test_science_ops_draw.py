"""Per-run science pictures (rocky7/draw/science_run.py): each writes a real, non-empty PNG of the right size."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import pytest
import numpy as np

from rocky7.draw import science_run as D
from rocky7.hardware.arm import PlanarPose
from rocky7.rover.arm import inverse_kinematics
from rocky7.world import science as S
from rocky7.world.terrain import load_terrain


@pytest.mark.slow
def test_images_and_hole_drawing(tmp_path: Path):
    img = (np.arange(240 * 320) % 251).astype(np.uint8).reshape(240, 320)
    p = D.save_image(img, tmp_path / "a.png")
    back = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    assert back.shape == (240, 320) and np.array_equal(back, img)  # lossless, full resolution
    q = D.save_laser_image(img, (100.0, 50.0), tmp_path / "l.png", visible=True, label="laser")
    col = cv2.imread(str(q))
    b_, g_, r_ = (int(c) for c in col[50, 109])  # the red ring, 9 px out (anti-aliased)
    assert col.shape == (240, 320, 3) and r_ > 150 and r_ > b_ + 100 and r_ > g_ + 100
    pano = D.save_panorama([img, img], ["front", "rear"], tmp_path / "p.png")
    assert cv2.imread(str(pano)).shape == (240, 642, 3)
    t = load_terrain("flat", 0)
    w = S.ScienceWorld(t)
    pose = PlanarPose(7.5, 5.0, 0.0, math.pi / 2)
    sol = inverse_kinematics(np.array([7.5, 5.4, -0.1]), np.array([0, 0, -1.0]), pose)
    b = w.bury_seismometer(sol.pose, sol.joints, 0.10)
    h = D.draw_hole(w.last_patch, tmp_path / "hole.png", dig=w.record.digs[-1], burial=b)
    assert h.stat().st_size > 5000
    assert w.last_patch.before.shape == w.last_patch.after.shape
    lp = w.last_patch
    j, i = int((b.y - lp.y0) / lp.resolution), int((b.x - lp.x0) / lp.resolution)
    assert float(lp.after[j, i]) == float(t.heights[j + int(lp.y0 / t.resolution + 0.5), i + int(lp.x0 / t.resolution + 0.5)])
    assert float(lp.after[j, i]) > float(lp.before[j, i])  # back-filled, heaped over the seismometer
