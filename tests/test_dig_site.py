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
from rocky7.rover.manipulation import SITE_CLEARANCE, dig_site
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
    """Four cells (8 x 8 cm) 4 cm high: 4 x 16 cm^2 x 4 cm = 256 cm^3, 0.72 kg at 2.8 g/cm^3, under the arm's
    0.90 kg push: the dig goes ahead as planned."""
    s = dig_site(_map([(0.48, 0.56, 0.0, 0.08, 0.04)]), (0.50, 0.02), 0.12)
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
    assert mass == pytest.approx(0.16 * 0.16 * 0.08 * ROCK_DENSITY, rel=1e-4)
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


def test_soil_hidden_behind_a_rock_is_not_chosen():
    """The rock as above, the ground beyond it (x > 0.64) unseen (its shadow): the hole moves to seen soil."""
    m = _map([(0.48, 0.64, 0.0, 0.16, 0.08)], unknown=lambda gx, gy: (gx > 0.64) & (gy > -0.04))
    s = dig_site(m, (0.60, 0.06), 0.25)
    assert s is not None and s.clear
    gx, gy = GRID.centres()
    near = np.hypot(gx - s.x, gy - s.y) <= HOLE_RADIUS + SITE_CLEARANCE
    assert np.isfinite(m.height[near]).mean() >= 0.6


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
