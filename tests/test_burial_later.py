"""The buried seismometer judged at the run's end: a later dig over it takes its cover away, a dig elsewhere
leaves it be (the summary kept the cover at burial, whatever came after)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.hardware.arm import PlanarPose
from rocky7.rover.arm import inverse_kinematics
from rocky7.world import science as S
from rocky7.world.terrain import load_terrain
from run_util import run, write_mission


def _down(pose: PlanarPose, x: float, y: float, z: float):
    sol = inverse_kinematics(np.array([x, y, z]), np.array([0.0, 0.0, -1.0]), pose, surface_z=pose.z)
    return sol.pose, sol.joints


def test_a_dig_over_the_seismometer_takes_its_cover_and_a_dig_elsewhere_does_not():
    t = load_terrain("flat", 0)
    w = S.ScienceWorld(t)
    pose, joints = _down(PlanarPose(9.0, 4.6, 0.0, math.pi / 2), 9.0, 5.0, -0.10)
    b = w.bury_seismometer(pose, joints, 0.10)
    assert b.ok and b.cover >= S.MIN_COVER
    # a dig 1.5 m away: nothing over the seismometer changed, the record is the same
    far_pose, far_joints = _down(PlanarPose(7.5, 4.6, 0.0, math.pi / 2), 7.5, 5.0, -0.03)
    w.dig(far_pose, far_joints, 0.03)
    assert w.record.burial == b
    w.dump(far_pose, far_joints)
    assert w.record.burial == b
    # a 3 cm scoop right over it: the hole's centre drops by exactly 3 cm (level soil, the pile 12 cm aside)
    pose2, joints2 = _down(PlanarPose(9.0, 4.6, 0.0, math.pi / 2), 9.0, 5.0, b.surface_z - 0.03)
    w.dig(pose2, joints2, 0.03)
    now = w.record.burial
    assert now.surface_z == pytest.approx(b.surface_z - 0.03, abs=1e-6)
    assert now.cover == pytest.approx(b.cover - 0.03, abs=1e-6)
    assert now.ok is (b.cover - 0.03 >= S.MIN_COVER)
    assert (now.x, now.y, now.top_z, now.bottom_z) == (b.x, b.y, b.top_z, b.bottom_z)
    assert S.summary_counts(w.record)["seismometer_cover_m"] == pytest.approx(b.cover - 0.03, abs=1e-6)
    w.dump(far_pose, far_joints)  # the sample elsewhere
    assert w.record.burial == now
    # a deeper scoop, down past its top: uncovered
    pose3, joints3 = _down(PlanarPose(9.0, 4.6, 0.0, math.pi / 2), 9.0, 5.0, now.surface_z - 0.08)
    w.dig(pose3, joints3, 0.08)
    last = w.record.burial
    assert last.cover == pytest.approx(b.cover - 0.11, abs=1e-6) and last.cover < 0
    assert not last.ok and "a later dig uncovered the seismometer" in last.note
    assert S.summary_counts(w.record)["burial_ok"] is False
    # the sample put back on it: 40 cm^3 over the hole raises the soil again
    w.dump(pose3, joints3)
    assert w.record.burial.cover > last.cover


@pytest.mark.slow
def test_a_mission_that_digs_over_its_seismometer_reports_the_burial_not_ok(tmp_path):
    """Through the executive and the judge: the summary's cover is the end state, and the dig's event says so."""
    m = write_mission(tmp_path, """
bury seismometer at (2 m, 2.45 m) depth 10 cm
dig (2 m, 2.45 m) depth 8 cm
""")
    s, events, _ = run(tmp_path, m, "flat")
    buried = next(e for e in events if e["event"] == "buried")
    dug = next(e for e in events if e["event"] == "dug")
    at_burial = buried["data"]["cover"]
    assert s.status == "success"
    assert dug["data"]["seismometer_cover"] == pytest.approx(s.seismometer_cover_m, abs=1e-4)
    assert s.seismometer_cover_m < at_burial - 0.05  # the dig took most of its 8 cm over it
    assert s.burial_ok is False and "NOT OK" in dug["detail"]
