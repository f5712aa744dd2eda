"""A stance the hazard map gives no straight way to is reached by a navigation episode (issue 13, "manipulation
that brings its target into reach itself"): ``science_ops._ScienceOp.reach`` and ``motion_check.clear_at``."""

import json
import math

import numpy as np
import pytest

from rocky7.constants import VEHICLE_LENGTH, VEHICLE_WIDTH
from rocky7.hardware.vehicle import Pose
from rocky7.rover.motion_check import HazardMemory


def test_clear_at_is_the_vehicle_envelope_grown_by_the_margin():
    m = HazardMemory()
    assert m.clear_at(Pose(0.0, 0.0, 0.0))  # nothing remembered
    hl, hw = VEHICLE_LENGTH / 2.0, VEHICLE_WIDTH / 2.0  # 30.5 x 24.5 cm
    m.points = np.array([[hl + 0.06, 0.0]])  # 6 cm ahead of the front face
    assert m.clear_at(Pose(0.0, 0.0, 0.0), margin=0.04)
    assert not m.clear_at(Pose(0.0, 0.0, 0.0), margin=0.08)
    # facing north, the same point lies 36.5 cm to the vehicle's right: outside its side (24.5 + 8 cm)
    assert m.clear_at(Pose(0.0, 0.0, math.pi / 2), margin=0.08)
    # a contact point counts as well, whatever motion left it
    m.points = np.zeros((0, 2))
    m.contacts, m.contact_kind = np.array([[0.0, hw + 0.02]]), np.array([2], np.int8)
    assert not m.clear_at(Pose(0.0, 0.0, 0.0), margin=0.04)
    assert m.clear_at(Pose(0.0, 0.0, 0.0), margin=0.0)


@pytest.mark.slow
def test_seismometer_vl2_seed19_reaches_a_stance_round_the_rocks(tmp_path, monkeypatch):
    """missions/seismometer.r7 on vl2 seed 19 with ORACLE perception: at the quiet spot the positioning for the
    burial was refused, and the straight way (turn, drive, turn) to every other stance around the target crossed
    hazards: "no approach for the arm" (arm.blocked) at line 20.  Reaching a stance by a navigation episode (to
    its lead point, then onto its line), the rover buries the seismometer and the mission succeeds, touching no
    rock."""
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec
    from rocky7.rover import science_ops
    from run_util import rover_of_session_12

    rover_of_session_12(monkeypatch)  # found on session 12's rover (with the look at the hole it gets there otherwise)
    spec = RunSpec("missions/seismometer.r7", terrain="vl2", seed=19, perception="oracle")
    with monkeypatch.context() as m:
        m.setattr(science_ops, "MAX_STANCE_DRIVES", 0)
        lit = run_mission(spec, None)
    assert lit.status == "failed" and lit.failure_category == "arm.blocked"
    assert "no approach for the arm" in lit.failure_reason and lit.failed_source.endswith(":20:1")
    out = tmp_path / "run"
    fixed = run_mission(spec, out)
    assert fixed.status == "success" and fixed.collisions == 0, fixed.failure_reason
    ev = [json.loads(line) for line in (out / "events.jsonl").read_text(encoding="utf-8").splitlines()]
    drives = [e for e in ev if e["event"] == "re-approach" and "its straight way refused: navigation to" in e["detail"]]
    assert 1 <= len(drives) <= science_ops.MAX_STANCE_DRIVES
