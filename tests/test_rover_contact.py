"""pymunk chassis contact with explicit rocks (rocky7/world/contact.py)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from rocky7.hardware.vehicle import Pose, Straight, Turn, Vehicle
from rocky7.world.chassis import Chassis, SlipModel
from rocky7.world.contact import ContactWorld, Obstacle, obstacles_from_rocks, outline_from_vertices

VEH = Vehicle()


def square(cx, cy, half):
    return np.array([[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half], [cx - half, cy + half]])


def run(world, start, motion, **kw):
    d = VEH.duration(motion)
    return world.drive(np.asarray(start, float), VEH.body_twist(motion, d), d, **kw)


def test_outline_is_convex_hull_of_mesh_vertices():
    mesh = trimesh.creation.box(extents=(0.4, 0.2, 0.3))
    mesh.apply_translation((1.0, 2.0, 0.1))
    out = outline_from_vertices(mesh.vertices)
    assert len(out) == 4
    assert sorted(map(tuple, np.round(out, 9))) == [(0.8, 1.9), (0.8, 2.1), (1.2, 1.9), (1.2, 2.1)]
    x, y = out[:, 0], out[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area == pytest.approx(0.08)  # positive: counter-clockwise


def test_only_rocks_above_the_step_limit_become_obstacles():
    m = trimesh.creation.box(extents=(0.3, 0.3, 0.3))
    rocks = [SimpleNamespace(id=0, height=0.10, vertices=m.vertices, faces=m.faces),
             SimpleNamespace(id=1, height=0.25, vertices=m.vertices, faces=m.faces)]
    obs = obstacles_from_rocks(rocks)
    assert [o.rock_id for o in obs] == [1]


def test_free_space_follows_the_kinematics():
    w = ContactWorld([])
    for m in (Straight(0.7), Turn(math.pi / 2)):
        r = run(w, [0, 0, 0], m)
        exact = VEH.apply(Pose(0, 0, 0), m).as_array()
        assert r.poses[-1] == pytest.approx(exact, abs=2e-3)
        assert r.events == []


def test_rock_ahead_stops_the_vehicle_and_is_recorded():
    w = ContactWorld([Obstacle(square(1.2, 0.0, 0.2), 0.3, 7)])
    r = run(w, [0, 0, 0], Straight(2.0))
    assert len(r.events) == 1 and r.events[0].kind == "collision" and "rock 7" in r.events[0].detail
    # the wheels' front edge is 0.305 m ahead of the centre; the rock's face at x = 1.0
    assert r.poses[-1][0] == pytest.approx(0.695, abs=0.005)
    assert r.events[0].x == pytest.approx(1.0, abs=1e-3)
    # pushing on again is another collision at once; backing away is not
    again = run(w, r.poses[-1], Straight(0.5))
    assert again.events and again.times[-1] <= 0.02
    back = run(w, r.poses[-1], Straight(-0.5))
    assert back.events == [] and back.poses[-1][0] == pytest.approx(0.195, abs=0.005)


def test_rock_beside_the_path_is_passed():
    w = ContactWorld([Obstacle(square(1.2, 0.6, 0.2), 0.3, 1)])  # inner edge at y = 0.4 > 0.245
    r = run(w, [0, 0, 0], Straight(2.5))
    assert r.events == [] and r.poses[-1][0] == pytest.approx(2.5, abs=1e-3)


def test_oblique_contact_deflects_when_not_stopped():
    # a diamond (square turned 45 deg) whose upper-left face meets the right front wheel
    c, h = np.array([1.2, -0.45]), 0.25
    diamond = np.array([c + (0, -h), c + (h, 0), c + (0, h), c + (-h, 0)])
    w = ContactWorld([Obstacle(diamond, 0.3, 3)])
    r = run(w, [0, 0, 0], Straight(2.5), stop_on_contact=False)
    assert len(r.events) == 1  # one contact episode recorded
    # slid left along the 45 deg face until its right side (y - 0.245) cleared the vertex at y = -0.2
    assert r.poses[-1][0] > 2.0 and 0.03 < r.poses[-1][1] < 0.06
    # a square face stalls it instead
    w = ContactWorld([Obstacle(square(1.2, 0.0, 0.2), 0.3, 7)])
    r = run(w, [0, 0, 0], Straight(2.5), stop_on_contact=False)
    assert r.poses[-1][0] == pytest.approx(0.695, abs=0.005) and abs(r.poses[-1][1]) < 1e-3


def test_chassis_drive_with_contact_stops_and_counts_partial_encoders():
    w = ContactWorld([Obstacle(square(1.2, 0.0, 0.2), 0.3, 7)])
    flat = lambda x, y: np.zeros_like(np.asarray(x, float))  # noqa: E731
    ch = Chassis(flat, slip_model=SlipModel(base=0.0, noise=0.0))
    res = ch.drive(np.zeros(3), Straight(2.0), np.random.default_rng(0), contact=w)
    assert not res.completed and res.events[0].kind == "collision"
    assert res.final[0] == pytest.approx(0.695, abs=0.005)
    # the motors stop at the contact: wheels turned 0.3 m/s x the time driven
    assert res.wheel_rolling == pytest.approx(np.full(6, 0.3 * res.duration), rel=1e-6)
    assert res.wheel_rolling[0] == pytest.approx(0.695, abs=0.01)


def test_outline_of_a_partly_buried_rock_is_its_section_above_the_soil():
    # a sphere of radius 0.2 m centred at z = 0, sticking out 0.1 m: the soil at z = +0.1; the part above
    # it is a cap whose widest section (at the soil) has radius sqrt(0.2^2 - 0.1^2) = 0.173 m
    from rocky7.world.contact import above_ground_outline

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.2)
    out = above_ground_outline(mesh.vertices, mesh.faces, height=0.1)
    r = np.hypot(out[:, 0], out[:, 1])
    assert r.max() == pytest.approx(math.sqrt(0.2 ** 2 - 0.1 ** 2), abs=0.003)
    # the whole projection would be 0.2 m across
    assert np.hypot(*outline_from_vertices(mesh.vertices).T).max() == pytest.approx(0.2, abs=1e-6)


def test_a_contact_names_the_part_of_the_vehicle_that_met_the_rock():
    """The wheels' motor controllers (one LM629 per wheel, Table 3) tell which wheel stalled against a rock;
    the contact event names it.  Hand-worked: the left front wheel's box spans x 0.175-0.305, y 0.165-0.245 m
    (13 x 8 cm about (0.24, 0.205)); the chassis's front is at x = 0.205, between the front wheels' inner edges
    at y = +-0.165."""
    # a 10 cm block ahead of the left front wheel only (y 0.16-0.26 m, clear of the chassis' y <= 0.135)
    r = run(ContactWorld([Obstacle(square(1.0, 0.21, 0.05), 0.3, 1)]), [0, 0, 0], Straight(1.0))
    assert r.events[0].touching == ("left_steer",)
    assert r.poses[-1][0] == pytest.approx(0.95 - 0.305, abs=0.005)  # the wheel's front met the block's face
    # a 10 cm block between the front wheels (|y| <= 0.05 m): the chassis's front meets it, 10 cm further on
    r = run(ContactWorld([Obstacle(square(1.0, 0.0, 0.05), 0.3, 2)]), [0, 0, 0], Straight(1.0))
    assert r.events[0].touching == ("chassis",)
    assert r.poses[-1][0] == pytest.approx(0.95 - 0.205, abs=0.005)
    # backing into a block behind the right rear wheel (0.24 m behind the centre, y = -0.205)
    r = run(ContactWorld([Obstacle(square(-1.0, -0.21, 0.05), 0.3, 3)]), [0, 0, 0], Straight(-1.0))
    assert r.events[0].touching == ("right_end",)


def test_a_slope_creeping_the_vehicle_against_a_rock_beside_it_is_no_collision():
    """The push that makes a collision is the wheels' (commanded) motion: the slope's side creep into a rock the
    vehicle stands beside is held back by the rock, as on mars yard ground.  (issue 13: marsyard_tour.r7 vl2 seed 1
    gave "6 motions stopped" with every straight, forward and back, stopped by the rock at the vehicle's side.)"""
    # a long rock's face at y = 0.245, the wheels' outer edge: the vehicle stands against it with its left side
    wall = np.array([[-1.0, 0.245], [1.0, 0.245], [1.0, 0.6], [-1.0, 0.6]])
    w = ContactWorld([Obstacle(wall, 0.3, 5)])
    creep = np.array([0.0, 0.02])  # [m/s] site-frame creep toward +y: into the rock (2 cm in a 1 s straight)
    for s in (0.25, -0.25):  # forward along the rock and back along it
        r = run(w, [0, 0, 0], Straight(s), creep=creep)
        assert r.events == []
        # it went the whole way and the rock held it at its face: no creep into the rock's side
        assert r.poses[-1][0] == pytest.approx(s, abs=2e-3)
        assert r.poses[-1][1] < 1e-3
    # away from the rock the creep is free: the same straight with the creep the other way moves it 2 cm over
    r = run(w, [0, 0, 0], Straight(0.25), creep=-creep)
    assert r.events == [] and r.poses[-1][1] == pytest.approx(-0.02 * VEH.duration(Straight(0.25)), abs=2e-3)
    # the wheels' own push into it is still a collision: a turn that swings the left front corner into the rock
    r = run(w, [0, 0, 0], Turn(0.3), creep=creep)
    assert r.events and "rock 5" in r.events[0].detail


def test_the_product_batch_wedge_backs_away_along_the_rock():
    """marsyard_tour.r7 on vl2 seed 1 (the product batch, issue 13): the vehicle stood with its left front wheel
    against rock 81 (36 cm across, 24 cm high) on ground rolled 4 deg toward it, and every motion, back along the
    rock too, was stopped at once until "6 motions stopped".  From the run's own true pose, with the terrain's own
    slip and creep: backing away along the rock is made in full, the turn away from it too; the turn into it is
    still a collision at once, and a straight on ahead meets the rock's curve further on."""
    from rocky7.world.terrain import load_terrain

    t = load_terrain("vl2", 1)
    rock = next(r for r in t.rocks if r.id == 81)
    assert rock.height > 0.16  # an obstacle of the one rule
    ch = Chassis(t.height_at, VEH, SlipModel())
    w = ContactWorld(obstacles_from_rocks(t.rocks), VEH)
    pose = np.array([6.688773, 3.426302, 1.867258])  # trajectory.csv at the first stop
    back = ch.drive(pose, Straight(-0.25), np.random.default_rng(0), contact=w)
    assert back.completed and back.events == []
    assert math.hypot(*(back.final[:2] - pose[:2])) == pytest.approx(0.25, abs=0.02)
    assert ch.drive(pose, Turn(-0.3), np.random.default_rng(0), contact=w).completed
    into = ch.drive(pose, Turn(0.3), np.random.default_rng(0), contact=w)
    assert not into.completed and "rock 81" in into.events[0].detail
    ahead = ch.drive(pose, Straight(0.25), np.random.default_rng(0), contact=w)
    assert not ahead.completed and 0.1 < math.hypot(*(ahead.final[:2] - pose[:2])) < 0.25
