"""The corrections of Fig. 6 (rocky7/rover/navigation.py, ``# CORRECTION Fig. 6``), each reproduced on the
terrain and seed where the literal rule failed, and shown gone with the correction.

Every case runs with ORACLE perception (ground-truth hazards), so what fails is the navigation itself.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from nav_util import scripted
from rocky7.harness.run import run_mission
from rocky7.harness.summary import RunSpec
from rocky7.rover.navigation import (
    Arrived, Classified, DetectObstacles, Failed, Localized, Moved, NavigationParameters, Rocky3Navigator,
)
from rocky7.world.readings import ObstacleClassification, RegionReport
from rocky7.hardware.vehicle import Arc, Pose, Straight, Turn, wrap_angle

FREE, ROCK = RegionReport(0.0, 0.0), RegionReport(1.0, 0.0)
CLEAR = ObstacleClassification(FREE, FREE, FREE)
LEFT = ObstacleClassification(ROCK, FREE, FREE)
RIGHT = ObstacleClassification(FREE, FREE, ROCK)
CENTRE = ObstacleClassification(FREE, ROCK, FREE)

ROOT = Path(__file__).resolve().parents[1]
LITERAL = dict(keep_search_direction=False, search_toward_goal=False, advance_after_search=False)
BOUND_6PI = 6.0 * math.pi  # [rad] the give-up bound until session 10 (now 10 pi), when some of the literal
# failures below were recorded: with the longer search the literal rules too get there on some of these seeds


def _run(tmp_path: Path, mission: Path, name: str, seed: int | None = None, **nav) -> tuple:
    out = tmp_path / name
    s = run_mission(RunSpec(str(mission), seed=seed, perception="oracle"), out,
                    nav_params=NavigationParameters(**nav) if nav else None)
    ev = [json.loads(line) for line in (out / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    return s, ev


def _bench_case(tmp_path: Path, terrain: str, seed: int):
    """bench/bench_nav.py's goal on this terrain and seed, and its one-goto mission file."""
    import sys

    sys.path.insert(0, str(ROOT / "bench"))
    import bench_nav

    case = bench_nav.make_case(terrain, seed)
    assert case is not None
    m = tmp_path / "nav.r7"
    m.write_text(bench_nav.mission_text(case), encoding="utf-8")
    return case, m


def _views(ev: list[dict]) -> list[str]:
    return [e["detail"] for e in ev if e["machine"] == "navigation" and e.get("from") == "obstacle-detect"]


def _turns(ev: list[dict]) -> list[str]:
    return [e["detail"] for e in ev if e["machine"] == "navigation" and e.get("from") == "turn-in-place"]


def _scripted(nav: Rocky3Navigator, pose: Pose, view, limit: int = 400, refuse=None):
    """Drive the navigator with exact kinematics (``nav_util.scripted``); ``refuse`` (optional), a hazard check:
    ``refuse(pose, motion)`` True -> the motion is not made.  Returns the final request, the turns made, the final
    pose and the number of refusals."""
    check = None if refuse is None else (lambda p, move: "refused: hazard" if refuse(p, move.motion) else None)
    req, turns, pose, refusals, _ = scripted(nav, pose, lambda p, _req: view(p), limit, check)
    return req, turns, pose, refusals


def test_dig_seed0_oscillation_between_two_rocks():
    """missions/dig.r7 on mars_nominal seed 0 (issue 13's log): standing 2 m from the start, "right blocked
    -> turn nominal rotation left -> centre blocked -> turn nominal rotation right -> right blocked ..." until
    the 4 pi bound.  The views of that log, where the rover stood, depend only on the heading: facing h0 a
    rock on the right, facing h0 + 0.5 rad another in the centre, beyond that clear (and clear once the
    rover has moved 30 cm away).  Read literally, Fig. 6 turns right on
    the centre obstacle and oscillates; keeping the search's direction it turns on left and gets away."""
    h0 = math.atan2(2.0, 1.0)  # dig.r7: from (7.5, 2.5) to the patch (8.5, 4.5)

    def view(p: Pose):
        if math.hypot(p.x - 7.5, p.y - 2.5) > 0.3:
            return CLEAR
        d = float(wrap_angle(p.heading - h0))
        if abs(d) < 0.25:
            return RIGHT
        if abs(d - 0.5) < 0.25:
            return CENTRE
        return CLEAR

    start = Pose(7.5, 2.5, h0)
    lit, turns, _, _ = _scripted(Rocky3Navigator(goal=(12.0, 11.5), params=NavigationParameters(**LITERAL)), start, view)
    assert isinstance(lit, Failed) and "without progress" in lit.reason
    assert turns[:6] == [0.5, -0.5, 0.5, -0.5, 0.5, -0.5]  # the oscillation
    fixed, turns2, pose, _ = _scripted(Rocky3Navigator(goal=(12.0, 11.5)), start, view)
    assert turns2[:2] == [0.5, 0.5]  # right blocked: left; centre blocked: left again (the search's way)
    assert not isinstance(fixed, Failed)


def test_face_the_goal_cycle_after_a_search():
    """missions/dig.r7 on mars_nominal seed 3 (oracle perception, before the corrections): 1 m from the goal
    with a rock between, the log cycles "search -> clear -> large error within the medium distance: face the
    goal -> the rock again -> search ..." without ever moving, until the bound.  Here the rock is a disc of
    0.2 m radius half-way to the goal; a view is blocked when the 0.8 m ahead of the vehicle centre, 0.5 m wide,
    meets it.  With the corrections the rover moves on along the cleared heading, arcs round, and arrives."""
    rock, radius = (0.5, 0.0), 0.2
    goal = (1.05, 0.0)

    def view(p: Pose):
        dx, dy = rock[0] - p.x, rock[1] - p.y
        u = math.cos(p.heading) * dx + math.sin(p.heading) * dy
        v = -math.sin(p.heading) * dx + math.cos(p.heading) * dy
        if -0.3 < u < 0.8 + radius and abs(v) < 0.245 + radius:
            return CENTRE
        if 0.3 < u < 0.8 + radius and 0.245 < v < 1.0:
            return LEFT
        if 0.3 < u < 0.8 + radius and -1.0 < v < -0.245:
            return RIGHT
        return CLEAR

    lit, turns, _, _ = _scripted(Rocky3Navigator(goal=goal, params=NavigationParameters(**LITERAL)), Pose(0, 0, 0), view)
    assert isinstance(lit, Failed) and "without progress" in lit.reason
    fixed, _, pose, _ = _scripted(Rocky3Navigator(goal=goal), Pose(0, 0, 0), view)
    assert isinstance(fixed, Arrived) and math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.25


