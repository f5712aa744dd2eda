"""Issue 13, manipulation that brings its target into reach from wherever a `goto ... within L` left the rover.

Two kinds of case:

* analytic, on a level 4 x 4 m site with no rocks: the rover starts 50 cm from the point P (inside the goto's
  60 cm, so the goto does not move it) with P ahead, to the left, behind or to the right; `dig P`, `bury
  seismometer at P` and `image closeup at P` must then succeed.  The dig's geometry is checked by hand: on level
  ground the shoulder stands 23 cm above the soil (rocky7/hardware/arm.py), 25.5 cm ahead of and 8.5 cm left of
  the vehicle centre, so a hole of depth d whose centre is h from the shoulder horizontally has its bottom
  sqrt(h^2 + (0.23 + d)^2) from it, at most the arm's 33 cm (Table 1) plus the scoop lip's 1.5 cm;
* the product batch's arm failures (session 5, bench/RESULTS-nav.md's product batch), each from its named
  terrain and seed with stereo perception, the mission cut after the arm operation: each asserts the outcome
  and, where the rover had to find another approach, that it did (the events say how).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from rocky7.harness.run import RunArtifacts, run_mission
from rocky7.harness.summary import RunSpec
from run_util import level_site_toml, rover_of_session_12

ROOT = Path(__file__).resolve().parents[1]
P = (2.0, 2.0)
SHOULDER = (0.255, 0.085, 0.23)  # [m] rover frame, rocky7/hardware/arm.py (written here, not imported)
ARM = 0.33  # [m] Table 1
LIP = 0.015  # [m] the scoop cups' lips beyond the hub (rocky7/world/science.py DIG_REACH_MARGIN)


def _level_run(tmp_path: Path, bearing_deg: float, heading_deg: float, body: str):
    """Start 50 cm from P in the direction ``bearing_deg`` (from P), heading ``heading_deg``."""
    b = math.radians(bearing_deg)
    sx, sy = P[0] + 0.5 * math.cos(b), P[1] + 0.5 * math.sin(b)
    site = tmp_path / "site.toml"
    site.write_text(level_site_toml("level", "level soil", []), encoding="utf-8")
    m = tmp_path / "m.r7"
    m.write_text(f'mission "approach"\nsite 4 m x 4 m\nlander at (0.5 m, 0.5 m)\nstart at ({sx:.3f} m, {sy:.3f} m) '
                 f"heading {heading_deg:g} deg\ntime 10:00\n\ntarget p = ({P[0]} m, {P[1]} m)\n"
                 "goto p within 60 cm\n" + body, encoding="utf-8")
    art = RunArtifacts()
    s = run_mission(RunSpec(str(m), terrain=str(site), seed=3, perception="oracle"), None, artifacts=art)
    assert s.status == "success", s.failure_reason
    return s, art


# P ahead, left, behind, right of the rover (bearing from P to the rover, the rover's heading)
STARTS = [(180.0, 0.0), (270.0, 0.0), (0.0, 0.0), (90.0, 0.0), (225.0, 135.0)]


@pytest.mark.slow
@pytest.mark.parametrize("bearing,heading", STARTS)
def test_dig_on_level_ground_from_any_start_heading(tmp_path: Path, bearing: float, heading: float):
    depth = 0.08
    s, art = _level_run(tmp_path, bearing, heading, "dig p depth 8 cm\n")
    rec = art.world.science.record.digs[-1]
    assert rec.ok and rec.depth == pytest.approx(depth)
    assert math.hypot(rec.x - P[0], rec.y - P[1]) < 0.04  # where asked, within the localization error
    # the shoulder where the vehicle stood (it does not move after the dig): the hole's bottom in reach
    x, y, h = (float(v) for v in art.world.pose)
    qx = x + SHOULDER[0] * math.cos(h) - SHOULDER[1] * math.sin(h)
    qy = y + SHOULDER[0] * math.sin(h) + SHOULDER[1] * math.cos(h)
    reach = math.hypot(math.hypot(rec.x - qx, rec.y - qy), SHOULDER[2] + depth)
    assert reach <= ARM + LIP + 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("bearing,heading", STARTS[:4])
def test_bury_on_level_ground_from_any_start_heading(tmp_path: Path, bearing: float, heading: float):
    s, art = _level_run(tmp_path, bearing, heading, "bury seismometer at p depth 10 cm\n")
    b = art.world.science.record.burial
    assert b is not None and b.ok
    assert math.hypot(b.x - P[0], b.y - P[1]) < 0.04
    assert b.bottom_z == pytest.approx(b.original_surface_z - 0.10, abs=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("bearing,heading", STARTS[:4])
def test_closeup_on_level_ground_from_any_start_heading(tmp_path: Path, bearing: float, heading: float):
    """P 50 cm away: ahead it is in the front cameras' view (they see the ground from 32 cm ahead), behind in
    the rear cameras'; to the side it is outside both 120 deg views and the rover turns."""
    s, art = _level_run(tmp_path, bearing, heading, "image closeup at p\n")
    img = [e for e in art.executive.events if e.event == "image"]
    assert img and img[-1].data["target_pixel"] is not None
    moved = [e for e in art.executive.events if e.event == "into-view"]
    assert bool(moved) == (bearing in (90.0, 270.0))


