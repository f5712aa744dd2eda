"""One definition of an obstacle (rocky7/obstacles.py) and the motion check (rocky7/rover/motion_check.py).

Hand-worked geometry: the vehicle envelope is 61 x 49 cm (Table 1), the nominal rotation axis 16.5 cm
behind the centre (mid-way between the double wheel pairs), so a turn in place swings the front corners
on a circle of radius hypot(0.305 + 0.165, 0.245) = 0.530 m about it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.constants import GROUND_CLEARANCE, OBSTACLE_HEIGHT, STEP_CLIMB
from rocky7.obstacles import Obstacle, inside_obstacles, is_obstacle
from rocky7.rover.motion_check import HazardMemory
from rocky7.world.readings import LocalHazards
from rocky7.hardware.vehicle import Pose, Straight, Turn
from rocky7.rover.vision.elevation import ElevationMap, Grid
from rocky7.rover.vision.hazards import hazard_map
from rocky7.world.oracle import OraclePerception


def square(cx: float, cy: float, half: float, height: float = 0.3, rid: int = 1) -> Obstacle:
    o = np.array([[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half], [cx - half, cy + half]])
    return Obstacle(o, height, rid)


def test_the_rule_is_the_lower_of_clearance_and_step():
    assert OBSTACLE_HEIGHT == pytest.approx(0.16) and OBSTACLE_HEIGHT == min(GROUND_CLEARANCE, STEP_CLIMB)
    assert is_obstacle(0.17) and not is_obstacle(0.15)
    assert list(is_obstacle(np.array([0.10, 0.161, 0.20]))) == [False, True, True]


def test_inside_obstacles_convex_outline():
    ob = square(1.0, 1.0, 0.1)
    x = np.array([1.0, 1.09, 1.11, 0.5])
    y = np.array([1.0, 0.95, 1.0, 0.5])
    assert list(inside_obstacles([ob], x, y)) == [True, True, False, False]
    assert not inside_obstacles([], x, y).any()


def test_oracle_reports_exactly_the_obstacles():
    """With the world's obstacles the oracle's centre region (0.305-0.805 m ahead, 0.49 m wide) is blocked
    exactly when an obstacle's outline reaches into it, whatever the heights say."""
    flat = lambda x, y: np.zeros_like(np.asarray(x, float))  # noqa: E731 - heights play no part
    inside = OraclePerception(flat, obstacles=[square(0.5, 0.0, 0.05)]).classify(0.0, 0.0, 0.0)
    assert inside.centre.obstacle == 1.0 and inside.left.obstacle == 0.0 and inside.right.obstacle == 0.0
    beyond = OraclePerception(flat, obstacles=[square(0.9, 0.0, 0.05)]).classify(0.0, 0.0, 0.0)
    assert beyond.centre.obstacle == 0.0  # 0.85 m ahead: past the 50 cm region
    hz = inside.hazards
    assert isinstance(hz, LocalHazards)
    # the hazard map holds the square's cells: the 2 cm cells centred 0.45-0.55 m ahead, |y| <= 0.05 m
    # (centres on the outline count as inside)
    jj, ii = np.nonzero(hz.hazard)
    xs = hz.x_min + (ii + 0.5) * hz.cell
    ys = -hz.y_half + (jj + 0.5) * hz.cell
    assert 0.45 - 1e-9 <= xs.min() <= 0.47 + 1e-9 and 0.53 - 1e-9 <= xs.max() <= 0.55 + 1e-9
    assert 0.03 - 1e-9 <= np.abs(ys).max() <= 0.05 + 1e-9  # the cells on the outline: in or out by rounding


def test_stereo_thresholds_follow_the_rule():
    """A block 17 cm high on flat ground is a hazard for the stereo analysis, one 15 cm high is not
    (before the rule, a 17 cm block passed the 19.5 cm step test)."""
    g = Grid(0.0, 2.0, 1.5, 0.04)
    for h, expected in ((0.17, True), (0.15, False)):
        z = np.zeros(g.shape, np.float32)
        z[30:45, 20:30] = h  # 0.6 x 0.4 m block
        hz = hazard_map(ElevationMap(g, z, np.ones(g.shape, np.int32)))
        assert bool(hz.hazard.any()) is expected


def memory(points: list[tuple[float, float]]) -> HazardMemory:
    m = HazardMemory()
    m.points = np.array(points, float)
    return m