def test_dig_seed3_no_face_the_goal_cycle(tmp_path):
    """missions/dig.r7 on mars_nominal seed 3: the literal rules cycle "clear -> large error within the medium
    distance: face the goal -> the rock again -> search -> clear -> face the goal ..." without moving.  The
    patch itself lies on a 28 cm rock (rock 6, 48 cm across, 6 cm from the designated point), so no
    navigation reaches it within 40 cm: with the corrections the rover moves on along every cleared
    heading (no turn back to face the goal right after a search) and ends with nav.no_path."""
    m = ROOT / "missions" / "dig.r7"
    # (the literal run without the retrace from a box too, a later correction: with it, the literal rules also
    # drive on after 12 refusals, and the distances below no longer tell the cycle from the corrections)
    lit, ev = _run(tmp_path, m, "literal", seed=3, retrace_when_boxed=False, **LITERAL)
    assert lit.status == "failed" and "without progress" in lit.failure_reason
    states = [(e.get("from"), e.get("to")) for e in ev if e["machine"] == "navigation" and e.get("to")]
    faced_after_search = sum(1 for a, b in zip(states, states[1:])
                             if a == ("turn-in-place", "loop-to-goal") and b == ("loop-to-goal", "turn-to-goal"))
    assert faced_after_search >= 5  # the cycle
    fixed, ev2 = _run(tmp_path, m, "fixed", seed=3)
    assert fixed.status == "failed" and fixed.collisions == 0
    assert any("moved along the heading the search found clear" in d for d in _turns(ev2))
    assert fixed.distance_m > 1.5 * lit.distance_m  # it went round instead of turning on the spot
    # the harness judges the plan infeasible on this seed (the patch under a rock); the rover's own fault:
    assert fixed.failure_category == "plan.infeasible"
    assert fixed.extra.get("rover_failure_category") == "nav.no_path"


def test_batch_short_arrival_beside_a_rock(tmp_path):
    """tests/data/missions/batch_short.r7 (one goto of 1 m within 30 cm) on mars_nominal seed 0 and vl2 seed 2:
    a rock taller than 16 cm stands 32 cm (rock 16) and 35 cm (rock 2) from the goal's edge, so every view near
    the goal is blocked.  Read literally, step 3's position test is made only on a clear view: a search move
    ends within the tolerance, nobody looks, and the rover searches round its goal until the 6 pi bound.  With
    the test after every motion it arrives, without touching anything."""
    m = ROOT / "tests" / "data" / "missions" / "batch_short.r7"
    goal = (7.5, 3.5)
    for terrain, seed in (("mars_nominal", 0), ("vl2", 2)):
        spec = RunSpec(str(m), terrain=terrain, seed=seed, perception="oracle")
        # (the later corrections 11, 13 and 14 and the final approach can each get the rover there too: they are
        # switched off as well)
        lit = run_mission(spec, None, nav_params=NavigationParameters(
            position_test_every_look=False, stop_at_goal=False, turn_bound_counts_made_turns=False,
            judge_up_to_goal=False, final_approach=False, max_turn_without_progress=BOUND_6PI))
        assert lit.status == "failed" and "without progress" in lit.failure_reason, (terrain, seed)
        # with every correction (the final approach drives to a stance from the first blocked view near the goal)
        full = run_mission(spec, None)
        assert full.status == "success" and full.collisions == 0, (terrain, seed, full.failure_reason)
        # this correction's own way there: the final approach (a later correction) switched off
        out = tmp_path / f"{terrain}-{seed}"
        fixed = run_mission(spec, out, nav_params=NavigationParameters(final_approach=False))
        assert fixed.status == "success" and fixed.collisions == 0, (terrain, seed, fixed.failure_reason)
        ev = [json.loads(line) for line in (out / "events.jsonl").read_text(encoding="utf-8").splitlines()]
        # the arrival came after a blocked view (the corrected test), not from a clear one
        nav = [e for e in ev if e["machine"] == "navigation" and e.get("to")]
        arrive = next(i for i, e in enumerate(nav) if e["to"] == "arrived")
        assert nav[arrive - 1]["from"] in ("turn-in-place", "thread-the-needle") and nav[arrive - 1]["to"] == "turn-to-goal"
        last_view = [e["detail"] for e in nav[:arrive] if e["from"] == "obstacle-detect"][-1]
        assert "blocked" in last_view
        # the true vehicle stands within the tolerance of the goal (plus the estimate's few centimetres)
        end = (out / "trajectory.csv").read_text(encoding="utf-8").splitlines()[-1].split(",")
        assert math.hypot(float(end[2]) - goal[0], float(end[3]) - goal[1]) <= 0.30 + 0.05


def test_no_turn_back_toward_a_refused_turn():
    """bench/bench_nav.py, vl2 seed 110 (oracle, 8 cm check margin, before the needle correction): at the site's
    south edge (9.98, 0.58), heading -24 deg, the view has the right blocked (the edge: unknown) and the left turn
    is refused (a rock beside the left side, at (10.28, 0.91)); the refused turn is made right instead (-52 deg),
    where the right is blocked again, so step 5 turns left, back to -24 deg: the log alternates between the two
    headings until 12 refusals.  Scripted from that log: the views blocked on the right within 10 cm of the spot,
    clear beyond; a left turn refused at the spot facing -24 deg.  With the correction the rover backs off
    before turning back that way and drives on to the goal (14.1, 4.3)."""
    spot, h0 = (9.98, 0.58), math.radians(-24.0)

    def at_spot(p: Pose) -> bool:
        return math.hypot(p.x - spot[0], p.y - spot[1]) < 0.10

    def view(p: Pose):
        return RIGHT if at_spot(p) else CLEAR

    def refuse(p: Pose, motion) -> bool:
        return (isinstance(motion, Turn) and motion.angle > 0 and at_spot(p)
                and abs(float(wrap_angle(p.heading - h0))) < 0.1)

    goal = (14.1, 4.3)
    start = Pose(spot[0], spot[1], h0)
    lit = NavigationParameters(no_turn_back_to_refusal=False, search_toward_goal=False)
    req, _, _, refusals = _scripted(Rocky3Navigator(goal=goal, params=lit), start, view, 600, refuse)
    assert isinstance(req, Failed) and "12 motions refused without progress" in req.reason and refusals == 12
    fixed = NavigationParameters(search_toward_goal=False)
    req, _, pose, refusals = _scripted(Rocky3Navigator(goal=goal, params=fixed), start, view, 600, refuse)
    assert isinstance(req, Arrived) and math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.25
    assert refusals == 1


