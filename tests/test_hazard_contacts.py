"""A motion the world stopped is a sensor reading: contact points where the vehicle met something
(rocky7/rover/motion_check.py, ``HazardMemory.add_stop``).

Hand-worked geometry: the vehicle outline is 61 x 49 cm (Table 1), grown by the 8 cm margin for the check
(|x| <= 0.385, |y| <= 0.325); the nominal rotation axis 16.5 cm behind the centre, the front corners on
hypot(0.47, 0.245) = 0.530 m about it.  STOP_REACH = 3 cm, STOP_SPACING = 2 cm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.hardware.vehicle import Arc, Pose, Straight, Turn
from rocky7.rover.motion_check import HazardMemory
from rocky7.world.readings import LocalHazards
from run_util import rover_of_session_12


def test_a_stopped_straight_remembers_the_front_face_and_no_look_erases_it():
    m = HazardMemory()
    m.add_stop(Pose(0.0, 0.0, 0.0), Straight(0.5))
    c = m.contacts
    face = c[np.isclose(c[:, 0], 0.305 + 0.03)]
    # the front face 3 cm ahead: 26 points 0.49 / 25 = 1.96 cm apart, from y = -0.245 to +0.245
    assert len(face) == 26 and face[:, 1].min() == pytest.approx(-0.245) and face[:, 1].max() == pytest.approx(0.245)
    # and the sides' last 3 cm: one more side point on each side beyond x = 0.305 - 0.03 (0.2853 + 3 cm; the side
    # points 0.61 / 31 = 1.97 cm apart)
    assert len(c) == 28 and c[:, 0].min() > 0.305 and c[:, 0].max() == pytest.approx(0.335)
    stop = Pose(0.0, 0.0, 0.0)
    r = m.check(stop, Straight(0.2))
    assert r is not None and r.side == "ahead"
    assert m.check(stop, Straight(-0.25)) is None  # backing away is free
    # backed off 25 cm: the grown front (-0.25 + 0.385 = 0.135) reaches the nearest point, the side point at
    # x = 0.3153, after 0.1803 m: at the next pose sampled every centimetre, 0.19 m of 0.25 (76 %)
    back = Pose(-0.25, 0.0, 0.0)
    r = m.check(back, Straight(0.25))
    assert r is not None and r.fraction == pytest.approx(0.76)
    assert m.check(back, Straight(0.1)) is None  # the grown front reaches only x = 0.235
    # a look that sees that ground clear (the stereo look that missed the rock) does not erase the contact
    ny, nx = 20, 20  # 4 cm cells, 0.8 m ahead x 0.8 m across
    m.add_look(back, "front", LocalHazards(0.0, 0.4, 0.04, np.zeros((ny, nx), bool), np.ones((ny, nx), bool)))
    assert len(m.contacts) == 28 and m.check(back, Straight(0.25)) is not None
    # forgotten beyond the memory's radius, like every hazard
    m.add_look(Pose(5.0, 0.0, 0.0), "front", None)
    m.add_look(Pose(5.0, 0.0, 0.0), "front", LocalHazards(0.0, 0.4, 0.04, np.zeros((ny, nx), bool),
                                                          np.zeros((ny, nx), bool)))
    assert len(m.contacts) == 0


def test_a_stopped_backward_straight_remembers_the_rear_face():
    m = HazardMemory()
    m.add_stop(Pose(1.0, 2.0, math.pi / 2), Straight(-0.3))  # facing north, backing south
    c = m.contacts
    assert len(c) == 28 and np.allclose(c[:, 1].min(), 2.0 - 0.335) and c[:, 1].max() < 2.0 - 0.305
    assert m.check(Pose(1.0, 2.0, math.pi / 2), Straight(0.25)) is None
    assert m.check(Pose(1.0, 2.0, math.pi / 2), Straight(-0.1)) is not None


def test_a_stopped_turn_remembers_the_leading_front_parts():
    """A left turn stopped: continued by 3 cm at the front corners (0.0566 rad about the axis), the front face's
    right part (y < -0.031 m: 0.47 cos d - y sin d > 0.47 + 0.001) and the left side's front half leave the
    outline; nothing behind the centre is remembered."""
    m = HazardMemory()
    stop = Pose(0.0, 0.0, 0.0)
    m.add_stop(stop, Turn(0.8))
    c = m.contacts
    assert len(c) and (c[:, 0] > 0).all()
    front = c[c[:, 0] > 0.306]
    # (the face points with y < -0.031 m before the 3 cm, carried 0.47 sin d = 2.66 cm to the left: y < -0.45 cm)
    assert len(front) and front[:, 1].max() < -0.0045
    left = c[c[:, 1] > 0.246]
    assert len(left) and left[:, 0].min() > 0.0
    assert m.check(stop, Turn(0.3)) is not None  # the same way again: into it
    assert m.check(stop, Straight(-0.25)) is None  # backing away
    # backed off 25 cm, the front-face points are 0.72 m and more from the axis: beyond the grown corners'
    # 0.639 m, no turn reaches them; the left side's points still lie beside the vehicle
    back = Pose(-0.25, 0.0, 0.0)
    r = m.check(back, Turn(-0.8))
    assert r is None or r.y > 0.245


def test_only_a_stop_adds_contacts():
    m = HazardMemory()
    m.add_stop(Pose(0, 0, 0), Straight(0.0))
    m.add_stop(Pose(0, 0, 0), Turn(0.0))
    assert len(m.contacts) == 0 and m.check(Pose(0, 0, 0), Straight(1.0)) is None


def test_the_executive_remembers_a_stop_and_refuses_the_same_motion(tmp_path):
    """run_one_rock.toml: a 30 cm rock of 20 cm radius at (3.3, 2.0) m; the rover at (2.55, 2) m facing it (its
    front 0.245 m from the rock's edge).  With a memory that believes the ground seen and clear (as a look that
    missed the rock leaves it), a 0.5 m drive is made and the world stops it against the rock; the executive
    remembers contact points just ahead of the front, so the same drive again is refused without touching the
    rock, and backing away is made."""
    from test_nav_obstacles import _executive

    ex, world = _executive(tmp_path, "(2.55 m, 2 m) heading 0 deg")
    ex.initialize()
    ny, nx = 75, 50
    ex.hazards.add_look(ex.estimator.pose, "front", LocalHazards(0.0, 1.5, 0.04, np.zeros((ny, nx), bool),
                                                                 np.ones((ny, nx), bool)))
    first = ex.ctx.move(Straight(0.5))
    assert not first.completed and not first.refused and "collision" in first.reason and world.collisions == 1
    c = ex.hazards.contacts
    stop = ex.estimator.pose
    assert 3.1 < stop.x + 0.305 < 3.3  # the front stopped at the rock (its outline above the soil starts there)
    assert len(c) == 28 and c[:, 0].max() == pytest.approx(stop.x + 0.335, abs=0.01)  # 3 cm beyond the front
    again = ex.ctx.move(Straight(0.5))
    assert again.refused and "stopped by a rock from this very place" in again.reason and world.collisions == 1
    ex.hazards.stops.clear()  # the contact points alone refuse it too
    assert "hazard seen ahead" in ex.hazards.check(ex.estimator.pose, Straight(0.5)).text("straight")
    back = ex.ctx.move(Straight(-0.25))
    assert back.completed and world.collisions == 1


def test_contacts_hold_for_the_motions_that_meet_them_the_same_way():
    """A forward straight's contacts (the whole front face; the rock may touch only part of it) refuse forward
    translations, not turns nor backing; a left turn's (its leading corners) refuse left turns and translations
    into them, not right turns."""
    m = HazardMemory()
    stop = Pose(0.0, 0.0, 0.0)
    m.add_stop(stop, Straight(0.5))
    assert m.check(stop, Straight(0.1)) is not None
    assert m.check(stop, Arc(1.0, 0.25)) is not None  # a forward arc meets the front face too
    assert m.check(stop, Turn(0.5)) is None and m.check(stop, Turn(-0.5)) is None
    assert m.check(stop, Straight(-0.25)) is None
    t = HazardMemory()
    t.add_stop(stop, Turn(0.8))
    assert t.check(stop, Turn(0.3)) is not None
    assert t.check(stop, Straight(0.25)) is not None  # its points just ahead of the front face's right part
    assert t.check(stop, Turn(-0.3)) is None


@pytest.mark.slow
def test_vl2_seed_224_goes_round_the_rock_it_stopped_against(tmp_path):
    """bench_nav vl2 seed 224 (tuning set), stereo: session 5's code failed it with "4 motions stopped without
    progress (collision: chassis hit rock N)" (bench/RESULTS-nav.md); with the stopped motions remembered as
    contact points the navigator's next moves toward the same place are refused, it turns its search way, and
    the goal is reached (oracle perception reaches the same goal untouched)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import bench_nav

    case = bench_nav.make_case("vl2", 224)
    r = bench_nav.run_case((case, "stereo", str(tmp_path)))
    assert r["status"] == "success", r["reason"]


