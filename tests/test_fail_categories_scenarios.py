"""Failure categories (issue 13) produced by real runs, one scenario per category that the budget, input and
executive tests (tests/test_fail_categories.py) and the navigation and manipulation scenarios do not reach:
``nav.high_centre``, ``sensor.fault``, ``arm.out_of_reach``, ``arm.blocked`` and ``dig.soil``.  Each is a
small site built for the case, with its outcome worked out from the geometry in the test's comment, run
with ORACLE perception (perfect hazards: a collision would be a rover bug, so none may happen)."""

from __future__ import annotations

from pathlib import Path

from rocky7 import failures as F
from rocky7.commands import FaultPolicy  # noqa: F401  (the policies the scenarios rely on: abort by default)
from rocky7.harness.run import RunArtifacts, run_mission
from rocky7.harness.summary import RunSpec
from rocky7.world.sim import FaultInjection
from run_util import level_site_toml

HEAD = """mission "category scenario"
site 4 m x 4 m
lander at (0.5 m, 0.5 m)
start at (1.0 m, 2.0 m) heading 0 deg
time 10:00
"""


def _run(tmp_path: Path, terrain: str, body: str, faults: FaultInjection | None = None, head: str = HEAD,
         seed: int = 1):
    t = tmp_path / "site.toml"
    t.write_text(terrain, encoding="utf-8")
    m = tmp_path / "m.r7"
    m.write_text(head + body, encoding="utf-8")
    art = RunArtifacts()
    kw = {} if faults is None else {"faults": faults}
    s = run_mission(RunSpec(str(m), terrain=str(t), seed=seed, perception="oracle"), None, artifacts=art, **kw)
    ev = art.executive.events
    collisions = [e for e in ev if e.machine == "world" and e.event == "collision"]
    faults_ = [e for e in ev if e.machine == "executive" and e.event == "command-fault"]
    return s, faults_, collisions


def _rock(x: float, y: float, d: float, h: float, material: str = "basalt") -> dict:
    return dict(x=x, y=y, diameter=d, height=h, material=material)


def test_rough_soil_that_stops_the_wheels_is_nav_high_centre(tmp_path):
    # soil relief of 12 cm rms at a 0.4 m wavelength: rises of 20 cm and more within a wheel's 13 cm, over the
    # 19.5 cm step limit (1.5 wheel diameters, section 2), stop the motions; there is no rock anywhere, so
    # nothing is a collision
    # (the relief is random: on this seed the wheels meet such a rise within the first metres)
    site = level_site_toml("rough", "rough soil", []).replace("width = 4.0", "width = 6.0") \
        .replace("length = 4.0", "length = 6.0") + "\n[[soil.relief]]\nwavelength = 0.4\nrms = 0.12\n"
    head = HEAD.replace("4 m x 4 m", "6 m x 6 m").replace("(1.0 m, 2.0 m)", "(1.0 m, 3.0 m)")
    s, f, col = _run(tmp_path, site, "goto (5 m, 3 m) within 25 cm\n", head=head, seed=0)
    assert s.status == "failed" and s.failure_category == F.NAV_HIGH_CENTRE, s.failure_reason
    assert "step" in s.failure_reason or "belly" in s.failure_reason
    assert [e.data["category"] for e in f] == ["nav.high_centre"] and not col


def test_a_stalled_wheel_is_a_sensor_fault(tmp_path):
    s, f, _ = _run(tmp_path, level_site_toml("clear", "clear", []), "goto (3.4 m, 2 m) within 25 cm\n",
                   faults=FaultInjection(stalled_wheel=1, after=10.0))
    assert s.status == "failed" and s.failure_reason == "wheel stalled: left_middle"
    assert s.failure_category == F.SENSOR_FAULT and [e.data["category"] for e in f] == ["sensor.fault"]


def test_a_blinded_pair_with_stereo_is_a_sensor_fault(tmp_path):
    t = tmp_path / "site.toml"
    t.write_text(level_site_toml("clear", "clear", []), encoding="utf-8")
    m = tmp_path / "m.r7"
    m.write_text(HEAD + "goto (3.4 m, 2 m) within 25 cm\n", encoding="utf-8")
    s = run_mission(RunSpec(str(m), terrain=str(t), seed=1, perception="stereo"), None,
                    faults=FaultInjection(blind_camera="front"))
    assert s.status == "failed" and s.failure_reason.startswith("front cameras blind")
    assert s.failure_category == F.SENSOR_FAULT


def test_a_target_beyond_positioning_range_is_arm_out_of_reach(tmp_path):
    # (3.6, 3.6) is 3.6 m from the start, beyond the 1.5 m the Manipulation machine drives for the arm: the
    # fault tells the planner to goto it first
    s, f, col = _run(tmp_path, level_site_toml("clear", "clear", []),
                     "calibrate spectrometer\nspectrometer (3.6 m, 3.6 m) approach down\n")
    assert s.status == "failed" and s.failure_category == F.ARM_OUT_OF_REACH
    assert "goto it first" in s.failure_reason and not col