def test_thread_between_obstacles_left_and_right_vl2_seed113(tmp_path):
    """bench/bench_nav.py, vl2 seed 113 (oracle): the goal 5.0 m away along the grid's path, through a field of
    rocks whose gaps (about 1 m) are narrower than the side regions' reach: views "left blocked, centre clear,
    right blocked" in every gap.  Read literally (step 5 turns away as from a centre obstacle) the rover turns
    round every gap and gives up (nav.no_path, 6 pi without progress); threading the needle on such a view it
    arrives, with a path no longer than 1.3 times the grid's, and touches nothing."""
    case, m = _bench_case(tmp_path, "vl2", 113)
    assert case.goal == (3.53, 4.98)
    lit, _ = _run(tmp_path, m, "literal", thread_between_both_sides=False)
    assert lit.status == "failed" and lit.failure_category == "nav.no_path" and "without progress" in lit.failure_reason
    fixed, ev = _run(tmp_path, m, "fixed")
    assert fixed.status == "success" and fixed.collisions == 0
    assert any("thread the needle" in e["detail"] for e in ev if e["machine"] == "navigation")
    assert fixed.distance_m <= 1.3 * case.grid_path


def test_refused_turns_do_not_count_toward_the_give_up_bound_vl2_seed227(tmp_path):
    """bench/bench_nav.py, vl2 seed 227 (oracle): 1.3 m from the goal (2.62, 7.98) with a rock cluster between,
    step 7's "large orientation error within the medium distance: face the goal" asks for turns of 71-119 deg
    that the hazard check refuses (a rock beside the vehicle, at (2.98, 7.25)).  Counted toward the 6 pi bound,
    those turns that were never made (8.8 rad in that log) spent the bound while the vehicle turned 11 rad, and
    the rover gave up (nav.no_path, "turned 19.99 rad without progress").  Counting only the turns made, it
    goes round the cluster and arrives, touching nothing."""
    case, m = _bench_case(tmp_path, "vl2", 227)
    assert case.goal == (2.62, 7.98)
    lit, ev = _run(tmp_path, m, "literal", turn_bound_counts_made_turns=False, max_turn_without_progress=BOUND_6PI)
    assert lit.status == "failed" and lit.failure_category == "nav.no_path" and "without progress" in lit.failure_reason
    refused = [e for e in ev if e["machine"] == "navigation" and e.get("from") == "turn-to-goal"
               and e["detail"].startswith("refused: the turn")]
    assert len(refused) >= 3  # the face-the-goal turns refused beside the rock
    fixed, _ = _run(tmp_path, m, "fixed")
    assert fixed.status == "success" and fixed.collisions == 0
    end = (tmp_path / "fixed" / "trajectory.csv").read_text(encoding="utf-8").splitlines()[-1].split(",")
    assert math.hypot(float(end[2]) - case.goal[0], float(end[3]) - case.goal[1]) <= 0.25 + 0.10


def test_a_refused_translation_keeps_the_refused_turn():
    """bench/bench_nav.py, vl2 seed 326 (stereo): beside a rock it had touched, at (5.20, 9.11), the rover
    alternated between two headings a nominal rotation apart until 12 refusals: at each the straight ahead was
    refused (the contact points) and the turn on the outer side too (right at 56 deg, left at 84 deg), so each
    refused turn was made the other way, back to the other heading; the refused straight in between made the
    navigator forget the refused turn, so "the other way too" never came.  Scripted from that log: at the spot,
    views clear, every forward motion refused, the right turn refused facing h0 and the left one facing h0 plus
    the nominal rotation; the goal 4 m ahead.  Keeping the refused turn over the refused straight, the second
    refused turn is "both ways refused": the rover backs off, goes round and arrives."""
    h0, h1 = 0.0, NavigationParameters().nominal_rotation

    def near(h: float, a: float) -> bool:
        return abs(float(wrap_angle(h - a))) < 0.1

    def refuse(p: Pose, motion) -> bool:
        if math.hypot(p.x, p.y) >= 0.10:  # the spot (a turn about the nominal axis moves the centre 8 cm)
            return False
        if isinstance(motion, Turn):
            return (motion.angle < 0 and near(p.heading, h0)) or (motion.angle > 0 and near(p.heading, h1))
        return motion.distance > 0

    goal = (4.0, 0.0)
    lit = NavigationParameters(keep_refused_turn=False)
    req, turns, _, refusals = _scripted(Rocky3Navigator(goal=goal, params=lit), Pose(0, 0, h0), lambda p: CLEAR,
                                        600, refuse)
    assert isinstance(req, Failed) and "12 motions refused without progress" in req.reason and refusals == 12
    assert turns == pytest.approx([h1, -h1, h1, -h1, h1])  # the two headings, never a back-off
    req, _, pose, refusals = _scripted(Rocky3Navigator(goal=goal), Pose(0, 0, h0), lambda p: CLEAR, 600, refuse)
    assert isinstance(req, Arrived) and math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.25
    assert refusals == 4  # the straight and the right turn at h0, the straight and the left turn at h1


def test_where_both_turns_were_refused_is_not_driven_back_into_vl2_seed303(tmp_path):
    """bench/bench_nav.py, vl2 seed 303 (oracle): walked round the rocks east of the lander to the site's south
    edge, the rover enters a pocket between three rocks (about (9.15, 0.83), heading -48 deg) where both turns are
    refused.  It backs off and makes the search's turn, but the search, turning on round the rocks beside it,
    comes back to the heading it backed out along, finds that view clear and moves the nominal translation
    straight back into the pocket: the log repeats "both turns refused -> back off -> ... -> moved along the
    heading the search found clear" until 12 refusals (nav.no_path).  Remembering the way in as a dead end
    (its mouth where the back-off ends), the search turns on past it and the rover gets out and arrives,
    touching nothing."""
    case, m = _bench_case(tmp_path, "vl2", 303)
    assert case.goal == (11.78, 5.53)
    # (the literal run without the retrace from a box, a later correction that gets out of that pocket too:
    # tests/test_retrace.py)
    lit, ev = _run(tmp_path, m, "literal", remember_turn_trap=False, retrace_when_boxed=False)
    assert lit.status == "failed" and lit.failure_category == "nav.no_path"
    assert "12 motions refused without progress" in lit.failure_reason
    both = [e for e in ev if e["machine"] == "navigation" and e["detail"].endswith("; the other way too")]
    assert len(both) >= 2  # the pocket entered again after backing out of it
    fixed, ev = _run(tmp_path, m, "fixed")
    assert fixed.status == "success" and fixed.collisions == 0
    assert any(e["detail"] == "remembered dead-end alley ahead" for e in ev if e["machine"] == "navigation")
    end = (tmp_path / "fixed" / "trajectory.csv").read_text(encoding="utf-8").splitlines()[-1].split(",")
    assert math.hypot(float(end[6]) - case.goal[0], float(end[7]) - case.goal[1]) <= 0.25  # the estimate: arrived
    # the true vehicle: within the tolerance plus the dead reckoning's drift over a 15 m drive (about 1 %)
    assert math.hypot(float(end[2]) - case.goal[0], float(end[3]) - case.goal[1]) <= 0.25 + 0.20