def _blob(*corners: tuple[int, int]) -> LocalHazards:
    """A look's map of 4 cm cells, 0.8 m ahead x 0.8 m across, all seen, hazard in the 2 x 2 cells from each
    (i0, j0)."""
    hz = np.zeros((20, 20), bool)
    for i0, j0 in corners:
        hz[j0:j0 + 2, i0:i0 + 2] = True
    return LocalHazards(0.0, 0.4, 0.04, hz, np.ones((20, 20), bool))


def test_the_ground_the_vehicle_drove_over_holds_no_hazard():
    """``HazardMemory.add_drive``: hand-worked.  A look from the origin facing +x sees two 2 x 2 blobs of 4 cm cells
    (area 64 cm^2, above MIN_BLOB): one on the centre line, u 0.60-0.68 m, v -0.04..0.04 m; one to the left,
    v 0.20-0.28 m.  The vehicle then drives 0.5 m straight ahead: its outline inset by 5 cm (|u| <= 0.255,
    |v| <= 0.195 about the centre) covers x 0-0.755 m, |y| <= 0.195 m, so the 5 cm cells holding the first blob's
    points (centres x 0.625 / 0.675, y -0.025 / 0.025) are driven over and the blob is forgotten; the second
    blob's cells (centres y 0.225 / 0.275) are not, and it stays.  A later look reporting the first blob again
    adds nothing; a contact point on the driven ground is kept."""
    m = HazardMemory()
    here = Pose(0.0, 0.0, 0.0)
    m.add_look(here, "front", _blob((15, 9), (15, 15)))
    assert len(m.points) == 8
    m.add_stop(Pose(0.3, 0.0, 0.0), Straight(0.3))  # contact points on the face 3 cm ahead, x = 0.635
    contacts = len(m.contacts)
    m.add_drive(here, Straight(0.5))
    assert len(m.points) == 4 and np.all(m.points[:, 1] > 0.2)  # only the blob to the left is remembered
    assert len(m.contacts) == contacts  # the wheels' stop is not erased by the track
    # from x = 0.5 the first blob again (u 0.08-0.16: on the track, not added) and one beyond the track's end
    # (u 0.32-0.40: x 0.82-0.90, remembered); the blob to the left lies in cells this look saw clear: replaced
    m.add_look(Pose(0.5, 0.0, 0.0), "front", _blob((2, 9), (8, 9)))
    assert len(m.points) == 4 and np.all(m.points[:, 0] > 0.8)


