"""The final approach to a way-point beside a rock (rocky7/rover/final_approach.py; ``# CORRECTION Fig. 6`` in
rocky7/rover/navigation.py, ``final_approach``).

Hand-worked geometry: the vehicle outline is 61 x 49 cm (Table 1), grown by the motion check's 8 cm margin
(|u| <= 0.385, |v| <= 0.325 in the vehicle frame); the nominal rotation axis 16.5 cm behind the centre.  The rock
of the unit cases is a 20 x 20 cm square of hazard points, x in [1.0, 1.2] m, y in [-0.1, 0.1] m.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from rocky7.hardware.vehicle import Pose, Straight, Turn, Vehicle
from rocky7.obstacles import Obstacle
from rocky7.rover import final_approach as fa
from rocky7.rover.motion_check import HazardMemory
from rocky7.rover.navigation import (
    Arrived, Classified, DetectObstacles, Failed, Localize, Localized, Moved, NavigationParameters, NavState,
    Rocky3Navigator,
)
from rocky7.world.oracle import OraclePerception

VEH = Vehicle()
HL, HW = 0.305 + 0.08, 0.245 + 0.08  # the grown envelope's half length and half width


def _square(x0: float, x1: float, y0: float, y1: float, step: float = 0.02) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(x0, x1 + 1e-9, step), np.arange(y0, y1 + 1e-9, step))
    return np.column_stack([xs.ravel(), ys.ravel()])


def _inside_grown(poses: np.ndarray, pts: np.ndarray) -> bool:
    """Any of ``pts`` inside the grown envelope at any of ``poses`` ((n, 3)), by the test's own geometry."""
    dx = pts[None, :, 0] - poses[:, None, 0]
    dy = pts[None, :, 1] - poses[:, None, 1]
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    return bool(((np.abs(c * dx + s * dy) <= HL) & (np.abs(-s * dx + c * dy) <= HW)).any())


def _memory(points: np.ndarray) -> HazardMemory:
    m = HazardMemory()
    m.points = points
    return m


ROCK = _square(1.0, 1.2, -0.1, 0.1)


def test_stance_before_a_wall_is_side_on_and_clear_hand_worked():
    """A wall of hazard points 1.6 m wide (x in [1.0, 1.2] m, |y| <= 0.8 m), the goal 12 cm in front of its face,
    tolerance 25 cm.  Facing the wall (heading 0) the grown front x_c + 0.385 must stay below 1.0: x_c <= 0.615,
    26.5 cm from the goal - out of the tolerance, so Fig. 6's straight approach cannot arrive.  At heading h the
    grown envelope reaches x_c + 0.385 |cos h| + 0.325 |sin h| (the wall spans every y the envelope can reach from
    within the aim circle: |y| <= 0.23 + 0.385); side-on (+-90 deg) that is x_c < 0.675, and the aim radius (25 - 2
    cm) asks x_c >= 0.88 - 0.23 = 0.65; at 90 - d deg the reach is 0.385 sin d + 0.325 cos d, above 0.35 for d >= 4
    deg: the stance found is side-on within 4 deg, and every pose of its motions (swept every centimetre) keeps the
    wall out of the grown envelope.  Near the wall only a small turn is free (the front corners swing on 0.53 m
    about the axis, 0.34 m from the face): the vehicle comes along the wall, from (0.5, -1.0) m heading 90 deg."""
    wall = _square(1.0, 1.2, -0.8, 0.8)
    goal = (0.88, 0.0)
    start = Pose(0.5, -1.0, math.pi / 2)
    st = fa.find_stance(_memory(wall), start, goal, 0.25)
    assert st is not None
    assert math.hypot(st.end.x - goal[0], st.end.y - goal[1]) <= 0.23 + 1e-9
    assert abs(abs(st.end.heading) - math.pi / 2) < math.radians(4.0)
    assert 0.65 - 1e-9 <= st.end.x < 0.675
    # the motions end where the stance says (the vehicle's own kinematics), and sweep clear of the wall
    p = start
    for m in st.motions:
        poses = VEH.sample(p, m, VEH.samples_for(m, 0.01))
        assert not _inside_grown(poses, wall), m
        p = VEH.apply(p, m)
    assert (p.x, p.y) == pytest.approx((st.end.x, st.end.y), abs=1e-6)
    assert math.cos(p.heading - st.end.heading) == pytest.approx(1.0)