def test_dig_plan_margin_takes_the_ground_found_low_hand_worked():
    """The positioning aims 2 cm below the hole's bottom (DIG_PLAN_MARGIN), plus the ground a guarded move found
    below the wheels' plane, within the arm's 10 cm digging depth below that plane (section 2)."""
    from rocky7.rover.manipulation import dig_plan_margin

    assert dig_plan_margin(0.03) == pytest.approx(0.02)
    assert dig_plan_margin(0.03, low=0.03) == pytest.approx(0.05)
    assert dig_plan_margin(0.04, low=0.08) == pytest.approx(0.06)  # 4 + 6 = 10 cm: the most there is
    assert dig_plan_margin(0.10, low=0.05) == 0.0
    assert dig_plan_margin(0.05, low=-0.01) == pytest.approx(0.02)  # ground found higher: the margin as before


@pytest.mark.slow
@pytest.mark.parametrize("learn", [True, False])
def test_second_dig_in_the_same_hole_plans_for_the_ground_it_found(tmp_path: Path, monkeypatch, learn: bool):
    """Level ground, `dig p depth 4 cm`, `dump sample`, `dig p depth 4 cm` again.  The second dig's hole is the
    first's: its surface 4 cm below the wheels' plane, so the bottom asked for lies 23 + 4 + 4 = 31 cm below the
    shoulder (in reach, 33 cm + the 1.5 cm lip, only within sqrt(0.345^2 - 0.31^2) = 15.1 cm of it horizontally),
    while the positioning aimed at 23 + 4 + 2 = 29 cm below it, the hole sqrt(0.33^2 - 0.29^2) = 15.7 cm ahead: the
    bottom sqrt(0.31^2 + 0.157^2) = 34.8 cm from the shoulder, out of reach.  The
    guarded move finds that before any soil is moved; it touched the surface 27 cm below the shoulder, 4 cm lower
    than planned, and the next approach is planned that much deeper: the second dig is made at the next attempt,
    in the first hole.  With that reading ignored (the positioning of before) every stance is planned on the
    wheels' plane again, each misses the same way, and the dig fails (arm.out_of_reach)."""
    import rocky7.rover.science_ops as so

    if not learn:
        orig = so.dig_plan_margin
        monkeypatch.setattr(so, "dig_plan_margin", lambda depth, arm=None, low=0.0: orig(depth))
    site = tmp_path / "site.toml"
    site.write_text(level_site_toml("level", "level soil", []), encoding="utf-8")
    m = tmp_path / "m.r7"
    m.write_text(f'mission "two scoops"\nsite 4 m x 4 m\nlander at (0.5 m, 0.5 m)\nstart at (1.5 m, 2 m) heading 0 deg\n'
                 f"time 10:00\ntarget p = ({P[0]} m, {P[1]} m)\ngoto p within 60 cm\n"
                 "dig p depth 4 cm\ndump sample\ndig p depth 4 cm\n", encoding="utf-8")
    art = RunArtifacts()
    s = run_mission(RunSpec(str(m), terrain=str(site), seed=3, perception="oracle"), None, artifacts=art)
    misses = [e for e in art.executive.events if e.event == "not-in-reach"]
    assert misses and all(e.command == 4 for e in misses)  # the second dig's only
    first = art.world.science.record.digs[0]
    assert first.ok and first.depth == pytest.approx(0.04)
    if learn:
        assert s.status == "success", s.failure_reason
        second = art.world.science.record.digs[-1]
        assert second.ok and second.depth == pytest.approx(0.04) and len(misses) == 1
        # in the first hole: its bottom is the second's surface
        assert second.surface_z == pytest.approx(first.surface_z - 0.04, abs=1e-3)
    else:
        assert s.status == "failed" and s.failure_category == "arm.out_of_reach", s.failure_reason
        assert len(misses) >= 2


# ---- the product batch's arm failures, from their terrain and seed (stereo) -------------------------------------