def test_vl2_seed_303_stereo_a_hazard_seen_where_the_vehicle_stood(tmp_path, monkeypatch):
    """bench_nav vl2 seed 303 (tuning set), stereo: after touching rock 35 at (8.32, 3.11) the rear cameras' look
    reported a hazard at (8.18, 2.79), where the vehicle's centre had stood 10 s before; with it the back-off and
    both turns were refused, the straight ahead met the contact points, and the rover gave up ("12 motions
    refused without progress").  Remembering the ground it drove over as free, it backs off and arrives.

    The stereo pipeline is the one of the time (the mean height per cell, no support test, uniqueness 1.1): with
    session 12's the false hazard is not reported at all, and the rover arrives with or without the track; so are
    a stop's contact points (a trailing wheel's stop leaves them on the leading face, as then).
    The contact points are kept on the whole face here (``TOUCH_NEAR`` 0: no narrowing to the looks' hazard
    cells), as when this failure was found: narrowed, the first stop (rock 77, met by the left side of an arc)
    sends the rover round rock 77 the other way, where it meets rock 108, which stereo missed, side-on and gives
    up with "4 motions stopped" - a run that never comes to the place this test is about."""
    import sys
    from pathlib import Path

    import rocky7.rover.motion_check as motion_check

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import bench_nav

    monkeypatch.setattr(motion_check, "TOUCH_NEAR", 0.0)
    monkeypatch.setattr(HazardMemory, "_trailing", lambda self, motion, stalled: [])  # no trailing-wheel contacts
    _stereo_before_session_12(monkeypatch)
    case = bench_nav.make_case("vl2", 303)
    r = bench_nav.run_case((case, "stereo", str(tmp_path)))
    assert r["status"] == "success", r["reason"]
    monkeypatch.setattr(HazardMemory, "add_drive", lambda self, pose, motion: None)
    r = bench_nav.run_case((case, "stereo", str(tmp_path / "no-track")))
    assert r["status"] == "failed" and "12 motions refused without progress" in r["reason"]


