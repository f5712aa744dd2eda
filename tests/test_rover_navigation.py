"""The Rocky 3 state machine (Fig. 6) against scripted obstacle classifications.

A py_trees StatusQueue-like idea: each DetectObstacles request takes the next view from a
script; motions are applied with the exact kinematics.  Each test asserts the sequence of
states and motions that Fig. 6 prescribes, worked out by hand from the figure.
"""

import math

import pytest

from nav_util import VEH, scripted
from rocky7.errors import UserError
from rocky7.rover.navigation import (
    Arrived, CameraEnd, Classified, DetectObstacles, Failed, Localized, Move, Moved,
    NavigationParameters, NavState, Rocky3Navigator,
)
from rocky7.world.readings import ObstacleClassification, RegionReport
from rocky7.hardware.vehicle import Arc, Pose, Straight, Turn

FREE = RegionReport(0.0, 0.0)
ROCK = RegionReport(1.0, 0.0)
CLEAR = ObstacleClassification(FREE, FREE, FREE)
LEFT = ObstacleClassification(ROCK, FREE, FREE)
RIGHT = ObstacleClassification(FREE, FREE, ROCK)
CENTRE = ObstacleClassification(FREE, ROCK, FREE)
BOTH = ObstacleClassification(ROCK, FREE, ROCK)


def drive(nav, start, views, default=CLEAR, rear_views=(), limit=2000):
    """Run the navigator (``nav_util.scripted``); returns (final request, motions, visited states, requested
    cameras, final pose)."""
    views = list(views)
    rear_views = list(rear_views)
    motions, cams = [], []

    def view(_pose, req):
        cams.append(req.cameras)
        src = rear_views if req.cameras is CameraEnd.REAR else views
        return src.pop(0) if src else default

    req, _, pose, _, _ = scripted(nav, start, view, limit, made=lambda _p, move: motions.append((move.motion, move.cameras)))
    states = [e.target for e in nav.events]
    return req, motions, states, cams, pose


def compress(states):
    out = []
    for s in states:
        if not out or out[-1] != s:
            out.append(s)
    return out


S = NavState


def test_clear_straight_run():
    nav = Rocky3Navigator(goal=(2.0, 0.0))
    req, motions, states, _, pose = drive(nav, Pose(0, 0, 0), [])
    assert isinstance(req, Arrived)
    # facing the goal: no turn; 7 nominal translations bring the distance from 2.0 to 0.25 (small)
    assert [m for m, _ in motions] == [Straight(0.25)] * 7
    assert states[:5] == [S.LOCALIZATION, S.WAY_POINT, S.TURN_TO_GOAL, S.OBSTACLE_DETECT, S.TURN_IN_PLACE]
    assert compress(states)[-3:] == [S.LOOP_TO_GOAL, S.TURN_TO_GOAL, S.ARRIVED]
    assert pose.x == pytest.approx(1.75)


def test_turn_to_goal_first():
    nav = Rocky3Navigator(goal=(0.0, 2.0))
    _, motions, _, _, _ = drive(nav, Pose(0, 0, 0), [])
    assert motions[0][0] == Turn(pytest.approx(math.pi / 2))


def test_rock_dead_ahead_turns_right_then_arcs_back():
    nav = Rocky3Navigator(goal=(3.0, 0.0))
    req, motions, states, _, _ = drive(nav, Pose(0, 0, 0), [CENTRE])
    assert isinstance(req, Arrived)
    first = [m for m, _ in motions[:3]]
    # centre obstacle: nominal rotation right; the search found a clear heading: one nominal translation
    # along it (CORRECTION Fig. 6); then heading error ~ +0.5 rad (medium): large-radius arc left
    assert first[0] == Turn(-0.5)
    assert first[1] == Straight(0.25)
    assert isinstance(first[2], Arc) and first[2].radius == 3.0 and first[2].distance == 0.25
    assert compress(states)[3:10] == [S.OBSTACLE_DETECT, S.TURN_IN_PLACE, S.OBSTACLE_DETECT, S.TURN_IN_PLACE,
                                      S.OBSTACLE_DETECT, S.TURN_IN_PLACE, S.LOOP_TO_GOAL]


def test_left_and_right_together_turns_right():
    # Fig. 6 read literally: "obstacles ... left and right: turn nominal rotation right"
    nav = Rocky3Navigator(goal=(3.0, 0.0), params=NavigationParameters(thread_between_both_sides=False))
    _, motions, _, _, _ = drive(nav, Pose(0, 0, 0), [BOTH])
    assert motions[0][0] == Turn(-0.5)


def test_left_and_right_with_centre_clear_threads_the_needle():
    # CORRECTION Fig. 6: the needle of Fig. 7a seen in one look: step 6 at once, a nominal translation into the
    # alley (0.25 m), then the alley's next view: right only -> another 0.25 m (0.5 m alley), clear -> one more
    # nominal translation and back to step 4; nothing turned
    nav = Rocky3Navigator(goal=(3.0, 0.0))
    req, motions, states, _, _ = drive(nav, Pose(0, 0, 0), [BOTH, RIGHT, CLEAR])
    assert isinstance(req, Arrived)
    assert [m for m, _ in motions[:3]] == [Straight(0.25)] * 3
    assert compress(states)[3:7] == [S.OBSTACLE_DETECT, S.TURN_IN_PLACE, S.THREAD_THE_NEEDLE, S.OBSTACLE_DETECT]


