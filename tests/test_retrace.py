"""Boxed in by refusals, or stopped by rocks again and again round one stance, the rover backs along the way it came
(``NavigationParameters.retrace_when_boxed``, ``rocky7/rover/navigation.py``; the track: ``HazardMemory.track``,
``rocky7/rover/motion_check.py``).

Hand-worked geometry: the vehicle outline is 61 x 49 cm (Table 1); the check grows it by 8 cm (``MARGIN``: half
width 0.325 m), a retrace's motions by 4 cm (``TRACK_MARGIN``: 0.285 m); the nominal rotation axis is 16.5 cm
behind the centre and the front corners swing on 0.53 m about it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from nav_util import VEH, scripted
from run_util import rover_of_session_12
from rocky7.hardware.vehicle import Arc, Pose, Straight, Turn, scaled
from rocky7.rover.motion_check import TRACK_LENGTH, HazardMemory, _reduced
from rocky7.rover.navigation import Arrived, Failed, Move, NavigationParameters, NavState, Rocky3Navigator, retrace_plan
from rocky7.world.readings import ObstacleClassification, RegionReport

CLEAR = ObstacleClassification(RegionReport(0.0, 0.0), RegionReport(0.0, 0.0), RegionReport(0.0, 0.0))


def _track(*motions):
    t: list = []
    for m in motions:
        t = _reduced(t, m)
    return t


def test_the_track_merges_turns_and_a_straight_continued_or_reversed():
    # a search's turns at one stance are one net turn; turned back to where it was, nothing
    assert _track(Turn(0.5), Turn(0.5), Turn(-0.25)) == [Turn(0.75)]
    assert _track(Straight(0.25), Turn(0.5), Turn(-0.5)) == [Straight(0.25)]
    # a straight stopped after 10 cm, then the 25 cm back-off: 15 cm behind where it started
    t = _track(Straight(0.25), Turn(0.5), Straight(0.10), Straight(-0.25))
    assert t[:2] == [Straight(0.25), Turn(0.5)] and len(t) == 3 and t[2].distance == pytest.approx(-0.15)
    assert _track(Straight(0.25), Straight(-0.25)) == []
    # an arc merges with an arc of the same radius only
    assert _track(Arc(1.0, 0.25), Arc(1.0, 0.25)) == [Arc(1.0, 0.5)]
    assert _track(Arc(1.0, 0.25), Arc(3.0, 0.25)) == [Arc(1.0, 0.25), Arc(3.0, 0.25)]
    assert _track(Straight(0.25), Arc(1.0, -0.25)) == [Straight(0.25), Arc(1.0, -0.25)]
    # the last TRACK_LENGTH of translation is kept, from the motion that reaches it
    t = _track(*[m for _ in range(20) for m in (Straight(0.25), Turn(0.1))])
    assert sum(abs(m.distance) for m in t if not isinstance(m, Turn)) == pytest.approx(TRACK_LENGTH)
    assert isinstance(t[0], Straight)


def test_the_retrace_plan_undoes_the_track_newest_first():
    # a motion times a negative fraction undoes that part of it
    assert scaled(Arc(1.0, 0.5), -0.5) == Arc(1.0, -0.25) and scaled(Turn(0.5), -1.0) == Turn(-0.5)
    assert scaled(Straight(0.25), 0.5) == Straight(0.125)
    plan = retrace_plan([Straight(0.5), Turn(0.3), Arc(1.0, 0.25)], 0.6)
    assert plan[0] == Arc(1.0, -0.25) and plan[1] == Turn(-0.3)
    assert isinstance(plan[2], Straight) and plan[2].distance == pytest.approx(-0.35) and len(plan) == 3
    # a backward motion is undone forward; a turn before the first translation undone is left alone
    assert retrace_plan([Turn(1.0), Straight(-0.25)], 1.0) == [Straight(0.25)]
    assert retrace_plan([Straight(0.25), Turn(1.0)], 0.1) == [Turn(-1.0), Straight(-0.1)]
    assert retrace_plan([Turn(1.0)], 1.0) == [] and retrace_plan([], 1.0) == []


def _corridor() -> HazardMemory:
    """The vehicle has driven 1.25 m east along y = 0 into a pocket: hazard points beside it on both sides at
    y = +-0.30 m (5.5 cm outside its 24.5 cm half width: inside the check's grown envelope, outside a retrace's)
    from x = 0.5 to 1.3 m, and a wall 6 cm ahead of its front (x = 1.365 m, the front at 1.305 m)."""
    m = HazardMemory(VEH)
    m.add_drive(Pose(-0.25, 0.0, 0.0), Straight(1.25))
    xs = np.arange(0.50, 1.30 + 1e-9, 0.02)
    ys = np.arange(-0.30, 0.30 + 1e-9, 0.02)
    m.points = np.vstack([np.column_stack([xs, np.full_like(xs, 0.30)]), np.column_stack([xs, np.full_like(xs, -0.30)]),
                          np.column_stack([np.full_like(ys, 1.365), ys])])
    return m


def _view(m: HazardMemory, p: Pose) -> ObstacleClassification:
    """The regions 0.5 m beyond the vehicle's front (left / centre / right thirds of 0.98 m across), blocked where a
    hazard point of the memory lies in them: a sensor that sees exactly the memory's hazards."""
    c, s = math.cos(p.heading), math.sin(p.heading)
    dx, dy = m.points[:, 0] - p.x, m.points[:, 1] - p.y
    u, v = c * dx + s * dy, -s * dx + c * dy
    ahead = (u >= 0.305) & (u <= 0.805)
    third = 0.98 / 3

    def region(lo: float, hi: float) -> RegionReport:
        return RegionReport(1.0 if bool((ahead & (v >= lo) & (v < hi)).any()) else 0.0, 0.0)

    return ObstacleClassification(region(third / 2, 0.49), region(-third / 2, third / 2), region(-0.49, -third / 2))