def _stereo_before_session_12(monkeypatch) -> None:
    """The onboard stereo pipeline as it was before session 12: the mean height of a cell's points, no support
    test (``drop_unsupported``), uniqueness ratio 1.1 (and no height allowance, nor session 13's tracking of the
    gyro's bias, which move the run)."""
    import functools

    from rocky7.rover.vision import pipeline
    from rocky7.rover.vision.elevation import ElevationMap

    def mean_map(points, grid, min_points=1):
        p = points.reshape(-1, 3)
        p = p[np.isfinite(p).all(axis=1)]
        ny, nx = grid.shape
        i = np.floor((p[:, 0] - grid.x_min) / grid.cell).astype(np.int64)
        j = np.floor((p[:, 1] + grid.y_half) / grid.cell).astype(np.int64)
        ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        cnt = np.bincount(j[ok] * nx + i[ok], minlength=nx * ny)
        tot = np.bincount(j[ok] * nx + i[ok], weights=p[ok, 2], minlength=nx * ny)
        with np.errstate(invalid="ignore", divide="ignore"):
            h = np.where(cnt >= min_points, tot / np.maximum(cnt, 1), np.nan)
        return ElevationMap(grid, h.reshape(ny, nx).astype(np.float32), cnt.reshape(ny, nx).astype(np.int32))

    rover_of_session_12(monkeypatch)
    monkeypatch.setattr(pipeline, "PipelineConfig", functools.partial(pipeline.PipelineConfig, uniqueness=1.1,
                                                                     support_needed=0))
    monkeypatch.setattr(pipeline, "elevation_map", mean_map)


def _one_cell(i: int, j: int) -> LocalHazards:
    """A look's map of 4 cm cells, 0.8 m ahead x 0.8 m across, all seen, one hazard cell (i, j): centred at
    x = (i + 0.5) 0.04, y = -0.4 + (j + 0.5) 0.04 in the look's frame; 16 cm^2, under MIN_BLOB (50 cm^2), so not
    remembered as a hazard point - only as a faint one."""
    hz = np.zeros((20, 20), bool)
    hz[j, i] = True
    return LocalHazards(0.0, 0.4, 0.04, hz, np.ones((20, 20), bool))


def test_a_stop_keeps_the_part_of_the_face_nearest_the_looks_hazard_cells():
    """A forward straight stopped at (0, 0) heading 0; the last look (from there) saw one small hazard cell at
    (0.38, 0.18) m, beside the front left corner.  The face 3 cm ahead (x = 0.335, 26 points 1.96 cm apart from
    y = -0.245) comes nearest it at y = 0.1862 (dx 0.045: d = 0.0454 m); kept are the outline points within
    TOUCH_BAND (6 cm) of that: the face points with (y - 0.18)^2 <= 0.1054^2 - 0.045^2, y >= 0.0847 (the 9 of
    y = 0.0882 .. 0.245), and the left side's point at (0.3153, 0.245) (d = 0.0917), not the right side's: 10."""
    m = HazardMemory()
    stop = Pose(0.0, 0.0, 0.0)
    m.add_look(stop, "front", _one_cell(9, 14))
    assert len(m.points) == 0 and len(m.faint) == 1 and m.faint[0] == pytest.approx([0.38, 0.18])
    m.add_stop(stop, Straight(0.5))
    c = m.contacts
    assert len(c) == 10 and c[:, 1].min() == pytest.approx(0.0882) and c[:, 1].max() == pytest.approx(0.245)
    assert m.check(stop, Straight(0.2)) is not None  # straight on: into the kept part
    # 35 cm to the right the grown envelope spans y -0.675 .. -0.025: clear of the kept points (the whole face,
    # down to y = -0.245, refused this before)
    right = Pose(0.0, -0.35, 0.0)
    assert m.check(right, Straight(0.3)) is None


