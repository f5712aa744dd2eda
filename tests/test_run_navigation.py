"""Navigation behaviour through the whole system: mission -> executive -> Rocky 3 navigator -> World (pymunk
contact, chassis, sensors, estimator), on terrain files with explicit rocks (tests/data/terrains/run_*.toml).

Each test asserts the sequence of navigation states read back from the run's events.jsonl and the outcome
against the terrain's ground truth (where the rocks are, where the goal is).  The pure navigation cases use
ORACLE perception; the clear run and the rock-ahead case also run with the stereo pipeline.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.rover.navigation import NavigationParameters
from run_util import compress, moves, nav_states, run, trajectory, write_mission

ROCK = (3.3, 2.0, 0.2)  # run_one_rock.toml: centre x, y and radius [m]
HALF_WIDTH = 0.245  # [m] Table 1: 49 cm wide


def min_clearance(track: np.ndarray, rock: tuple[float, float, float]) -> float:
    """[m] closest approach of the true vehicle centre to a rock's edge."""
    return float(np.min(np.hypot(track[:, 2] - rock[0], track[:, 3] - rock[1])) - rock[2])


@pytest.mark.parametrize("perception", ["oracle", pytest.param("stereo", marks=pytest.mark.slow)])
def test_clear_straight_run(tmp_path, perception):
    m = write_mission(tmp_path, "goto (4.4 m, 2 m) within 25 cm", start="(1 m, 2 m) heading 0 deg")
    s, ev, d = run(tmp_path, m, "run_clear", perception=perception)
    assert s.status == "success" and s.collisions == 0
    st = compress(nav_states(ev))
    # Fig. 6: 1 localization, 2 way-point, 3 turn-to-goal (already facing it), then 4-5-7 clear views only
    assert st[:5] == ["localization", "way-point", "turn-to-goal", "obstacle-detect", "turn-in-place"]
    assert st[-3:] == ["turn-to-goal", "arrived", "idle"]
    assert "thread-the-needle" not in st and "recover" not in st
    tr = trajectory(d)
    if perception == "oracle":
        assert set(st[3:-3]) == {"obstacle-detect", "turn-in-place", "loop-to-goal"}
        # 3.4 m to go, stop within 0.25 m: ceil(3.15 / 0.25) = 13 nominal translations (12 leave 0.4 m), no turns
        assert sum(1 for r in moves(ev) if r == "loop move done") == 13
        assert np.max(np.abs(tr[:, 3] - 2.0)) < 0.05  # stayed on the line y = 2
        assert s.path_efficiency == pytest.approx(1.0, abs=0.02)
    else:
        # the stereo pipeline sees the flat soil's texture; a rare false obstacle costs a detour, no more
        views = [e["detail"] for e in ev if e["machine"] == "navigation" and e.get("to") == "turn-in-place"]
        assert sum("blocked" in v for v in views) <= 0.15 * len(views)
        assert s.path_efficiency > 0.8
    assert math.hypot(tr[-1, 2] - 4.4, tr[-1, 3] - 2.0) < 0.25 + 0.1  # within the tolerance (+ unseen slip)


@pytest.mark.parametrize("perception", ["oracle", pytest.param("stereo", marks=pytest.mark.slow)])
def test_one_rock_dead_ahead(tmp_path, perception):
    m = write_mission(tmp_path, "goto (4.5 m, 2 m) within 25 cm")
    s, ev, d = run(tmp_path, m, "run_one_rock", perception=perception)
    assert s.status == "success", s.failure_reason
    assert s.collisions == 0
    views = [e["detail"] for e in ev if e["machine"] == "navigation" and e.get("to") == "turn-in-place"]
    assert any("centre blocked" in v for v in views)  # the rock was seen dead ahead
    assert "turned nominal rotation right" in moves(ev)  # Fig. 6 step 5: centre -> turn right
    tr = trajectory(d)
    assert min_clearance(tr, ROCK) > HALF_WIDTH - 0.05  # went round it, never over it
    near = tr[np.abs(tr[:, 2] - ROCK[0]) < 0.15]
    assert near.size and np.all(np.abs(near[:, 3] - ROCK[1]) > ROCK[2] + 0.1)  # passed beside it
    assert math.hypot(tr[-1, 2] - 4.5, tr[-1, 3] - 2.0) < 0.35


