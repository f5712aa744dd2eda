"""Issue 13, digging: a hole the vehicle cannot stand to dig moves to the nearest point where it can
(``manipulation.room_to_dig``; ``science_ops._ScienceOp._room``).

The wall case is worked by hand below from the stance geometry (``stance_poses``: the hole under the shoulder,
25.5 cm ahead of the vehicle centre and 8.5 cm to its left, ``ArmGeometry.shoulder``; ``dig_reach_ahead`` is 0 at
the 10 cm a burial plans for) and the vehicle's 61 x 49 cm envelope (Table 1) grown by the 4 cm stance clearance.
The run is a product batch tuning case (missions/dig.r7 on mars_nominal seed 13, stereo): arm.blocked before."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rocky7.hardware.vehicle import Pose
from rocky7.rover.manipulation import ROOM_STEP, dig_plan_margin, dig_reach_ahead, room_to_dig
from rocky7.rover.motion_check import HazardMemory

HOLE = (5.0, 5.0)
EST = Pose(5.0, 4.0, math.pi / 2)  # the rover 1 m south of the hole, facing it
CLEARANCE = 0.04


def _wall(gap: float) -> HazardMemory:
    """Hazard points every 1 cm along an east-west line ``gap`` [m] north of the hole, 6 m long."""
    x = np.arange(-300, 301) * 0.01 + HOLE[0]
    return HazardMemory(points=np.column_stack([x, np.full(x.shape, HOLE[1] + gap)]))


def _room(memory: HazardMemory, max_move: float = 0.15):
    return room_to_dig(HOLE, EST, memory, dig_ahead=dig_reach_ahead(0.08 + dig_plan_margin(0.08)),
                       clearance=CLEARANCE, max_move=max_move)


def test_the_stance_geometry_this_file_assumes():
    assert dig_reach_ahead(0.08 + dig_plan_margin(0.08)) == pytest.approx(0.0, abs=1e-9)
    assert ROOM_STEP == pytest.approx(0.03)


def test_a_hole_13_cm_from_a_wall_moves_9_cm_away_from_it():
    """The other stances (``APPROACH_DIRECTIONS`` about the hole from the rover's side, south) face east, north-east,
    west, north-west, south-west, south-east and south: the envelope's northern extent above the hole is
    -0.255 sin h - 0.085 cos h + 0.345 |sin h| + 0.285 |cos h| = 0.200 m facing east (the shoulder's 8.5 cm to the
    left puts the centre 8.5 cm south), 0.205 north-east, 0.325 north-west, 0.370 west and more for the others.
    So a wall 13 cm from the hole leaves no stance; one 13 + r cm away does when r > 7 cm: the first ring of
    candidate holes that does is the third (9 cm), and on it the candidate straight away from the wall (south)."""
    r = _room(_wall(0.13))
    assert r is not None
    x, y, moved = r
    assert moved == pytest.approx(0.09, abs=1e-9)
    assert (x, y) == pytest.approx((HOLE[0], HOLE[1] - 0.09), abs=1e-9)


def test_no_move_when_the_planned_hole_has_a_stance_or_none_near_has_one():
    assert _room(_wall(0.25)) is None  # 25 cm > 20 cm: the stance facing east fits
    assert _room(_wall(0.13), max_move=0.06) is None  # 13 + 6 = 19 cm < 20 cm: no ring within 6 cm fits
    assert _room(HazardMemory()) is None  # nothing seen at all: the planned hole has every stance


def test_a_candidate_on_a_hazard_is_not_taken():
    """Hazard points on the ring's southern candidates too: (5.0, 4.91) and its neighbours within 7.5 cm
    (HOLE_RADIUS 3.5 cm + the clearance) are skipped; the hole moves to another candidate of the ring or beyond,
    never onto the points."""
    m = _wall(0.13)
    m.points = np.vstack([m.points, [[5.0, 4.91]]])
    r = _room(m)
    assert r is not None
    assert math.hypot(r[0] - 5.0, r[1] - 4.91) > 0.075 and r[2] >= 0.09 - 1e-9


# --- the run: missions/dig.r7 on mars_nominal seed 13 (a tuning seed of the product batch), stereo ---------------

def _run(tmp_path: Path, monkeypatch):
    """dig.r7 on mars_nominal seed 13, stereo, on the stereo hazard map before session 23's rock rims (which move
    the run: the dig then has a stance without the move)."""
    from rocky7.harness.run import RunArtifacts, run_mission
    from rocky7.harness.summary import RunSpec
    from run_util import ROOT, stereo_without_rims

    stereo_without_rims(monkeypatch)

    art = RunArtifacts()
    s = run_mission(RunSpec(str(ROOT / "missions" / "dig.r7"), terrain="mars_nominal", seed=13, perception="stereo"),
                    None, artifacts=art)
    return s, art


@pytest.mark.slow
def test_the_dig_beside_a_rock_moves_its_hole_and_digs(tmp_path: Path, monkeypatch):
    s, art = _run(tmp_path, monkeypatch)
    assert s.status == "success", s.failure_reason
    moved = [e for e in art.executive.events if e.event == "dig-site" and "no stance about the hole" in e.detail]
    assert len(moved) == 1 and 0.0 < moved[0].data["moved"] <= 0.15 + 1e-9
    rec = art.world.science.record.digs[-1]
    assert rec.ok
    # where the hole was really dug: near the planned point (8.5, 4.5) m, within the dead reckoning's error and the move
    assert math.hypot(rec.x - 8.5, rec.y - 4.5) < 0.30


@pytest.mark.slow
def test_without_the_move_the_same_dig_finds_no_stance(tmp_path: Path, monkeypatch):
    """The control: the failure the move mends (every stance about the planned hole refused: arm.blocked)."""
    import rocky7.rover.science_ops as so

    monkeypatch.setattr(so, "room_to_dig", lambda *a, **k: None)
    s, _ = _run(tmp_path, monkeypatch)
    assert s.status == "failed" and s.failure_category == "arm.blocked", s.failure_reason