def test_a_stop_keeps_the_whole_face_without_a_hazard_cell_near_it():
    """No hazard cell within TOUCH_NEAR (30 cm) of the outline points: the whole face is kept (28 points, as
    without any look).  The cell at (0.70, 0.0): 0.365 m from the face's middle."""
    m = HazardMemory()
    stop = Pose(0.0, 0.0, 0.0)
    m.add_look(stop, "front", _one_cell(17, 10))
    assert m.faint[0] == pytest.approx([0.70, 0.02])
    m.add_stop(stop, Straight(0.5))
    assert len(m.contacts) == 28
    assert m.check(Pose(0.0, -0.35, 0.0), Straight(0.3)) is not None  # the face's right part reaches y = -0.245


def test_faint_cells_follow_the_looks_and_the_track():
    """Faint hazard cells are replaced where a later look saw the ground (within MAX_RANGE), forgotten on ground
    the vehicle drove over, and none is taken beyond MAX_RANGE (1.3 m)."""
    m = HazardMemory()
    m.add_look(Pose(0.0, 0.0, 0.0), "front", _one_cell(9, 14))
    assert len(m.faint) == 1
    m.add_look(Pose(0.0, 0.0, 0.0), "front", LocalHazards(0.0, 0.4, 0.04, np.zeros((20, 20), bool),
                                                          np.ones((20, 20), bool)))
    assert len(m.faint) == 0  # seen clear
    m.add_look(Pose(0.0, 0.0, 0.0), "front", _one_cell(9, 14))
    m.add_drive(Pose(0.0, 0.18, 0.0), Straight(0.3))  # the outline (inset 5 cm) covers (0.38, 0.18) at the end
    assert len(m.faint) == 0
    m.add_look(Pose(-1.0, 0.0, 0.0), "front", _one_cell(9, 14))  # 0.38 m ahead: taken
    far = np.zeros((20, 40), bool)
    far[10, 35] = True  # 1.42 m ahead: beyond MAX_RANGE (a look 2 m to the left, not over the first cell)
    m.add_look(Pose(-1.0, 2.0, 0.0), "front", LocalHazards(0.0, 0.4, 0.04, far, np.ones((20, 40), bool)))
    assert len(m.faint) == 1


@pytest.mark.slow
def test_marsyard_tour_vl1_seed_10_goes_round_the_rock_it_touched(tmp_path):
    """missions/marsyard_tour.r7 on vl1 seed 10 (tuning set), stereo: on the way to the way-point of line 36 an
    arc stopped against rock 47 at the vehicle's front left corner (stereo had seen it only in part); the whole
    front face remembered, its right part refused every way round on the right, and the goto failed with
    "12 motions refused without progress" (nav.no_path).  With the contact points narrowed to the part of the
    face beside the hazard cells the looks saw, the rover goes round and the mission succeeds."""
    from run_util import ROOT

    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    s = run_mission(RunSpec(str(ROOT / "missions" / "marsyard_tour.r7"), terrain="vl1", seed=10, perception="stereo"),
                    tmp_path / "run", figures="record")
    assert s.status == "success", (s.failure_category, s.failure_reason)
    assert s.failure_category is None


def test_a_stopped_turn_keeps_its_side_points_and_narrows_its_face():
    """A left turn stopped at (0, 0) heading 0 (test_a_stopped_turn_remembers_the_leading_front_parts: the front
    face's right part and the left side's front half); a small hazard cell seen at (0.38, -0.22), beside the front
    right corner.  The face points are narrowed to those near it: the nearest lies about 4.5 cm from it (the face
    3 cm ahead, turned 0.0566 rad), those kept within 6 cm more, so 10.5 cm: none with y above -0.22 + 0.105 =
    -0.115 m; the left side's points, which the cell says nothing of, are all kept."""
    whole = HazardMemory()
    whole.add_stop(Pose(0.0, 0.0, 0.0), Turn(0.8))
    m = HazardMemory()
    m.add_look(Pose(0.0, 0.0, 0.0), "front", _one_cell(9, 4))
    assert m.faint[0] == pytest.approx([0.38, -0.22])
    m.add_stop(Pose(0.0, 0.0, 0.0), Turn(0.8))
    front_w, front = whole.contacts[whole.contacts[:, 0] > 0.306], m.contacts[m.contacts[:, 0] > 0.306]
    left_w, left = whole.contacts[whole.contacts[:, 1] > 0.246], m.contacts[m.contacts[:, 1] > 0.246]
    assert len(left) == len(left_w) > 0
    assert 0 < len(front) < len(front_w) and front[:, 1].max() < -0.115