def test_a_dig_behind_a_rock_with_a_rock_behind_the_rover_goes_round_it_or_is_arm_blocked_without_a_collision(tmp_path, monkeypatch):
    # the dig point (2.15, 2) lies 20 cm beyond a 30 cm high rock (1.55-1.95 m), and the rover, at x = 1 m
    # facing it, has a second such rock 55 cm behind its centre (0.05-0.45 m): the drive that would bring the
    # point within the arm's 33 cm reach crosses the first rock, backing away to approach again meets the
    # second. Nothing was seen yet when the dig starts: the rover looks before each move into unseen ground
    # (motion_check.look_first), so both moves are refused, none is driven into a rock
    from rocky7.rover import science_ops

    site = level_site_toml("blocked", "rocks ahead and behind", [_rock(1.75, 2.0, 0.40, 0.30),
                                                                  _rock(0.25, 2.0, 0.40, 0.30)])
    for d in ("straight", "round"):
        (tmp_path / d).mkdir()
    with monkeypatch.context() as m:
        m.setattr(science_ops, "MAX_STANCE_DRIVES", 0)  # the straight ways only: every one refused
        s, f, col = _run(tmp_path / "straight", site, "dig (2.15 m, 2.0 m) depth 5 cm\n")
    assert s.status == "failed" and s.failure_category == F.ARM_BLOCKED, s.failure_reason
    assert "refused" in s.failure_reason and "backing away" in s.failure_reason
    assert not col
    assert s.distance_m < 0.05  # refused before moving, both ways
    # with a stance reached by navigation the rover goes round the rock and digs from the far side
    s, f, col = _run(tmp_path / "round", site, "dig (2.15 m, 2.0 m) depth 5 cm\n")
    assert s.status == "success" and not col, s.failure_reason
    assert s.distance_m > 1.0


def test_dumping_onto_rock_is_dig_soil(tmp_path):
    # dig in soil, stop at (2, 2) facing east, and dump: the sample falls in front of the rover, where a flat
    # 3 cm rock (crossable, 2.4-3.1 m) covers the ground, so there is no soil to put it on
    site = level_site_toml("dump", "a flat rock ahead", [_rock(2.75, 2.0, 0.70, 0.03)])
    s, f, col = _run(tmp_path, site, "dig (1.5 m, 2.0 m) depth 4 cm\ngoto (2.0 m, 2.0 m) within 10 cm\ndump sample\n")
    assert s.status == "failed" and s.failure_category == F.DIG_SOIL, s.failure_reason
    assert "is rock" in s.failure_reason and s.failed_op == "dump" and not col


def test_a_laser_spot_the_cameras_never_see_is_science_pointing(tmp_path, monkeypatch):
    # a 20 cm, 8 cm high calcite rock 70 cm ahead, in reach after the arm's own positioning; the run is made
    # with a camera that sees no laser spot in any image (as when sunlight on a bright rock washes the 680 nm
    # spot out): the aim check (section 5) then finds the spot on the rock from none of its aim points, and
    # a reading of the ground beside the rock is refused
    from rocky7.rover import science_ops

    seen: list[int] = []

    def no_spot(on, off):
        seen.append(1)
        return None

    monkeypatch.setattr(science_ops, "find_laser_spot", no_spot)
    site = level_site_toml("pointing", "one rock", [_rock(1.7, 2.0, 0.20, 0.08, "calcite")])
    s, f, col = _run(tmp_path, site, "target r = rock near (1.7 m, 2.0 m) within 30 cm\n"
                   "calibrate spectrometer\nspectrometer r\n")
    assert s.status == "failed" and s.failure_category == F.SCIENCE_POINTING, s.failure_reason
    assert "laser spot did not land on the rock" in s.failure_reason and seen and not col
    assert s.spectrometer_readings == 0
    # the same rock with the spot seen is read (the camera, not the scene, made the difference)
    monkeypatch.undo()
    ok, _, _ = _run(tmp_path, site, "target r = rock near (1.7 m, 2.0 m) within 30 cm\ncalibrate spectrometer\n"
                    "spectrometer r\n")
    assert ok.status == "success" and ok.spectrometer_readings == 1


def test_a_turn_against_a_rock_the_rover_starts_touching_is_nav_collision(tmp_path, monkeypatch):
    # the plan puts the rover's start against a 25 cm high rock (keep_clear.start_radius 0): its rim, 24 cm
    # left of the centre line, is inside the vehicle's 49 cm wide envelope (Table 1), where the motion check
    # cannot refuse (a hazard the rover touches is ignored, or it could never move away from it); turning
    # left in place swings the left side into it, and the contact model stops the turn.  Since session 24 a
    # longer way round (a part turn, a straight, the rest: final_approach.longer_way_round) clears the rock and
    # the turn is made; without it the short ways round are stopped or refused too, and the fault is a collision
    from rocky7.rover import final_approach

    site = level_site_toml("touch", "a rock against the start", [_rock(1.05, 2.36, 0.24, 0.25)]) \
        .replace("[rocks]", "[keep_clear]\nstart_radius = 0.0\n\n[rocks]")
    ok, _, col = _run(tmp_path, site, "turn to 90 deg\n")
    assert ok.status == "success" and col, ok.failure_reason  # touched the rock, then went round
    monkeypatch.setattr(final_approach, "longer_way_round", lambda *a: None)
    s, f, col = _run(tmp_path, site, "turn to 90 deg\n")
    assert s.status == "failed" and s.failure_category == F.NAV_COLLISION, s.failure_reason
    # stopped, or (its ways round stopped too, their contact points then refusing the rest) not made
    assert s.failure_reason.startswith(("turn stopped: collision", "turn not made: collision")) and s.collisions >= 1
