"""Plan feasibility (issue 13): the harness judges the plan on ground truth before a run - hand-made
terrains with explicit rocks (a dig point on a rock, a goal inside a rock, a goal closed off by a ring of
rocks, a `rock near` with only a pebble in range), a localize planned beyond the lander's fix range;
an infeasible run is still run and reported as `plan.infeasible` with the rover's own outcome kept;
and the checker's static warning for a far `localize`."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dsl.compiler import compile_file
from lang_util import diags
from rocky7 import failures as F
from rocky7.constants import GROUND_CLEARANCE, LANDER_FIX_RANGE, VEHICLE_WIDTH
from rocky7.harness.feasibility import check_plan
from rocky7.obstacles import crossable, measurable_rock, scoop_takes
from rocky7.world.terrain import load_terrain
from run_util import level_site_toml, run, write_mission


def _terrain(tmp_path: Path, rocks: list[dict], name: str = "yard") -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(level_site_toml(name, "feasibility test", [{"material": "basalt", **r} for r in rocks]),
                 encoding="utf-8")
    return p


def _issues(tmp_path: Path, body: str, rocks: list[dict], *, localization: str = "lander",
            start: str = "(1 m, 2 m) heading 0 deg", lander: str = "(0.5 m, 0.5 m)") -> list[str]:
    m = write_mission(tmp_path, body, start=start, lander=lander)
    q = compile_file(str(m)).queue
    assert q is not None
    t = load_terrain(str(_terrain(tmp_path, rocks)), 0, lander=q.settings.lander, start=q.settings.start)
    return [i.text() for i in check_plan(q, t, localization=localization).issues]


def test_the_rules_at_their_edges():
    assert crossable(GROUND_CLEARANCE) and not crossable(GROUND_CLEARANCE + 0.001)  # Table 1: 16 cm
    # project choices of rocky7/obstacles.py: measurable from 10 cm across and 3 cm high; the scoop lifts a
    # rock up to its 4 cm mouth and pushes aside one up to 2 N / (0.6 x 3.71 m/s^2) = 0.898 kg at 2800 kg/m^3
    assert measurable_rock(0.10, 0.03) and not measurable_rock(0.099, 0.03) and not measurable_rock(0.2, 0.029)
    assert scoop_takes(0.04, 1.0) and scoop_takes(0.078, 3.2e-4) and not scoop_takes(0.078, 3.3e-4)


def test_a_dig_point_on_a_rock(tmp_path):
    rock = {"x": 3.0, "y": 2.0, "diameter": 0.3, "height": 0.12}
    body = "goto (2.5 m, 2 m) within 60 cm\ndig (3 m, 2 m) depth 5 cm"
    assert _issues(tmp_path, body, [rock]) == [
        f"{tmp_path / 'm.r7'}:7:1: dig: (3, 2) m is on rock 0 (30 cm across, 12 cm high), too big for the scoop"]
    # 25 cm from the rock's centre: its edge (15 cm) is clear of the 3.5 cm hole
    assert _issues(tmp_path, "goto (2.5 m, 2 m) within 60 cm\ndig (3 m, 2.25 m) depth 5 cm", [rock]) == []
    # a 5 cm pebble at the point: the scoop takes it
    assert _issues(tmp_path, body, [{**rock, "diameter": 0.05, "height": 0.02}]) == []
    # the same for a burial point
    bury = _issues(tmp_path, "goto (2.5 m, 2 m) within 60 cm\nbury seismometer at (3 m, 2 m)", [rock])
    assert len(bury) == 1 and "bury_seismometer: (3, 2) m is on rock 0" in bury[0]


@pytest.mark.parametrize("shift_cm, depth_cm, feasible", [(-1, 10, False), (4, 10, True), (-1, 8, True)])
def test_a_burial_point_where_the_vehicle_cannot_stand(tmp_path, shift_cm, depth_cm, feasible):
    """A rock 20 cm high (the vehicle cannot cross it) beside the hole, on a 1 cm grid.  A 10 cm hole lies right
    under the shoulder (23 cm up, 25.5 cm ahead of the centre and 8.5 cm to its left: the 33 cm arm then points
    straight down), so the outline reaches 5 cm beyond the hole ahead, 16 cm to the left, 33 cm to the right and
    55.5 cm behind: every point within 5 cm of the hole lies under the vehicle, whatever its heading.  The rock's
    nearest cell 3.5-5 cm from the hole (outside the hole's disc): no stance.  Farther than 6 cm: facing it, the
    front stops short.  An 8 cm hole the hub reaches sqrt(0.33^2 - 0.31^2) = 11.3 cm about the shoulder's foot:
    the vehicle stands back (its front 6 cm short of the hole)."""
    from rocky7.harness.feasibility import ReachGrid

    rock = {"x": 3.0 + 0.15 + shift_cm / 100, "y": 2.0, "diameter": 0.3, "height": 0.2, "material": "basalt"}
    p = tmp_path / "yard.toml"
    p.write_text(level_site_toml("yard", "1 cm", [rock]).replace("resolution = 0.02", "resolution = 0.01"),
                 encoding="utf-8")
    m = write_mission(tmp_path, f"goto (2.5 m, 2 m) within 60 cm\nbury seismometer at (3 m, 2 m) depth {depth_cm} cm",
                      start="(1 m, 2 m) heading 0 deg")
    q = compile_file(str(m)).queue
    t = load_terrain(str(p), 0, lander=q.settings.lander, start=q.settings.start)
    g = ReachGrid(t, (1.0, 2.0))  # the precondition, on the terrain's own raster: the rock's nearest cell
    jj, ii = np.nonzero(g.blocked)
    near = float(np.min(np.hypot((ii + 0.5) * g.res - 3.0, (jj + 0.5) * g.res - 2.0)))
    assert (0.035 < near < 0.05) if shift_cm < 0 else near > 0.06
    got = [i.text() for i in check_plan(q, t).issues]
    if feasible:
        assert got == []
    else:
        assert len(got) == 1 and "no place the vehicle can reach and stand at" in got[0] and "10 cm deep" in got[0]


def test_a_goal_inside_a_rock(tmp_path):
    rock = {"x": 3.0, "y": 2.0, "diameter": 0.6, "height": 0.3}
    got = _issues(tmp_path, "goto (3 m, 2 m) within 10 cm", [rock])
    assert got == [f"{tmp_path / 'm.r7'}:6:1: goto: the goal (3, 2) m is inside rock 0 (60 cm across, 30 cm high) "
                   "with no place within 10 cm of it that the vehicle can reach"]
    # the vehicle's centre stops 30 cm (radius) + 24.5 cm (half its width) from the centre at the nearest:
    # a 60 cm tolerance reaches beyond that
    assert 0.3 + VEHICLE_WIDTH / 2 < 0.6
    assert _issues(tmp_path, "goto (3 m, 2 m) within 60 cm", [rock]) == []
    # a rock the vehicle drives over (12 cm, below the 16 cm clearance) is no obstacle
    assert _issues(tmp_path, "goto (3 m, 2 m) within 10 cm", [{**rock, "height": 0.12}]) == []


def test_a_goal_closed_off_by_a_ring_of_rocks(tmp_path):
    # twelve 30 cm rocks, 25 cm high, on a 60 cm circle: the gaps between them (a few cm) are far narrower
    # than the 49 cm vehicle; inside, the centre is free soil
    ring = [{"x": round(2.8 + 0.6 * math.cos(k * math.pi / 6), 4), "y": round(2.0 + 0.6 * math.sin(k * math.pi / 6), 4),
             "diameter": 0.3, "height": 0.25} for k in range(12)]
    got = _issues(tmp_path, "goto (2.8 m, 2 m) within 20 cm", ring)
    assert len(got) == 1 and "goto: no way to (2.8, 2) m within 20 cm on the ground truth" in got[0]
    # the same ring 5 cm high (crossable): no issue
    assert _issues(tmp_path, "goto (2.8 m, 2 m) within 20 cm", [{**r, "height": 0.05} for r in ring]) == []


def test_rock_near_without_a_measurable_rock(tmp_path):
    body = "target r = rock near (3 m, 2 m) within 30 cm\ngoto r within 60 cm\nspectrometer r"
    got = _issues(tmp_path, body, [{"x": 3.0, "y": 2.1, "diameter": 0.05, "height": 0.03}])
    assert got == [f"{tmp_path / 'm.r7'}:7:1: goto: no measurable rock (at least 10 cm across and 3 cm high) within 0.3 m of "
                   "(3, 2) m for rock 'r'"]  # once, at the first command that uses it
    assert _issues(tmp_path, body, [{"x": 3.0, "y": 2.1, "diameter": 0.2, "height": 0.1}]) == []
    assert len(_issues(tmp_path, body, [])) == 1  # no rock at all


def test_an_issue_the_plan_lets_skip_leaves_the_plan_feasible(tmp_path):
    # `or skip` on the command (or on the procedure call it came through): the plan lets it be dropped
    pebble = [{"x": 3.0, "y": 2.1, "diameter": 0.05, "height": 0.03}]  # not measurable: 5 cm across
    where = "no measurable rock (at least 10 cm across and 3 cm high) within 0.3 m of (3, 2) m for rock 'r'"

    def judged(body: str) -> tuple[bool, list[str]]:
        m = write_mission(tmp_path, body)
        q = compile_file(str(m)).queue
        t = load_terrain(str(_terrain(tmp_path, pebble)), 0, lander=q.settings.lander, start=q.settings.start)
        f = check_plan(q, t)
        return f.feasible, [i.text() for i in f.issues]

    head = "target r = rock near (3 m, 2 m) within 30 cm\n"
    ok, got = judged(head + "spectrometer r or skip")
    assert ok and got == [f"{tmp_path / 'm.r7'}:7:1: spectrometer: {where} (or skip: the plan allows it)"]
    ok, got = judged(head + "define look(t) {\n  goto t within 60 cm\n  spectrometer t\n}\nlook(r) or skip")
    assert ok and got == [f"{tmp_path / 'm.r7'}:8:3: goto: {where} (or skip: the plan allows it)"]
    ok, got = judged(head + "spectrometer r")  # the control: no skip
    assert not ok and got == [f"{tmp_path / 'm.r7'}:7:1: spectrometer: {where}"]
    # skipped first, then asked for firmly: said again, at the firm use, and the plan is infeasible
    ok, got = judged(head + "laser r or skip\nspectrometer r")
    assert not ok and got == [f"{tmp_path / 'm.r7'}:7:1: laser: {where} (or skip: the plan allows it)",
                              f"{tmp_path / 'm.r7'}:8:1: spectrometer: {where}"]


def test_a_localize_beyond_the_fix_range(tmp_path):
    # the lander 11 m east of the start (off the 4 x 4 m terrain, inside the mission's 15 x 25 m site): beyond its 10 m range
    assert LANDER_FIX_RANGE == 10.0
    got = _issues(tmp_path, "localize", [], lander="(13 m, 2 m)", start="(2 m, 2 m) heading 0 deg")
    assert got == [f"{tmp_path / 'm.r7'}:6:1: localize: planned at (2, 2) m, 11.0 m from the lander, beyond the "
                   "10 m range of the lander fix"]
    assert _issues(tmp_path, "localize", [], lander="(13 m, 2 m)", localization="beacon") == []  # 100 m
    # after a goto toward the lander: 10.3 m from it, but within 50 cm: it may stop within range
    assert _issues(tmp_path, "goto (2.7 m, 2 m) within 50 cm\nlocalize", [], lander="(13 m, 2 m)") == []
    assert len(_issues(tmp_path, "goto (2.7 m, 2 m) within 20 cm\nlocalize", [], lander="(13 m, 2 m)")) == 1


def test_the_shipped_missions_are_feasible_on_their_own_terrain_and_seed(repo_root):
    for m in sorted((repo_root / "missions").glob("*.r7")):
        q = compile_file(str(m)).queue
        s = q.settings
        t = load_terrain(s.terrain, s.seed, lander=s.lander, start=s.start)
        assert check_plan(q, t).feasible, (m.name, check_plan(q, t).text())


def test_an_infeasible_run_is_run_and_reported_as_plan_infeasible(tmp_path):
    m = write_mission(tmp_path, "localize", lander="(13 m, 2 m)", start="(2 m, 2 m) heading 0 deg")
    s, ev, _ = run(tmp_path, m, str(_terrain(tmp_path, [])))
    assert s.status == "failed" and s.failure_reason.startswith("no position fix: rover 11.0 m from the lander")
    assert s.failure_category == F.PLAN_INFEASIBLE
    assert s.extra["rover_failure_category"] == F.LOC_NO_FIX  # the rover's own outcome is kept
    assert s.plan_feasible is False and "beyond the 10 m range of the lander fix" in s.plan_issues
    assert any(e["event"] == "command-fault" for e in ev)  # it was run
    ok = write_mission(tmp_path, "localize", name="ok.r7", start="(2 m, 2 m) heading 0 deg")
    s2, _, _ = run(tmp_path, ok, str(_terrain(tmp_path, [])), out="ok")
    assert s2.status == "success" and s2.plan_feasible is True and s2.plan_issues is None
    assert s2.failure_category is None


@pytest.mark.parametrize("body, warned", [
    ("goto (7.5 m, 14 m) within 30 cm\nlocalize", [(3, 1)]),  # 12.5 m from the lander
    ("goto (7.5 m, 11.6 m) within 30 cm\nlocalize", []),  # 10.1 m, but within 30 cm of it: maybe in range
    ("localize\ngoto (7.5 m, 14 m)\nreturn to lander\nlocalize", []),
    ("define far() { goto (7.5 m, 14 m) }\nfar()\nlocalize", [(4, 1)]),  # through a call
    ("repeat 2 { localize\ngoto (7.5 m, 14 m) }", [(2, 12)]),  # the second time round
    ("target r = rock near (7.5 m, 13 m) within 50 cm\ngoto r within 60 cm\nlocalize", []),  # rock: 0.5 + 0.6 + 1 m slack
    ("target r = rock near (7.5 m, 15 m) within 50 cm\ngoto r within 60 cm\nlocalize", [(4, 1)]),
])
def test_the_checker_warns_of_a_localize_beyond_the_fix_range(body, warned):
    header = 'mission "t"\n'  # lander at (7.5, 1.5) m by default
    got = [(line, col) for line, col, sev, msg in diags(body, header=header)
           if sev == "warning" and "beyond the lander's 10 m fix range" in msg]
    assert got == warned


def test_the_far_localize_warning_names_the_place_and_what_to_do(tmp_path):
    from lang_util import compile_src

    res = compile_src("goto (7.5 m, 14 m) within 30 cm\nlocalize")
    (w,) = [d for d in res.diagnostics if d.severity == "warning"]
    assert (w.line, w.column, w.message) == (3, 1, "`localize` planned at (7.5 m, 14 m), 12.5 m from the lander: "
                                            "beyond the lander's 10 m fix range")
    assert (w.end_line, w.end_column) == (3, 9)  # the span of `localize`
    assert w.hint == "localize before driving that far, or run with `--localization beacon`"
    assert res.ok  # a warning: the mission still compiles
