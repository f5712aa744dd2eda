"""The corrections of Fig. 6 (rocky7/rover/navigation.py, ``# CORRECTION Fig. 6``), each reproduced on the
terrain and seed where the literal rule failed, and shown gone with the correction.

Every case runs with ORACLE perception (ground-truth hazards), so what fails is the navigation itself.
"""

from __future__ import annotations

import json
import math
from pathlib import Path


from rocky7.harness.run import run_mission
from rocky7.harness.summary import RunSpec
from rocky7.rover.navigation import (
    Arrived, Classified, DetectObstacles, Failed, Localize, Localized, Moved, NavigationParameters, Rocky3Navigator,
)
from rocky7.world.readings import ObstacleClassification, RegionReport
from rocky7.hardware.vehicle import Pose, Turn, Vehicle, wrap_angle

FREE, ROCK = RegionReport(0.0, 0.0), RegionReport(1.0, 0.0)
CLEAR = ObstacleClassification(FREE, FREE, FREE)
LEFT = ObstacleClassification(ROCK, FREE, FREE)
RIGHT = ObstacleClassification(FREE, FREE, ROCK)
CENTRE = ObstacleClassification(FREE, ROCK, FREE)
VEH = Vehicle()

ROOT = Path(__file__).resolve().parents[1]
LITERAL = dict(keep_search_direction=False, search_toward_goal=False, advance_after_search=False)


def _run(tmp_path: Path, mission: Path, name: str, seed: int | None = None, **nav) -> tuple:
    out = tmp_path / name
    s = run_mission(RunSpec(str(mission), seed=seed, perception="oracle"), out,
                    nav_params=NavigationParameters(**nav) if nav else None)
    ev = [json.loads(line) for line in (out / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    return s, ev


def _views(ev: list[dict]) -> list[str]:
    return [e["detail"] for e in ev if e["machine"] == "navigation" and e.get("from") == "obstacle-detect"]


def _turns(ev: list[dict]) -> list[str]:
    return [e["detail"] for e in ev if e["machine"] == "navigation" and e.get("from") == "turn-in-place"]


def _scripted(nav: Rocky3Navigator, pose: Pose, view, limit: int = 400):
    """Drive the navigator with exact kinematics; ``view(pose)`` gives the classification at a pose."""
    req = nav.start()
    turns = []
    for _ in range(limit):
        if isinstance(req, (Arrived, Failed)):
            break
        if isinstance(req, Localize):
            req = nav.feed(Localized(pose))
        elif isinstance(req, DetectObstacles):
            req = nav.feed(Classified(view(pose)))
        else:
            if isinstance(req.motion, Turn):
                turns.append(req.motion.angle)
            pose = VEH.apply(pose, req.motion)
            req = nav.feed(Moved(pose))
    return req, turns, pose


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
    lit, turns, _ = _scripted(Rocky3Navigator(goal=(12.0, 11.5), params=NavigationParameters(**LITERAL)), start, view)
    assert isinstance(lit, Failed) and "without progress" in lit.reason
    assert turns[:6] == [0.5, -0.5, 0.5, -0.5, 0.5, -0.5]  # the oscillation
    fixed, turns2, pose = _scripted(Rocky3Navigator(goal=(12.0, 11.5)), start, view)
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

    lit, turns, _ = _scripted(Rocky3Navigator(goal=goal, params=NavigationParameters(**LITERAL)), Pose(0, 0, 0), view)
    assert isinstance(lit, Failed) and "without progress" in lit.reason
    fixed, _, pose = _scripted(Rocky3Navigator(goal=goal), Pose(0, 0, 0), view)
    assert isinstance(fixed, Arrived) and math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.25


def test_dig_seed3_no_face_the_goal_cycle(tmp_path):
    """missions/dig.r7 on mars_nominal seed 3: the literal rules cycle "clear -> large error within the medium
    distance: face the goal -> the rock again -> search -> clear -> face the goal ..." without moving.  The
    patch itself lies on a 28 cm rock (rock 6, 48 cm across, 6 cm from the designated point), so no
    navigation reaches it within 40 cm: with the corrections the rover moves on along every cleared
    heading (no turn back to face the goal right after a search) and ends with nav.no_path."""
    m = ROOT / "missions" / "dig.r7"
    lit, ev = _run(tmp_path, m, "literal", seed=3, **LITERAL)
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