def test_stance_beside_a_small_rock_is_clear():
    """The 20 x 20 cm rock, the goal 12 cm in front of it: the stance found is within the aim radius, its envelope
    and every pose of its motions clear of the rock (the test's own geometry)."""
    goal, start = (0.88, 0.0), Pose(0.0, 0.0, 0.0)
    st = fa.find_stance(_memory(ROCK), start, goal, 0.25)
    assert st is not None and math.hypot(st.end.x - goal[0], st.end.y - goal[1]) <= 0.23 + 1e-9
    p = start
    for m in st.motions:
        assert not _inside_grown(VEH.sample(p, m, VEH.samples_for(m, 0.01)), ROCK), m
        p = VEH.apply(p, m)
    assert (p.x, p.y) == pytest.approx((st.end.x, st.end.y), abs=1e-6)


def test_no_stance_when_the_goal_is_too_near_the_rock_hand_worked():
    """The goal 5 cm from the wall's face: side-on needs x_c < 0.675, 27.5 cm from the goal, beyond the 25 cm
    tolerance; every other heading needs more room (the reach above).  No stance: the navigator goes on with
    Fig. 6."""
    assert fa.find_stance(_memory(_square(1.0, 1.2, -0.8, 0.8)), Pose(0.0, 0.0, 0.0), (0.95, 0.0), 0.25) is None


def test_the_near_margin_when_the_standard_one_leaves_no_stance_hand_worked():
    """The goal 8 cm from the wall's face, the vehicle coming along the wall as above.  With the 8 cm margin the
    side-on stance needs x_c < 1.0 - 0.325 = 0.675, 24.5 cm from the goal, beyond the 23 cm aim radius: none.  With
    NEAR_MARGIN (4 cm) x_c < 1.0 - 0.285 = 0.715, 20.5 cm from the goal: the planner answers that stance and its
    margin (which the navigator's moves then carry to the check: the box test below)."""
    wall = _square(1.0, 1.2, -0.8, 0.8)
    start, goal = Pose(0.5, -1.0, math.pi / 2), (0.92, 0.0)
    assert fa.NEAR_MARGIN == pytest.approx(0.04)
    assert fa.find_stance(_memory(wall), start, goal, 0.25) is None
    plan = fa.FinalApproach(_memory(wall))(start, goal, 0.25)
    assert plan is not None and plan.motions and plan.margin == fa.NEAR_MARGIN
    p = start
    for m in plan.motions:
        p = VEH.apply(p, m)
    assert math.hypot(p.x - goal[0], p.y - goal[1]) <= 0.23 + 1e-9 and 0.69 - 1e-9 <= p.x < 0.715


def test_on_open_ground_the_quickest_stance_is_the_straight_into_the_aim_circle():
    """No hazard: the goal 0.5 m straight ahead; the quickest candidate is the straight to the first point within
    the aim radius (25 - 2 cm), 0.5 - 0.23 = 0.27 m."""
    st = fa.find_stance(_memory(np.zeros((0, 2))), Pose(0.0, 0.0, 0.0), (0.5, 0.0), 0.25)
    assert st is not None and len(st.motions) == 1
    assert isinstance(st.motions[0], Straight) and st.motions[0].distance == pytest.approx(0.27)


def test_a_stance_needs_a_motion_the_check_allows():
    """A wall of hazard points across the way (x = 0.5 m, |y| <= 1 m) between the vehicle and a goal beyond it:
    stances beyond the wall are clear, but no motion reaches them through the wall - None."""
    wall = _square(0.5, 0.52, -1.0, 1.0)
    assert fa.find_stance(_memory(wall), Pose(0.0, 0.0, 0.0), (1.3, 0.0), 0.25) is None


def test_the_planner_does_not_plan_twice_from_the_same_place_on_the_same_map():
    m = _memory(ROCK)
    planner = fa.FinalApproach(m)
    assert planner(Pose(0.0, 0.0, 0.0), (0.88, 0.0), 0.25).motions
    assert planner(Pose(0.0, 0.0, 0.0), (0.88, 0.0), 0.25) is None  # same pose, same map
    assert planner(Pose(0.01, 0.0, 0.0), (0.88, 0.0), 0.25).motions  # moved
    assert planner.attempts == 2


# --- the navigator with the final approach: a rock beside the goal, oracle views --------------------------------

BOX = Obstacle(np.array([[1.0, -0.2], [1.4, -0.2], [1.4, 0.2], [1.0, 0.2]]), 0.30, 1)  # 40 x 40 cm, 30 cm high