def _cut_mission(tmp_path: Path, name: str, last: str) -> Path:
    """The shipped mission up to and including its first line starting with ``last`` (its library beside it)."""
    src = (ROOT / "missions" / name).read_text(encoding="utf-8").splitlines()
    k = next(i for i, line in enumerate(src) if line.strip().startswith(last))
    out = tmp_path / name
    out.write_text("\n".join(src[: k + 1]) + "\n", encoding="utf-8")
    shutil.copytree(ROOT / "missions" / "lib", tmp_path / "lib", dirs_exist_ok=True)
    return out


def _product_run(tmp_path: Path, name: str, last: str, terrain: str, seed: int):
    art = RunArtifacts()
    s = run_mission(RunSpec(str(_cut_mission(tmp_path, name, last)), terrain=terrain, seed=seed), None,
                    artifacts=art)
    ev = art.executive.events
    return s, art, ev


@pytest.mark.slow
def test_dig_whose_guarded_move_finds_the_bottom_out_of_reach_tries_another_stance(tmp_path: Path, monkeypatch):
    """dig.r7 on mars_nominal seed 1: the vehicle stood nose up (a rock under a front wheel), so the plane of its
    wheels lay above the true ground at the hole and the planned bottom was 34.8 cm from the shoulder (session 5:
    arm.out_of_reach).  The scoop's guarded move finds that before any soil is moved; the rover stands elsewhere
    and digs the 8 cm hole."""
    rover_of_session_12(monkeypatch)  # as when found (tests/run_util.py)
    s, art, ev = _product_run(tmp_path, "dig.r7", "dig patch", "mars_nominal", 1)
    assert s.status == "success", s.failure_reason
    assert any(e.event == "not-in-reach" for e in ev)
    rec = art.world.science.record.digs[-1]
    assert rec.ok and rec.depth == pytest.approx(0.08)
    assert math.hypot(rec.x - 8.5, rec.y - 4.5) < 0.06


@pytest.mark.slow
def test_burial_blocked_ahead_approaches_from_another_side(tmp_path: Path):
    """seismometer.r7 on vl2 seed 0: the straight drive of eq. 9 was refused (a hazard seen ahead, the 13 cm
    rock 9 cm from the point); after backing off and looking again the rover finds a stance and buries it."""
    s, art, ev = _product_run(tmp_path, "seismometer.r7", "bury seismometer", "vl2", 0)
    assert s.status == "success", s.failure_reason
    assert any(e.event == "re-approach" for e in ev)
    b = art.world.science.record.burial
    assert b is not None and b.ok and math.hypot(b.x - 9.3, b.y - 4.0) < 0.12  # the fix's error on vl2 at 6 m


@pytest.mark.slow
def test_closeup_whose_turn_is_refused_finds_another_way_into_view(tmp_path: Path, monkeypatch):
    """sample_return.r7 on vl1 seed 3: the turn to face far_patch was refused (a hazard on the left, session 5:
    arm.blocked); a turn the other way round or the rear cameras bring it into view."""
    rover_of_session_12(monkeypatch)  # as when found (tests/run_util.py)
    s, art, ev = _product_run(tmp_path, "sample_return.r7", "sample_soil(far_patch", "vl1", 3)
    assert s.status == "success", s.failure_reason
    imgs = [e for e in ev if e.event == "image" and e.op == "image"]
    assert imgs and all(e.data["target_pixel"] is not None for e in imgs)


@pytest.mark.slow
def test_no_approach_names_the_hazard_in_the_way(tmp_path: Path, monkeypatch):
    """dig.r7 on vl1 seed 0: the dig point is 14 cm from the hazard cells of a rock 40 cm across and 24 cm high
    (rock 21; its edge 2 cm from the point), so every stance with the shoulder within reach puts the vehicle
    (with its 8 cm hazard margin) on it.  The fault is arm.blocked and says where the hazard is, in the
    planner's terms (no solver state).  Since session 15 the hole moves off such a rock when a point near it has
    a stance (tests/test_dig_room.py), and this dig succeeds: the fault's wording is checked with that move off."""
    import rocky7.rover.science_ops as so

    rover_of_session_12(monkeypatch)  # as when found (tests/run_util.py)
    monkeypatch.setattr(so, "room_to_dig", lambda *a, **k: None)
    s, art, ev = _product_run(tmp_path, "dig.r7", "dig patch", "vl1", 0)
    assert s.status == "failed" and s.failure_category == "arm.blocked"
    assert "hazard seen" in s.failure_reason and "stances" in s.failure_reason
    # the nearest hazard is on rock 21: between its edge (22 cm - 19.75 cm = 2 cm from the point) and its centre
    near_cm = float(s.failure_reason.split("the nearest hazard seen is ")[1].split(" cm")[0])
    assert 2.0 <= near_cm <= 22.0
    assert "converge" not in s.failure_reason
    pos = [tuple(float(v) for v in t.split(")")[0].split(", ")) for t in s.failure_reason.split("at (")[1:2]]
    assert pos and math.hypot(pos[0][0] - 8.43, pos[0][1] - 4.71) < 0.25  # on rock 21 (its radius 20 cm)
    assert np.isfinite(s.sim_time_s)