def test_goal_half_a_metre_inside_two_edges_of_a_level_site(tmp_path):
    """The edge-of-site bug: a level 4 x 4 m site without rocks, start (2, 1) heading 0, `goto (3.5 m, 3.5 m)
    within 10 cm`, oracle.  The goal lies 0.5 m inside the east and north edges; the side regions reach 0.87 m
    either side (0.5 m x tan 60 deg) and 0.74 m ahead of the vehicle centre, so within about 0.8 m of the goal
    the views run beyond the site (unknown, so blocked).  Read literally, the rover searches (step 5) 0.34 m
    from the goal, threads the "needle" (step 6) with 25 cm moves - passing 11 cm from the goal, 1 cm beyond the
    tolerance, and on to 18 cm beyond it - finds the site's edge ahead (a dead end), backs out and turns round
    its goal until the give-up bound.  With the corrections (the straight that would pass the goal stops beside it,
    step 6 tests the position, the regions are judged only up to the goal) it arrives."""
    from run_util import level_site_toml, write_mission

    terrain = tmp_path / "level4.toml"
    terrain.write_text(level_site_toml("level4", "level 4 x 4 m, no rocks", []), encoding="utf-8")
    m = write_mission(tmp_path, "goto (3.5 m, 3.5 m) within 10 cm", start="(2 m, 1 m) heading 0 deg",
                      lander="(2 m, 2 m)")
    spec = RunSpec(str(m), terrain=str(terrain), perception="oracle")
    # (the final approach and correction 18, later corrections, switched off in the runs of the literal rules: they
    # get the rover there too - the second run's search, beside the dead end at the site's edge, is correction 18's case)
    lit = run_mission(spec, None, nav_params=NavigationParameters(stop_at_goal=False, position_test_every_look=False,
                                                                  judge_up_to_goal=False, final_approach=False,
                                                                  no_turn_back_into_dead_end=False))
    assert lit.status == "failed" and lit.failure_category == "nav.no_path" and "without progress" in lit.failure_reason
    lit2 = run_mission(spec, None, nav_params=NavigationParameters(stop_at_goal=False, judge_up_to_goal=False,
                                                                   final_approach=False, no_turn_back_into_dead_end=False))
    assert lit2.status == "failed" and lit2.failure_category == "nav.no_path"
    # each of the two remaining corrections alone gets the rover there: the straight stopped beside the goal
    # (with step 6's position test), or the regions judged only up to the goal (the site's edge beyond it unseen)
    for alone in (dict(judge_up_to_goal=False), dict(stop_at_goal=False)):
        one = run_mission(spec, None, nav_params=NavigationParameters(final_approach=False, **alone))
        assert one.status == "success" and one.collisions == 0, (alone, one.failure_reason)
    full = run_mission(spec, None)
    assert full.status == "success" and full.collisions == 0, full.failure_reason
    out = tmp_path / "fixed"
    fixed = run_mission(spec, out, nav_params=NavigationParameters(final_approach=False))
    assert fixed.status == "success" and fixed.collisions == 0, fixed.failure_reason
    ev = [json.loads(line) for line in (out / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    nav = [e for e in ev if e["machine"] == "navigation" and e.get("to")]
    arrive = next(i for i, e in enumerate(nav) if e["to"] == "arrived")
    # the arrival found by the position test after a blocked view (step 5 or step 6), not on a clear one
    assert nav[arrive - 1]["from"] in ("turn-in-place", "thread-the-needle")
    end = (out / "trajectory.csv").read_text(encoding="utf-8").splitlines()[-1].split(",")
    est = math.hypot(float(end[6]) - 3.5, float(end[7]) - 3.5)
    assert est <= 0.10  # the navigator's own test, on the estimate
    true = math.hypot(float(end[2]) - 3.5, float(end[3]) - 3.5)
    assert true <= 0.10 + fixed.final_localization_error_m + 0.005


def test_a_straight_that_passes_the_goal_stops_beside_it():
    """``stop_at_goal``, hand-worked: at (0, 0) heading 0 with the goal at (0.14, 0.02) (bearing 0.142 rad: a
    small orientation error, so step 7 moves straight) and a 10 cm tolerance, the line of the straight passes
    2 cm from the goal 14 cm ahead: the straight is 0.14 m, not the nominal 0.25 m (which ends
    hypot(0.11, 0.02) = 11.2 cm from the goal, outside the tolerance).  With a 1 cm tolerance (the line
    passes outside it) and with the goal 30 cm ahead the straight stays nominal."""
    from rocky7.hardware.vehicle import Straight

    def first_straight(goal, tol=0.10, **kw):
        nav = Rocky3Navigator(goal=goal, params=NavigationParameters(position_error_small=tol, **kw))
        nav.start()
        req = nav.feed(Localized(Pose(0.0, 0.0, 0.0)))
        assert isinstance(req.motion, Turn)  # step 3 turns to face the goal ...
        req = nav.feed(Moved(Pose(0.0, 0.0, 0.0)))  # ... scripted to leave the heading at 0
        req = nav.feed(Classified(CLEAR))
        assert isinstance(req.motion, Straight)
        return req.motion.distance

    assert first_straight((0.14, 0.02)) == pytest.approx(0.14)
    assert first_straight((0.14, 0.02), stop_at_goal=False) == pytest.approx(0.25)
    assert first_straight((0.14, 0.02), tol=0.01) == pytest.approx(0.25)
    assert first_straight((0.30, 0.04)) == pytest.approx(0.25)


def test_regions_judged_only_up_to_the_goal_hand_worked():
    """``judge_up_to_goal``: the regions cut at a depth beyond the vehicle's end, in the ORACLE and in the stereo
    pipeline's classification.  A 30 cm wall (a block 4 m wide) across the whole view from 35 cm beyond the vehicle's front end
    (x >= 0.305 + 0.35 m, the vehicle, 61 cm long, at the origin facing +x): Fig. 6's 50 cm regions see it in all three; cut at
    30 cm none does; cut at 10 cm the side regions (which begin where the 120 deg wedge passes the vehicle's half
    width, 0.245 / tan 60 deg = 14 cm beyond the end) are empty, so not in the way: clear."""
    import numpy as np

    from rocky7.rover.vision.classify import FRONT, classify_within, region_masks
    from rocky7.rover.vision.elevation import Grid
    from rocky7.rover.vision.hazards import HazardMap
    from rocky7.world.oracle import OraclePerception

    from rocky7.constants import VEHICLE_LENGTH

    wall = VEHICLE_LENGTH / 2.0 + 0.35
    from rocky7.obstacles import Obstacle

    block = Obstacle(np.array([[wall, -2.0], [wall + 1.0, -2.0], [wall + 1.0, 2.0], [wall, 2.0]]), 0.30, 1)
    o = OraclePerception(lambda x, y: np.zeros(np.shape(x)), obstacles=[block])
    full = o.classify(0.0, 0.0, 0.0)
    assert (full.left.obstacle, full.centre.obstacle, full.right.obstacle) == (1.0, 1.0, 1.0)
    cut = o.classify(0.0, 0.0, 0.0, depth=0.30)
    assert (cut.left.obstacle, cut.centre.obstacle, cut.right.obstacle) == (0.0, 0.0, 0.0)
    assert (cut.left.unknown, cut.centre.unknown, cut.right.unknown) == (0.0, 0.0, 0.0)
    near = o.classify(0.0, 0.0, 0.0, depth=0.10)
    assert near.left == near.right == RegionReport(0.0, 0.0) and near.centre.obstacle == 0.0

    # the stereo pipeline's classification on its grid: every cell known, hazards from the same wall
    g = Grid()
    x, _ = g.centres()
    hz = HazardMap(step=x >= FRONT + 0.35, high_centre=np.zeros(x.shape, bool), known=np.ones(x.shape, bool))
    regions = region_masks(g, np.abs(g.centres()[1]) <= np.maximum(x - FRONT, 0.0) * math.tan(math.radians(60)))
    full = classify_within(hz, regions, g, None)
    assert full.centre.obstacle == 1.0 and full.left.obstacle > 0.0 and full.right.obstacle > 0.0
    cut = classify_within(hz, regions, g, 0.30)
    assert (cut.left.obstacle, cut.centre.obstacle, cut.right.obstacle) == (0.0, 0.0, 0.0)
    near = classify_within(hz, regions, g, 0.10)
    assert near.left == near.right == RegionReport(0.0, 0.0) and near.centre == RegionReport(0.0, 0.0)


def test_navigator_cuts_the_view_near_its_goal():
    """The depth the navigator asks for: the goal's distance less the tolerance, at least ``min_view_depth`` (the
    nominal 0.25 m straight plus the motion check's 8 cm margin: 0.33 m), None (Fig. 6's 50 cm) from 0.5 m +
    the tolerance on: facing a goal 0.60 m away (25 cm tolerance) the look is judged to 0.35 m; 0.40 m away, to
    0.33 m; 0.80 m away, in full."""
    for dist, want in ((0.60, 0.35), (0.40, 0.33), (0.80, None)):
        nav = Rocky3Navigator(goal=(dist, 0.0))
        nav.start()
        req = nav.feed(Localized(Pose(0.0, 0.0, 0.0)))
        assert isinstance(req, DetectObstacles)
        assert req.depth == (pytest.approx(want) if want is not None else None)
        off = Rocky3Navigator(goal=(dist, 0.0), params=NavigationParameters(judge_up_to_goal=False))
        off.start()
        assert off.feed(Localized(Pose(0.0, 0.0, 0.0))).depth is None



@pytest.mark.slow
def test_a_side_obstacle_after_a_dead_end_turn_does_not_turn_back_into_it_vl2_seed427(tmp_path):
    """bench/bench_nav.py, vl2 seed 427 (oracle): the rover, searching round rocks east of the start, walks south
    into a pocket between rocks and the site's south edge (about (7.97, 0.75) m), threads it, finds it a dead end
    and backs out.  Then, read literally, three headings alternate for ever: the view toward the pocket is a
    remembered dead end (turn the search's way), the next shows an obstacle on the side turned toward (turn away:
    back toward the dead end), the next is the dead end again - the log repeats "remembered dead-end alley ahead"
    between "turned nominal rotation left/right" until the give-up bound, 6 m driven.  Turning on the way it turned
    from the dead end, the search comes round to open ground and the rover arrives, touching nothing."""
    case, m = _bench_case(tmp_path, "vl2", 427)
    assert case.goal == (14.08, 4.83)
    lit, ev = _run(tmp_path, m, "literal", no_turn_back_into_dead_end=False)
    assert lit.status == "failed" and lit.failure_category == "nav.no_path"
    assert "rad without progress" in lit.failure_reason
    assert sum(e["detail"] == "remembered dead-end alley ahead" for e in ev if e["machine"] == "navigation") >= 5
    fixed, ev = _run(tmp_path, m, "fixed")
    assert fixed.status == "success" and fixed.collisions == 0
    assert any(e["detail"].endswith("away from the dead end behind") for e in ev if e["machine"] == "navigation")
    end = (tmp_path / "fixed" / "trajectory.csv").read_text(encoding="utf-8").splitlines()[-1].split(",")
    assert math.hypot(float(end[6]) - case.goal[0], float(end[7]) - case.goal[1]) <= 0.25  # the estimate: arrived
    # the true vehicle: within the tolerance plus the dead reckoning's drift over the drive (17.6 m here, about
    # twice the grid's path: the pocket and back; 2 % of the distance, the odometry's and gyro's drift over it)
    assert math.hypot(float(end[2]) - case.goal[0], float(end[3]) - case.goal[1]) <= 0.25 + 0.02 * fixed.distance_m


@pytest.mark.slow
def test_boxed_in_behind_the_search_turns_on_the_other_way_vl2_seed500(tmp_path):
    """bench/bench_nav.py, vl2 seed 500 (oracle): at about (4.3, 7.2) m, among rocks, with a rock behind the
    left rear, the search turns left until the hazard check refuses the next left turn, turns right instead
    (correction 8's refused side: left) until the view shows an obstacle on the right and step 5 asks to turn
    away from it - back left, toward the refused turn; correction 8 backs off first, but the back-off too is
    refused (the same rock, behind).  "Look again" from the same pose repeats the same views and requests: the
    log cycles "back toward a refused turn" -> refused back-off -> three turns left -> refused -> three right ...
    until the 6 pi bound, without moving.  Boxed in on that side, the search turns on the other way, past the
    side obstacle, and the rover gets out and arrives, touching nothing."""
    case, m = _bench_case(tmp_path, "vl2", 500)
    assert case.goal == (2.12, 8.93)
    # (advance_when_boxed off too: it gets out of this box another way, ahead - session 19's correction)
    lit, ev = _run(tmp_path, m, "literal", turn_on_when_boxed=False, advance_when_boxed=False,
                   max_turn_without_progress=BOUND_6PI)
    assert lit.status == "failed" and lit.failure_category == "nav.no_path"
    assert "rad without progress" in lit.failure_reason
    nav = [e for e in ev if e["machine"] == "navigation"]
    cycles = [i for i, e in enumerate(nav) if e["detail"].endswith("back toward a refused turn")]
    assert len(cycles) >= 3
    # each back-off it asked for was refused (a hazard behind), and the rover looked again from the same pose
    assert all(nav[i + 1]["event"] == "refused" and "straight -0.250 m" in nav[i + 1]["detail"] for i in cycles)
    fixed, ev = _run(tmp_path, m, "fixed")
    assert fixed.status == "success" and fixed.collisions == 0
    assert any("boxed in, the search turns on the other way" in e["detail"] for e in ev if e["machine"] == "navigation")
    end = (tmp_path / "fixed" / "trajectory.csv").read_text(encoding="utf-8").splitlines()[-1].split(",")
    assert math.hypot(float(end[6]) - case.goal[0], float(end[7]) - case.goal[1]) <= 0.25  # the estimate: arrived
    # the true vehicle: within the tolerance plus the dead reckoning's drift (2 % of the distance driven)
    assert math.hypot(float(end[2]) - case.goal[0], float(end[3]) - case.goal[1]) <= 0.25 + 0.02 * fixed.distance_m


def test_boxed_in_behind_the_search_turns_on_the_other_way_scripted():
    """Scripted from the vl2 seed 500 log (oracle; the run itself: the slow test above), headings relative to the
    one where the view shows an obstacle on the right (0): at +0.5 and +1.0 rad the centre is blocked, at +1.5
    the right again, and the left turn from +1.5 is refused (a rock beside the left rear); a backward straight is
    refused at the spot (the same rock, behind).  Read literally the rover swings between 0 and +1.5 rad - at 0
    correction 8 asks to back off before turning back left, the back-off is refused, it looks again and turns
    left - until a give-up bound.  With the correction it turns on right from 0 (at -0.5 the centre is blocked,
    -1.0 is clear), leaves the spot and arrives at a goal 6 m away along +1.0 rad."""
    spot = (0.0, 0.0)

    def at_spot(p: Pose) -> bool:
        return math.hypot(p.x - spot[0], p.y - spot[1]) < 0.30  # a turn moves the centre (nominal axis)

    def near(p: Pose, h: float) -> bool:
        return abs(float(wrap_angle(p.heading - h))) < 0.1

    def view(p: Pose):
        if not at_spot(p):
            return CLEAR
        if near(p, 0.0) or near(p, 1.5):
            return RIGHT
        if near(p, 0.5) or near(p, 1.0) or near(p, -0.5):
            return CENTRE
        return CLEAR

    def refuse(p: Pose, motion) -> bool:
        if not at_spot(p):
            return False
        if isinstance(motion, Turn):
            return motion.angle > 0 and near(p, 1.5)
        return motion.distance < 0  # a back-off: the rock behind

    goal = (6.0 * math.cos(1.0), 6.0 * math.sin(1.0))
    start = Pose(spot[0], spot[1], 1.0)
    lit = NavigationParameters(turn_on_when_boxed=False, advance_when_boxed=False)  # (the latter gets out ahead)
    req, turns, _, refusals = _scripted(Rocky3Navigator(goal=goal, params=lit), start, view, 600, refuse)
    assert isinstance(req, Failed) and "without progress" in req.reason
    assert refusals >= 6 and len(turns) >= 12  # the same sector swept again and again
    req, turns, pose, refusals = _scripted(Rocky3Navigator(goal=goal), start, view, 600, refuse)
    assert isinstance(req, Arrived) and math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.25
    assert refusals == 2  # the left turn from +1.5 rad and one back-off, then the search turned on right


@pytest.mark.slow
def test_a_turn_away_back_over_searched_headings_threads_instead_vl2_seed614(tmp_path):
    """bench/bench_nav.py, vl2 seed 614 (oracle): at about (7.2, 4.6) m the view shows a rock on the right (centre
    clear) at 95, 122 and 150 deg, the search turns left (step 5: away), the centre is blocked from 178 round to
    -99 deg, and at -71 deg a rock on the left (centre clear): step 5 turns away, back right over the same blocked
    headings to 150 deg, where the rock on the right turns it left again.  The same views every sweep, without a
    translation, until the give-up bound.  With the correction, the turn away at -71 deg would go back over a heading
    seen blocked from here, toward the rock seen on the right from here: Fig. 7a's obstacles on both sides in turn.
    The rover threads along -71 deg instead, gets out and arrives, touching nothing."""
    case, m = _bench_case(tmp_path, "vl2", 614)
    assert case.goal == (8.53, 9.22)
    lit, ev = _run(tmp_path, m, "literal", thread_before_search_repeats=False)
    assert lit.status == "failed" and lit.failure_category == "nav.no_path"
    assert "rad without progress" in lit.failure_reason
    views = _views(ev)
    sweep = [v for v in views if v.startswith("left blocked, centre clear, right clear")]
    assert len(sweep) >= 4  # the sector's left end, reached again and again
    fixed, ev = _run(tmp_path, m, "fixed")
    assert fixed.status == "success" and fixed.collisions == 0
    assert any("goes back over headings searched from here: thread the needle" in e["detail"]
               for e in ev if e["machine"] == "navigation")
    end = (tmp_path / "fixed" / "trajectory.csv").read_text(encoding="utf-8").splitlines()[-1].split(",")
    assert math.hypot(float(end[6]) - case.goal[0], float(end[7]) - case.goal[1]) <= 0.25  # the estimate: arrived
    # the true vehicle: within the tolerance plus the dead reckoning's drift (2 % of the distance driven)
    assert math.hypot(float(end[2]) - case.goal[0], float(end[3]) - case.goal[1]) <= 0.25 + 0.02 * fixed.distance_m


def test_a_turn_away_back_over_searched_headings_threads_instead_scripted():
    """Scripted from the vl2 seed 614 log (oracle; the run itself: the slow test above), headings relative to the
    first one with a rock on the right: from about -1.0 to 1.25 rad the view shows an obstacle on the right only,
    from 3.25 to 3.75 rad one on the left only (centre clear both), every other heading at the spot the centre is
    blocked.  Read literally the search sweeps from one end of the blocked sector to the other and back, turning
    away at each end, until the give-up bound without a translation.  With the correction the rover threads along
    the sector's far end (its first turn away that would go back over a heading seen blocked from there, with the
    obstacle on the right seen from there too), leaves the spot and arrives at a goal 6 m away along -0.37 rad."""
    axis_offset = 0.165  # [m] the nominal axis behind the centre (rocky7/hardware/vehicle.py)

    def at_spot(p: Pose) -> bool:  # the nominal axis, which a turn in place does not move, at the origin
        return math.hypot(p.x - axis_offset * math.cos(p.heading), p.y - axis_offset * math.sin(p.heading)) < 0.05

    def view(p: Pose):
        if not at_spot(p):
            return CLEAR
        r = float(p.heading) % (2.0 * math.pi)
        if r < 1.25 or r >= 2.0 * math.pi - 1.0:
            return RIGHT
        if 3.25 <= r < 3.75:
            return LEFT
        return CENTRE

    h0 = -0.37
    start = Pose(axis_offset * math.cos(h0), axis_offset * math.sin(h0), h0)
    goal = (start.x + 6.0 * math.cos(h0), start.y + 6.0 * math.sin(h0))
    lit = NavigationParameters(thread_before_search_repeats=False)
    req, turns, pose, _ = _scripted(Rocky3Navigator(goal=goal, params=lit), start, view, 600)
    assert isinstance(req, Failed) and "without progress" in req.reason
    assert at_spot(pose) and len(turns) >= 30  # swept the sector back and forth, never left the spot
    assert sum(1 for a, b in zip(turns, turns[1:]) if a * b < 0) >= 4  # reversed at each end, again and again
    req, turns, pose, _ = _scripted(Rocky3Navigator(goal=goal), start, view, 600)
    assert isinstance(req, Arrived) and math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.25
    assert turns[:8] == [0.5] * 8  # one sweep left, to the sector's far end, then threading out


@pytest.mark.slow
def test_the_longer_give_up_bound_gets_out_of_a_rock_row_vl2_seed515(tmp_path):
    """bench/bench_nav.py, vl2 seed 515 (oracle, a tuning seed): the goal (10.98, 7.12) m, 6.0 m along the grid's
    path, behind rows of rocks.  With the give-up bound of 6 pi (until session 10) the rover searches along the rows
    and gives up (nav.no_path, "rad without progress"); with 10 pi it finds the way round and arrives, 22 m driven
    (bench/RESULTS-nav.md, "The give-up bound"), touching nothing."""
    case, m = _bench_case(tmp_path, "vl2", 515)
    assert case.goal == (10.98, 7.12)
    short, _ = _run(tmp_path, m, "six_pi", max_turn_without_progress=BOUND_6PI)
    assert short.status == "failed" and short.failure_category == "nav.no_path"
    assert "rad without progress" in short.failure_reason and "bound 18.85 rad" in short.failure_reason
    assert NavigationParameters().max_turn_without_progress == pytest.approx(10 * math.pi)
    full, _ = _run(tmp_path, m, "ten_pi")
    assert full.status == "success" and full.collisions == 0
    assert full.distance_m > 2 * case.grid_path  # the way round: a long search, not a corridor the rover missed


def test_boxed_in_beside_and_behind_with_the_centre_clear_moves_ahead_scripted():
    """A rock on the right (the centre clear), the search's turn away from it and the turn the other way both
    refused (hazards beside the front corners), the back-off refused (a hazard behind): read as before, the rover
    looked again, saw the same view and made the same three requests until the give-up bound.  With the correction
    it drives the nominal translation ahead, where the view is clear, and arrives at a goal 3 m ahead."""

    def at_spot(p: Pose) -> bool:
        return math.hypot(p.x, p.y) < 0.10

    def view(p: Pose):
        return RIGHT if at_spot(p) else CLEAR

    def refuse(p: Pose, motion) -> bool:
        return at_spot(p) and (isinstance(motion, Turn) or motion.distance < 0)

    goal, start = (3.0, 0.0), Pose(0.0, 0.0, 0.0)
    lit = NavigationParameters(advance_when_boxed=False)
    req, _, _, refusals = _scripted(Rocky3Navigator(goal=goal, params=lit), start, view, 600, refuse)
    assert isinstance(req, Failed) and "motions refused without progress" in req.reason
    assert refusals >= 12
    req, _, pose, refusals = _scripted(Rocky3Navigator(goal=goal), start, view, 600, refuse)
    assert isinstance(req, Arrived) and math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.25
    assert refusals == 3  # the two turns and the back-off, then ahead


@pytest.mark.slow
def test_boxed_in_beside_and_behind_moves_ahead_corner_mars_nominal_seed42(tmp_path, monkeypatch):
    """bench/unseen_missions/corner.r7 on mars_nominal seed 42, stereo (a mission written without looking at the
    terrain, session 19): going west from (13, 8) m the vehicle meets a rock beside it; from there the stereo view
    shows the right blocked and the centre clear, the hazard check refuses both turns and the back-off, and "look
    again" repeats them until "12 motions refused without progress".  With the correction the rover moves ahead
    out of the box and finishes the mission.  (The box was also of the rover's making: its hazard memory stayed
    behind when a lander fix moved the estimate.  Since session 20 the memory moves with the fix
    (``HazardMemory.reframe``) and the rover is not boxed in there; the case is run on the memory as it was, and
    on the stereo hazard map before session 23's rock rims, which move the run.)"""
    from rocky7.rover.motion_check import HazardMemory
    from run_util import stereo_without_rims

    monkeypatch.setattr(HazardMemory, "reframe", lambda self, old, new: None)
    stereo_without_rims(monkeypatch)
    m = ROOT / "bench" / "unseen_missions" / "corner.r7"
    spec = dict(terrain="mars_nominal", seed=42, perception="stereo")
    lit = run_mission(RunSpec(str(m), **spec), tmp_path / "literal", figures="record",
                      nav_params=NavigationParameters(advance_when_boxed=False))
    assert lit.status == "failed" and lit.failure_category == "nav.no_path"
    assert "12 motions refused without progress" in lit.failure_reason
    fixed = run_mission(RunSpec(str(m), **spec), tmp_path / "fixed", figures="record")
    assert fixed.status == "success"
    ev = [json.loads(line) for line in (tmp_path / "fixed" / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    assert any(e["detail"] == "moved ahead, out of the box" for e in ev if e["machine"] == "navigation")


def _stopped_arc_run(params: NavigationParameters, refuse_first_back: bool = False):
    """Scripted: facing east, the goal 4 m ahead; the first look shows the right blocked, so the search turns left
    0.5 rad and advances 25 cm, and the loop arcs back toward the goal (radius 3 m).  The second arc is stopped
    where it starts (a rock beside the vehicle).  Returns the motions asked for, in order (the made ones and the
    stopped or refused ones), and the final request."""
    from nav_util import scripted
    from rocky7.rover.motion_check import _reduced

    trail: list = []
    nav = Rocky3Navigator(goal=(4.0, 0.0), params=params, trail=lambda: trail)
    asked: list = []
    looks, arcs = [0], [0]

    def view(_p: Pose, _req):
        looks[0] += 1
        return RIGHT if looks[0] == 1 else CLEAR

    def made(_p: Pose, move) -> None:
        trail[:] = _reduced(trail, move.motion)

    def stop(_p: Pose, move) -> str | None:
        asked.append(move)
        if isinstance(move.motion, Arc) and move.motion.distance > 0:
            arcs[0] += 1
            if arcs[0] == 2:
                return "collision: chassis hit rock 1"
        return None

    def refuse(_p: Pose, move) -> str | None:
        if refuse_first_back and arcs[0] == 2 and isinstance(move.motion, Arc) and move.motion.distance < 0:
            asked.append(move)
            return "refused: hazard"
        return None

    req, *_ = scripted(nav, Pose(0.0, 0.0, 0.0), view, 300, refuse=refuse, made=made, stop=stop)
    return asked, req


def test_a_stopped_arc_backs_off_along_the_way_it_came():
    """The back-off after a stopped arc: by default the nominal translation straight back along the heading the arcs
    had turned to; with ``back_off_along_track`` the arc made before it driven back (the track), checked with the
    track's 4 cm margin, then the turn away from the stop as before.  Refused, the straight back-off."""
    along = NavigationParameters(back_off_along_track=True)
    lit, req = _stopped_arc_run(NavigationParameters())
    assert isinstance(req, Arrived)
    kinds = [m.motion for m in lit[:6]]
    assert kinds[:4] == [Turn(0.5), Straight(0.25), Arc(-3.0, 0.25), Arc(-3.0, 0.25)]  # the second arc stopped
    assert kinds[4] == Straight(-0.25) and lit[4].margin is None and kinds[5] == Turn(0.5)
    fixed, req = _stopped_arc_run(along)
    assert isinstance(req, Arrived)
    assert [m.motion for m in fixed[:4]] == kinds[:4]
    assert fixed[4].motion == Arc(-3.0, -0.25) and fixed[4].margin == pytest.approx(0.04)  # the first arc undone
    assert fixed[5].motion == Turn(0.5)  # then away from the stop (the arcs turned right)
    refused, req = _stopped_arc_run(along, refuse_first_back=True)
    assert isinstance(req, Arrived)
    assert refused[4].motion == Arc(-3.0, -0.25) and refused[5].motion == Straight(-0.25)  # refused: straight back


def test_a_turn_stopped_part_way_is_turned_back_then_backs_off_along_the_way_in():
    """With ``back_off_along_track``, a turn about the nominal axis stopped after half of it (a front corner met a
    rock): the part made turned back, then the 25 cm straight the vehicle came by driven back (the track), then the
    turn away from the stop."""
    from nav_util import VEH
    from rocky7.rover.navigation import Move

    start = Pose(0.0, 0.0, 0.0)
    trail: list = [Straight(0.5)]  # the way in, made by an earlier command
    nav = Rocky3Navigator(goal=(-2.0, 3.0), params=NavigationParameters(back_off_along_track=True), trail=lambda: trail)
    req = nav.start()
    req = nav.feed(Localized(start))
    assert isinstance(req, Move) and isinstance(req.motion, Turn) and req.motion.angle > 1.0  # to face the goal
    half = Turn(req.motion.angle / 2)
    pose = VEH.apply(start, half)
    trail.append(half)
    req = nav.feed(Moved(pose, False, "collision: chassis hit rock 3"))
    assert isinstance(req, DetectObstacles)  # the rear cameras
    req = nav.feed(Classified(CLEAR))
    assert isinstance(req, Move) and req.motion == Turn(-half.angle) and req.margin == pytest.approx(0.04)
    pose = VEH.apply(pose, req.motion)
    req = nav.feed(Moved(pose))
    assert isinstance(req, Move) and req.motion == Straight(-0.25) and req.margin == pytest.approx(0.04)
    pose = VEH.apply(pose, req.motion)
    req = nav.feed(Moved(pose))
    assert isinstance(req, Move) and isinstance(req.motion, Turn) and req.motion.angle < 0  # away from the stop


@pytest.mark.slow
def test_back_off_along_the_way_in_bench_nav_vl2_seed_1806_oracle(tmp_path):
    """bench/bench_nav.py vl2 seed 1806, ORACLE perception (the fresh set 1800-1829, session 19): arcing round a
    rock it had seen (rock 44, 29 cm high), the rover's left side met it (the estimate had drifted 12 cm since the
    look); the back-off straight back along the new heading met it again.  Along the way in
    (``back_off_along_track``), it does not."""
    _, m = _bench_case(tmp_path, "vl2", 1806)
    lit = run_mission(RunSpec(str(m), perception="oracle"), tmp_path / "literal", figures="record")
    ev = [json.loads(line) for line in (tmp_path / "literal" / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    hits = [e for e in ev if e["event"] == "collision"]
    assert lit.collisions == 2 and all("rock 44" in e["detail"] for e in hits)
    fixed = run_mission(RunSpec(str(m), perception="oracle"), tmp_path / "fixed", figures="record",
                        nav_params=NavigationParameters(back_off_along_track=True))
    assert fixed.status == "success" and fixed.collisions == 1
