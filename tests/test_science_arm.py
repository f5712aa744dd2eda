"""Arm kinematics: forward kinematics by hand, the paper's inverse solution (corrected) and its faults."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rocky7.hardware.arm import STOWED, ArmGeometry, ArmJoints, PlanarPose, forward_kinematics
from rocky7.rover.arm import ArmFault, ArmFaultReason, inverse_kinematics, paper_inverse, spectrometer_goal

ARM = ArmGeometry()
Q = np.array(ARM.shoulder)  # shoulder in the rover frame = site frame for a vehicle at the origin facing +x
ORIGIN = PlanarPose(0.0, 0.0, 0.0, 0.0)


# ---- forward kinematics, hand-worked -----------------------------------------------------------
def test_fk_straight_down_reaches_exactly_10_cm_below_the_surface() -> None:
    s = forward_kinematics(ORIGIN, ArmJoints(0.0, math.pi / 2, 0.0))
    np.testing.assert_allclose(s.tool, [0.255, 0.085, 0.23 - 0.33], atol=1e-12)
    np.testing.assert_allclose(s.approach, [0, 0, -1], atol=1e-12)


def test_fk_straight_ahead_and_heading_rotation() -> None:
    s = forward_kinematics(ORIGIN, ArmJoints(0.0, 0.0, 0.0))
    np.testing.assert_allclose(s.tool, [0.255 + 0.33, 0.085, 0.23], atol=1e-12)
    # facing north (+y) from (1, 2): rover x -> site +y, rover y (left) -> site -x
    s = forward_kinematics(PlanarPose(1.0, 2.0, 0.5, math.pi / 2), ArmJoints(0.0, 0.0, math.pi / 2))
    np.testing.assert_allclose(s.tool, [1.0 - 0.085, 2.0 + 0.255 + 0.33, 0.5 + 0.23], atol=1e-12)
    np.testing.assert_allclose(s.approach, [0, 0, -1], atol=1e-12)  # sigma = 90 deg turns the axis down


def test_fk_stowed_lies_across_the_chassis_front_within_the_vehicle_width() -> None:
    s = forward_kinematics(ORIGIN, STOWED)
    np.testing.assert_allclose(s.tool, [0.255, 0.085 - 0.33, 0.23], atol=1e-12)
    assert abs(s.tool[1]) <= 0.49 / 2 + 1e-12  # Table 1 width 49 cm


def test_fk_positive_phi_tilts_the_arm_to_the_left() -> None:
    s = forward_kinematics(ORIGIN, ArmJoints(math.radians(30), math.pi / 2, 0.0))
    np.testing.assert_allclose(s.tool, [0.255, 0.085 + 0.33 * 0.5, 0.23 - 0.33 * math.cos(math.radians(30))],
                               atol=1e-12)


# ---- inverse kinematics, hand-worked ---------------------------------------------------------
def test_ik_goal_ahead_on_the_ground_vertical_approach() -> None:
    g, a = np.array([0.5, 0.085, 0.0]), np.array([0.0, 0.0, -1.0])
    sol = inverse_kinematics(g, a, ORIGIN)
    theta = math.asin(0.23 / 0.33)  # 0.23 m from the forward axis
    assert sol.alpha == pytest.approx(0.0, abs=1e-12)
    assert sol.joints.phi == pytest.approx(0.0, abs=1e-12)
    assert sol.joints.theta == pytest.approx(theta, abs=1e-12)
    assert sol.joints.sigma == pytest.approx(math.pi / 2 - theta, abs=1e-12)
    assert sol.drive == pytest.approx(0.245 - 0.33 * math.sqrt(1 - (0.23 / 0.33) ** 2), abs=1e-12)
    assert sol.drive == pytest.approx(0.00836, abs=1e-5)


def test_ik_goal_to_the_left_turns_left_about_the_shoulder() -> None:
    sol = inverse_kinematics(np.array([0.255, 0.6, 0.0]), np.array([0, 0, -1.0]), ORIGIN)
    assert sol.alpha == pytest.approx(math.pi / 2, abs=1e-12)
    assert sol.centre_arc == pytest.approx(math.hypot(0.255, 0.085) * math.pi / 2, abs=1e-12)  # eq. 4
    # the shoulder did not move in the turn: the new pose's shoulder is q + drive * (new heading)
    q_new = sol.pose.to_site(Q)
    np.testing.assert_allclose(q_new, Q + sol.drive * np.array([0, 1, 0]), atol=1e-12)


def test_ik_goal_behind_turns_round() -> None:
    sol = inverse_kinematics(np.array([-1.0, 0.085, 0.0]), np.array([0, 0, -1.0]), ORIGIN)
    assert abs(sol.alpha) == pytest.approx(math.pi, abs=1e-9)


def test_spectrometer_goal_stands_off_along_the_line_of_sight() -> None:
    g, a = spectrometer_goal(np.array([0.6, 0.0, 0.05]), np.array([1.0, 0.0, -1.0]), 0.04)
    np.testing.assert_allclose(g, [0.6 - 0.04 / math.sqrt(2), 0.0, 0.05 + 0.04 / math.sqrt(2)])
    sol = inverse_kinematics(g, a, ORIGIN)
    s = forward_kinematics(sol.pose, sol.joints)
    np.testing.assert_allclose(s.tool + 0.04 * s.approach, [0.6, 0.0, 0.05], atol=1e-9)


# ---- the paper's equations as printed vs the corrections ------------------------------------
def test_paper_eq2_sign_turns_the_rover_round_for_a_goal_ahead() -> None:
    lit = paper_inverse([0.5, 0.085, 0.0], [0, 0, -1], [0, 0, 0], [1, 0, 0], Q)
    assert lit["alpha"] == pytest.approx(math.pi)  # s = q - p points backwards
    assert inverse_kinematics(np.array([0.5, 0.085, 0.0]), np.array([0, 0, -1.0]), ORIGIN).alpha == pytest.approx(0)


def test_paper_eq5_is_not_a_unit_vector_and_eq7_then_gives_the_wrong_theta() -> None:
    a = np.array([1.0, 0.0, -1.0]) / math.sqrt(2)  # 45 deg down and forward
    g = np.array([0.5, 0.085, 0.0])
    lit = paper_inverse(g, a, [0, 0, 0], [1, 0, 0], Q)
    assert np.linalg.norm(lit["d"]) == pytest.approx(math.sqrt(0.5))
    assert lit["theta"] == pytest.approx(math.asin(0.23 * math.sqrt(0.5) / 0.33))  # 29.5 deg: wrong
    sol = inverse_kinematics(g, a, ORIGIN)
    assert sol.joints.theta == pytest.approx(math.asin(0.23 / 0.33))  # 44.2 deg: g is 0.23 m below the axis
    assert sol.joints.sigma == pytest.approx(math.pi / 4 - math.asin(0.23 / 0.33))  # eq. 8, signed
    s = forward_kinematics(sol.pose, sol.joints)
    np.testing.assert_allclose(s.tool, g, atol=1e-9)
    np.testing.assert_allclose(s.approach, a, atol=1e-9)


def test_paper_eq6_cannot_tell_left_from_right() -> None:
    a_left, a_right = np.array([0.3, 0.6, -1.0]), np.array([0.3, -0.6, -1.0])
    g_left, g_right = np.array([0.5, 0.2, 0.0]), np.array([0.5, -0.2, 0.0])
    pl = paper_inverse(g_left, a_left, [0, 0, 0], [1, 0, 0], Q)["phi"]
    pr = paper_inverse(g_right, a_right, [0, 0, 0], [1, 0, 0], Q)["phi"]
    assert pl >= 0 and pr >= 0  # arcsin of a norm: never negative
    sl = inverse_kinematics(g_left, a_left, ORIGIN).joints.phi
    sr = inverse_kinematics(g_right, a_right, ORIGIN).joints.phi
    assert sl * sr < 0  # corrected phi has a side


def test_paper_eq9_needs_the_full_vector_d_and_gives_the_backward_distance() -> None:
    g, a = np.array([0.5, 0.085, 0.0]), np.array([0, 0, -1.0])
    lit = paper_inverse(g, a, [0, 0, 0], [1, 0, 0], Q)
    sol = inverse_kinematics(g, a, ORIGIN)
    assert lit["x_eq9"] != pytest.approx(-sol.drive, abs=1e-3)  # unit d added to a point: nonsense
    d_full = np.array([0, 0, 0.23])  # g -> its foot on the forward axis
    x9 = 0.33 * math.cos(sol.joints.theta) - np.linalg.norm(g + d_full - Q)
    assert x9 == pytest.approx(-sol.drive, abs=1e-12)  # eq. 9 with the full d: distance to back up


# ---- faults ------------------------------------------------------------------------------------
def _reason(goal, approach, pose=ORIGIN, **kw) -> ArmFaultReason:
    with pytest.raises(ArmFault) as info:
        inverse_kinematics(np.array(goal, float), np.array(approach, float), pose, **kw)
    assert str(info.value)  # a readable message
    return info.value.reason


def test_fault_beyond_digging_depth() -> None:
    assert _reason([0.4, 0.085, -0.12], [0, 0, -1]) is ArmFaultReason.TOO_DEEP
    assert _reason([0.4, 0.085, 0.10], [0, 0, -1], surface_z=0.25) is ArmFaultReason.TOO_DEEP  # 15 cm into a mound


def test_fault_out_of_reach() -> None:
    assert _reason([0.4, 0.085, 0.7], [0, 0, -1]) is ArmFaultReason.OUT_OF_REACH  # 47 cm above the axis
    g, a = np.array([1.0, 0.085, 0.0]), np.array([0.0, 1.0, -0.5]) / math.sqrt(1.25)
    p = g + a * (0.23 / -a[2])
    line = (p - Q)
    line[2] = 0
    line /= np.linalg.norm(line)
    dist = np.linalg.norm(np.cross(g - Q, line))  # distance of g from the forward axis through q and p
    assert dist > 0.33
    assert _reason(g, a) is ArmFaultReason.OUT_OF_REACH


def test_fault_approach_impossible() -> None:
    assert _reason([0.5, 0.0, 0.05], [1, 0, 0]) is ArmFaultReason.APPROACH_IMPOSSIBLE  # horizontal
    assert _reason([0.5, 0.0, -0.05], [0, 0, 1]) is ArmFaultReason.APPROACH_IMPOSSIBLE  # buried, from below
    assert _reason([0.4, 0.085, 0.35], [0, 0, -1]) is ArmFaultReason.APPROACH_IMPOSSIBLE  # plane upside down
    assert _reason([0.4, 0.0, 0.0], [0, 0, 0]) is ArmFaultReason.APPROACH_IMPOSSIBLE  # no direction


# ---- property tests -----------------------------------------------------------------------------
angles = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(x=st.floats(-5, 5), y=st.floats(-5, 5), heading=angles, phi=st.floats(-1.74, 1.74),
       theta=st.floats(0.0, math.pi / 2), sigma=angles, along=st.floats(-1.0, 1.0), new_heading=angles)
def test_property_inverse_then_forward_reproduces_reachable_goals(x, y, heading, phi, theta, sigma, along,
                                                                  new_heading) -> None:
    """Goals made by FK from one pose, solved from another pose whose shoulder lies on the same forward
    axis (the paper's manoeuvre keeps the shoulder in place, so these are exactly its reachable goals)."""
    p0 = PlanarPose(x, y, 0.0, heading)
    truth = forward_kinematics(p0, ArmJoints(phi, theta, sigma))
    assume(abs(truth.approach[2]) > math.sin(math.radians(3)))  # not (nearly) horizontal
    assume(not (truth.tool[2] < 0 and truth.approach[2] > 0))  # no buried goal approached from below
    q_start = truth.shoulder + along * p0.forward
    off = PlanarPose(0, 0, 0, new_heading).to_site(Q)
    start = PlanarPose(q_start[0] - off[0], q_start[1] - off[1], 0.0, new_heading)
    sol = inverse_kinematics(truth.tool, truth.approach, start, surface_z=0.0)
    got = forward_kinematics(sol.pose, sol.joints)
    assert np.linalg.norm(got.tool - truth.tool) < 1e-3  # within 1 mm
    assert math.degrees(math.acos(min(1.0, float(got.approach @ truth.approach)))) < 1.0  # within 1 deg


@settings(max_examples=400, deadline=None)
@given(gx=st.floats(-0.8, 0.8), gy=st.floats(-0.8, 0.8), gz=st.floats(-0.3, 0.6),
       ax=st.floats(-1, 1), ay=st.floats(-1, 1), az=st.floats(-1, 1), heading=angles)
def test_property_any_goal_is_faulted_or_solved_right(gx, gy, gz, ax, ay, az, heading) -> None:
    pose = PlanarPose(0.0, 0.0, 0.0, heading)
    g, a = np.array([gx, gy, gz]), np.array([ax, ay, az])
    assume(np.linalg.norm(a) > 1e-3)
    try:
        sol = inverse_kinematics(g, a, pose)
    except ArmFault as fault:
        assert isinstance(fault.reason, ArmFaultReason)
        return
    got = forward_kinematics(sol.pose, sol.joints)
    assert np.linalg.norm(got.tool - g) < 1e-3
    assert float(got.approach @ (a / np.linalg.norm(a))) > math.cos(math.radians(1.0))
    assert -gz <= ARM.max_dig_depth + 1e-9
    assert ARM.phi_limits[0] - 1e-9 <= sol.joints.phi <= ARM.phi_limits[1] + 1e-9
    assert ARM.theta_limits[0] - 1e-9 <= sol.joints.theta <= ARM.theta_limits[1] + 1e-9


def test_ik_line_of_sight_through_the_shoulder_keeps_the_heading() -> None:
    """p = q (eq. 3 undefined): the approach along the link; the current heading already works."""
    truth = forward_kinematics(ORIGIN, ArmJoints(0.3, 0.5, 0.0))
    sol = inverse_kinematics(truth.tool, truth.approach, ORIGIN)
    assert sol.alpha == pytest.approx(0.0, abs=1e-12)
    assert (sol.joints.phi, sol.joints.theta, sol.joints.sigma) == pytest.approx((0.3, 0.5, 0.0), abs=1e-9)


def test_named_approaches() -> None:
    from rocky7.rover.arm import named_approach

    np.testing.assert_allclose(named_approach("down", (0, 0), (1, 1)), [0, 0, -1])
    a = named_approach("side", (0.0, 0.0), (0.0, 2.0))
    np.testing.assert_allclose(a, [0, math.cos(math.radians(30)), -0.5], atol=1e-12)
    with pytest.raises(ValueError):
        named_approach("up", (0, 0), (1, 1))


def test_eq4_arc_uses_the_horizontal_radius_and_the_centre_moves_on_a_circle_about_q() -> None:
    g = np.array([0.255, 0.6, 0.0])
    sol = inverse_kinematics(g, np.array([0, 0, -1.0]), ORIGIN)
    r = math.hypot(0.255, 0.085)  # horizontal |c - q|
    lit = paper_inverse(g, [0, 0, -1], [0, 0, 0], [1, 0, 0], Q)
    assert lit["x_eq4"] == pytest.approx(np.linalg.norm(Q) * lit["alpha"])  # printed: 3-D |c - q| (q is 23 cm up)
    assert sol.centre_arc == pytest.approx(r * abs(sol.alpha))
    c_turned = np.array([sol.pose.x, sol.pose.y]) - sol.drive * sol.axis[:2]  # undo the drive
    assert np.linalg.norm(c_turned - Q[:2]) == pytest.approx(r)  # still r from the shoulder
    assert np.linalg.norm(c_turned) == pytest.approx(2 * r * math.sin(abs(sol.alpha) / 2))  # the chord