def test_turn_that_sweeps_a_corner_into_a_rock_is_refused():
    # The envelope grown by the 8 cm margin: |x| <= 0.305 + 0.08 = 0.385, |y| <= 0.245 + 0.08 = 0.325; the nominal
    # axis 0.165 m behind the centre, so the grown front corners sweep a circle of hypot(0.55, 0.325) = 0.639 m.
    # A point 0.50 m ahead, 0.40 m left: outside the envelope, hypot(0.665, 0.40) = 0.776 m from the axis -> no
    # turn reaches it.
    assert memory([(0.50, 0.40)]).check(Pose(0, 0, 0), Turn(0.5)) is None
    assert memory([(0.50, 0.40)]).check(Pose(0, 0, 0), Turn(-0.5)) is None
    # at (0.30, 0.38): outside the envelope (0.38 > 0.325), 0.6005 m from the axis at 39.3 deg.  Turning left, it
    # moves (in the vehicle's frame) to 10.7 deg and crosses the corner region (23.7-32.8 deg at that radius):
    # refused, the hazard seen on the left; turning right swings the front away from it
    m = memory([(0.30, 0.38)])
    r = m.check(Pose(0, 0, 0), Turn(0.5))
    assert r is not None and r.side == "left" and "hazard seen left at (0.30, 0.38)" in r.text("turn")
    assert m.check(Pose(0, 0, 0), Turn(-0.5)) is None


def test_straight_into_a_rock_is_refused_and_a_touching_point_is_ignored():
    m = memory([(0.50, 0.0)])
    r = m.check(Pose(0, 0, 0), Straight(0.25))
    # the front face (0.305 + 0.08 margin) reaches x = 0.50 after 0.115 m: 46 % of the motion, at the
    # next of the poses sampled every centimetre (0.12 m, 48 %)
    assert r is not None and r.side == "ahead" and r.fraction == pytest.approx(0.48)
    assert m.check(Pose(0, 0, 0), Straight(-0.25)) is None  # backing away
    # a point already inside the envelope at the start does not block the way out
    assert memory([(0.2, 0.0)]).check(Pose(0, 0, 0), Straight(-0.25)) is None
    # a point inside the grown envelope (0.36 < 0.385) but clear of the vehicle (0.305): the margin covers the
    # estimate's drift, so driving toward it is refused at once (1 cm deeper at the second pose, 4 %),
    # backing away is not
    near = memory([(0.36, 0.0)])
    r = near.check(Pose(0, 0, 0), Straight(0.25))
    assert r is not None and r.side == "ahead" and r.fraction == pytest.approx(0.01 / 0.25)
    assert near.check(Pose(0, 0, 0), Straight(-0.25)) is None


def test_a_new_look_replaces_what_it_saw():
    """The memory keeps hazards in the site frame; a later look that sees the same cells clear removes them."""
    m = HazardMemory()
    ny, nx = 10, 20  # 4 cm cells, 0.8 m ahead x 0.4 m across, y from -0.2 m
    known = np.ones((ny, nx), bool)
    hazard = np.zeros((ny, nx), bool)
    hazard[4:7, 10:13] = True  # cells centred 0.42-0.50 m ahead, y -0.02..0.06 (9 cells, 0.0144 m^2)
    m.add_look(Pose(1.0, 1.0, math.pi / 2), "front", LocalHazards(0.0, 0.2, 0.04, hazard, known))
    assert len(m.points) == 9
    assert m.points[:, 1].min() == pytest.approx(1.42) and m.points[:, 0].min() == pytest.approx(0.94)
    # a small blob (2 cells, 0.0032 m^2) is a stray mismatch: not remembered
    small = np.zeros((ny, nx), bool)
    small[0, 0:2] = True
    m2 = HazardMemory()
    m2.add_look(Pose(0, 0, 0), "front", LocalHazards(0.0, 0.2, 0.04, small, known))
    assert len(m2.points) == 0
    # the same place seen clear from the rear cameras of a rover beyond it, facing north
    m.add_look(Pose(1.0, 2.0, math.pi / 2), "rear", LocalHazards(0.0, 0.2, 0.04, np.zeros((ny, nx), bool), known))
    assert len(m.points) == 0


def _executive(tmp_path, start: str, perception: str = "oracle"):
    from dsl.compiler import compile_file
    from rocky7.rover.executive import Executive
    from rocky7.world.sim import World
    from rocky7.world.terrain import load_terrain
    from run_util import TERRAINS, write_mission

    m = write_mission(tmp_path, "wait 1 s", start=start)
    q = compile_file(str(m)).queue
    terrain = load_terrain(TERRAINS / "run_one_rock.toml", 0, lander=q.settings.lander, start=q.settings.start)
    world = World(terrain, q.settings, np.random.default_rng([0, 1]))
    return Executive(q, world, perception=perception), world