def _drive(params: NavigationParameters, goal: tuple[float, float], start: Pose, with_planner: bool):
    """The navigator with exact kinematics, oracle views of BOX and the rover's own hazard memory checking every
    motion (as Executive.move does).  Returns the final request, the pose, and whether the vehicle's outline
    ever entered the box."""
    oracle = OraclePerception(lambda x, y: np.zeros(np.shape(x)), obstacles=[BOX])
    mem = HazardMemory()
    nav = Rocky3Navigator(goal=goal, params=params, approach=fa.FinalApproach(mem) if with_planner else None)
    pose, req, touched = start, nav.start(), False
    box = _square(1.0, 1.4, -0.2, 0.2, 0.01)
    for _ in range(800):
        if isinstance(req, (Arrived, Failed)):
            break
        if isinstance(req, Localize):
            req = nav.feed(Localized(pose))
        elif isinstance(req, DetectObstacles):
            c = oracle.classify(pose.x, pose.y, pose.heading, req.cameras.value, req.depth)
            mem.add_look(pose, req.cameras.value, c.hazards)
            req = nav.feed(Classified(c))
        else:
            if mem.check(pose, req.motion, req.margin) is not None:
                req = nav.feed(Moved(pose, False, "refused: hazard", refused=True))
                continue
            poses = VEH.sample(pose, req.motion, VEH.samples_for(req.motion, 0.01))
            dx, dy = box[None, :, 0] - poses[:, None, 0], box[None, :, 1] - poses[:, None, 1]
            c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
            touched |= bool(((np.abs(c * dx + s * dy) <= 0.305) & (np.abs(-s * dx + c * dy) <= 0.245)).any())
            pose = VEH.apply(pose, req.motion)
            req = nav.feed(Moved(pose))
    return req, pose, touched, nav


@pytest.mark.parametrize("gap", [0.12, 0.08])
def test_navigator_reaches_a_goal_beside_a_rock_with_the_final_approach(gap):
    """A 40 x 40 cm box 30 cm high (an obstacle: above 16 cm) with its face at x = 1.0 m, the goal 12 cm in front of
    it, the rover 2.5 m away facing it, tolerance 25 cm.  Facing the box the grown front must stay short of it:
    the centre at most 1.0 - 0.385 = 0.615 m, 0.265 m from the goal, out of the tolerance: Fig. 6 without the final
    approach turns round the goal until a give-up bound.  Side-on the centre may come to x < 1.0 - 0.325 = 0.675,
    0.205 m from the goal: with the final approach the rover arrives within the tolerance, never touching the box.
    With the goal 8 cm from the face, facing leaves it 30.5 cm away; the approach then needs the near margin
    (4 cm), and every move of it is checked with that margin."""
    goal, start = (1.0 - gap, 0.0), Pose(-1.5 - gap, 0.0, 0.0)
    off = NavigationParameters(final_approach=False)
    req, _, _, _ = _drive(off, goal, start, with_planner=True)
    assert isinstance(req, Failed) and req.category == "nav.no_path"
    req, pose, touched, nav = _drive(NavigationParameters(), goal, start, with_planner=True)
    assert isinstance(req, Arrived), req
    assert math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.25 and not touched
    approach = [e.reason for e in nav.events if e.target is NavState.FINAL_APPROACH]
    assert approach and (("check margin 4 cm" in approach[-1]) == (gap < 0.1))
    # without a planner (the navigator's unit tests) nothing changes: the same failure
    req, _, _, _ = _drive(NavigationParameters(), goal, start, with_planner=False)
    assert isinstance(req, Failed)


def test_no_stance_answer_carries_the_nearest_hazard_hand_worked():
    """The unit rock (hazard points every 2 cm over x in [1.0, 1.2] m, y in [-0.1, 0.1] m), the goal (1.1, 0.13) m:
    3 cm beyond the rock's edge.  The grown envelope holds the disc of its half width about its centre (0.245 +
    0.04 m with the near margin, more with the standard one), and the point (1.1, 0.1) m lies within 0.25 + 0.03
    = 0.28 m < 0.285 m of every centre within the 25 cm tolerance: no stance at either margin.  The answer says
    how near the goal the nearest hazard lies: that point, 3 cm."""
    planner = fa.FinalApproach(_memory(ROCK))
    plan = planner(Pose(0.0, 0.5, 0.0), (1.1, 0.13), 0.25)
    assert plan is not None and plan.motions == ()
    assert plan.nearest == pytest.approx(0.03, abs=1e-9)
    far = fa.FinalApproach(_memory(ROCK + np.array([5.0, 0.0])))  # the rock 5 m away: nothing near the goal
    plan = far(Pose(0.0, 0.5, 0.0), (1.1, 0.13), 0.25)
    assert plan is not None and plan.motions and plan.nearest is None