def test_a_turn_stopped_by_a_rear_wheel_remembers_that_wheel_not_the_front():
    """Each wheel has its own motor controller (an LM629 per wheel, Table 3): the one whose wheel met the rock stalls
    first (``DriveReport.stalled``).  A left turn about the nominal axis (16.5 cm behind the centre) moves the right
    rear wheel (centre (-0.24, -0.205), box x -0.305..-0.175, y -0.245..-0.165) forward and outward to the right, so a
    rock stopping it stands at the right side's rear stretch: the points go there (the box grown by 4 cm: x -0.345..
    -0.135), 3 cm of the turn on (0.03 / 0.53 rad), not on the front half.  Turning on left is refused; the
    straights ahead and back and the turn right are not (the front half's points refused the straight ahead)."""
    stop = Pose(0.0, 0.0, 0.0)
    m = HazardMemory()
    m.add_stop(stop, Turn(0.5), ("right_end",))
    m.stops.clear()  # the contact points alone (the same turn from the stop itself is refused anyway: stopped_from)
    c = m.contacts
    assert len(c) >= 4
    assert c[:, 0].min() > -0.345 and c[:, 0].max() < -0.135 and np.all(np.abs(c[:, 1] + 0.25) < 0.01)
    assert m.check(stop, Turn(0.3)) is not None and m.check(stop, Turn(0.3)).side == "right"
    assert m.check(stop, Straight(0.3)) is None and m.check(stop, Straight(-0.3)) is None
    assert m.check(stop, Turn(-0.3)) is None
    front = HazardMemory()
    front.add_stop(stop, Turn(0.5))  # the wheels not known: the front half
    assert front.contacts[:, 0].min() > 0.0 and front.check(stop, Straight(0.3)) is not None
    # a front wheel stalled: the front half as before
    steer = HazardMemory()
    steer.add_stop(stop, Turn(0.5), ("right_steer",))
    assert np.array_equal(steer.contacts, front.contacts)


def test_a_backward_drive_stopped_by_a_front_wheel_leaves_its_points_at_that_wheel():
    """A backward straight stopped with the left front (steering) wheel's controller stalled: the vehicle slid
    against a rock beside its front left, and the rear face met nothing (on the product batch's tuning runs the
    rear-face points of such stops lay a median 0.49 m from where the wheel met the rock).  The points go on that
    wheel's stretch of the outline, 3 cm outside it: the wheel's box (centre (0.24, 0.205) m, 13 x 8 cm) grown by
    4 cm reaches x 0.135-0.345 and y 0.125-0.285 - the left side (y 0.245 + 0.03) from x 0.135 to the corner and the
    front face (x 0.305 + 0.03) from y 0.125 to it.  They refuse the forward drive that would push the wheel into the
    rock, not the backward one."""
    m = HazardMemory()
    m.add_stop(Pose(0.0, 0.0, 0.0), Straight(-0.25), ("left_steer",))
    m.stops.clear()  # the contact points alone (the same drive from the stop itself is refused anyway: stopped_from)
    c = m.contacts
    assert len(c) > 5 and (m.contact_kind == 1).all()
    side = np.isclose(c[:, 1], 0.275)
    face = np.isclose(c[:, 0], 0.335)
    assert (side | face).all()
    assert (c[side, 0] >= 0.135 - 1e-9).all() and (c[side, 0] <= 0.335 + 1e-9).all()
    assert (c[face, 1] >= 0.125 - 1e-9).all() and (c[face, 1] <= 0.275 + 1e-9).all()
    assert m.check(Pose(0.0, 0.0, 0.0), Straight(-0.10)) is None
    assert m.check(Pose(0.0, 0.0, 0.0), Straight(0.10)) is not None
    # a forward drive stopped by the same wheel met the rock with its leading face: points ahead of the outline
    # (x 0.305-0.335: the face and the sides' last 3 cm), as before
    f = HazardMemory()
    f.add_stop(Pose(0.0, 0.0, 0.0), Straight(0.25), ("left_steer",))
    assert len(f.contacts) and (f.contacts[:, 0] > 0.305).all() and (f.contact_kind == 1).all()