def test_fig7a_thread_the_needle():
    # obstacle left -> turn right; obstacle right (previous left) -> half turn left, thread:
    # in the alley twice (left, right), then clear -> one more nominal move and back to step 4
    nav = Rocky3Navigator(goal=(4.0, 0.0))
    req, motions, states, _, _ = drive(nav, Pose(0, 0, 0), [LEFT, RIGHT, LEFT, RIGHT, CLEAR])
    assert isinstance(req, Arrived)
    ms = [m for m, _ in motions[:5]]
    assert ms == [Turn(-0.5), Turn(0.25), Straight(0.25), Straight(0.25), Straight(0.25)]
    assert compress(states)[3:11] == [
        S.OBSTACLE_DETECT, S.TURN_IN_PLACE, S.OBSTACLE_DETECT, S.TURN_IN_PLACE, S.THREAD_THE_NEEDLE,
        S.OBSTACLE_DETECT, S.TURN_IN_PLACE, S.LOOP_TO_GOAL]
    assert nav.alley_length == 0.0


def test_mirror_thread_right_then_left():
    nav = Rocky3Navigator(goal=(4.0, 0.0))
    _, motions, _, _, _ = drive(nav, Pose(0, 0, 0), [RIGHT, LEFT, CLEAR])
    assert [m for m, _ in motions[:3]] == [Turn(0.5), Turn(-0.25), Straight(0.25)]


def test_dead_end_alley_backs_out_whole_length_and_resumes_turning():
    nav = Rocky3Navigator(goal=(4.0, 0.0))
    views = [LEFT, RIGHT,  # -> half turn, thread
             LEFT, RIGHT, LEFT,  # three nominal moves into the alley: 0.75 m
             CENTRE]  # dead end
    req, motions, states, cams, _ = drive(nav, Pose(0, 0, 0), views, rear_views=[CLEAR])
    assert isinstance(req, Arrived)
    ms = motions[:7]
    assert [m for m, _ in ms[:5]] == [Turn(-0.5), Turn(0.25), Straight(0.25), Straight(0.25), Straight(0.25)]
    retreat, cam = ms[5]
    assert retreat == Straight(pytest.approx(-0.75)) and cam is CameraEnd.REAR
    # resumes the search in its original direction (right), by a nominal rotation
    assert ms[6][0] == Turn(-0.5)
    assert CameraEnd.REAR in cams  # looked back before backing out
    back_pose = VEH.apply(VEH.apply(Pose(0, 0, 0), Turn(-0.5)), Turn(0.25))
    assert len(nav.dead_ends) == 1 and nav.dead_ends[0].x == pytest.approx(back_pose.x)


def test_dead_end_with_blocked_way_back_is_a_fault():
    nav = Rocky3Navigator(goal=(4.0, 0.0))
    req, motions, states, _, _ = drive(nav, Pose(0, 0, 0), [LEFT, RIGHT, LEFT, CENTRE], rear_views=[CENTRE])
    assert isinstance(req, Failed) and "way back is blocked" in req.reason
    assert states[-1] is S.FAULT


def test_goal_beside_a_rock():
    # the rock shows on the right when the rover is 0.5 m short of the goal: it turns left, moves the
    # nominal translation along the cleared heading (CORRECTION Fig. 6), which leaves the goal more than
    # 1 rad to its right within the medium distance: step 7 turns it to face the goal (step 3), and it arrives
    nav = Rocky3Navigator(goal=(1.25, 0.0))
    req, motions, states, _, pose = drive(nav, Pose(0, 0, 0), [CLEAR, CLEAR, CLEAR, RIGHT])
    assert isinstance(req, Arrived)
    ms = [m for m, _ in motions]
    assert ms[:5] == [Straight(0.25), Straight(0.25), Straight(0.25), Turn(0.5), Straight(0.25)]
    assert isinstance(ms[5], Turn) and ms[5].angle < -1.0
    assert math.hypot(pose.x - 1.25, pose.y) <= 0.25


def test_orbit_prevention_turns_to_face_goal():
    # goal 1.2 m to the left; after three centre obstacles the heading error is large and the
    # distance medium: Fig. 6 step 7 goes back to step 3 (turn to face the goal) - the literal rule,
    # with the two corrections that follow a search switched off
    nav = Rocky3Navigator(goal=(0.0, 1.2), params=NavigationParameters(
        arc_radius_small=2.0, advance_after_search=False))
    req, motions, states, _, _ = drive(nav, Pose(0, 0, math.pi / 2), [CENTRE, CENTRE, CENTRE])
    assert isinstance(req, Arrived)
    i = states.index(S.LOOP_TO_GOAL)
    assert states[i + 1] is S.TURN_TO_GOAL
    assert "face the goal" in nav.events[i + 1].reason
    assert isinstance(motions[3][0], Turn) and motions[3][0].angle > 1.0