def test_a_goal_against_a_rock_fails_saying_the_final_approach_found_no_room():
    """The goal 2 cm in front of BOX's face (x = 0.98 m), tolerance 25 cm: the face point (1.0, 0) lies within
    0.02 + 0.25 = 0.27 m < 0.285 m (the near margin's half width) of every centre within the tolerance, so no
    stance fits, and the rover gives up (nav.no_path).  The reason names what a planner can act on - the final
    approach found no stance within the tolerance, and the nearest hazard it saw, BOX's face cells (2 cm oracle
    cells: centres 1-3 cm inside the face, 3-5 cm from the goal) - beside the give-up bound that ended the
    search; without any search near the goal (no planner) the reason is the bound's alone."""
    goal, start = (0.98, 0.0), Pose(-1.52, 0.0, 0.0)
    req, _, touched, nav = _drive(NavigationParameters(), goal, start, with_planner=True)
    assert isinstance(req, Failed) and req.category == "nav.no_path" and not touched
    assert "without progress" in req.reason
    m = re.search(r"near the goal the final approach found no stance within the 25 cm tolerance that the hazard map "
                  r"allows \((\d+) search(?:es)?; the nearest hazard it saw lies (\d+) cm from the goal\)$", req.reason)
    assert m is not None, req.reason
    assert 1 <= int(m.group(1)) <= fa.MAX_ATTEMPTS and 2 <= int(m.group(2)) <= 5
    req, _, _, _ = _drive(NavigationParameters(), goal, start, with_planner=False)
    assert isinstance(req, Failed) and "final approach" not in req.reason


