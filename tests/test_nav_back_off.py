"""Issue 13, navigation: a back-off the hazard check refuses is made as far as the check allows
(``NavigationParameters.shorten_refused_back_off``, ``# CORRECTION Fig. 6`` in rocky7/rover/navigation.py;
``motion_check.Refusal.allowed``).

The hand-worked case: the vehicle's envelope (61 x 49 cm, Table 1) grown by the check's 8 cm margin reaches a
point behind it after the point's distance beyond the grown rear face.  The run is a product batch tuning case
(missions/spectro_survey.r7 on vl2 seed 18, stereo): "12 motions refused" before, the back-off before a turn back
toward a refused turn refused again and again by a hazard 19 cm behind the rear face (11 cm beyond the check's 8 cm
margin), near the site's south edge."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rocky7.constants import VEHICLE_LENGTH
from rocky7.hardware.vehicle import Pose, Straight, Turn
from rocky7.rover.motion_check import MARGIN, HazardMemory
from rocky7.rover.navigation import NavigationParameters

ROOT = Path(__file__).resolve().parents[1]


def test_a_refused_straight_says_how_far_it_may_go():
    """A point 10 cm beyond the grown rear face (0.305 + 0.08 + 0.10 m behind the centre): 10 cm of a 25 cm
    back-off are allowed, less the check's 1 cm between swept poses; a turn or a forward straight says 0."""
    gap = 0.10
    m = HazardMemory(points=np.array([[-(VEHICLE_LENGTH / 2 + MARGIN + gap), 0.0]]))
    start = Pose(0.0, 0.0, 0.0)
    r = m.check(start, Straight(-0.25))
    assert r is not None and r.side == "behind"
    allowed = r.allowed(Straight(-0.25))
    assert gap - 0.02 <= allowed <= gap
    assert m.check(start, Straight(-allowed)) is None  # what it says is allowed is allowed
    assert m.check(start, Straight(-(gap + 0.02))) is not None
    assert r.allowed(Turn(0.5)) == 0.0


@pytest.mark.slow
def test_boxed_in_between_a_rock_and_a_false_hazard_the_short_back_off_frees_the_turn_vl2_seed18(tmp_path: Path):
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    def run(on: bool):
        out = tmp_path / f"run-{on}"
        s = run_mission(RunSpec(str(ROOT / "missions" / "spectro_survey.r7"), terrain="vl2", seed=18,
                                perception="stereo"), out,
                        nav_params=NavigationParameters(shorten_refused_back_off=on))
        ev = [json.loads(x) for x in (out / "events.jsonl").read_text(encoding="utf-8").splitlines()]
        return s, ev

    s_off, _ = run(False)
    assert s_off.status == "failed" and "motions refused without progress" in (s_off.failure_reason or "")
    s_on, ev = run(True)
    assert s_on.status == "success", s_on.failure_reason
    assert any("as far as the hazard map allows" in (e.get("detail") or "") for e in ev)
