"""Faults, budgets and fault policies: each ends in a recorded fault (or the policy's outcome) and a complete
run folder, never a traceback.  Also the executive's contracts: the handler registry, the behaviour outline,
and a crash inside a run becoming status "error"."""

from __future__ import annotations

import math

import pytest

from rocky7.rover import executive as X
from rocky7.rover import motion_handlers as M  # registers the built-in handlers
from rocky7.rover.executive import Behaviour, CommandBehaviour, Status, register_handler
from rocky7.world.sim import FaultInjection, World
from run_util import RUN_FILES, moves, read_events, run, write_mission

DRIVE = "goto (4.4 m, 2 m) within 25 cm"
START = "(1 m, 2 m) heading 0 deg"


def complete(d):
    for f in RUN_FILES:
        assert (d / f).is_file() and (d / f).stat().st_size > 0, f


def faults_of(ev):
    return [e for e in ev if e["machine"] == "executive" and e["event"] == "command-fault"]


def test_stalled_wheel_is_a_recorded_fault(tmp_path):
    m = write_mission(tmp_path, DRIVE, start=START)
    s, ev, d = run(tmp_path, m, "run_clear", faults=FaultInjection(stalled_wheel=1, after=20.0))
    assert s.status == "failed" and s.failure_reason == "wheel stalled: left_middle"
    assert s.failed_op == "goto" and s.failed_source.endswith("m.r7:6:1")
    f = faults_of(ev)
    assert len(f) == 1 and f[0]["t"] > 20.0  # found on the first motion after the fault began
    complete(d)
    assert not (d / "error.log").exists()


def test_gyro_bias_jump_is_found_standing_still(tmp_path):
    m = write_mission(tmp_path, DRIVE, start=START)
    jump = math.radians(1.0)  # 1 deg/s: 4x the detection limit, 20x the turn-on bias sigma
    s, ev, d = run(tmp_path, m, "run_clear", faults=FaultInjection(gyro_bias_jump=jump, after=25.0))
    assert s.status == "failed" and s.failure_reason.startswith("gyro bias jump: +1.0")
    assert faults_of(ev)[0]["t"] >= 25.0
    complete(d)
    # without the fault the same run succeeds (the check does not fire on the gyro's own noise and drift)
    ok, _, _ = run(tmp_path, m, "run_clear", out="ok")
    assert ok.status == "success"


def test_lost_lander_fix(tmp_path):
    m = write_mission(tmp_path, "localize\n" + DRIVE, start=START)
    s, ev, d = run(tmp_path, m, "run_clear", faults=FaultInjection(lander_fix_lost=True))
    assert s.status == "failed" and s.failure_reason == "no position fix: lander fix lost"
    assert s.failed_op == "localize" and s.commands_done == 0
    complete(d)
    # in a goto the lost fix is not fatal: step 1 falls back to dead reckoning, with an event
    m2 = write_mission(tmp_path, DRIVE, start=START, name="g.r7")
    s2, ev2, _ = run(tmp_path, m2, "run_clear", out="g", faults=FaultInjection(lander_fix_lost=True))
    assert s2.status == "success"
    assert any(e["event"] == "no-fix" and "lander fix lost" in e["detail"] for e in ev2)


def test_blinded_front_camera(tmp_path):
    m = write_mission(tmp_path, DRIVE, start=START)
    s, ev, d = run(tmp_path, m, "run_clear", perception="stereo", faults=FaultInjection(blind_camera="front"))
    assert s.status == "failed"
    assert s.failure_reason.startswith("front cameras blind: left image is saturated")
    assert s.stereo_frames == X.BLIND_FRAMES
    # an unseen view is blocked, never clear: it only turned in place (the centre swings 0.165 m per radian
    # about the nominal axis: two nominal rotations, 0.17 m), it never drove into what it could not see
    assert "loop move done" not in moves(ev) and s.distance_m < 2 * 0.5 * 0.165 + 0.01
    vis = [e["to"] for e in ev if e["machine"] == "vision" and e["event"] == "transition"]
    assert vis[-1] == "blind"
    complete(d)