@pytest.mark.slow
def test_sample_return_vl1_seed14_backs_away_from_a_rock_beside_its_front(monkeypatch):
    """missions/sample_return.r7 on vl1 seed 14 with stereo: at (5.7, 7.6) a turn, then a backward straight were
    stopped against rock 44 (21 cm high, beside the front right), the backward one by a front wheel, and its
    points on the rear face - 0.65 m from any rock - refused every way back: "12 motions refused without
    progress".  With the points at the stalled wheel the rover gets away and the mission succeeds."""
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    rover_of_session_12(monkeypatch)  # as when found
    spec = RunSpec("missions/sample_return.r7", terrain="vl1", seed=14, perception="stereo")
    with pytest.MonkeyPatch.context() as m:
        m.setattr(HazardMemory, "_trailing", lambda self, motion, stalled: [])
        lit = run_mission(spec, None)
    assert lit.status == "failed" and "12 motions refused without progress" in lit.failure_reason
    fixed = run_mission(spec, None)
    assert fixed.status == "success", fixed.failure_reason


def test_envelope_depth_is_the_distance_inside_the_grown_box():
    # the outline's half sizes 0.305 x 0.245 m (Table 1's 61 x 49 cm), grown by 8 cm: 0.385 x 0.325 m
    from rocky7.rover.motion_check import envelope_depth

    d = envelope_depth(np.array([0.375, 0.0, 0.2, 0.39]), np.array([0.0, 0.33, 0.1, 0.0]), 0.08)
    assert d == pytest.approx([0.01, -0.005, 0.185, -0.005])  # 1 cm in ahead; 0.5 cm out beside; 18.5 cm; out


def test_the_same_motion_from_where_it_was_stopped_is_refused_and_only_that():
    """A stopped motion asked again from where it stopped (within 1 cm and 0.01 rad) meets the same rock: refused,
    whatever the contact points say.  Another kind or sense of motion, or the same one from 2 cm away, is left to
    the contact points; a global fix carries the stop's place along with the vehicle."""
    from rocky7.rover.motion_check import same_way

    m = HazardMemory()
    stop = Pose(1.0, 2.0, 0.5)
    m.add_stop(stop, Straight(-0.25), ("left_steer",))  # the trailing-wheel case: its points refuse forward drives
    r = m.check(stop, Straight(-0.10))
    assert r is not None and r.stopped_here and r.side == "behind" and (r.x, r.y) == (1.0, 2.0)
    assert "stopped by a rock from this very place" in r.text("straight -0.100 m")
    near = Pose(1.0 + 0.007, 2.0, 0.5 + 0.009)
    assert m.check(near, Straight(-0.5)).stopped_here
    assert m.check(Pose(1.0, 2.02, 0.5), Straight(-0.10)) is None  # 2 cm away: the contact points only
    assert m.check(Pose(1.0, 2.0, 0.52), Straight(-0.10)) is None  # 0.02 rad round
    assert m.check(stop, Turn(0.3)) is None and m.check(stop, Arc(-1.0, -0.25)) is None  # other motions
    # an arc stopped: the same arc (and an arc to the same side) refused, the other side's not
    a = HazardMemory()
    a.add_stop(stop, Arc(1.0, 0.25))
    a.contacts = a.contacts[:0]
    a.contact_kind = a.contact_kind[:0]
    assert a.check(stop, Arc(2.0, 0.1)).stopped_here and a.check(stop, Arc(-1.0, 0.25)) is None
    # a fix moves the estimate 30 cm east and turns it 0.1 rad: the stop keeps its place beside the vehicle
    new = Pose(1.3, 2.0, 0.6)
    m.reframe(stop, new)
    assert m.check(new, Straight(-0.1)).stopped_here and m.check(stop, Straight(-0.1)) is None
    assert same_way(Turn(0.2), Turn(0.5)) and not same_way(Turn(0.2), Turn(-0.2))
    assert not same_way(Straight(0.1), Arc(1.0, 0.1)) and not same_way(Straight(0.0), Straight(0.0))

