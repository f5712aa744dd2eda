"""A global fix moves the hazard memory with the estimate (rocky7/rover/motion_check.py, ``HazardMemory.reframe``).

The memory is placed with the pose estimate of its time.  A fix makes the estimate jump by the drift since the last
one; the hazards the rover saw just before it stay where they were relative to the vehicle.  Hand-worked geometry:
the vehicle outline is 61 x 49 cm (Table 1), grown by the 8 cm margin for the check (|y| <= 0.325 m beside it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.hardware.vehicle import Arc, Pose, Straight, Turn
from rocky7.rover.motion_check import SEEN_CELL, HazardMemory, _centres
from rocky7.world.readings import LocalHazards


def _relative(p: np.ndarray, pose: Pose) -> np.ndarray:
    """(k, 2) site points in the vehicle frame of ``pose``."""
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    dx, dy = p[:, 0] - pose.x, p[:, 1] - pose.y
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy])


def _memory() -> tuple[HazardMemory, Pose]:
    """A memory with hazard points, faint cells, contacts, seen and driven ground and a look's pose."""
    m = HazardMemory()
    here = Pose(3.0, 2.0, 0.3)
    ny, nx = 20, 30  # 4 cm cells, 1.2 m ahead x 0.8 m across
    hazard = np.zeros((ny, nx), bool)
    hazard[8:13, 12:17] = True  # a 20 x 20 cm rock 0.48-0.68 m ahead
    hazard[2, 25] = True  # one stray cell: faint only
    m.add_look(here, "front", LocalHazards(0.0, 0.4, 0.04, hazard, np.ones((ny, nx), bool)))
    m.add_drive(here, Straight(-0.2))
    m.add_stop(Pose(2.8, 2.0, 0.3), Turn(0.4))
    assert len(m.points) and len(m.faint) > len(m.points) and len(m.contacts) and len(m.seen) and len(m.driven)
    return m, here


def test_every_point_and_pose_keeps_its_place_relative_to_the_vehicle():
    m, _ = _memory()
    old, new = Pose(2.8, 2.0, 0.3), Pose(2.95, 1.83, 0.3 + math.radians(4.0))  # 23 cm and 4 deg of drift
    before = {k: _relative(getattr(m, k).copy(), old) for k in ("points", "faint", "contacts")}
    look = m.looked_from["front"]
    m.reframe(old, new)
    for k, rel in before.items():
        assert np.allclose(_relative(getattr(m, k), new), rel, atol=1e-12), k
    moved = m.looked_from["front"]
    rel_look = _relative(np.array([[look.x, look.y]]), old)
    assert np.allclose(_relative(np.array([[moved.x, moved.y]]), new), rel_look, atol=1e-12)
    assert moved.heading - new.heading == pytest.approx(look.heading - old.heading)


def test_the_seen_and_driven_cells_move_with_it_to_within_a_cell():
    m, _ = _memory()
    old, new = Pose(2.8, 2.0, 0.3), Pose(2.95, 1.83, 0.3)  # a fix moves the position only
    seen, driven = _centres(m.seen), _centres(m.driven)
    m.reframe(old, new)
    for was, now in ((seen, m.seen), (driven, m.driven)):
        rel_was = np.sort(_relative(np.column_stack(was), old), axis=0)
        rel_now = np.sort(_relative(np.column_stack(_centres(now)), new), axis=0)
        assert len(now) == len(was[0])  # a translation keeps distinct cells distinct
        assert np.abs(rel_now - rel_was).max() <= SEEN_CELL / 2 + 1e-9  # each cell centre within half a cell


def test_the_check_gives_the_same_answer_from_the_new_estimate():
    m, _ = _memory()
    old, new = Pose(2.8, 2.0, 0.3), Pose(2.62, 2.21, 0.3 - math.radians(3.0))
    motions = [Straight(0.5), Straight(-0.3), Turn(0.6), Turn(-0.6), Arc(1.0, 0.4), Arc(-1.0, 0.4)]
    answers = [m.check(old, mo) for mo in motions]
    assert any(a is not None for a in answers) and any(a is None for a in answers)
    m.reframe(old, new)
    for mo, a in zip(motions, answers):
        b = m.check(new, mo)
        assert (a is None) == (b is None), mo
        if a is not None:
            assert b.fraction == pytest.approx(a.fraction, abs=0.02) and b.side == a.side


def test_no_jump_leaves_the_memory_as_it_was():
    m, _ = _memory()
    pts, seen = m.points.copy(), m.seen.copy()
    m.reframe(Pose(2.8, 2.0, 0.3), Pose(2.8, 2.0, 0.3))
    assert np.array_equal(m.points, pts) and np.array_equal(m.seen, seen)


def test_after_a_lander_fix_a_rock_seen_before_it_still_refuses_the_turn_into_it(tmp_path, monkeypatch):
    """run_one_rock.toml: a 30 cm high rock of 20 cm radius at (3.3, 2.0) m.  The rover starts at (2.55, 2.545) m
    facing east, its estimate 30 cm south of the truth (the drift since the last fix).  It looks (ORACLE): the rock
    goes into the memory where that estimate puts it, 30 cm south of the truth.  It drives 0.75 m east, to beside
    the rock (its right side 10 cm from the rock's), and a lander fix puts the estimate back on the truth.  A 70 deg
    turn to the right about the nominal axis (16.5 cm behind the centre) swings the front right corner (0.53 m
    from the axis) into the rock (0.37-0.77 m from the axis).  With the memory moved with the fix it is refused;
    left where it was (the rock 0.66 m and more from the axis, beyond the grown corner's 0.64 m) the turn is made
    and hits the rock."""
    from rocky7.rover.motion_check import HazardMemory as HM
    from test_nav_obstacles import _executive

    def attempt(folder):
        folder.mkdir()
        ex, world = _executive(folder, "(2.55 m, 2.545 m) heading 0 deg")
        ex.initialize()
        ex.estimator.pose = Pose(2.55, 2.245, ex.estimator.pose.heading)  # 30 cm of drift
        ex.perceive("front")
        assert len(ex.hazards.points)
        assert ex.ctx.move(Straight(0.75)).completed
        assert ex.localize() is None
        assert ex.estimator.pose.y == pytest.approx(2.545, abs=0.03)  # the lander fix (sigma of a few mm)
        return ex.ctx.move(Turn(-math.radians(70.0))), world

    out, world = attempt(tmp_path / "moved")
    assert out.refused and "hazard seen right" in out.reason and world.collisions == 0
    monkeypatch.setattr(HM, "reframe", lambda self, old, new: None)  # the memory as it was before the change
    out, world = attempt(tmp_path / "left")
    assert not out.refused and not out.completed and world.collisions == 1
