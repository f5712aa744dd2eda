"""Onboard reach planning (rocky7/rover/manipulation.py): eqs. 1-9 realised with Rocky 7's own motions.

The checks use independent pieces: the vehicle's planar kinematics (``Vehicle.apply``) to replay the planned
motions and the arm's forward kinematics to see where the tool ends up."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rocky7.rover.arm import ArmFault, ArmFaultReason
from rocky7.hardware.arm import ArmGeometry, PlanarPose, forward_kinematics
from rocky7.world.readings import Designation
from rocky7.rover.manipulation import (
    MAX_POSITIONING_MOVE, dig_goal, dump_goal, nominal_axis_heading, plan_reach, point_from_here, settle,
    spectrometer_aim,
)
from rocky7.hardware.vehicle import Pose, Straight, Turn, Vehicle

V = Vehicle()
ARM = ArmGeometry()


def _replay(start: Pose, motions) -> Pose:
    p = start
    for m in motions:
        assert isinstance(m, (Turn, Straight)), "Rocky 7 positions for the arm by turns about its axis and drives"
        p = V.apply(p, m)
    return p


def _check_plan(goal, a, start: Pose) -> None:
    plan = plan_reach(goal, a, start)
    end = _replay(start, plan.motions)
    assert (end.x, end.y) == pytest.approx((plan.end_pose.x, plan.end_pose.y), abs=1e-9)
    st_ = forward_kinematics(PlanarPose(end.x, end.y, 0.0, end.heading), plan.final.joints)
    assert np.linalg.norm(st_.tool - goal) < 1e-3
    a_u = np.asarray(a, float) / np.linalg.norm(a)
    assert math.degrees(math.acos(min(1.0, float(st_.approach @ a_u)))) < 1.0
    assert abs(plan.final.alpha) < 1e-6 and abs(plan.final.drive) < 1e-6


def test_dig_straight_ahead_needs_no_turn_about_the_shoulder():
    """Goal on the shoulder's forward line: the plan is one straight drive, by eq. 9's amount."""
    start = Pose(0.0, 0.0, 0.0)
    y_q = ARM.shoulder[1]
    goal, a = dig_goal(0.8, y_q, 0.05)
    plan = plan_reach(goal, a, start)
    # hand-worked: theta = asin((0.23 + 0.05) / 0.33); the shoulder stops L cos(theta) short of the goal
    theta = math.asin(0.28 / 0.33)
    drive = 0.8 - ARM.shoulder[0] - 0.33 * math.cos(theta)
    assert len(plan.motions) == 1 and isinstance(plan.motions[0], Straight)
    assert plan.motions[0].distance == pytest.approx(drive, abs=1e-9)
    assert plan.final.joints.theta == pytest.approx(theta)
    _check_plan(goal, a, start)


def test_nominal_axis_turn_puts_the_shoulder_line_through_p():
    start = Pose(1.0, 2.0, 0.4)
    p = np.array([1.6, 2.5])
    h = nominal_axis_heading(p, start, 0.4, V, ARM)
    end = V.apply(start, Turn(h - start.heading))
    q = PlanarPose(end.x, end.y, 0.0, end.heading).to_site(np.array(ARM.shoulder))
    f = np.array([math.cos(end.heading), math.sin(end.heading)])
    rel = p - q[:2]
    assert abs(rel[0] * f[1] - rel[1] * f[0]) < 1e-12  # p on the forward line through the shoulder
    assert rel @ f > 0  # and ahead of it


@settings(max_examples=60, deadline=None)
@given(dist=st.floats(0.35, 0.9), bearing=st.floats(-math.pi, math.pi), heading=st.floats(-math.pi, math.pi),
       kind=st.sampled_from(["down", "side"]), height=st.floats(0.02, 0.2))
def test_reach_plans_land_the_tool_on_the_goal(dist, bearing, heading, kind, height):
    """Over targets around the rover: every plan that is returned puts the tool on the goal within 1 mm and
    along the approach within 1 deg when replayed; a target that cannot be reached is an ArmFault."""
    des = Designation("r", dist * math.cos(bearing), dist * math.sin(bearing), "rock", 0.12, height)
    start = Pose(0.0, 0.0, heading)
    goal, a = spectrometer_aim(des, kind, start)
    try:
        _check_plan(goal, a, start)
    except ArmFault as f:
        assert f.reason in tuple(ArmFaultReason)


def test_reach_success_rate_over_a_grid():
    """Stated bound: from 0.3-0.8 m and any heading, at least 98 % of rock looks (down and side, rocks
    3-20 cm high) and digs are planned (the rest are reported faults, never wrong plans)."""
    ok = n = 0
    for h_rock in (0.03, 0.1, 0.2):
        des_at = lambda x, y: Designation("b", x, y, "rock", 0.1, h_rock)  # noqa: E731
        for kind in ("side", "down", "dig"):
            for dist in (0.3, 0.5, 0.8):
                for hd in np.linspace(-math.pi, math.pi, 7)[:-1]:
                    for ang in (math.pi, 0.75 * math.pi, 1.25 * math.pi):
                        start = Pose(dist * math.cos(ang), dist * math.sin(ang), float(hd))
                        if kind == "dig":
                            goal, a = dig_goal(0.0, 0.0, 0.08)
                        else:
                            goal, a = spectrometer_aim(des_at(0.0, 0.0), kind, start)
                        n += 1
                        try:
                            _check_plan(goal, a, start)
                            ok += 1
                        except ArmFault:
                            pass
    assert ok / n >= 0.98, f"{ok}/{n} planned"


def test_far_target_is_out_of_reach_and_too_deep_is_refused():
    with pytest.raises(ArmFault) as ei:
        plan_reach(*dig_goal(3.0, 0.0, 0.05), Pose(0.0, 0.0, 0.0))
    assert ei.value.reason is ArmFaultReason.OUT_OF_REACH and "goto it first" in str(ei.value)
    assert MAX_POSITIONING_MOVE < 3.0
    with pytest.raises(ArmFault) as ei:
        plan_reach(*dig_goal(0.6, 0.0, 0.12), Pose(0.0, 0.0, 0.0))
    assert ei.value.reason is ArmFaultReason.TOO_DEEP


def test_no_approach_is_said_in_the_planners_terms_not_the_solvers():
    # a side approach pointing away from the rover, to a point behind it: eqs. 1-9 would need the arm plane rolled
    # past its limits.  The fault names where the target is (hand-worked from the shoulder at (0.255, 0.085) m of
    # the centre, heading 0): 1.4708 m from it, atan2(0.215, -1.455) = 171.6 deg, to the left.
    with pytest.raises(ArmFault) as ei:
        plan_reach(np.array([-1.2, 0.3, 0.1]), np.array([1.0, 0.0, 0.0]), Pose(0.0, 0.0, 0.0))
    text = str(ei.value)
    assert ei.value.reason is ArmFaultReason.APPROACH_IMPOSSIBLE
    assert "1.47 m from the shoulder, 172 deg to the left of the heading" in text
    assert not any(w in text for w in ("phi", "theta", "converge", "deg, outside"))


def test_settle_accepts_a_hole_right_under_the_shoulder():
    """A 10 cm hole right under the shoulder: theta = 90 deg, eq. 3's alpha is ill-defined; the arm points
    straight down from where the rover stands and misses by | |g - q| - L |."""
    est = Pose(0.0, 0.0, 0.3)
    q = PlanarPose(0.0, 0.0, 0.0, 0.3).to_site(np.array(ARM.shoulder))
    goal, a = dig_goal(float(q[0]) + 0.002, float(q[1]), 0.10)
    s = settle(goal, a, est)
    assert s.done
    tool = forward_kinematics(PlanarPose(0.0, 0.0, 0.0, 0.3), s.joints).tool
    expect = abs(math.hypot(0.002, 0.33) - 0.33)
    assert np.linalg.norm(tool - goal) == pytest.approx(expect, abs=1e-3)
    j, miss, err = point_from_here(goal, a, est)
    assert miss == pytest.approx(expect, abs=1e-9) and err < math.radians(1.0)


def test_dump_goal_goes_to_the_lander_when_near():
    g, a, to_lander = dump_goal(Pose(7.5, 2.5, math.pi / 2), (7.5, 1.5))
    assert to_lander and (g[0], g[1]) == pytest.approx((7.5, 2.1)) and a[2] == -1.0
    g, a, to_lander = dump_goal(Pose(7.5, 8.0, 0.0), (7.5, 1.5))
    assert not to_lander and (g[0], g[1]) == pytest.approx((8.05, 8.0))


def test_find_rock_in_an_elevation_map():
    """A synthetic stereo elevation map (4 cm cells): a 9 cm bump is found at its centre; a taller one
    outside the search radius is ignored; a bump below the threshold is not a rock; unknown cells are skipped."""
    from rocky7.rover.manipulation import REACQUIRE_MIN_HEIGHT, find_rock
    from rocky7.rover.vision.elevation import ElevationMap, Grid

    grid = Grid()
    gx, gy = grid.centres()
    h = np.zeros(gx.shape, np.float32)
    bump = np.hypot(gx - 0.70, gy - 0.10) <= 0.07
    h[bump] = 0.09
    h[np.hypot(gx - 1.60, gy + 0.60) <= 0.10] = 0.25  # far from the designation
    h[np.hypot(gx - 0.40, gy - 0.50) <= 0.05] = REACQUIRE_MIN_HEIGHT * 0.8  # too low
    h[:, :3] = np.nan
    em = ElevationMap(grid, h, np.ones(gx.shape, np.int32))
    r = find_rock(em, (0.60, 0.0), expected_height=0.08)
    expect = (float(gx[bump].mean()), float(gy[bump].mean()))  # flat-topped bump: plain centroid
    assert r is not None and (r.x, r.y) == pytest.approx(expect, abs=1e-6)
    assert r.height == pytest.approx(0.09) and r.cells == int(bump.sum())
    assert find_rock(em, (0.40, 0.50), expected_height=0.02) is None
    assert find_rock(None, (0.6, 0.0), 0.1) is None


def test_find_rock_prefers_a_rock_sized_blob_to_a_speck_nearer_the_designation():
    """A designation off by the lander stereo's error (issue 15): an 18 cm rock 20 cm from it, a one-cell speck
    of stereo noise 12 cm from it.  Told the designated diameter, the rover takes the rock-sized blob (a quarter
    of the disc's pi * 0.09^2 / 0.04^2 = 15.9 cells at least); without it, the nearest blob, the speck."""
    from rocky7.rover.manipulation import find_rock
    from rocky7.rover.vision.elevation import ElevationMap, Grid

    grid = Grid()
    gx, gy = grid.centres()
    h = np.zeros(gx.shape, np.float32)
    rock = np.hypot(gx - 0.80, gy - 0.20) <= 0.09
    h[rock] = 0.08
    speck = np.zeros(gx.shape, bool)
    j = np.unravel_index(np.argmin(np.hypot(gx - 0.92, gy - 0.0)), gx.shape)
    speck[j] = True
    h[speck] = 0.05
    em = ElevationMap(grid, h, np.ones(gx.shape, np.int32))
    near = (float(gx[j]) - 0.12, float(gy[j]))  # the speck 12 cm away, the rock's centre about 20+ cm away
    d_rock = float(np.hypot(gx[rock].mean() - near[0], gy[rock].mean() - near[1]))
    assert d_rock > 0.12 and rock.sum() >= 0.25 * np.pi * 0.09 ** 2 / grid.cell ** 2
    sized = find_rock(em, near, expected_height=0.08, search_radius=0.4, expected_diameter=0.18)
    assert sized is not None and sized.cells == int(rock.sum())
    plain = find_rock(em, near, expected_height=0.08, search_radius=0.4)
    assert plain is not None and plain.cells == 1


def test_tilt_compensation_puts_the_tilted_tool_on_the_goal():
    """Joints solved by the level arm model for the compensated goal, applied to the TILTED vehicle (as the
    world does, rocky7.world.science.arm_in_world), put the tool on the real goal along the real approach."""
    from rocky7.rover.manipulation import tilt_compensated
    from rocky7.world.science import arm_in_world
    from rocky7.hardware.vehicle import body_to_site

    pitch, roll = math.radians(6.0), math.radians(-4.0)
    pose = Pose(2.0, 3.0, 0.7)
    goal = np.array([2.0 + 0.5 * math.cos(0.7), 3.0 + 0.5 * math.sin(0.7), 0.05])
    a = np.array([0.3, 0.2, -0.9])
    a /= np.linalg.norm(a)
    g_l, a_l = tilt_compensated(goal, a, pose, pitch, roll)
    # the compensation is for the pose it was computed at: point the arm from there
    j, miss, err = point_from_here(g_l, a_l, pose)
    T0 = np.eye(4)
    T0[:3, :3] = body_to_site(pose.heading, pitch, roll)
    T0[:3, 3] = (pose.x, pose.y, 0.0)
    level_tool = forward_kinematics(PlanarPose(pose.x, pose.y, 0.0, pose.heading), j).tool
    st = arm_in_world(T0, j)
    assert np.linalg.norm(level_tool - g_l) == pytest.approx(miss, abs=1e-9)
    assert np.linalg.norm(st.tool - goal) == pytest.approx(miss, abs=1e-9)  # same miss as the level model's
    assert math.acos(min(1.0, float(st.approach @ a))) == pytest.approx(err, abs=1e-9)
