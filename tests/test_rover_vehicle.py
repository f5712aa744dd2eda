"""Rocky 7 planar kinematics against hand-computed values.

Geometry (rocky7/hardware/vehicle.py): wheel centres at x = +-0.24 m, bogie wheels 0.15 m apart,
track 0.41 m; front steering puts the nominal axis at x = -0.165 m, the wheelbase is 0.405 m.
"""

import math

import numpy as np
import pytest

from rocky7.hardware.vehicle import Arc, Pose, Straight, Turn, Vehicle

FRONT = Vehicle("front")
REAR = Vehicle("rear")


def test_geometry_from_table1():
    assert FRONT.axis_x == pytest.approx(-0.165)
    assert REAR.axis_x == pytest.approx(+0.165)
    assert FRONT.wheelbase == pytest.approx(0.405)
    assert FRONT.track == pytest.approx(0.41)
    w = FRONT.wheel_positions
    assert w[0] == pytest.approx([0.24, 0.205])
    assert w[1] == pytest.approx([-0.09, 0.205])
    assert w[5] == pytest.approx([-0.24, -0.205])


def test_ackermann_front_left_turn_radius_1m():
    left, right = FRONT.ackermann_angles(1.0)
    # inner (left) wheel: atan(L / (R - t/2)) = atan(0.405 / 0.795); outer atan(0.405 / 1.205)
    assert left == pytest.approx(0.471166, abs=1e-5)
    assert right == pytest.approx(0.324238, abs=1e-5)


def test_ackermann_rear_steering_turns_wheels_the_other_way():
    left, right = REAR.ackermann_angles(1.0)
    assert left == pytest.approx(-0.471166, abs=1e-5)
    assert right == pytest.approx(-0.324238, abs=1e-5)
    # right turn with front steering: inner wheel is the right one
    l2, r2 = FRONT.ackermann_angles(-1.0)
    assert r2 == pytest.approx(-0.471166, abs=1e-5) and l2 == pytest.approx(-0.324238, abs=1e-5)


def test_turn_in_place_steering_is_tangent_to_circle_about_axis():
    left, right = FRONT.ackermann_angles(0.0)
    # toed in: atan(0.405 / 0.205) = 63.15 deg
    assert left == pytest.approx(-math.radians(63.148), abs=1e-4)
    assert right == pytest.approx(math.radians(63.148), abs=1e-4)
    assert FRONT.ackermann_angles(math.inf) == (0.0, 0.0)


def test_straight():
    p = FRONT.apply(Pose(1.0, 2.0, math.pi / 2), Straight(0.5))
    assert (p.x, p.y, p.heading) == pytest.approx((1.0, 2.5, math.pi / 2))
    p = FRONT.apply(Pose(0, 0, 0), Straight(-0.25))
    assert (p.x, p.y) == pytest.approx((-0.25, 0.0))


def test_rotation_about_nominal_axis_front_and_rear():
    # front steering: axis point (-0.165, 0) stays; centre = axis - Rot(90deg)(-0.165, 0) = (-0.165, 0.165)
    p = FRONT.apply(Pose(0, 0, 0), Turn(math.pi / 2))
    assert (p.x, p.y, p.heading) == pytest.approx((-0.165, 0.165, math.pi / 2))
    # rear steering: axis (0.165, 0); centre = (0.165, 0) - (0, 0.165)
    p = REAR.apply(Pose(0, 0, 0), Turn(math.pi / 2))
    assert (p.x, p.y, p.heading) == pytest.approx((0.165, -0.165, math.pi / 2))
    # a half turn swings the centre 0.33 m
    p = FRONT.apply(Pose(0, 0, 0), Turn(math.pi))
    assert (p.x, p.y) == pytest.approx((-0.33, 0.0), abs=1e-12)


def test_quarter_arc_left_front_and_rear():
    # axis point moves on a circle of radius 1 about (axis_x, 1): ends at (axis_x + 1, 1), heading 90 deg
    p = FRONT.apply(Pose(0, 0, 0), Arc(1.0, math.pi / 2))
    assert (p.x, p.y, p.heading) == pytest.approx((0.835, 1.165, math.pi / 2))
    p = REAR.apply(Pose(0, 0, 0), Arc(1.0, math.pi / 2))
    assert (p.x, p.y, p.heading) == pytest.approx((1.165, 0.835, math.pi / 2))


def test_right_arc_backward():
    # backward on a right-hand arc (R = -2): heading change = distance / R = (-pi) / (-2) = +pi/2
    p = FRONT.apply(Pose(0, 0, 0), Arc(-2.0, -math.pi))
    # ICR (-0.165, -2); axis point (-0.165, 0) rotated +90 deg about it -> (-2.165, -2)
    # centre = axis point - Rot(90)(-0.165, 0) = (-2.165, -2) - (0, -0.165)
    assert (p.x, p.y, p.heading) == pytest.approx((-2.165, -1.835, math.pi / 2))


def test_wheel_paths_turn_in_place():
    roll, scrub = FRONT.wheel_paths(Turn(1.0))
    # left middle wheel at (-0.09, 0.205): rel. axis (0.075, 0.205) -> rolls -0.205 m, scrubs 0.075 m
    assert roll[1] == pytest.approx(-0.205) and scrub[1] == pytest.approx(0.075)
    assert roll[4] == pytest.approx(0.205)
    # steered wheels roll their whole circle: hypot(0.405, 0.205) = 0.45393 m per rad
    assert abs(roll[0]) == pytest.approx(0.45393, abs=1e-5) and scrub[0] == 0.0
    assert np.sign(roll[0]) == -1 and np.sign(roll[3]) == 1


def test_wheel_paths_arc_differential():
    roll, _ = FRONT.wheel_paths(Arc(1.0, 1.0))
    # fixed wheels: (R -+ t/2) * dtheta = 0.795 and 1.205
    assert roll[1] == pytest.approx(0.795) and roll[2] == pytest.approx(0.795)
    assert roll[4] == pytest.approx(1.205)
    assert roll[3] == pytest.approx(math.hypot(0.405, 1.205))


def test_duration_at_30_cm_per_s():
    assert FRONT.duration(Straight(0.3)) == pytest.approx(1.0)
    assert FRONT.duration(Straight(-0.6)) == pytest.approx(2.0)
    assert FRONT.duration(Turn(1.0)) == pytest.approx(0.45393 / 0.3, abs=1e-4)


def test_sample_is_consistent_with_twist():
    m = Arc(0.8, 0.5)
    t = FRONT.duration(m)
    vx, vy, om = FRONT.body_twist(m, t)
    # origin velocity of a rotation about ICR (-0.165, 0.8): om * (0.8, 0.165)
    assert om == pytest.approx((0.5 / 0.8) / t)
    assert (vx, vy) == pytest.approx((om * 0.8, om * 0.165))
    s = FRONT.sample(Pose(0, 0, 0), m, 101)
    assert s[0] == pytest.approx([0, 0, 0])
    assert s[-1] == pytest.approx(FRONT.apply(Pose(0, 0, 0), m).as_array())


def test_bad_arc():
    with pytest.raises(ValueError):
        FRONT.apply(Pose(0, 0, 0), Arc(0.0, 1.0))
    with pytest.raises(ValueError):
        Vehicle("sideways")  # type: ignore[arg-type]
