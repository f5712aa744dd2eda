"""The operators' designations carry the lander stereo's range-dependent error (issue 15; DESIGN.md
"Operators' station"), with the model fitted to bench/RESULTS-designation.md's measured medians."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.commands import RockTarget
from rocky7.world.readings import Designation
from rocky7.world.science import DESIGNATION_FLOOR, DESIGNATION_K, designate, designation_error, designation_sigma


class _Flat:
    """A level site 20 m across at height 0 (all the error model reads of a terrain)."""

    def height_at(self, x, y):
        return 0.0 * np.asarray(x, float)


def test_sigma_follows_the_measured_medians():
    # median |N(0, s)| = 0.6745 s: the model's median error is max(1 cm, K r^2)
    for r, median in ((2.0, 0.010), (10.0, 1.09e-3 * 100), (15.0, 1.09e-3 * 225)):
        assert designation_sigma(r) * 0.6744897501960817 == pytest.approx(median, rel=1e-9)
    # the fit is within the measured figures' spread (RESULTS-designation.md: 2.3 / 11.1 / 24.4 cm at 5 / 10 / 15 m)
    for r, measured in ((5.0, 0.023), (10.0, 0.111), (15.0, 0.244)):
        assert abs(DESIGNATION_K * r * r - measured) <= 0.2 * measured
    assert DESIGNATION_FLOOR == 0.010


def test_the_error_lies_along_the_line_of_sight_with_the_stated_spread():
    rng = np.random.default_rng(3)
    lander = (0.0, 0.0)
    d = Designation("r", 8.0, 6.0, "rock", 0.2, 0.1)  # 10 m away on the ground, the head 1.5 m up
    errs = np.array([designation_error(d, lander, _Flat(), rng) for _ in range(4000)])
    # along the horizontal direction to the rock (0.8, 0.6): no component across it
    across = errs[:, 0] * -0.6 + errs[:, 1] * 0.8
    assert np.max(np.abs(across)) < 1e-12
    along = errs[:, 0] * 0.8 + errs[:, 1] * 0.6
    slant = math.hypot(10.0, 1.5)
    horizontal = 10.0 / slant  # the error is along the slant ray: its ground projection is shortened
    want = DESIGNATION_K * slant ** 2 * horizontal  # median |along| in the ground plane
    assert np.median(np.abs(along)) == pytest.approx(want, rel=0.05)
    assert abs(np.mean(along)) < 3 * want / math.sqrt(len(along))  # unbiased


def test_a_rock_target_is_designated_once_with_its_error_and_no_other_draw_moves():
    from rocky7.commands import Settings
    from rocky7.world.sim import World
    from rocky7.world.terrain import load_terrain
    from pathlib import Path

    site = Path(__file__).parent / "data" / "terrains" / "run_one_rock.toml"
    terrain = load_terrain(site, 0)
    s = Settings()
    rock = terrain.rocks[0]
    t = RockTarget("r", float(rock.x), float(rock.y), 0.5)
    truth = designate(terrain, t)
    assert truth is not None and (truth.x, truth.y) == (float(rock.x), float(rock.y))
    w1 = World(terrain, s, np.random.default_rng([5, 1]))
    w2 = World(terrain, s, np.random.default_rng([5, 1]))
    d1 = w1.designation(t)
    assert w1.designation(t) == d1  # one designation per target and run
    assert (d1.diameter, d1.height) == (truth.diameter, truth.height)
    off = math.hypot(d1.x - truth.x, d1.y - truth.y)
    assert 0.0 < off < 6 * designation_sigma(math.hypot(truth.x - s.lander[0], truth.y - s.lander[1]) + 2.0)
    assert w1.designate_rock(t) == (d1.x, d1.y, d1.diameter)
    # the run's own stream is untouched by the designation draws
    assert w1.rng.random() == w2.rng.random()
    # a point target is the mission's own point
    from rocky7.commands import PointTarget

    p = w1.designation(PointTarget(1.0, 2.0))
    assert (p.x, p.y) == (1.0, 2.0)