@pytest.mark.slow
def test_sample_return_second_way_point_vl1_seed17(tmp_path):
    """missions/sample_return.r7's second way-point (4.9, 7.2) m, as a one-goto mission from the first (8.2, 3.6) m
    heading to it, on vl1 seed 17 (a tuning seed of the product's batch, where the stereo run failed there),
    oracle perception.  Without the final approach the rover comes near the goal, every view near it blocked by a
    rock beside it, and turns round it until the give-up bound (nav.no_path); with it, it drives to a stance within the
    tolerance after a blocked view and arrives, without a collision."""
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    m = tmp_path / "m.r7"
    m.write_text('mission "sample_return.r7, way-point 2"\nterrain vl1 seed 17\n'
                 "start at (8.2 m, 3.6 m) heading 132.5 deg\ntime 11:30\ngoto (4.9 m, 7.2 m)\n", encoding="utf-8")
    spec = RunSpec(str(m), perception="oracle")
    off = run_mission(spec, None, nav_params=NavigationParameters(final_approach=False))
    assert off.status == "failed" and off.failure_category == "nav.no_path" and "without progress" in off.failure_reason
    out = tmp_path / "fa"
    on = run_mission(spec, out)
    assert on.status == "success" and on.collisions == 0, on.failure_reason
    ev = [json.loads(line) for line in (out / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    nav = [e for e in ev if e["machine"] == "navigation" and e.get("to")]
    arrive = next(i for i, e in enumerate(nav) if e["to"] == "arrived")
    assert nav[arrive - 1]["from"] == "final-approach"  # the arrival is the final approach's
    end = (out / "trajectory.csv").read_text(encoding="utf-8").splitlines()[-1].split(",")
    assert math.hypot(float(end[6]) - 4.9, float(end[7]) - 7.2) <= 0.25  # the navigator's test, on the estimate


def test_turn_plan_backs_off_until_the_corner_clears_a_rock_hand_worked():
    """`turn to 90 deg` from the origin heading 0 with a hazard point at (0.10, 0.50) m, beside the front-left
    corner.  The nominal axis is at (-0.165, 0); the grown envelope's corners (0.47 + 0.08, 0.245 + 0.08) from it
    swing on hypot(0.55, 0.325) = 0.639 m, and the point is 0.566 m from the axis: the left turn sweeps it.  The
    turn the other way round ends at the same pose, 90 deg, where the point is inside the grown envelope (0.335 m
    ahead of the centre (-0.165, 0.165), 0.265 m to its right: under 0.385 and 0.325).  Backing off b moves the
    axis to (-0.165 + b, 0): the point leaves every swept envelope when hypot(0.265 - b, 0.5) > 0.639, b < -0.133 m;
    the 5 cm steps give -0.15 m, then the quarter turn left - quicker than any turn the long way round."""
    from rocky7.rover.final_approach import turn_plan

    m = _memory(np.array([[0.10, 0.50]]))
    plan = turn_plan(m, Pose(0.0, 0.0, 0.0), lambda p: math.pi / 2)
    assert plan is not None and len(plan) == 2
    assert isinstance(plan[0], Straight) and plan[0].distance == pytest.approx(-0.15)
    assert isinstance(plan[1], Turn) and plan[1].angle == pytest.approx(math.pi / 2)
    # nothing in the way: the turn alone
    assert turn_plan(_memory(np.zeros((0, 2))), Pose(0.0, 0.0, 0.0), lambda p: math.pi / 2) == [Turn(math.pi / 2)]


def _turn_beside_rocks() -> np.ndarray:
    """(106, 2) the hazard map of tests/data/turn_beside_rocks.csv, vehicle frame = site frame (pose at the origin,
    heading 0)."""
    from pathlib import Path

    path = Path(__file__).parent / "data" / "turn_beside_rocks.csv"
    return np.loadtxt(path, delimiter=",", comments="#", skiprows=4)


def test_turn_plan_beside_rocks_turns_part_way_to_give_a_straight_room():
    """bench/unseen_missions/corner.r7 on mars_nominal seed 68 (stereo): after `goto (13 m, 3 m) within 30 cm` the
    rover stands with a 40 cm rock beside its left rear (hazard points from 0.34 m left of the centre line, 9 mm
    outside the grown envelope) and a 51 cm rock ahead on the left, and `face (13 m, 8 m)` (at (-0.503, 5.239) m in
    the vehicle's frame, faced from the nominal axis as the command does) needs +93.7 deg.  The turn
    either way round sweeps a grown corner over the points (left: the front-left corner, on 0.639 m about the axis;
    right: the rear-left one, on hypot(0.22, 0.325) = 0.39 m, over the points 0.34-0.4 m left of the axis), and so
    does every straight back or on up to 50 cm followed by the turn: that was the command's fault ("turn not made").
    The longer way round (part turn, straight, the rest) is found; every motion of it clears every point by the
    test's own geometry, sampled every few millimetres, and it ends at the heading."""
    pts = _turn_beside_rocks()
    mem = _memory(pts)
    start = Pose(0.0, 0.0, 0.0)

    def goal(p: Pose) -> float:  # the bearing of the face point from the nominal axis point
        ax = VEH.axis_x
        return math.atan2(5.239 - (p.y + ax * math.sin(p.heading)), -0.503 - (p.x + ax * math.cos(p.heading)))

    assert math.degrees(goal(start)) == pytest.approx(93.7, abs=0.05)
    assert not _inside_grown(np.array([[0.0, 0.0, 0.0]]), pts)  # nothing inside the envelope where it stands

    def clear(p: Pose, m) -> bool:
        return not _inside_grown(VEH.sample(p, m, 400), pts)

    for b in fa.TURN_STRAIGHTS:  # the premise: no straight and turn either way clears the points
        p1 = VEH.apply(start, Straight(b)) if b else start
        if b and not clear(start, Straight(b)):
            continue
        e = float(goal(p1) - p1.heading)
        assert not clear(p1, Turn(e)) and not clear(p1, Turn(e - 2.0 * math.pi)), b
    plan = fa.turn_plan(mem, start, goal)
    assert plan is not None and 3 <= len(plan) <= 4, plan
    p = start
    for m in plan:
        assert clear(p, m), (m, plan)
        p = VEH.apply(p, m)
    assert abs(math.remainder(p.heading - goal(p), 2.0 * math.pi)) < 1e-9
    assert math.hypot(p.x, p.y) <= 1.0  # two straights of at most 50 cm and the axis' swing
    assert all(abs(m.distance) <= 0.5 for m in plan if isinstance(m, Straight))


def test_turn_plan_boxed_in_answers_none():
    """A ring of hazard points 10 mm outside the grown envelope all round (a vehicle boxed in): no turn, and no
    straight back or on, is allowed, so there is no way to any heading - within the search's bound on checks."""
    u = np.arange(-HL - 0.01, HL + 0.011, 0.02)
    v = np.arange(-HW - 0.01, HW + 0.011, 0.02)
    ring = np.vstack([np.column_stack([u, np.full(u.size, side)]) for side in (HW + 0.01, -HW - 0.01)]
                     + [np.column_stack([np.full(v.size, end), v]) for end in (HL + 0.01, -HL - 0.01)])
    assert fa.turn_plan(_memory(ring), Pose(0.0, 0.0, 0.0), lambda p: math.pi / 2) is None
