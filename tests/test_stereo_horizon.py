"""Issue 13, false hazards: the pixels whose ray rises above ``PipelineConfig.horizon_cut`` are not triangulated.

Ground truth: a level 10 x 10 m soil site with no rock (tests/run_util.level_site_toml), the rover at its centre
turned to eight headings, the site's edges 5 m away, so the horizon (the site's far edge against the sky) is in
the top of every view.  Every cell of the map truly lies at 0 (the site is level), so a cell 20 cm up within the
hazard memory's 1.3 m is a false hazard (the obstacle rule less the stereo allowance is 14 cm)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.rover.vision.pipeline import PipelineConfig, StereoPipeline


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    from rocky7.world.camera import capture_stereo, rover_pose_on_terrain
    from rocky7.world.terrain import load_terrain
    from run_util import level_site_toml

    text = level_site_toml("level", "level soil, no rock", []).replace("width = 4.0", "width = 10.0")
    p = tmp_path_factory.mktemp("site") / "level.toml"
    p.write_text(text.replace("length = 4.0", "length = 10.0"), encoding="utf-8")
    t = load_terrain(str(p), 1, lander=(0.5, 0.5), start=(1.0, 1.0))
    out = []
    for seed in range(4):
        for heading in np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False):
            cap = capture_stereo(t, rover_pose_on_terrain(t, 5.0, 5.0, float(heading)), end="front",
                                 rng=np.random.default_rng(seed), sun_time=10 * 3600.0)
            out.append((cap.left, cap.right))
    return out


def _counts(views, cut):
    pipe = StereoPipeline("front", config=PipelineConfig(horizon_cut=cut))
    high = known = 0
    for left, right in views:
        e = pipe.process(left, right).elevation
        gx, _ = e.grid.centres()
        h = np.asarray(e.height, float)
        near = np.isfinite(h) & (gx < 1.3)
        high += int((near & (h > 0.20)).sum())
        known += int(near.sum())
    return high, known


def test_rays_above_the_cut_put_no_false_cell_near_the_vehicle(views):
    high, known = _counts(views, PipelineConfig().horizon_cut)
    assert PipelineConfig().horizon_cut == -4.0
    assert high <= 5  # of some 25,000 known cells within 1.3 m in 32 views (2 on the machine it was written on)
    base_high, base_known = _counts(views, None)
    assert base_high >= 15  # the control: without the cut the horizon's mismatches stand 20-30 cm up (45 here)
    assert known >= 0.99 * base_known  # the ground within 1.3 m is as well seen as before


def test_the_cut_is_on_the_levelled_ray(views):
    """Tilted by 8 deg of pitch (the accelerometers' attitude), the pixels kept are those whose ray, levelled by
    that attitude, stays below the cut: each pixel's ray computed here from the rectified pinhole (f, cx, cy)
    and the camera's mount."""
    from rocky7.hardware.vehicle import body_to_site

    pipe = StereoPipeline("front")
    g = pipe.geometry
    left, right = views[0]
    for pitch in (-8.0, 8.0):
        level = body_to_site(0.0, math.radians(pitch), 0.0)
        d = pipe.process(left, right, level_from_rover=level).disparity
        v, u = np.nonzero(np.isfinite(d))
        ray = np.stack([(u - g.cx) / g.f, (v - g.cy) / g.f, np.ones(len(u))], axis=-1)
        ray = ray @ (level @ pipe.travel_from_rect[:3, :3]).T
        el = np.degrees(np.arcsin(ray[:, 2] / np.linalg.norm(ray, axis=-1)))
        assert len(el) > 1000 and el.max() <= -4.0 + 1e-3
        assert el.max() > -6.0  # the cut, not the view's edge, bounds them