def test_time_budget_aborts(tmp_path):
    m = write_mission(tmp_path, "wait 2 min\nlocalize", extra="budget time 60 s")
    s, ev, d = run(tmp_path, m, "run_clear")
    assert s.status == "failed" and s.failure_reason.startswith("time budget exceeded")
    assert s.failed_op == "wait" and 60.0 < s.sim_time_s <= 60.0 + M.WAIT_CHUNK + 5.0
    assert [e for e in ev if e["machine"] == "executive"][-1]["to"] == "aborted"
    complete(d)


def test_energy_budget_aborts(tmp_path):
    # standing still draws 40 W (Table 1 less the motors): 0.2 Wh lasts 18 s, the wait is 5 min
    m = write_mission(tmp_path, "wait 5 min", extra="budget energy 0.2 Wh")
    s, _, d = run(tmp_path, m, "run_clear")
    assert s.status == "failed" and s.failure_reason.startswith("energy budget exceeded")
    assert 0.2 < s.energy_Wh <= 0.2 + 40 * M.WAIT_CHUNK / 3600 + 1e-6
    complete(d)


def test_skip_policy_goes_on(tmp_path):
    m = write_mission(tmp_path, "localize or skip\nwait 10 s", start=START)
    s, ev, _ = run(tmp_path, m, "run_clear", faults=FaultInjection(lander_fix_lost=True))
    assert s.status == "success" and s.commands_done == 1 and s.extra["commands_skipped"] == 1
    assert [e["event"] for e in ev if e["machine"] == "executive" and e["command"] == 1 and e["event"] != "transition"][-2:] == \
        ["command-fault", "skip"]


def test_retry_policy_retries_then_aborts(tmp_path):
    m = write_mission(tmp_path, "localize or retry 2\nwait 10 s", start=START)
    s, ev, _ = run(tmp_path, m, "run_clear", faults=FaultInjection(lander_fix_lost=True))
    assert s.status == "failed" and s.failure_reason == "no position fix: lander fix lost (after 2 retries)"
    ex = [e["event"] for e in ev if e["machine"] == "executive" and e["command"] == 1]
    assert ex.count("command-start") == 3 and ex.count("retry") == 2


class FlakyWait(CommandBehaviour):
    """Fails its first attempt, then waits: a retry must build a new handler and succeed."""

    attempts = 0

    def update(self) -> Status:
        type(self).attempts += 1
        self.ctx.world.idle(1.0, "flaky")
        self.ctx.emit("test", "attempt", f"attempt {type(self).attempts}", n=type(self).attempts)
        return self.fail("first try fails") if type(self).attempts == 1 else Status.SUCCESS


def test_retry_succeeds_and_handlers_register_by_op(tmp_path, monkeypatch):
    monkeypatch.setitem(X._REGISTRY, "wait", FlakyWait)
    FlakyWait.attempts = 0
    m = write_mission(tmp_path, "wait 10 s or retry 1")
    s, ev, _ = run(tmp_path, m, "run_clear")
    assert s.status == "success" and s.commands_done == 1
    mine = [e for e in ev if e["machine"] == "test"]
    assert [e["data"]["n"] for e in mine] == [1, 2] and all(e["src"].endswith("m.r7:6:1") for e in mine)


def test_registry_and_behaviour_outline():
    with pytest.raises(ValueError, match="already registered"):
        register_handler("goto", FlakyWait)
    with pytest.raises(TypeError, match="CommandBehaviour"):
        register_handler("dig", object)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="overrides Behaviour.tick"):
        type("Bad", (Behaviour,), {"tick": lambda self: Status.SUCCESS})

    class Count(Behaviour):
        def __init__(self):
            super().__init__()
            self.calls = []

        def start(self):
            self.calls.append("start")

        def update(self):
            self.calls.append("update")
            return Status.SUCCESS if self.calls.count("update") == 2 else Status.RUNNING

        def finish(self, status):
            self.calls.append(f"finish {status.value}")

    b = Count()
    assert [b.tick(), b.tick(), b.tick()] == [Status.RUNNING, Status.SUCCESS, Status.SUCCESS]
    assert b.calls == ["start", "update", "update", "finish success"]
    assert X.not_supported_reason("dig") == "not yet supported: dig (the science issue)"