def test_every_motion_goes_through_the_check(tmp_path):
    """run_one_rock.toml: a 30 cm high rock of 20 cm radius at (3.3, 2.0) m.  The rover 0.75 m west of it,
    facing it: after one look, a 0.5 m drive (its front would pass 3.1 m, the rock's edge, after 0.245 m)
    is not made: a MoveOutcome not completed, refused, naming the hazard; no time passes, nothing is hit.
    Backing away is made.  The same check covers ``ctx.move``, the science handlers' way of moving."""
    ex, world = _executive(tmp_path, "(2.55 m, 2 m) heading 0 deg")
    ex.initialize()
    ex.perceive("front")
    t0, x0 = world.time, world.true_xy()
    out = ex.ctx.move(Straight(0.5))
    assert not out.completed and out.refused and "would sweep the vehicle into a hazard seen ahead" in out.reason
    assert world.time == t0 and world.true_xy() == x0 and world.collisions == 0
    assert any(e.event == "refused" for e in ex.events)
    ok = ex.ctx.move(Straight(-0.2))
    assert ok.completed and not ok.refused and world.collisions == 0


def test_a_far_look_does_not_erase_a_near_hazard():
    """A look adds the hazards within MAX_RANGE (1.3 m) of the vehicle centre; it erases only there too.  A hazard
    seen 0.46 m ahead stays remembered when a later look, 1 m farther back, sees its cells (1.46 m away) clear:
    at that range the look would not have added it either (before: it was forgotten, and a later turn beside
    it was not refused)."""
    ny, nx = 10, 50  # 4 cm cells, 2 m ahead x 0.4 m across
    known = np.ones((ny, nx), bool)
    hazard = np.zeros((ny, nx), bool)
    hazard[4:7, 11:14] = True  # cells centred 0.46-0.54 m ahead
    m = HazardMemory()
    m.add_look(Pose(0.0, 0.0, 0.0), "front", LocalHazards(0.0, 0.2, 0.04, hazard, known))
    assert len(m.points) == 9
    clear = np.zeros((ny, nx), bool)
    m.add_look(Pose(-1.0, 0.0, 0.0), "front", LocalHazards(0.0, 0.2, 0.04, clear, known))
    assert len(m.points) == 9
    m.add_look(Pose(-0.5, 0.0, 0.0), "front", LocalHazards(0.0, 0.2, 0.04, clear, known))  # 0.96-1.04 m: erased
    assert len(m.points) == 0


def test_a_motion_into_unseen_ground_asks_for_a_look_with_the_cameras_facing_it():
    """Seen-ground memory (motion_check.look_first). Hand-worked: the grown envelope is (0.305 + 0.08) x 2 =
    0.77 m long and (0.245 + 0.08) x 2 = 0.65 m wide, so a 25 cm straight sweeps 0.25 x 0.65 = 0.1625 m^2 of
    new ground; on 5 cm cells that is between 0.20 x 0.65 and 0.30 x 0.75 m^2 (a cell row of quantisation at
    each edge)."""
    from rocky7.rover.motion_check import UNSEEN_LIMIT

    m = HazardMemory()
    here = Pose(2.0, 2.0, 0.0)
    a = m.unseen_area(here, Straight(0.25))
    assert 0.20 * 0.65 <= a <= 0.30 * 0.75 and a > UNSEEN_LIMIT
    assert m.look_first(here, Straight(0.25)) == "front"
    assert m.look_first(here, Straight(-0.25)) == "rear"  # backing: the rear pair faces it
    # a front look that saw everything 0-2 m ahead and 1.5 m either side (4 cm cells), no hazard in it
    known = np.ones((75, 50), bool)
    m.add_look(here, "front", LocalHazards(0.0, 1.5, 0.04, np.zeros_like(known), known))
    assert m.unseen_area(here, Straight(0.25)) == 0.0 and m.look_first(here, Straight(0.25)) is None
    assert m.look_first(here, Straight(-0.25)) == "rear"  # behind the vehicle is still unseen
    # a rear look that saw nothing (a blank view): the rover has looked from here, so it does not look again
    m.add_look(here, "rear", LocalHazards(0.0, 1.5, 0.04, np.zeros_like(known), np.zeros_like(known)))
    assert m.look_first(here, Straight(-0.25)) is None
    # ... but it does from 5 cm further on (more than SAME_PLACE, 1 cm, from the last rear look)
    assert m.look_first(Pose(2.05, 2.0, 0.0), Straight(-0.25)) == "rear"
