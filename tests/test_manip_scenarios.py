"""Issue 13, manipulation: the failing cases as scenario tests on small level sites with explicit rocks.

Each runs a whole mission through the executive (ORACLE hazards for the navigator; no manipulation decision uses
them) and asserts the outcome and the failure category, read from the handler's ``fault`` event.  The expected
values come from the site's geometry (rock sizes and places written here), not from the code's own output."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rocky7.harness.run import RunArtifacts, run_mission
from rocky7.harness.summary import RunSpec
from run_util import level_site_toml

HEAD = """mission "manipulation scenario"
site 4 m x 4 m
lander at (0.5 m, 0.5 m)
start at (1.0 m, 2.0 m) heading 0 deg
time 10:00
"""


def _run(tmp_path: Path, rocks: list[dict], body: str, seed: int = 1):
    site = tmp_path / "site.toml"
    site.write_text(level_site_toml("manip", "level soil with explicit rocks", rocks), encoding="utf-8")
    m = tmp_path / "m.r7"
    m.write_text(HEAD + body, encoding="utf-8")
    art = RunArtifacts()
    s = run_mission(RunSpec(str(m), terrain=str(site), seed=seed, perception="oracle"), None, artifacts=art)
    assert s.status != "error", s.failure_reason
    return s, art


def _events(art, event: str) -> list:
    return [e for e in art.executive.events if e.event == event]


def _categories(art) -> list[str]:
    return [e.data["category"] for e in _events(art, "fault") if "category" in e.data]


def _world(art):
    return art.world.science


def test_goto_within_30_cm_then_dig_brings_the_point_into_reach(tmp_path: Path):
    """`goto P within 30 cm` stops with P up to 30 cm from the vehicle centre, under the chassis or beside it,
    where the arm (shoulder 25.5 cm ahead, 33 cm long) cannot dig; the dig positions the vehicle itself."""
    s, art = _run(tmp_path, [], "goto (2.5 m, 2.0 m) within 30 cm\ndig (2.5 m, 2.0 m) depth 8 cm\n")
    assert s.status == "success", s.failure_reason
    rec = _world(art).record.digs[-1]
    assert rec.ok and rec.depth == pytest.approx(0.08)
    assert math.hypot(rec.x - 2.5, rec.y - 2.0) < 0.05  # where it was asked, within the localization error
    stop = [e for e in art.executive.events if e.event == "command-done" and e.op == "goto"]
    assert stop  # the goto ended first, then the dig's own positioning moved the vehicle
    assert _events(art, "reach-plan")


@pytest.mark.parametrize("depth_cm", [6, 10])
def test_dig_from_beside_the_point_after_a_wide_goto(tmp_path: Path, depth_cm: int):
    """From 60 cm off to the side (the shipped library's tolerance) the dig still reaches; 10 cm is the arm's
    full digging depth (section 2), reached with the point right under the shoulder."""
    s, art = _run(tmp_path, [], f"goto (2.0 m, 2.6 m) within 60 cm\ndig (2.0 m, 2.6 m) depth {depth_cm} cm\n")
    assert s.status == "success", s.failure_reason
    rec = _world(art).record.digs[-1]
    assert rec.ok and rec.depth == pytest.approx(depth_cm / 100)


def test_pebbles_in_the_dig_are_pushed_aside_or_lifted_and_recorded(tmp_path: Path):
    """The issue's case: a pebble 7.8 cm across and 2.3 cm high at the dig point.  Wider than the clamshell's
    4 cm mouth, lighter than the arm can push (2 N against sliding friction on Mars: 0.90 kg; as an ellipsoid
    half buried it would weigh about pi/6 * 0.078^2 * 0.046 m^3 * 2800 kg/m^3 = 0.4 kg): pushed aside.  A 3.5 cm
    pebble at the second dig goes through the mouth with its pass's soil."""
    from rocky7.world.science import PUSH_MAX_MASS

    rocks = [dict(x=2.5, y=2.0, diameter=0.078, height=0.023, material="basalt"),
             dict(x=2.51, y=2.61, diameter=0.035, height=0.02, material="basalt")]
    s, art = _run(tmp_path, rocks, "goto (2.5 m, 2.0 m) within 40 cm\ndig (2.5 m, 2.0 m) depth 5 cm\ndump sample\n"
                  "localize\ndig (2.51 m, 2.61 m) depth 5 cm\n")
    assert s.status == "success", s.failure_reason
    first, second = [d for d in _world(art).record.digs]
    assert first.ok and second.ok
    assert [(round(p.diameter, 3), p.fate) for p in first.pebbles] == [(0.078, "pushed aside")]
    p = first.pebbles[0]
    assert 0.05 < p.mass < PUSH_MAX_MASS
    # pushed out of the hole: its new centre is at least the hole's radius plus its own off the hole's centre
    assert math.hypot(p.to_xy[0] - first.x, p.to_xy[1] - first.y) >= 0.035 + 0.039
    assert [(round(q.diameter, 3), q.fate in ("sample", "spoil")) for q in second.pebbles] == [(0.035, True)], (second.x, second.y)
    t = art.terrain
    assert t.rock_at(first.x, first.y) is None and bool(t.rock_taken[0]) and bool(t.rock_taken[1])


def test_a_rock_too_big_for_the_scoop_stops_the_dig_saying_how_big(tmp_path: Path):
    """A 40 cm rock 10 cm high under the dig point: about 2.8 g/cm^3 x (> 4 L) > 10 kg, beyond the 0.9 kg the
    arm pushes; the dig faults with dig.rock and the rock's size.  (The look at the hole sees the rock, but the
    nearest clear soil, 20 cm + the hole's 3.5 cm + 6 cm of clearance from its centre, is beyond the 15 cm a hole
    moves at most, SITE_MAX_MOVE: the plan put the hole on the rock, and the rover does not dig elsewhere.  A rock
    half as wide can leave soil within that: tests/test_dig_site.py.)"""
    rocks = [dict(x=2.5, y=2.0, diameter=0.40, height=0.10, material="basalt")]
    s, art = _run(tmp_path, rocks, "goto (2.0 m, 2.0 m) within 30 cm\ndig (2.5 m, 2.0 m) depth 5 cm or skip\n")
    assert s.status == "success" and s.extra["commands_skipped"] == 1
    f = [e for e in _events(art, "fault") if e.op == "dig"]
    assert len(f) == 1 and f[0].data["category"] == "dig.rock"
    assert "40.0 cm across" in f[0].detail and "10.0 cm high" in f[0].detail
    assert [e for e in _events(art, "dig-site") if "no clear soil" in e.detail]


def test_rock_near_chooses_a_rock_the_spectrometer_can_measure(tmp_path: Path):
    """Nearest to P is a 4 cm pebble (the issue's case); 25 cm from P, within R, a 16 cm rock 6 cm high: the
    designation takes the rock (dsl/REFERENCE.md: at least 10 cm across and 3 cm high)."""
    from rocky7.commands import RockTarget
    from rocky7.world.science import designate, designated_rock

    rocks = [dict(x=2.5, y=2.0, diameter=0.04, height=0.02, material="basalt"),
             dict(x=2.5, y=2.25, diameter=0.16, height=0.06, material="dolomite")]
    s, art = _run(tmp_path, rocks, "target b = rock near (2.5 m, 2.0 m) within 50 cm\ncalibrate spectrometer\n"
                  "goto b within 60 cm\nspectrometer b approach down\n")
    assert s.status == "success", s.failure_reason
    t = art.terrain
    r = designated_rock(t, RockTarget("b", 2.5, 2.0, 0.5))
    assert r is not None and r.material == "dolomite"
    d = designate(t, RockTarget("b", 2.5, 2.0, 0.5))
    assert (d.x, d.y) == pytest.approx((2.5, 2.25), abs=0.01)
    spec = _events(art, "spectrum")
    assert len(spec) == 1 and spec[0].data["true"] == "dolomite" and spec[0].data["on_target"] >= 0.5


def test_rock_near_with_only_pebbles_in_range_is_science_no_target(tmp_path: Path):
    rocks = [dict(x=2.5, y=2.0, diameter=0.04, height=0.02, material="basalt"),
             dict(x=2.5, y=2.25, diameter=0.09, height=0.05, material="basalt"),  # too narrow
             dict(x=2.2, y=1.7, diameter=0.30, height=0.02, material="basalt")]  # too low
    s, art = _run(tmp_path, rocks, "target b = rock near (2.5 m, 2.0 m) within 50 cm\ncalibrate spectrometer\n"
                  "spectrometer b or skip\n")
    assert s.status == "success" and s.extra["commands_skipped"] == 1
    f = [e for e in _events(art, "fault") if e.op == "spectrometer"]
    assert len(f) == 1 and f[0].data["category"] == "science.no_target"
    assert "10 cm across" in f[0].detail and "3 cm high" in f[0].detail


def test_a_low_rock_with_a_side_approach_is_read_on_the_rock(tmp_path: Path):
    """A rock 16 cm across and only 4 cm high, read with the default side approach after `goto within 60 cm`:
    the look is steepened for the low rock, the laser spot checks the aim, the spot lands on the rock."""
    rocks = [dict(x=2.5, y=2.0, diameter=0.16, height=0.04, material="chlorite")]
    s, art = _run(tmp_path, rocks, "target b = rock near (2.5 m, 2.0 m) within 20 cm\ncalibrate spectrometer\n"
                  "goto b within 60 cm\nspectrometer b\n")
    assert s.status == "success", s.failure_reason
    spec = _events(art, "spectrum")
    assert len(spec) == 1 and spec[0].data["on_target"] >= 0.5 and spec[0].data["true"] == "chlorite"
    checks = _events(art, "laser-check")
    assert checks and checks[-1].data["on_target"]
    assert not any("converge" in e.detail for e in art.executive.events)


def test_closeup_turns_to_a_target_out_of_view(tmp_path: Path):
    """A point 0.5 m to the rover's left: outside both pairs' 120 deg views (front +-60 deg, rear the other
    way), so the rover turns to face it and the image has it in view."""
    s, art = _run(tmp_path, [], "image closeup at (1.0 m, 2.5 m)\n")
    assert s.status == "success", s.failure_reason
    assert _events(art, "into-view")
    img = [e for e in _events(art, "image")]
    assert img and img[-1].data["target_pixel"] is not None