def _drive(nav: Rocky3Navigator, m: HazardMemory, pose: Pose, limit: int = 600):
    """The executive's part (``nav_util.scripted``): every motion checked against the memory with the margin the
    request asks, made with exact kinematics and added to the track.  Returns the final request, the final pose,
    the refusals and the poses the vehicle stood at."""
    def refuse(p: Pose, move: Move) -> str | None:
        r = m.check(p, move.motion, move.margin)
        return None if r is None else r.text("motion")

    req, _, pose, refusals, stood = scripted(nav, pose, lambda p, _req: _view(m, p), limit, refuse,
                                             lambda p, move: m.add_drive(p, move.motion))
    return req, pose, refusals, stood


def test_boxed_in_a_pocket_the_rover_backs_out_along_its_track_and_goes_round():
    start = Pose(1.0, 0.0, 0.0)
    goal = (4.0, 0.0)
    m = _corridor()
    # from the pocket every motion the navigator asks is refused: the turns (the front corners reach the side
    # points), the straight ahead (the wall), the back-off (the grown rear reaches the side points from x = 0.5 m)
    assert m.check(start, Turn(0.5)) is not None and m.check(start, Turn(-0.5)) is not None
    assert m.check(start, Straight(0.25)) is not None and m.check(start, Straight(-0.25)) is not None
    assert m.check(start, Straight(-1.0), 0.04) is None  # the way in, 5.5 cm clear of the side points on each side
    lit = NavigationParameters(retrace_when_boxed=False)
    req, pose, refusals, _ = _drive(Rocky3Navigator(goal=goal, params=lit, trail=lambda: m.track), m, start)
    assert isinstance(req, Failed) and "12 motions refused without progress" in req.reason
    assert math.hypot(pose.x - start.x, pose.y - start.y) < 1e-9  # it never moved
    m = _corridor()
    nav = Rocky3Navigator(goal=goal, trail=lambda: m.track)
    req, pose, refusals, stood = _drive(nav, m, start)
    assert isinstance(req, Arrived) and math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.25
    retrace = [e for e in nav.events if e.target == NavState.RETRACE]
    assert len(retrace) == 1 and "boxed in, back along the way in (1.00 m)" in retrace[0].reason
    after = [e.reason for e in nav.events if e.source == NavState.RETRACE]
    assert after and after[-1].startswith("retraced: 1.00 m from where it was boxed in")
    # it went round the pocket, never through it: no pose it stood at has its outline over a hazard point
    for p in stood:
        c, s = math.cos(p.heading), math.sin(p.heading)
        dx, dy = m.points[:, 0] - p.x, m.points[:, 1] - p.y
        assert not ((np.abs(c * dx + s * dy) <= 0.305) & (np.abs(-s * dx + c * dy) <= 0.245)).any()


