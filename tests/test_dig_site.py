"""Issue 13, digging: the rover looks at the hole before the arm is set and moves it off a rock the scoop cannot
take (``manipulation.dig_site``; ``science_ops._ScienceOp._dig_site``).

The synthetic maps' expected values are worked by hand from their cells (4 cm, ``Grid``); the scenario's from the
site's geometry (the rock and the fix's error written here)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rocky7.obstacles import HOLE_RADIUS, ROCK_DENSITY
from rocky7.rover.manipulation import SITE_CLEARANCE, SITE_MASS_FACTOR, dig_site
from rocky7.rover.vision.elevation import ElevationMap, Grid

GRID = Grid(x_min=0.0, x_max=1.2, y_half=0.6, cell=0.04)


def _map(blocks: list[tuple[float, float, float, float, float]] = (), unknown=None) -> ElevationMap:
    """Level ground (0), with boxes (x0, x1, y0, y1, height) [m] of cells whose centres lie inside set to height."""
    gx, gy = GRID.centres()
    h = np.zeros(gx.shape, np.float32)
    for x0, x1, y0, y1, z in blocks:
        h[(gx > x0) & (gx < x1) & (gy > y0) & (gy < y1)] = z
    if unknown is not None:
        h[unknown(gx, gy)] = np.nan
    return ElevationMap(GRID, h, np.ones(gx.shape, np.int32))


def test_clear_ground_is_dug_as_planned():
    s = dig_site(_map(), (0.50, 0.02), 0.12)
    assert s is not None and s.clear and s.rock is None and s.moved == 0.0 and (s.x, s.y) == (0.50, 0.02)


def test_a_pebble_the_scoop_pushes_aside_is_not_in_the_way():
    """Four cells (8 x 8 cm) 2.4 cm high: 4 x 16 cm^2 x 2.4 cm = 153.6 cm^3 seen, twice that for the part the
    cameras do not see (SITE_MASS_FACTOR) 307.2 cm^3, 0.86 kg at 2.8 g/cm^3, under the arm's 0.90 kg push: the
    dig goes ahead as planned."""
    assert SITE_MASS_FACTOR == 2.0
    s = dig_site(_map([(0.48, 0.56, 0.0, 0.08, 0.024)]), (0.50, 0.02), 0.12)
    assert s is not None and s.rock is None and s.moved == 0.0


def test_a_rock_seen_lighter_than_the_push_is_judged_with_its_unseen_part():
    """The same four cells 4 cm high: 256 cm^3 seen (0.72 kg, under the push), 512 cm^3 with the factor: 1.43 kg,
    more than the 0.90 kg the arm pushes aside: in the way.  Its mass as the look reports it is that 1.43 kg."""
    s = dig_site(_map([(0.48, 0.56, 0.0, 0.08, 0.04)]), (0.50, 0.02), 0.20)
    assert s is not None and s.rock is not None and s.clear and s.moved > 0.0
    assert s.rock[2] == pytest.approx(2 * 4 * 0.04 * 0.04 * 0.04 * ROCK_DENSITY, rel=1e-4)
    s1 = dig_site(_map([(0.48, 0.56, 0.0, 0.08, 0.04)]), (0.50, 0.02), 0.20, mass_factor=1.0)
    assert s1 is not None and s1.rock is None  # judged by the seen volume alone: pushed aside


def test_a_small_rock_is_its_peak_and_flank():
    """A rock seen as one cell 5 cm up among eight at 1.7 cm (its flank, above SITE_FLANK_HEIGHT, 1.5 cm): a blob
    of 9 cells (12 x 12 cm: equivalent diameter 2 sqrt(144 / pi) = 13.5 cm), volume 16 cm^2 x (5 + 8 x 1.7) cm =
    297.6 cm^3, 1.67 kg with the factor: in the way.  By the 2 cm cells alone it would be one cell, no 2 x 2 block
    (a matcher's speck), and dug into.  The hole keeps HOLE_RADIUS + SITE_CLEARANCE = 9.5 cm from where the rock
    stands 2 cm up (the clearance holds its flank): from the centre cell, the nearest cell centres that far are the
    diagonal ones 8 cm off in x and y, 11.3 cm away (8 cm straight off is too near, 12 cm is farther)."""
    m = _map([(0.48, 0.60, 0.0, 0.12, 0.017), (0.52, 0.56, 0.04, 0.08, 0.05)])
    s = dig_site(m, (0.54, 0.06), 0.25)
    assert s is not None and s.rock is not None and s.clear
    d, top, mass = s.rock
    assert d == pytest.approx(2 * math.sqrt(0.12 * 0.12 / math.pi), rel=1e-6)
    assert top == pytest.approx(0.05, abs=1e-6)
    assert mass == pytest.approx(2 * 0.04 * 0.04 * (0.05 + 8 * 0.017) * ROCK_DENSITY, rel=1e-4)
    assert s.moved == pytest.approx(0.08 * math.sqrt(2.0), abs=1e-9)
    assert abs(s.x - 0.54) == pytest.approx(0.08, abs=1e-9) and abs(s.y - 0.06) == pytest.approx(0.08, abs=1e-9)


def test_a_flank_without_a_peak_is_soil():
    """Nine cells 1.7 cm up and none 2 cm (a soil hump): no rock, dug as planned."""
    s = dig_site(_map([(0.48, 0.60, 0.0, 0.12, 0.017)]), (0.54, 0.06), 0.25)
    assert s is not None and s.rock is None and s.moved == 0.0


def test_a_rock_in_the_hole_moves_it_to_the_nearest_clear_soil():
    """A rock of 4 x 4 cells (16 x 16 cm: x 0.48-0.64, y 0.00-0.16) 8 cm high, its near edge 2 cm beside a hole
    planned at (0.54, -0.02) (a cell centre): volume 16 x 16 cm^2 x 8 cm = 2,048 cm^3, 5.7 kg, equivalent diameter
    2 sqrt(256 / pi) = 18.1 cm.  The hole must keep every rock cell centre (the nearest row at y = 0.02) at least
    HOLE_RADIUS + SITE_CLEARANCE = 9.5 cm away: straight down in y the nearest cell centre is y = -0.10 (12 cm off
    the row, the one at -0.06 is 8 cm: too near), 8 cm from the planned point; off to the side, (0.42, -0.06) clears
    it (11.3 cm from the corner cell (0.50, 0.02)) but lies 12.6 cm from the planned point."""
    s = dig_site(_map([(0.48, 0.64, 0.0, 0.16, 0.08)]), (0.54, -0.02), 0.20)
    assert s is not None and s.clear and s.rock is not None
    d, top, mass = s.rock
    assert d == pytest.approx(2 * math.sqrt(0.16 * 0.16 / math.pi), rel=1e-6)
    assert top == pytest.approx(0.08, abs=1e-6)
    assert mass == pytest.approx(2 * 0.16 * 0.16 * 0.08 * ROCK_DENSITY, rel=1e-4)  # SITE_MASS_FACTOR
    assert (s.x, s.y) == pytest.approx((0.54, -0.10), abs=1e-9) and s.moved == pytest.approx(0.08, abs=1e-9)
    # independently: every rock cell centre is HOLE_RADIUS + SITE_CLEARANCE from the moved hole
    gx, gy = GRID.centres()
    rock = (gx > 0.48) & (gx < 0.64) & (gy > 0.0) & (gy < 0.16)
    assert np.min(np.hypot(gx[rock] - s.x, gy[rock] - s.y)) >= HOLE_RADIUS + SITE_CLEARANCE


def test_a_streak_one_cell_wide_is_not_a_rock():
    """The matcher's thin diagonal streaks (cells 27 cm up in a line, one cell wide, seen on level sites) through the
    hole: 8 cells x 16 cm^2 x 27 cm would be 3.5 kg, but no 2 x 2 block of it stands up: dug as planned."""
    gx, gy = GRID.centres()
    m = _map()
    for k in range(8):
        m.height[np.argmin(np.abs(gy[:, 0] - (-0.10 + 0.04 * k))), np.argmin(np.abs(gx[0] - (0.42 + 0.04 * k)))] = 0.27
    s = dig_site(m, (0.54, 0.02), 0.12)
    assert s is not None and s.rock is None and s.moved == 0.0


def test_no_clear_soil_within_the_uncertainty_digs_as_planned():
    """The same rock, the hole planned on its middle: the nearest clear cell is 16 cm away, beyond a 12 cm radius
    (the rover knows its position better than that: the plan itself put the hole on the rock)."""
    s = dig_site(_map([(0.48, 0.64, 0.0, 0.16, 0.08)]), (0.56, 0.06), 0.12)
    assert s is not None and not s.clear and s.rock is not None and (s.x, s.y) == (0.56, 0.06)


def test_a_hole_the_look_did_not_see_is_not_judged():
    s = dig_site(_map(unknown=lambda gx, gy: gx < 0.7), (0.50, 0.02), 0.12)
    assert s is None


def test_a_slope_is_not_a_rock():
    """Level soil tilted 8 cm a metre across the map (4.6 deg; seismometer.r7 vl2 seed 0's look from a vehicle
    tilted 6 deg sloped 4-5 cm across the hole): the cells 25-40 cm uphill of the hole stand 2-3.2 cm above the
    ground under it.  The fitted plane is the slope itself: no rock, dug as planned.  The same slope with the
    16 cm x 8 cm rock on it is still found, with the rock's own volume above the slope."""
    gx, gy = GRID.centres()
    slope = 0.08 * gy
    m = _map()
    m.height[:] = slope
    s = dig_site(m, (0.54, 0.02), 0.25)
    assert s is not None and s.rock is None and s.moved == 0.0
    rock = (gx > 0.48) & (gx < 0.64) & (gy > 0.0) & (gy < 0.16)
    m.height[rock] += 0.08
    s = dig_site(m, (0.54, -0.02), 0.20)
    assert s is not None and s.rock is not None
    assert s.rock[2] == pytest.approx(2 * 0.16 * 0.16 * 0.08 * ROCK_DENSITY, rel=1e-3)


def test_a_hole_a_rock_hides_in_part_is_judged_by_the_rock():
    """The rock 16 cm across (x 0.48-0.64, y 0.00-0.16) 8 cm high, everything beyond x = 0.60 unseen, the hole
    planned at (0.58, 0.06) on it: the disc and clearance's 7 x 7 cell window (x 0.46-0.70) is 4 / 7 = 57 %
    seen, under SITE_MIN_KNOWN, but the rock's 12 seen cells (3 columns x 4 rows, 8 cm: 1,536 cm^3, 8.6 kg with
    the factor) stand in it: the hole moves to seen soil clear of them."""
    m = _map([(0.48, 0.64, 0.0, 0.16, 0.08)], unknown=lambda gx, gy: gx > 0.60)
    s = dig_site(m, (0.58, 0.06), 0.25)
    assert s is not None and s.rock is not None and s.clear
    assert s.rock[2] == pytest.approx(2 * 12 * 0.04 * 0.04 * 0.08 * ROCK_DENSITY, rel=1e-4)
    gx, gy = GRID.centres()
    assert np.isfinite(m.height[np.hypot(gx - s.x, gy - s.y) <= HOLE_RADIUS + SITE_CLEARANCE]).mean() >= 0.6


def test_soil_hidden_behind_a_rock_is_not_chosen():
    """The rock as above, the ground beyond it (x > 0.64) unseen (its shadow): the hole moves to seen soil."""
    m = _map([(0.48, 0.64, 0.0, 0.16, 0.08)], unknown=lambda gx, gy: (gx > 0.64) & (gy > -0.04))
    s = dig_site(m, (0.60, 0.06), 0.25)
    assert s is not None and s.clear
    gx, gy = GRID.centres()
    near = np.hypot(gx - s.x, gy - s.y) <= HOLE_RADIUS + SITE_CLEARANCE
    assert np.isfinite(m.height[near]).mean() >= 0.6


def test_the_product_batch_rock_is_seen_too_big_for_the_scoop():
    """marsyard_tour.r7 on vl2 seed 0 (the product batch, stereo): the dig's second look, from its stance (the true
    pose (10.605, 7.291) m heading -1.8428 rad), saw rock 510 - 15.5 cm across, 6.2 cm high, too big for the
    scoop by ground truth - at the hole (0.393, 0.084) m ahead as 0.6-0.9 kg by its seen volume, under the arm's
    0.90 kg push, and the scoop met it (dig.rock).  Judged with its unseen part it is in the way, whatever the
    cameras' noise, and the moved hole is clear of the true rock."""
    from rocky7.obstacles import PUSH_MAX_MASS
    from rocky7.rover.vision.pipeline import StereoPipeline
    from rocky7.world import camera as cam
    from rocky7.world.science import scoop_can_take
    from rocky7.world.terrain import load_terrain

    t = load_terrain("vl2", 0)
    rock = min(t.rocks, key=lambda r: math.hypot(r.x - 10.58, r.y - 6.89))
    assert scoop_can_take(rock) is None and rock.diameter == pytest.approx(0.155, abs=0.005)
    x, y, heading = 10.605, 7.291, -1.8428
    pipe = StereoPipeline("front")
    for seed in range(3):
        cap = cam.capture_stereo(t, cam.rover_pose_on_terrain(t, x, y, heading), end="front",
                                 rng=np.random.default_rng(seed))
        elev = pipe.process(cap.left, cap.right).elevation
        s = dig_site(elev, (0.393, 0.084), 0.15)
        assert s is not None and s.rock is not None and s.rock[2] > PUSH_MAX_MASS and s.clear
        c, sn = math.cos(heading), math.sin(heading)
        hx, hy = x + c * s.x - sn * s.y, y + sn * s.x + c * s.y
        assert math.hypot(hx - rock.x, hy - rock.y) > rock.diameter / 2 + HOLE_RADIUS
        seen_only = dig_site(elev, (0.393, 0.084), 0.15, mass_factor=1.0)
        assert seen_only is not None and seen_only.rock is None  # by its seen volume: pushed aside, as in the run


# --- the scenario: the lander fix's error puts the hole on a rock the planned point is clear of --------------------

HEAD = """mission "dig beside a rock"
site 4 m x 4 m
lander at (0.5 m, 0.5 m)
start at (2.5 m, 1.0 m) heading 90 deg
time 10:00
"""
BODY = "goto (2.5 m, 1.6 m) within 30 cm\nlocalize\ndig (2.5 m, 2.0 m) depth 5 cm or skip\n"
# a rock 16 cm across and 8 cm high, its edge 9 cm north of the planned point: the hole (3.5 cm) is clear of it
ROCK = dict(x=2.5, y=2.17, diameter=0.16, height=0.08, material="basalt")
BIAS = 0.10  # [m] the fixes' error: the scoop then meets the rock's flank 4.5 cm deep


def _scenario(tmp_path: Path, monkeypatch, bias: float):
    """The run with every lander fix ``bias`` [m] south of the truth: the rover believes itself south of where it
    stands, so it puts the scoop ``bias`` north of the planned point."""
    from rocky7.harness.run import RunArtifacts, run_mission
    from rocky7.harness.summary import RunSpec
    from rocky7.world.sim import World
    from run_util import level_site_toml

    fix = World.lander_fix

    def biased(self):
        f = fix(self)
        return replace(f, y=f.y - bias) if hasattr(f, "x") else f

    monkeypatch.setattr(World, "lander_fix", biased)
    site = tmp_path / "site.toml"
    site.write_text(level_site_toml("dig", "level soil, one rock", [ROCK]), encoding="utf-8")
    m = tmp_path / "m.r7"
    m.write_text(HEAD + BODY, encoding="utf-8")
    art = RunArtifacts()
    s = run_mission(RunSpec(str(m), terrain=str(site), seed=1, perception="stereo"), None, artifacts=art)
    assert s.status != "error", s.failure_reason
    return s, art


def _hole_clear(rec) -> float:
    """[m] from the true hole's rim to the rock's edge (ground truth)."""
    return math.hypot(rec.x - ROCK["x"], rec.y - ROCK["y"]) - ROCK["diameter"] / 2 - HOLE_RADIUS


@pytest.mark.slow
def test_a_fix_error_that_puts_the_hole_on_a_rock_is_seen_and_the_hole_moved(tmp_path: Path, monkeypatch):
    s, art = _scenario(tmp_path, monkeypatch, BIAS)
    assert s.status == "success" and s.extra["commands_skipped"] == 0, s.failure_reason
    rec = art.world.science.record.digs[-1]
    assert rec.ok and _hole_clear(rec) > 0.0
    moved = [e for e in art.executive.events if e.event == "dig-site" and "moves" in e.detail]
    # the first look sees the rock (more than the 0.9 kg the arm pushes aside) and moves the hole within the
    # 12 cm its position is known to right after a fix (REACQUIRE_MIN_RADIUS); a second look may move it again
    assert 1 <= len(moved) <= 2 and moved[0].data["mass"] > 0.9
    assert all(0.0 < e.data["moved"] <= 0.12 + 1e-9 for e in moved)


@pytest.mark.slow
def test_without_the_look_the_same_fix_error_digs_into_the_rock(tmp_path: Path, monkeypatch):
    """The control: the failure the look mends (the scoop meets the rock, dig.rock)."""
    import rocky7.rover.science_ops as so

    monkeypatch.setattr(so, "MAX_SITE_LOOKS", 0)
    s, art = _scenario(tmp_path, monkeypatch, BIAS)
    f = [e for e in art.executive.events if e.event == "fault" and e.op == "dig"]
    assert len(f) == 1 and f[0].data["category"] == "dig.rock"


@pytest.mark.slow
def test_with_a_true_fix_the_hole_is_dug_where_planned(tmp_path: Path, monkeypatch):
    s, art = _scenario(tmp_path, monkeypatch, 0.0)
    assert s.status == "success" and s.extra["commands_skipped"] == 0, s.failure_reason
    rec = art.world.science.record.digs[-1]
    assert math.hypot(rec.x - 2.5, rec.y - 2.0) < 0.03
    assert not [e for e in art.executive.events if e.event == "dig-site" and "moves" in e.detail]
