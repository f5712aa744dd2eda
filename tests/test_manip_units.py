"""Issue 13, manipulation: the pieces of the new onboard and world rules, against hand-worked values.

The laser spot's pixel and range (a synthetic spot at a known pixel; a point put at a known range on the line of
sight and projected through the calibrated camera), the scoop's pebble rule (boxes of known volume), the
hull volume, the measurable-rock rule, the close-up's turn into view and the dig's plane and margin."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from rocky7.hardware.arm import ArmJoints, PlanarPose, forward_kinematics
from rocky7.rover.manipulation import (
    DIG_PLAN_MARGIN, aim_candidates, camera_sees, dig_plan_margin, find_laser_spot, ground_plane_z, into_view,
    laser_on_rock, laser_range,
)
from rocky7.world.readings import Designation
from rocky7.hardware.vehicle import Pose, Vehicle


def test_laser_spot_found_at_its_pixel_and_not_without_it():
    rng = np.random.default_rng(3)
    off = rng.integers(40, 120, size=(240, 320)).astype(np.uint8)
    on_noise = np.clip(off.astype(int) + rng.integers(-3, 4, size=off.shape), 0, 255)
    yy, xx = np.mgrid[0:240, 0:320]
    u0, v0 = 123.4, 77.8
    spot = 200.0 * np.exp(-((xx - u0) ** 2 + (yy - v0) ** 2) / (2 * 1.5 ** 2))
    on = np.clip(on_noise + spot, 0, 255).astype(np.uint8)
    uv = find_laser_spot(on, off)
    assert uv is not None and abs(uv[0] - u0) < 0.3 and abs(uv[1] - v0) < 0.3
    assert find_laser_spot(on_noise.astype(np.uint8), off) is None  # noise alone: a few DN, under 40


@pytest.mark.parametrize("t_true", [0.0, 0.03, 0.09])
def test_laser_range_is_where_the_camera_ray_meets_the_line_of_sight(t_true: float):
    """A side look from a typical arm pose; the spot put t_true along the line of sight, projected through the
    front-left camera (OpenCV's fisheye model with the calibrated K, D): the range comes back within 2 mm."""
    import cv2

    from rocky7.rover.calibration import load_model

    cam = load_model()["front"]
    joints = ArmJoints(phi=0.0, theta=math.radians(40.0), sigma=math.radians(5.0))
    st = forward_kinematics(PlanarPose(0.0, 0.0, 0.0, 0.0), joints)
    p = st.tool + t_true * st.approach
    inv = np.linalg.inv(cam.rover_from_left)
    pc = inv[:3, :3] @ p + inv[:3, 3]
    uv, _ = cv2.fisheye.projectPoints(pc.reshape(1, 1, 3), np.zeros(3), np.zeros(3), cam.left.K,
                                      cam.left.D.reshape(4, 1))
    got = laser_range(tuple(uv.ravel()), cam.left.K, cam.left.D, cam.rover_from_left, joints)
    assert got is not None
    rng_, gap, spot = got
    assert rng_ == pytest.approx(t_true, abs=0.002) and gap < 1e-3
    assert np.linalg.norm(spot - p) < 0.002


def test_laser_on_rock_rules():
    rock = Designation("r", 1.0, 0.0, "rock", 0.2, 0.08)
    side = np.array([math.cos(0.6), 0.0, -math.sin(0.6)])
    # side look at the axis: the aperture 3 cm + 10 cm / cos 0.6 rad back along the line; on the rock within that
    # plus half of (0.75 * 8 cm / sin 0.6 rad), the run on to the ground beyond the axis: 15.12 + 5.31 cm
    limit = 0.03 + 0.10 / math.cos(0.6) + 0.5 * 0.75 * 0.08 / math.sin(0.6)
    assert laser_on_rock(limit - 0.001, np.zeros(3), rock, 0.08, "side", side)[0]
    assert not laser_on_rock(limit + 0.001, np.zeros(3), rock, 0.08, "side", side)[0]
    # down look: the spot's height above the wheels' plane against half the designated 8 cm
    assert laser_on_rock(0.5, np.array([0.5, 0.0, 0.041]), rock, 0.08, "down", np.array([0, 0, -1.0]))[0]
    assert not laser_on_rock(0.5, np.array([0.5, 0.0, 0.039]), rock, 0.08, "down", np.array([0, 0, -1.0]))[0]


def test_aim_candidates_try_the_stereo_blob_then_the_designation_then_beside_it():
    des = Designation("r", 2.0, 0.0, "rock", 0.2, 0.08)
    blob = Designation("r", 2.05, 0.03, "rock", 0.2, 0.07, 0.01)
    c = aim_candidates(des, blob, (1.0, 0.0))
    assert [(round(d.x, 3), round(d.y, 3)) for d in c] == [(2.05, 0.03), (2.0, 0.0), (2.0, 0.05), (2.0, -0.05),
                                                          (1.95, 0.0)]
    assert all(d.height == 0.08 for d in c[1:])  # the designation's height, not the blob's


def _box_rock(d: float, h: float):
    import trimesh

    b = trimesh.creation.box(extents=(d, d, h))
    return SimpleNamespace(id=0, diameter=d, height=h / 2, vertices=np.asarray(b.vertices),
                           faces=np.asarray(b.faces))


def test_hull_volume_of_a_box():
    from rocky7.world.terrain import hull_volume

    r = _box_rock(0.06, 0.04)
    assert hull_volume(r.vertices, r.faces) == pytest.approx(0.06 * 0.06 * 0.04, rel=1e-9)


def test_scoop_takes_by_mouth_and_push_mass():
    """Mouth 4 cm; push limit 2 N / (0.6 x 3.71 m/s^2) = 0.898 kg at 2800 kg/m^3, i.e. 3.21e-4 m^3."""
    from rocky7.world.science import PUSH_MAX_MASS, scoop_can_take

    assert PUSH_MAX_MASS == pytest.approx(2.0 / (0.6 * 3.71))
    assert scoop_can_take(_box_rock(0.035, 0.03)) == "lift"
    assert scoop_can_take(_box_rock(0.06, 0.06)) == "push"  # 2.16e-4 m^3 -> 0.60 kg
    assert scoop_can_take(_box_rock(0.07, 0.07)) is None  # 3.43e-4 m^3 -> 0.96 kg: stops the dig


def test_measurable_rule():
    from rocky7.world.science import measurable

    assert measurable(SimpleNamespace(diameter=0.10, height=0.03))
    assert not measurable(SimpleNamespace(diameter=0.099, height=0.2))
    assert not measurable(SimpleNamespace(diameter=0.5, height=0.029))


def test_closeup_target_beside_the_rover_is_turned_into_view():
    from rocky7.rover.calibration import load_model

    pairs = load_model()
    v = Vehicle()
    start = Pose(1.0, 2.0, 0.0)
    target = (1.0, 2.5)  # 0.5 m to the left: outside both 120 deg views
    moves = into_view(target, start, pairs, v)
    assert moves
    end = start
    for m in moves:
        end = v.apply(end, m)
    c, s = math.cos(end.heading), math.sin(end.heading)
    dx, dy = target[0] - end.x, target[1] - end.y
    p = np.array([c * dx + s * dy, -s * dx + c * dy, 0.0])
    assert p[0] == pytest.approx(0.55, abs=0.01) and abs(p[1]) < 0.01  # 55 cm straight ahead
    f = pairs["front"]
    assert camera_sees(p, f.left.K, f.left.D, f.rover_from_left, f.image_size) is not None
    assert into_view((2.0, 2.0), start, pairs, v) == []  # 1 m ahead: seen already


def test_dig_plane_and_margin():
    # nose up 10 deg facing +x: the wheels' plane rises tan(10 deg) per metre ahead
    assert ground_plane_z(Pose(0.0, 0.0, 0.0), math.radians(10.0), 0.0, 0.5, 0.0) == pytest.approx(
        0.5 * math.tan(math.radians(10.0)))
    # roll left side up 5 deg: the plane falls to the right (-y)
    assert ground_plane_z(Pose(0.0, 0.0, 0.0), 0.0, math.radians(5.0), 0.0, -0.4) == pytest.approx(
        -0.4 * math.tan(math.radians(5.0)))
    assert dig_plan_margin(0.05) == DIG_PLAN_MARGIN == 0.02
    assert dig_plan_margin(0.09) == pytest.approx(0.01) and dig_plan_margin(0.10) == 0.0