def test_a_retrace_whose_first_motion_is_refused_gives_up_as_before():
    start = Pose(1.0, 0.0, 0.0)
    m = _corridor()
    m.points = np.vstack([m.points, [[0.0, 0.0]]])  # a hazard on the way in (seen after the vehicle passed)
    nav = Rocky3Navigator(goal=(4.0, 0.0), trail=lambda: m.track)
    req, pose, _, _ = _drive(nav, m, start)
    assert isinstance(req, Failed) and "12 motions refused without progress" in req.reason
    assert pose == start and any(e.target == NavState.RETRACE for e in nav.events)


@pytest.mark.slow
def test_marsyard_tour_vl2_seed13_backs_out_of_the_pocket_it_was_boxed_in(tmp_path, monkeypatch):
    """missions/marsyard_tour.r7 on vl2 seed 13 with ORACLE perception (ground-truth hazards, so what fails is the
    navigation): on the way to way-point 4 (line 33) every turn, the back-off and the straight were refused from
    one stance until "12 motions refused without progress" (nav.no_path); the mission stopped there, 5 commands
    done.  With the retrace the rover backs out along its track, searches on from there and the whole tour
    succeeds, touching no rock."""
    import json

    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    rover_of_session_12(monkeypatch)  # as when found (tests/run_util.py)
    spec = RunSpec("missions/marsyard_tour.r7", terrain="vl2", seed=13, perception="oracle")
    lit = run_mission(spec, None, nav_params=NavigationParameters(retrace_when_boxed=False))
    assert lit.status == "failed" and lit.failure_category == "nav.no_path"
    assert "12 motions refused without progress" in lit.failure_reason and lit.failed_source.endswith(":33:6")
    out = tmp_path / "fixed"
    fixed = run_mission(spec, out)
    assert fixed.status == "success" and fixed.collisions == 0
    ev = [json.loads(line) for line in (out / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    boxed = [e for e in ev if e["machine"] == "navigation" and e.get("to") == "retrace"]
    assert len(boxed) == 1 and "12 motions refused without progress" in boxed[0]["detail"]


def test_stopped_again_and_again_the_rover_backs_out_too():
    """After ``max_interrupted_moves`` (4) motions stopped without progress (rocks stereo missed, met round one
    stance) the navigator retraces too, and the fault it gives up with at last keeps its category (nav.collision).
    Scripted: every motion is stopped where it starts, but the retrace's (the way in, 1 m east along y = 0)."""
    trail = [Straight(1.0)]

    def run(params: NavigationParameters):
        nav = Rocky3Navigator(goal=(4.0, 0.0), params=params, trail=lambda: trail)
        moves = []

        def stop(_pose: Pose, move: Move) -> str | None:
            moves.append((nav.state, move))
            return None if nav.state == NavState.RETRACE else "collision: chassis hit rock 1"

        req, *_ = scripted(nav, Pose(1.0, 0.0, 0.0), lambda p, _req: CLEAR, 200, stop=stop)
        return req, moves, nav

    req, moves, _ = run(NavigationParameters(retrace_when_boxed=False))
    assert isinstance(req, Failed) and req.category == "nav.collision" and len(moves) == 4
    req, moves, nav = run(NavigationParameters())
    back = [m for state, m in moves if state == NavState.RETRACE]
    # two retraces (max_retraces), each the way in undone with the track's margin, then the fault
    assert [m.motion for m in back] == [Straight(-1.0), Straight(-1.0)]
    assert all(m.margin == pytest.approx(0.04) for m in back)
    assert isinstance(req, Failed) and req.category == "nav.collision" and "4 motions stopped" in req.reason
    assert len(moves) == 4 + 1 + 4 + 1 + 4
    ends = [e.reason for e in nav.events if e.source == NavState.RETRACE]
    assert ends == ["retraced: 1.00 m from where it was boxed in"] * 2