# ---- the approach geometry, by hand ---------------------------------------------------------------------------

def test_dig_reach_ahead_by_hand():
    from rocky7.rover.manipulation import dig_reach_ahead

    assert dig_reach_ahead(0.10) == pytest.approx(0.0, abs=1e-9)  # 0.23 + 0.10 = the whole 33 cm link
    assert dig_reach_ahead(0.08) == pytest.approx(math.sqrt(0.33 ** 2 - 0.31 ** 2), abs=1e-9)  # 11.3 cm
    assert dig_reach_ahead(0.0) == pytest.approx(math.sqrt(0.33 ** 2 - 0.23 ** 2), abs=1e-9)


@pytest.mark.parametrize("goal", [(1.0, 0.5, math.radians(90.0)), (-0.4, 0.3, math.radians(-170.0)),
                                  (0.2, -0.6, 0.0), (0.0, 0.0, math.radians(45.0))])
def test_moves_to_pose_reach_the_goal_pose(goal):
    from rocky7.hardware.vehicle import Pose, Straight, Turn, Vehicle
    from rocky7.rover.manipulation import moves_to_pose

    v = Vehicle()
    start = Pose(0.0, 0.0, math.radians(30.0))
    g = Pose(*goal)
    moves = moves_to_pose(start, g, v)
    assert len(moves) <= 3 and sum(isinstance(m, Straight) for m in moves) <= 1
    assert all(abs(m.angle) <= math.pi + 1e-9 for m in moves if isinstance(m, Turn))
    p = start
    for m in moves:
        p = v.apply(p, m)
    assert (p.x, p.y) == pytest.approx((g.x, g.y), abs=1e-6)
    assert math.remainder(p.heading - g.heading, 2 * math.pi) == pytest.approx(0.0, abs=1e-6)


def test_dig_stances_put_the_hole_ahead_of_the_shoulder_on_its_forward_line():
    from rocky7.hardware.vehicle import Pose
    from rocky7.rover.manipulation import APPROACH_DIRECTIONS, stance_poses

    t = (3.0, 2.0)
    est = Pose(3.0, 1.4, math.radians(90.0))  # 60 cm south of the target
    poses = stance_poses(t, est, dig=True, dig_ahead=0.1131)
    assert len(poses) == len(APPROACH_DIRECTIONS) == 7
    for k, (deg, p) in enumerate(zip(APPROACH_DIRECTIONS, poses)):
        c, s = math.cos(p.heading), math.sin(p.heading)
        qx, qy = p.x + SHOULDER[0] * c - SHOULDER[1] * s, p.y + SHOULDER[0] * s + SHOULDER[1] * c
        ahead = (t[0] - qx) * c + (t[1] - qy) * s
        side = -(t[0] - qx) * s + (t[1] - qy) * c
        assert ahead == pytest.approx(0.1131, abs=1e-9) and side == pytest.approx(0.0, abs=1e-9)
        # the stance stands on the side of the target the direction says: south (-90 deg) rotated by deg
        b = math.atan2(p.y - t[1], p.x - t[0])
        assert math.remainder(b - math.radians(-90.0 + deg), 2 * math.pi) == pytest.approx(0.0, abs=0.3)


def test_view_plans_use_the_rear_cameras_and_both_turn_directions():
    """A point 50 cm to the rover's left on level ground is outside both pairs' views (fisheyes 120 deg across,
    the point at 90 deg off either axis, rocky7/data/camera_model.json).  The plans include a turn left (to face
    it with the front pair) and a turn right (to bring it behind, to the rear pair), each of at most 90 deg plus
    the margin to pass the view's edge, and the face-and-drive of into_view first."""
    from rocky7.hardware.vehicle import Pose, Turn, Vehicle
    from rocky7.rover.calibration import load_model
    from rocky7.rover.manipulation import into_view, view_plans

    pairs = load_model()
    est = Pose(1.0, 1.0, 0.0)
    plans = view_plans((1.0, 1.5), est, pairs, Vehicle())
    assert plans[0] == into_view((1.0, 1.5), est, pairs, Vehicle())
    turns = [p[0].angle for p in plans if len(p) == 1 and isinstance(p[0], Turn)]
    assert any(a > 0 for a in turns) and any(a < 0 for a in turns)
    assert all(abs(a) < math.radians(90.0) for a in turns)  # a 60 deg half view: less than a quarter turn
    assert view_plans((1.5, 1.0), est, pairs, Vehicle()) == []  # 50 cm ahead: in the front pair's view
