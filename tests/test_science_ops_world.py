"""World side of the science ops (rocky7/world/science.py), standalone: digging through the soil API,
dumping at the lander, seismometer burial and its end state, the spectrometer's true view, images.

Every expected value is computed here from the terrain (its heights and rock table) or by hand."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rocky7.hardware.arm import ArmJoints, PlanarPose, forward_kinematics
from rocky7.rover.arm import inverse_kinematics
from rocky7.hardware.scoops import SCOOP_CAPACITY, Holding
from rocky7.science.spectrometer import disc_overlap_fraction
from rocky7.world import science as S
from rocky7.world.terrain import load_terrain
from run_util import level_site_toml

ROCKS_TOML = level_site_toml("science_rocks", "Level soil with two explicit rocks (science tests)",
                             [dict(x=2.0, y=2.0, diameter=0.30, height=0.10, material="calcite"),
                              dict(x=1.0, y=3.0, diameter=0.20, height=0.08, material="basalt")])


@pytest.fixture(scope="module")
def rocks_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("terr") / "science_rocks.toml"
    p.write_text(ROCKS_TOML, encoding="utf-8")
    return p


def _terrain(path: Path, **kw):
    return load_terrain(path, 0, lander=(0.5, 0.5), start=(0.5, 1.5), **kw)


def _flat():
    return load_terrain("flat", 0)


def _down_solution(pose: PlanarPose, x: float, y: float, z: float):
    """Arm joints that put the hub at (x, y, z) looking straight down, and the pose they need."""
    sol = inverse_kinematics(np.array([x, y, z]), np.array([0.0, 0.0, -1.0]), pose, surface_z=pose.z)
    return sol.pose, sol.joints


def test_dig_removes_soil_to_depth_and_conserves_volume():
    t = _flat()
    w = S.ScienceWorld(t)
    pose, joints = _down_solution(PlanarPose(7.5, 5.0, 0.0, math.pi / 2), 7.5, 5.4, -0.08)
    total_before = float(np.asarray(t.soil, float).sum())
    rec = w.dig(pose, joints, 0.08)
    assert rec.ok and rec.depth == pytest.approx(0.08)
    assert (rec.x, rec.y) == pytest.approx((7.5, 5.4), abs=1e-6)
    # the cells of the hole are 8 cm lower than the level surface
    res = t.resolution
    i, j = int(7.5 / res), int(5.4 / res)
    assert float(t.heights[j, i]) == pytest.approx(-0.08, abs=1e-6)
    # 40 cm^3 in the clamshell; the rest on the spoil pile; the terrain lost exactly the sample
    assert w.scoops.holding is Holding.SOIL and w.scoops.sample_volume == pytest.approx(SCOOP_CAPACITY)
    assert rec.removed == pytest.approx(rec.spoil + rec.sample)
    total_after = float(np.asarray(t.soil, float).sum())
    assert (total_before - total_after) * res * res == pytest.approx(SCOOP_CAPACITY, rel=1e-3)
    # the spoil pile lies beside the hole, not in it
    sx, sy = rec.spoil_xy
    assert math.hypot(sx - rec.x, sy - rec.y) == pytest.approx(S.SPOIL_OFFSET)
    assert float(t.height_at(sx, sy)) > 0.0


def test_dig_into_rock_faults_and_leaves_scoops_empty(rocks_file: Path):
    t = _terrain(rocks_file)
    w = S.ScienceWorld(t)
    rock = t.rocks[0]
    pose, joints = _down_solution(PlanarPose(1.4, 2.0, 0.0, 0.0), rock.x, rock.y, -0.05)
    h_rock = float(t.height_at(rock.x, rock.y))
    with pytest.raises(S.ScienceFault) as ei:
        w.dig(pose, joints, 0.05)
    assert ei.value.reason is S.ScienceFaultReason.DIG_INTO_ROCK
    assert "met rock" in str(ei.value)
    assert w.scoops.holding is Holding.NOTHING
    rec = w.record.digs[-1]
    assert not rec.ok and rec.rock_id == rock.id and rec.rock_material == "calcite" and rec.depth == 0.0
    assert float(t.height_at(rock.x, rock.y)) == pytest.approx(h_rock)  # nothing removed
    assert S.summary_counts(w.record)["digs_failed"] == 1


def test_dump_near_lander_arrives_inside_its_footprint():
    t = _flat()
    w = S.ScienceWorld(t, lander=(7.5, 1.5))
    w.dig(*_down_solution(PlanarPose(7.5, 5.5, 0.0, -math.pi / 2), 7.5, 5.0, -0.05), 0.05)
    vol = w.scoops.sample_volume
    # open the clamshell 0.6 m north of the lander's centre, 3 cm above the ground
    pose, joints = _down_solution(PlanarPose(7.5, 2.7, 0.0, -math.pi / 2), 7.5, 2.1, 0.03)
    res = t.resolution
    yy, xx = np.mgrid[0:t.ny, 0:t.nx]
    disc = np.hypot((xx + 0.5) * res - 7.5, (yy + 0.5) * res - 1.5) <= t.lander_radius
    before = float(np.asarray(t.soil, float)[disc].sum()) * res * res
    rec = w.dump(pose, joints)
    after = float(np.asarray(t.soil, float)[disc].sum()) * res * res
    assert rec.at_lander and rec.distance_to_lander == pytest.approx(0.6, abs=1e-6)
    assert after - before == pytest.approx(vol, rel=1e-4)
    assert rec.lander_soil_gain == pytest.approx(vol, rel=1e-4)
    assert w.scoops.holding is Holding.NOTHING
    with pytest.raises(S.ScienceFault):
        w.dump(pose, joints)  # nothing held any more


def test_burial_end_state_and_second_burial_fault():
    t = _flat()
    w = S.ScienceWorld(t)
    pose, joints = _down_solution(PlanarPose(9.0, 4.6, 0.0, math.pi / 2), 9.0, 5.0, -0.10)
    total_before = float(np.asarray(t.soil, float).sum()) * t.resolution ** 2
    b = w.bury_seismometer(pose, joints, 0.10)
    assert (b.x, b.y) == pytest.approx((9.0, 5.0), abs=1e-6)
    assert b.bottom_z == pytest.approx(-0.10) and b.top_z == pytest.approx(-0.10 + S.SEISMOMETER_HEIGHT)
    assert b.surface_z == pytest.approx(float(t.height_at(9.0, 5.0)))
    assert b.cover == pytest.approx(b.surface_z - b.top_z)
    assert b.cover >= S.MIN_COVER and b.ok
    # the spoil went back: the height field gained exactly the seismometer's volume
    total_after = float(np.asarray(t.soil, float).sum()) * t.resolution ** 2
    v_seis = math.pi * 0.025 ** 2 * S.SEISMOMETER_HEIGHT
    assert total_after - total_before == pytest.approx(v_seis, rel=2e-3)
    assert not w.seismometer_aboard and w.scoops.holding is Holding.NOTHING
    assert S.summary_counts(w.record) == {"digs_ok": 0, "digs_failed": 0, "burial_ok": True,
                                          "seismometer_cover_m": pytest.approx(b.cover)}
    with pytest.raises(S.ScienceFault) as ei:
        w.bury_seismometer(pose, joints, 0.10)
    assert ei.value.reason is S.ScienceFaultReason.NO_SEISMOMETER


def test_line_of_sight_meets_level_ground_where_geometry_says():
    t = _flat()
    o = np.array([3.0, 3.0, 0.30])
    v = np.array([1.0, 0.0, -1.0])
    hit = S.march_line_of_sight(t, o, v)
    assert hit == pytest.approx([3.30, 3.0, 0.0], abs=1e-6)  # 45 deg down from 30 cm
    assert S.march_line_of_sight(t, o, np.array([0.0, 0.0, 1.0])) is None  # the sky


def test_spectrometer_view_truth_on_soil_rock_and_edge(rocks_file: Path):
    t = _terrain(rocks_file)
    w = S.ScienceWorld(t)
    rock = t.rocks[0]
    down = np.array([0.0, 0.0, -1.0])

    def tool_at(x, y, z):
        from rocky7.hardware.arm import ArmState

        return ArmState(shoulder=np.array([x, y, z + 0.2]), tool=np.array([x, y, z]), approach=down,
                        link=down, plane_normal=np.array([0.0, 1.0, 0.0]))

    soil = w.spectrometer_view(tool_at(3.0, 1.0, 0.03))
    assert soil.true_material == "soil" and soil.fractions == {"soil": 1.0} and soil.rock_id is None
    assert soil.spot.distance == pytest.approx(0.03, abs=1e-3)
    top = float(t.height_at(rock.x, rock.y))
    on = w.spectrometer_view(tool_at(rock.x, rock.y, top + 0.03))
    assert on.true_material == "calcite" and on.rock_id == rock.id
    assert on.spot.centre[2] == pytest.approx(top, abs=2e-3)
    # a wide spot across the rock's edge: the area fraction on the rock, against a dense 1 mm sampling of the
    # terrain's rock raster over the spot (seen from above) and against the disc model of the rock
    edge = w.spectrometer_view(tool_at(rock.x + 0.13, rock.y, 0.30))
    frac = edge.fractions.get("calcite", 0.0)
    d_spot = math.sqrt(edge.spot.minor_diameter * edge.spot.major_diameter)
    cx, cy = edge.spot.centre[:2]
    g = np.arange(-d_spot / 2, d_spot / 2, 0.001)
    gx, gy = np.meshgrid(cx + g, cy + g)
    inside = np.hypot(gx - cx, gy - cy) <= d_spot / 2
    rid = np.asarray(t.rock_id)[(gy[inside] / t.resolution).astype(int), (gx[inside] / t.resolution).astype(int)]
    dense = float(np.mean(rid == rock.id))
    assert 0.05 < dense < 0.95, "the spot must straddle the edge for this test"
    assert frac == pytest.approx(dense, abs=0.08)
    disc = disc_overlap_fraction(edge.spot.centre, d_spot, np.array([rock.x, rock.y]), rock.diameter)
    assert frac == pytest.approx(disc, abs=0.3)
    assert edge.target.materials == edge.fractions


def test_true_pose_matrix_tilts_the_arm():
    """With the simulator's 3-D pose the arm tilts with the body: a 10 deg pitch moves the tool as a rotation."""
    from rocky7.hardware.vehicle import body_to_site

    j = ArmJoints(0.0, math.radians(45.0), 0.0)
    level = forward_kinematics(PlanarPose(0.0, 0.0, 0.0, 0.0), j)
    T = np.eye(4)
    T[:3, :3] = body_to_site(0.0, math.radians(10.0), 0.0)
    st = S.arm_in_world(T, j)
    assert st.tool == pytest.approx(T[:3, :3] @ level.tool)
    assert np.linalg.norm(st.tool - st.shoulder) == pytest.approx(0.33)


