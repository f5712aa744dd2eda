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
    # a point 0.40 m ahead, 0.30 m left of the centre: outside the envelope (|y| <= 0.245 + 0.03), at
    # hypot(0.40 + 0.165, 0.30) = 0.640 m from the axis: beyond the corners' 0.53 m circle -> no turn hits it.
    assert memory([(0.40, 0.30)]).check(Pose(0, 0, 0), Turn(0.5)) is None
    # at (0.30, 0.30): 0.553 m from the axis, inside the 0.53 + 0.03 circle: turning left brings the left
    # side onto it; turning right swings the front away from it
    m = memory([(0.30, 0.30)])
    r = m.check(Pose(0, 0, 0), Turn(0.5))
    assert r is not None and r.side == "left" and "hazard seen left at (0.30, 0.30)" in r.text("turn")
    assert m.check(Pose(0, 0, 0), Turn(-0.5)) is None


def test_straight_into_a_rock_is_refused_and_a_touching_point_is_ignored():
    m = memory([(0.50, 0.0)])
    r = m.check(Pose(0, 0, 0), Straight(0.25))
    # the front face (0.305 + 0.03 margin) reaches x = 0.50 after 0.165 m: 66 % of the motion, at the
    # next of the poses sampled every centimetre (0.17 m, 68 %)
    assert r is not None and r.side == "ahead" and r.fraction == pytest.approx(0.68)
    assert m.check(Pose(0, 0, 0), Straight(-0.25)) is None  # backing away
    # a point already inside the envelope at the start does not block the way out
    assert memory([(0.2, 0.0)]).check(Pose(0, 0, 0), Straight(-0.25)) is None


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