def test_without_orbit_prevention_it_orbits_and_gives_up():
    # the same case with the medium distance shrunk to 0.3 m: a 2 m arc circles the goal (which
    # lies inside it) for ever; the give-up bound (10 pi turned without progress) ends it with a fault
    params = NavigationParameters(arc_radius_small=2.0, position_error_medium=0.3)
    nav = Rocky3Navigator(goal=(0.0, 1.2), params=params)
    req, motions, states, _, _ = drive(nav, Pose(0, 0, math.pi / 2), [CENTRE, CENTRE, CENTRE])
    assert isinstance(req, Failed) and "without progress" in req.reason
    arcs = [m for m, _ in motions if isinstance(m, Arc)]
    assert arcs and all(a.radius == 2.0 for a in arcs)
    # the three 0.5 rad turns plus arcs of 0.25 / 2 = 0.125 rad pass 10 pi (31.42 rad) at the
    # ceil((10 pi - 1.5) / 0.125) = 240th arc (the goal distance never improves by 0.1 m on the orbit; the
    # straight move along the cleared heading turns nothing)
    assert params.max_turn_without_progress == pytest.approx(10 * math.pi)
    assert len(arcs) == 240


def test_endless_obstacles_give_up():
    nav = Rocky3Navigator(goal=(3.0, 0.0))
    req, motions, _, _, _ = drive(nav, Pose(0, 0, 0), [], default=CENTRE)
    assert isinstance(req, Failed)
    # 0.5 rad per turn: the bound of 10 pi (31.42 rad) is passed at the 63rd turn (31.5 rad)
    assert len(motions) == 63


def test_unknown_counts_as_blocked():
    unseen = ObstacleClassification(FREE, RegionReport(0.0, 0.9), FREE, reason="low texture")
    nav = Rocky3Navigator(goal=(3.0, 0.0))
    _, motions, _, _, _ = drive(nav, Pose(0, 0, 0), [unseen])
    assert motions[0][0] == Turn(-0.5)


def test_stopped_motion_backs_off_turns_away_and_gives_up():
    nav = Rocky3Navigator(goal=(3.0, 0.0))
    req = nav.start()
    req = nav.feed(Localized(Pose(0, 0, 0)))
    assert isinstance(req, DetectObstacles)
    req = nav.feed(Classified(CLEAR))
    assert req == Move(Straight(0.25))
    # stopped (e.g. a rock beside the vehicle): look back, back off, turn away, look again
    req = nav.feed(Moved(Pose(0.1, 0, 0), completed=False, reason="chassis hit rock 3"))
    assert nav.state is S.RECOVER and req == DetectObstacles(CameraEnd.REAR)
    req = nav.feed(Classified(CLEAR))
    assert req == Move(Straight(-0.25), CameraEnd.REAR)
    req = nav.feed(Moved(Pose(-0.15, 0, 0)))
    assert req == Move(Turn(-0.5))  # straight move: away = the search direction (right)
    req = nav.feed(Moved(Pose(-0.15, 0, -0.5)))
    assert req == DetectObstacles(CameraEnd.FRONT)
    # clear after the turn away: the nominal translation along it (CORRECTION Fig. 6), then a left arc
    req = nav.feed(Classified(CLEAR))
    assert req == Move(Straight(0.25))
    req = nav.feed(Moved(Pose(0.07, -0.12, -0.5)))
    req = nav.feed(Classified(CLEAR))
    assert isinstance(req, Move) and isinstance(req.motion, Arc) and req.motion.radius > 0
    # a stopped left arc turns away to the right after backing off; the rear blocked: no back-off
    req = nav.feed(Moved(Pose(-0.1, 0, -0.45), completed=False, reason="collision"))
    req = nav.feed(Classified(CENTRE))  # rear view
    assert req == Move(Turn(-0.5))
    # the fourth stop without progress gives up
    for _ in range(2):
        req = nav.feed(Moved(Pose(-0.1, 0, -0.45), completed=False, reason="collision"))
        while not isinstance(req, (Move, Failed)):
            req = nav.feed(Classified(CLEAR))
    assert isinstance(req, Failed) and "4 motions stopped" in req.reason


def test_parameters_are_overridable_by_name():
    p = NavigationParameters().with_overrides({"nominal_translation": 0.5})
    assert p.nominal_translation == 0.5 and p.nominal_rotation == 0.5
    with pytest.raises(UserError) as e:
        NavigationParameters().with_overrides({"nominal_translaton": 0.5})
    assert "nominal_translation" in (e.value.hint or "")
    with pytest.raises(UserError):
        NavigationParameters(position_error_small=2.0)


def test_events_go_to_handlers():
    seen = []
    nav = Rocky3Navigator(goal=(0.5, 0.0), handlers=[seen.append])
    drive(nav, Pose(0, 0, 0), [])
    assert seen == nav.events and seen[-1].target is S.ARRIVED
    assert all(e.machine == "navigation" for e in seen)