def test_unsupported_science_op_faults_clearly(tmp_path, monkeypatch):
    monkeypatch.delitem(X._REGISTRY, "laser", raising=False)
    monkeypatch.setattr(X, "HANDLER_MODULES", ())
    m = write_mission(tmp_path, "laser (3 m, 2 m) or skip\nwait 5 s")
    s, ev, _ = run(tmp_path, m, "run_clear")
    assert s.status == "success" and s.extra["commands_skipped"] == 1
    assert any(e["detail"] == "not yet supported: laser (the science issue)" for e in ev)


def test_a_crash_inside_a_run_is_status_error_with_a_complete_folder(tmp_path, monkeypatch):
    def broken(self, motion):
        raise ZeroDivisionError("a defect in the world")

    monkeypatch.setattr(World, "drive", broken)
    m = write_mission(tmp_path, DRIVE, start=START)
    s, ev, d = run(tmp_path, m, "run_clear")
    assert s.status == "error" and "ZeroDivisionError: a defect in the world" in s.failure_reason
    log = (d / "error.log").read_text()
    assert "Traceback (most recent call last)" in log and "broken" in log
    complete(d)
    assert s.failed_op == "goto"
    assert read_events(d)  # what happened before the crash is kept


def test_wall_time_limit_is_an_error(tmp_path):
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    m = write_mission(tmp_path, DRIVE, start=START)
    d = tmp_path / "w"
    s = run_mission(RunSpec(str(m), terrain="tests/data/terrains/run_clear.toml", perception="oracle",
                            wall_time_limit=0.0), d)
    assert s.status == "error" and "wall-time limit" in s.failure_reason
    assert (d / "error.log").is_file() and (d / "summary.json").is_file()


def test_fault_spec_parsing():
    f = FaultInjection.parse("stalled_wheel=4, after=12.5, blind_camera=rear, lander_fix_lost")
    assert (f.stalled_wheel, f.after, f.blind_camera, f.lander_fix_lost) == (4, 12.5, "rear", True)
    with pytest.raises(ValueError):
        FaultInjection.parse("stalled_wheel=9")


def test_a_gyro_bias_that_wanders_below_the_jump_limit_is_tracked_at_each_look(tmp_path, monkeypatch):
    # a bias step of 0.2 deg/s at 25 s (under the 0.25 deg/s jump limit: drift, not a fault).  The rover reads the
    # gyro standing still at every look and takes its mean as the bias, so the step can act unobserved only until
    # the next look: at most one Fig. 6 step of motion (a 25 cm translation or a turn, a few seconds: 0.2 deg/s x
    # 2.5 s = 0.5 deg).  With the bias of the start's calibration only, it acts on every motion after 25 s: the
    # 3.4 m drive's remainder and four turns of 90-180 deg, tens of seconds, several degrees.
    m = write_mission(tmp_path, "goto (4.4 m, 2 m) within 25 cm\nturn to 90 deg\nturn to -90 deg\nturn to 0 deg\n"
                      "turn to 180 deg\ngoto (1.5 m, 2 m) within 25 cm", start=START)
    fault = FaultInjection(gyro_bias_jump=math.radians(0.2), after=25.0)

    def heading_error(d) -> float:  # [deg] at the end of the run, estimate against truth
        row = (d / "trajectory.csv").read_text(encoding="utf-8").strip().splitlines()
        head = row[0].split(",")
        last = dict(zip(head, row[-1].split(",")))
        e = float(last["true_heading_rad"]) - float(last["est_heading_rad"])
        return abs(math.degrees(math.atan2(math.sin(e), math.cos(e))))

    s, _, d = run(tmp_path, m, "run_clear", faults=fault, out="tracked")
    assert s.status == "success" and heading_error(d) < 0.5
    from rocky7.rover.estimation import StateEstimator
    monkeypatch.setattr(StateEstimator, "track_gyro_bias", lambda self, rates: None)
    s, _, d = run(tmp_path, m, "run_clear", faults=fault, out="start_only")
    assert heading_error(d) > 3.0