def passes_between(track: np.ndarray, a, b) -> bool:
    """Does the true track cross the segment between the two rocks' centres?"""
    a, b = np.asarray(a, float), np.asarray(b, float)

    def cross(u, v):
        return u[0] * v[1] - u[1] * v[0]

    pts = track[:, 2:4]
    for p, q in zip(pts[:-1], pts[1:]):
        dd = q - p
        den = cross(b - a, dd)
        if den == 0:
            continue
        t = cross(p - a, dd) / den
        u = cross(p - a, b - a) / den
        if 0 < t < 1 and 0 <= u <= 1:
            return True
    return False


def test_fig7a_thread_the_needle(tmp_path):
    m = write_mission(tmp_path, "goto (5.5 m, 1.7 m) within 25 cm")
    s, ev, d = run(tmp_path, m, "run_fig7a")
    assert s.status == "success" and s.collisions == 0
    st = compress(nav_states(ev))
    i = st.index("thread-the-needle")
    # the left rock seen, the nominal rotation right, then the right rock: half turn back and thread
    r = moves(ev)
    assert r.index("turned nominal rotation right") < r.index(next(x for x in r if "half turn" in x))
    assert "obstacle right after obstacle left: half turn left" in r
    assert st[i - 1] == "turn-in-place" and "loop-to-goal" in st[i:]
    a, b = (2.7, 2.45), (2.5, 1.15)  # run_fig7a.toml rock centres: 0.92 m gap, inside the turning circle
    assert passes_between(trajectory(d), a, b)


def test_dead_end_alley_backs_out_and_resumes_turning(tmp_path):
    m = write_mission(tmp_path, "goto (6.5 m, 3 m) within 25 cm", start="(2 m, 3 m) heading 0 deg")
    s, ev, d = run(tmp_path, m, "run_dead_end")
    r = moves(ev)
    backed = [x for x in r if x.startswith("backed out of a dead-end alley")]
    alley = [x for x in r[:r.index(backed[0])] if x.startswith("in the alley")] if backed else []
    assert len(backed) == 1 and len(alley) >= 3
    # the retreat is the whole remembered alley length: the last "alley length" before it
    last_len = float(alley[-1].rsplit("alley length ", 1)[1].split(" m")[0])
    back_len = float(backed[0].split("(")[1].split(" m")[0])
    # every nominal translation into the alley (each one logged), all of it backed out
    assert back_len == pytest.approx(0.25 * len(alley)) and back_len == pytest.approx(last_len)
    k = r.index(backed[0])
    assert r[k + 2] == "resuming the turn-in-place search"
    # the retreat looked with the rear cameras and drove backwards
    assert any(e["machine"] == "vision" and e["event"] == "transition" and e["detail"] == "rear cameras" for e in ev)
    tr = trajectory(d)
    t_back = next(e["t"] for e in ev if e["detail"] == backed[0])
    at = tr[np.argmin(np.abs(tr[:, 0] - t_back))]
    mouth_t = next(e["t"] for e in ev if e["detail"].startswith("obstacle") and "half turn" in e["detail"])
    mouth = tr[np.argmin(np.abs(tr[:, 0] - mouth_t))]
    assert math.hypot(at[2] - mouth[2], at[3] - mouth[3]) < 0.1  # back at the alley's mouth
    assert s.status == "success" and s.collisions == 0