def test_closeup_full_resolution_and_laser_spot_is_bright():
    t = _flat()
    w = S.ScienceWorld(t)
    pose = PlanarPose(7.5, 5.0, 0.0, math.pi / 2)
    at = (7.5, 5.8, 0.0)  # 80 cm ahead on the ground: in the front cameras' view
    a = w.closeup(pose, np.random.default_rng(1), 36000.0, at=at)
    assert a.image.shape == (240, 320) and a.image.dtype == np.uint8 and a.camera == "front left"
    assert a.target_pixel is not None
    behind = w.closeup(pose, np.random.default_rng(1), 36000.0, at=(7.5, 4.2, 0.0))
    assert behind.camera == "rear left" and behind.target_pixel is not None
    # the laser image: the same frame (same noise draws) plus the 680 nm spot at the target's pixel
    tool = forward_kinematics(*_down_solution(pose, 7.5, 5.8, 0.03))
    view = w.spectrometer_view(tool)
    shot = w.laser_image(inverse_kinematics(np.array([7.5, 5.8, 0.03]), np.array([0, 0, -1.0]), pose).pose,
                         view, np.random.default_rng(1), 36000.0)
    base = w.closeup(inverse_kinematics(np.array([7.5, 5.8, 0.03]), np.array([0, 0, -1.0]), pose).pose,
                     np.random.default_rng(1), 36000.0, at=tuple(view.spot.centre))
    assert shot.laser_visible
    u, v = (int(round(c)) for c in shot.target_pixel)
    assert int(shot.image[v, u]) == 255 and int(base.image[v, u]) < 200
    far = np.abs(shot.image.astype(int) - base.image.astype(int))
    far[max(v - 8, 0):v + 9, max(u - 8, 0):u + 9] = 0
    assert far.max() == 0  # the laser changes nothing else


def test_designation_is_the_nearest_rock_without_its_material(rocks_file: Path):
    from rocky7.commands import PointTarget, RockTarget

    t = _terrain(rocks_file)
    d = S.designate(t, RockTarget("r", 1.3, 3.1, 0.5))
    assert (d.kind, d.x, d.y, d.diameter, d.height) == ("rock", 1.0, 3.0, pytest.approx(0.2), pytest.approx(t.rocks[1].height))
    assert not hasattr(d, "material")
    assert S.designate(t, RockTarget("r", 3.5, 0.5, 0.3)) is None
    p = S.designate(t, PointTarget(1.5, 1.5, "p"))
    assert (p.kind, p.x, p.y) == ("point", 1.5, 1.5)
