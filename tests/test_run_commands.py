"""The built-in commands against hand-computed values: energy of standing still (Table 1), `turn`, `face`,
`panel`, and localization by the radio beacon instead of the lander."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rocky7.constants import POWER_COMPUTER, POWER_CONDITIONING, POWER_MOTORS_NOMINAL, POWER_SENSORS
from rocky7.rover import executive as X
from rocky7.rover import motion_handlers as M  # registers the built-in handlers
from rocky7.world.sim import FaultInjection
from run_util import read_events, run, trajectory, write_mission

IDLE_W = POWER_COMPUTER + POWER_SENSORS + POWER_CONDITIONING  # 40 W, Table 1
MOTORS_W = IDLE_W + POWER_MOTORS_NOMINAL  # 48 W


def test_waiting_draws_the_idle_loads_of_table_1(tmp_path):
    m = write_mission(tmp_path, "wait 2 min")
    s, _, d = run(tmp_path, m, "run_clear")
    assert s.status == "success"
    # gyro calibration then the wait, all standing still: 40 W x (5 + 120) s
    t = X.GYRO_CALIBRATION_TIME + 120.0
    assert s.sim_time_s == pytest.approx(t)
    assert s.energy_Wh == pytest.approx(IDLE_W * t / 3600.0)
    rows = (d / "energy.csv").read_text().splitlines()
    assert rows[0] == "command,duration_s,load_J,solar_J,state_of_charge"
    wait = [r.split(",") for r in rows[1:] if r.startswith("1:wait")]
    assert float(wait[0][1]) == pytest.approx(120.0) and float(wait[0][2]) == pytest.approx(IDLE_W * 120.0)


def test_panel_moves_with_the_motors_and_rejects_an_impossible_tilt(tmp_path):
    m = write_mission(tmp_path, "panel tilt 30 deg\npanel track sun")
    s, ev, _ = run(tmp_path, m, "run_clear")
    assert s.status == "success"
    assert s.energy_Wh == pytest.approx((IDLE_W * X.GYRO_CALIBRATION_TIME + 2 * MOTORS_W * M.PANEL_MOVE_TIME) / 3600)
    assert [e["data"]["tilt"] for e in ev if e["event"] == "panel"][0] == pytest.approx(math.radians(30))
    m2 = write_mission(tmp_path, "panel tilt 80 deg", name="p.r7")
    s2, _, _ = run(tmp_path, m2, "run_clear", out="p")
    assert s2.status == "failed" and "beyond its +-60 deg range" in s2.failure_reason


@pytest.mark.parametrize("stmt, heading", [("turn to 90 deg", math.pi / 2), ("turn to -45 deg", -math.pi / 4),
                                           ("face (2 m, 3 m)", math.pi / 2)])
def test_turn_and_face(tmp_path, stmt, heading):
    m = write_mission(tmp_path, stmt, start="(2 m, 2 m) heading 0 deg")
    s, _, d = run(tmp_path, m, "run_clear")
    assert s.status == "success"
    tr = trajectory(d)
    if stmt.startswith("face"):  # facing the point from where the swing about the nominal axis left the centre
        heading = math.atan2(3.0 - tr[-1, 3], 2.0 - tr[-1, 2])
    err = (tr[-1, 4] - heading + math.pi) % (2 * math.pi) - math.pi
    assert abs(err) < M.TURN_TOLERANCE + math.radians(1.5)  # true heading: the tolerance plus the sun sensor's noise
    # a rotation about the nominal axis (0.165 m behind the centre) swings the centre on that circle
    swing = 2 * 0.165 * abs(math.sin(heading / 2))
    assert math.hypot(tr[-1, 2] - 2.0, tr[-1, 3] - 2.0) == pytest.approx(swing, abs=0.02)



def test_face_a_point_half_a_metre_away_in_one_turn(tmp_path):
    """missions/seismometer.r7 on mars_nominal seed 2: `face quiet_spot` 0.47 m from the spot failed with
    "heading still 3.8 deg off after 4 turns": aimed from the vehicle centre, each turn about the nominal axis
    swung the centre and moved the bearing again.  Hand-worked: from (2, 2) heading 0 the axis point is
    (1.835, 2); the bearing of (2, 2.5) from it is atan2(0.5, 0.165) = 71.74 deg; after that turn the centre
    stands at (1.835 + 0.165 cos 71.74 deg, 2 + 0.165 sin 71.74 deg) = (1.887, 2.157) and faces the point."""
    m = write_mission(tmp_path, "face (2 m, 2.5 m)", start="(2 m, 2 m) heading 0 deg")
    s, _, d = run(tmp_path, m, "run_clear")
    assert s.status == "success", s.failure_reason
    tr = trajectory(d)
    want = math.atan2(0.5, 0.165)
    assert want == pytest.approx(math.radians(71.74), abs=1e-4)
    err = (tr[-1, 4] - want + math.pi) % (2 * math.pi) - math.pi
    assert abs(err) < M.TURN_TOLERANCE + math.radians(1.5)
    assert tr[-1, 2] == pytest.approx(1.887, abs=0.02) and tr[-1, 3] == pytest.approx(2.157, abs=0.02)
    turns = np.count_nonzero(np.abs(np.diff(tr[:, 4])) > 1e-6)
    assert 1 <= turns <= 2  # the turn, at most one correction within the sun sensor's noise

def test_beacon_localization(tmp_path):
    m = write_mission(tmp_path, "localize\ngoto (4.4 m, 2 m) within 25 cm", start="(1 m, 2 m) heading 0 deg")
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    d = tmp_path / "b"
    s = run_mission(RunSpec(str(m), terrain="tests/data/terrains/run_clear.toml", perception="oracle",
                            localization="beacon"), d)
    assert s.status == "success" and s.extra["localization"] == "beacon"
    fixes = [e for e in read_events(d) if e["event"] == "fix"]
    assert fixes and all(e["detail"] == "beacon fix" for e in fixes)
    # beacon 2 deg bearing at ~1.6 m plus 5 cm range noise: a fix within ~15 cm of the truth
    assert s.max_localization_error_m < 0.2
    lost = run_mission(RunSpec(str(m), terrain="tests/data/terrains/run_clear.toml", perception="oracle",
                               localization="beacon"), tmp_path / "bl", faults=FaultInjection(beacon_lost=True))
    assert lost.status == "failed" and lost.failure_reason == "no position fix: radio beacon lost"


def test_a_face_whose_every_way_the_map_refuses_is_no_path_not_a_collision(tmp_path, monkeypatch):
    """bench/unseen_missions/about_face.r7 on vl1 seed 54, ORACLE perception: at `face (7.5 m, 1.5 m)` the turn is
    refused (a hazard on the left) and so is every straight back or on followed by the turn either way.  Without the
    longer ways round (part turn, straight, the rest: ``final_approach.longer_way_round``) the map refuses every way and
    the rover touched nothing: the fault is nav.no_path (no way to the heading), not nav.collision, which says a rock
    stopped the vehicle.  With them (session 24) the face is made, without a collision."""
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec
    from rocky7.rover import final_approach

    root = Path(__file__).resolve().parents[1]
    spec = RunSpec(str(root / "bench" / "unseen_missions" / "about_face.r7"), terrain="vl1", seed=54,
                   perception="oracle")
    out = tmp_path / "on"
    s = run_mission(spec, out)
    assert s.status == "success" and s.collisions == 0, s.failure_reason
    face = [e for e in read_events(out) if e.get("op") == "turn"]
    assert any(e["event"] == "refused" for e in face)
    monkeypatch.setattr(final_approach, "longer_way_round", lambda *a: None)
    s = run_mission(spec, None)
    assert s.status == "failed" and s.failed_op == "turn", s.failure_reason
    assert s.failure_reason.startswith("turn not made: refused") and s.collisions == 0
    assert s.failure_category == "nav.no_path"


@pytest.mark.slow
def test_face_beside_a_rock_backs_off_when_the_turn_is_refused(tmp_path, monkeypatch):
    """missions/seismometer.r7 on vl1 seed 15 (a tuning seed of the product's batch; stereo, as there): after
    `goto quiet_spot + (0 m, -40 cm) within 30 cm` the rover stands beside a rock and the turn of `face quiet_spot`
    (+15.9 deg) is refused: its front-left corner would sweep into the rock.  That refusal was the command's fault
    ("turn not made", nav.collision).  Now the turn goes the other way round if the hazard map allows, else the
    rover backs off the nominal translation (checked too) and turns from there: the command succeeds and the
    vehicle faces the spot, as the sun sensor sees it, within the command's 3 deg.  (On the stereo hazard map
    before session 23's rock rims, which move the run: the goto then ends elsewhere.)"""
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec
    from run_util import stereo_without_rims

    stereo_without_rims(monkeypatch)

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "run"
    s = run_mission(RunSpec(str(root / "missions" / "seismometer.r7"), terrain="vl1", seed=15), out)
    ev = read_events(out)
    face = [e for e in ev if e.get("op") == "turn"]
    assert any(e["event"] == "refused" for e in face)
    assert not any(e["event"] == "command-fault" for e in face)
    assert s.status == "success", s.failure_reason
    # the heading after the face command: toward (9.3, 4.0) from the nominal axis, 0.165 m behind the centre
    t = trajectory(out)
    done = max(e["t"] for e in face)
    row = t[np.searchsorted(t[:, 0], done, side="right") - 1]
    ax = (row[2] - 0.165 * math.cos(row[4]), row[3] - 0.165 * math.sin(row[4]))
    want = math.atan2(4.0 - ax[1], 9.3 - ax[0])
    assert abs(math.remainder(row[4] - want, 2 * math.pi)) <= math.radians(3.0) + 0.02  # + the estimate's drift