def test_goal_beside_a_rock(tmp_path):
    m = write_mission(tmp_path, "goto (3.3 m, 2.55 m) within 25 cm", start="(2 m, 2.6 m) heading 0 deg")
    s, ev, d = run(tmp_path, m, "run_one_rock")
    assert s.status == "success" and s.collisions == 0
    tr = trajectory(d)
    assert math.hypot(tr[-1, 2] - 3.3, tr[-1, 3] - 2.55) < 0.35
    assert min_clearance(tr, ROCK) > HALF_WIDTH - 0.05
    assert nav_states(ev)[-2:] == ["arrived", "idle"]


def test_orbit_case_turns_to_face_the_goal(tmp_path):
    """Goal just behind the rock: avoiding it leaves a large heading error within the medium distance.
    Table 5's medium distance makes the rover turn to face the goal (Fig. 6 step 7) and arrive; with the
    medium distance shrunk to nothing it keeps arcing round the goal and gives up with a fault."""
    m = write_mission(tmp_path, "goto (3.9 m, 1.9 m) within 25 cm")
    s, ev, _ = run(tmp_path, m, "run_one_rock")
    assert s.status == "success" and s.collisions == 0
    faced = [x for x in moves(ev) if "face the goal" in x]
    assert faced and all("large orientation error" in x for x in faced)
    s2, ev2, _ = run(tmp_path, m, "run_one_rock", out="orbit", nav_params=NavigationParameters(position_error_medium=0.26))
    assert not any("face the goal" in x for x in moves(ev2))
    assert s2.status == "failed" and "without progress" in s2.failure_reason
    assert nav_states(ev2)[-2:] == ["fault", "idle"]
    assert s2.distance_m > 2 * s.distance_m  # it orbited


def test_goto_a_rock_stops_at_a_standoff(tmp_path):
    """A rock target is approached, not driven onto: the goal is the rock's radius + half the vehicle length
    + ROCK_STANDOFF short of its centre on the line from the rover (0.2 + 0.305 + 0.05 = 0.555 m).  With the
    missions' 60 cm tolerance the rover arrives before the rock fills its 50 cm hazard view; with 25 cm it
    searches round the rock in front of it, every motion checked against the hazard map, until it stands
    within 25 cm of the stand-off point, and never touches the rock."""
    from rocky7.rover.motion_handlers import ROCK_STANDOFF

    tgt = "target boulder = rock near (3.3 m, 2.1 m) within 30 cm"
    m = write_mission(tmp_path, "goto boulder within 60 cm", start="(1 m, 2 m) heading 0 deg", extra=tgt)
    s, ev, d = run(tmp_path, m, "run_one_rock")
    assert s.status == "success" and s.collisions == 0
    tr = trajectory(d)
    standoff = ROCK[2] + 0.61 / 2 + ROCK_STANDOFF
    dist = math.hypot(tr[-1, 2] - ROCK[0], tr[-1, 3] - ROCK[1])
    assert standoff < dist <= standoff + 0.6 + 0.05  # short of the stand-off point, within the tolerance
    assert abs(tr[-1, 3] - 2.0) < 0.1  # on the line from the start to the designated rock's centre
    m1 = write_mission(tmp_path, "goto boulder within 25 cm", start="(1 m, 2 m) heading 0 deg", extra=tgt,
                       name="near.r7")
    s1, _, d1 = run(tmp_path, m1, "run_one_rock", out="near")
    assert s1.status == "success" and s1.collisions == 0
    tr1 = trajectory(d1)
    goal = (ROCK[0] - standoff, 2.0)  # the stand-off point on the line from the start (y = 2 m) to the rock
    assert math.hypot(tr1[-1, 2] - goal[0], tr1[-1, 3] - goal[1]) <= 0.25 + 0.05  # tolerance + estimate error
    m2 = write_mission(tmp_path, "goto nothing", name="n.r7", extra="target nothing = rock near (1 m, 3.5 m) within 10 cm")
    s2, _, _ = run(tmp_path, m2, "run_one_rock", out="n")
    assert s2.status == "failed" and "no rock 'nothing' within 0.1 m" in s2.failure_reason
