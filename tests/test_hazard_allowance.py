"""The stereo pipeline's height allowance (rocky7/rover/vision/hazards.py, issue 13 "One definition of an
obstacle"): the thresholds lowered by an allowance for the stereo height error; the truth's analysis, ORACLE and
the contact model keep the exact rule.  The default is 2 cm, the 5th percentile of the measured height error
(bench/RESULTS-stereo.md; chosen on the product batch's tuning runs, bench/RESULTS-nav.md "Session 13").

Hand-worked: OBSTACLE_HEIGHT = 16 cm (Table 1 clearance, section 2 step climb); with a 2 cm allowance the
threshold is 14 cm.
"""


from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.constants import OBSTACLE_HEIGHT, VEHICLE_LENGTH
from rocky7.obstacles import is_obstacle
from rocky7.rover.vision.elevation import ElevationMap, Grid
from rocky7.rover.vision.hazards import STEREO_HEIGHT_ALLOWANCE, hazard_map, relief
from rocky7.rover.vision.pipeline import PipelineConfig

ALLOWANCE = 0.02  # [m] the measured 5th percentile of the height error


def _block(h: float) -> ElevationMap:
    g = Grid(0.0, 2.0, 1.5, 0.04)
    z = np.zeros(g.shape, np.float32)
    z[30:45, 20:30] = h  # 0.6 x 0.4 m block on flat ground
    return ElevationMap(g, z, np.ones(g.shape, np.int32))


def test_by_default_the_pipeline_applies_the_rule_less_the_allowance():
    assert STEREO_HEIGHT_ALLOWANCE == ALLOWANCE and PipelineConfig().height_allowance == ALLOWANCE


def test_a_block_within_the_stereo_error_below_the_rule_is_a_stereo_hazard_only():
    """A 15 cm block: no obstacle by the rule (the truth's map, ORACLE, the contact model), a hazard at the
    14 cm with the 2 cm allowance; a 13 cm block is neither; a 17 cm block is both."""
    rule = OBSTACLE_HEIGHT - ALLOWANCE
    for h, truth, stereo in ((0.13, False, False), (0.15, False, True), (0.17, True, True)):
        e = _block(h)
        assert bool(hazard_map(e).hazard.any()) is truth and bool(is_obstacle(h)) is truth
        assert bool(hazard_map(e, step_climb=rule, clearance=rule).hazard.any()) is stereo
    # the relief a threshold applies to is the block's height over the ground beside it, on both tests
    step, belly = relief(_block(0.15))
    assert np.nanmax(step) == pytest.approx(0.15) and np.nanmax(belly) == pytest.approx(0.15)


@pytest.mark.slow
def test_vl2_seed_211_rock_93_just_over_the_rule_is_seen():
    """bench_nav vl2 seed 211 (stereo, session 5): rock 93 stands 16.4 cm, 4 mm over the rule; the looks called
    the centre clear and the rover's front stopped against it.  Rendered from five directions with the
    vehicle's front 5, 15 and 25 cm from the rock's edge: with the exact rule the pipeline blocks the centre
    (membership >= 0.5) in none of the 15 views (measured 0/15, the cells' mean heights fall below 16 cm); with a
    2 cm allowance in most (measured 12/15)."""
    from rocky7.world import camera as cam
    from rocky7.world.terrain import load_terrain
    from rocky7.rover.vision.pipeline import StereoPipeline

    t = load_terrain("vl2", 211, lander=(7.5, 1.5), start=(7.5, 2.5))  # bench_nav's lander and start
    r = t.rocks[93]
    assert r.height == pytest.approx(0.164, abs=5e-4) and is_obstacle(r.height)
    rover = StereoPipeline("front", config=PipelineConfig(height_allowance=ALLOWANCE))
    exact = StereoPipeline("front", config=PipelineConfig(height_allowance=0.0))
    seen = seen_exact = 0
    for travel in (0.0, math.pi / 2, math.pi, -math.pi / 2, 0.7):
        for gap in (0.05, 0.15, 0.25):
            d = VEHICLE_LENGTH / 2 + r.diameter / 2 + gap
            w = cam.rover_pose_on_terrain(t, r.x - math.cos(travel) * d, r.y - math.sin(travel) * d, travel)
            c = cam.capture_stereo(t, w, end="front", rng=np.random.default_rng(3))
            seen += rover.process(c.left, c.right).classification.centre.obstacle >= 0.5
            seen_exact += exact.process(c.left, c.right).classification.centre.obstacle >= 0.5
    assert seen >= 10 and seen_exact <= 3, (seen, seen_exact)
