"""Failure categories (issue 13): the executive's own (budgets, the run's time limit, a handler that never
advances the clock, an op without a handler), the built-in handlers' (localize, panel), a crash and bad
input; the category of the command that ended a run in summary.json, the skipped commands' in the
events and the summary's extra; and every ``fail()`` of a behaviour naming its category."""

from __future__ import annotations

import ast
import importlib
import inspect
import json
from pathlib import Path

import pytest

from rocky7 import failures as F
from rocky7.rover import executive as X
from rocky7.rover import motion_handlers as M  # registers the built-in handlers
from rocky7.world.sim import FaultInjection
from run_util import run, write_mission

ROOT = Path(__file__).resolve().parents[1]

# Behaviour classes whose fail() calls their owners (the NAV and MANIP parts of issue 13) are giving
# categories in their own branches; the lead empties this set at the merge.
PENDING: set[tuple[str, str]] = set()  # the NAV and MANIP parts give every fail() a category


def test_the_catalogue_is_well_formed():
    for code, text in F.CATEGORIES.items():
        area, _, cause = code.partition(".")
        assert area and cause and code == code.lower() and " " not in code, code
        assert F.check_category(code) == code and text
    with pytest.raises(ValueError, match="unknown failure category 'nav.lost'"):
        F.check_category("nav.lost")


def test_time_budget(tmp_path):
    m = write_mission(tmp_path, "wait 10 min", extra="budget time 2 min")
    s, ev, d = run(tmp_path, m, "run_clear")
    assert s.status == "failed" and s.failure_reason.startswith("time budget exceeded")
    assert s.failure_category == F.BUDGET_TIME
    assert json.loads((d / "summary.json").read_text())["failure_category"] == "budget.time"


def test_energy_budget(tmp_path):
    # standing still draws 40 W (Table 1): 0.1 Wh lasts 9 s, so the 5 s gyro calibration and one 60 s chunk
    # of the wait are over it
    m = write_mission(tmp_path, "wait 10 min", extra="budget energy 0.1 Wh")
    s, _, _ = run(tmp_path, m, "run_clear")
    assert s.status == "failed" and s.failure_reason.startswith("energy budget exceeded")
    assert s.failure_category == F.BUDGET_ENERGY


def test_an_exhausted_battery_is_an_energy_failure(tmp_path):
    # 40 W standing still for a day is more than the battery and the panel's sun give
    m = write_mission(tmp_path, "wait 25 h")
    s, _, _ = run(tmp_path, m, "run_clear")
    assert s.status == "failed" and s.failure_reason == "battery exhausted"
    assert s.failure_category == F.BUDGET_ENERGY


def test_no_fix_aborts_with_loc_no_fix_and_a_skipped_one_is_recorded(tmp_path):
    m = write_mission(tmp_path, "localize or skip\nwait 1 min\nlocalize")
    s, ev, _ = run(tmp_path, m, "run_clear", faults=FaultInjection(lander_fix_lost=True))
    assert s.status == "failed" and s.failure_reason == "no position fix: lander fix lost"
    assert s.failure_category == F.LOC_NO_FIX and s.failed_command == 3
    # the skipped command's category: in the events and in the summary (the body starts on line 6)
    skips = [e for e in ev if e["machine"] == "executive" and e["event"] == "skip"]
    assert len(skips) == 1 and skips[0]["command"] == 1 and skips[0]["data"]["category"] == "loc.no_fix"
    faults = [e["data"]["category"] for e in ev if e["event"] == "command-fault"]
    assert faults == ["loc.no_fix", "loc.no_fix"]
    assert s.extra["skipped"] == [{"command": 1, "op": "localize", "src": f"{m}:6:1", "category": "loc.no_fix",
                                   "reason": "no position fix: lander fix lost"}]
    assert s.extra["skipped_categories"] == {"loc.no_fix": 1}


def test_a_successful_run_has_no_category_even_with_skips(tmp_path):
    m = write_mission(tmp_path, "localize or skip\nwait 1 min")
    s, _, _ = run(tmp_path, m, "run_clear", faults=FaultInjection(lander_fix_lost=True))
    assert s.status == "success" and s.failure_category is None and s.extra["commands_skipped"] == 1
    assert s.extra["skipped_categories"] == {"loc.no_fix": 1}


def test_impossible_panel_tilt_is_plan_infeasible(tmp_path):
    m = write_mission(tmp_path, "panel tilt 80 deg")  # the language allows 90 deg, the panel 60 (hardware/power.py)
    s, _, _ = run(tmp_path, m, "run_clear")
    assert s.status == "failed" and "beyond its +-60 deg range" in s.failure_reason
    assert s.failure_category == F.PLAN_INFEASIBLE
    assert s.plan_feasible is False and "panel tilt 80 deg beyond its +-60 deg range" in s.plan_issues


class _NeverAdvances(X.CommandBehaviour):
    """A handler that decides forever without the clock moving (a defect the executive must catch)."""

    def update(self) -> X.Status:
        return X.Status.RUNNING


class _Crashes(X.CommandBehaviour):
    def update(self) -> X.Status:
        raise ZeroDivisionError("a handler's defect")


def test_a_handler_that_never_advances_the_clock_is_a_sim_error(tmp_path, monkeypatch):
    monkeypatch.setitem(X._REGISTRY, "wait", _NeverAdvances)
    m = write_mission(tmp_path, "wait 1 min")
    s, _, _ = run(tmp_path, m, "run_clear")
    assert s.status == "failed" and s.failure_reason == f"wait made no progress in {X.MAX_IDLE_TICKS} decisions"
    assert s.failure_category == F.SIM_ERROR


def test_an_op_without_a_handler_is_a_sim_error(tmp_path, monkeypatch):
    monkeypatch.delitem(X._REGISTRY, "wait")
    m = write_mission(tmp_path, "wait 1 min")
    s, _, _ = run(tmp_path, m, "run_clear")
    assert s.status == "failed" and s.failure_reason == X.not_supported_reason("wait")
    assert s.failure_category == F.SIM_ERROR


def test_a_crash_and_a_wall_time_overrun_are_sim_errors(tmp_path, monkeypatch):
    monkeypatch.setitem(X._REGISTRY, "wait", _Crashes)
    m = write_mission(tmp_path, "wait 1 min")
    s, _, d = run(tmp_path, m, "run_clear")
    assert s.status == "error" and "ZeroDivisionError" in s.failure_reason and s.failure_category == F.SIM_ERROR
    assert json.loads((d / "summary.json").read_text())["failure_category"] == "sim.error"
    monkeypatch.setitem(X._REGISTRY, "wait", _NeverAdvances)
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    s2 = run_mission(RunSpec(str(m), terrain="tests/data/terrains/run_clear.toml", perception="oracle",
                             wall_time_limit=1e-6), None)
    assert s2.status == "error" and "wall-time limit" in s2.failure_reason and s2.failure_category == F.SIM_ERROR


def test_a_worker_that_dies_is_a_sim_error():
    from rocky7.harness.batch import error_summary
    from rocky7.harness.summary import RunSpec

    s = error_summary(RunSpec("m.r7", terrain="flat", seed=0), "the worker died (signal 9)", "runs/m-flat-0")
    assert s.status == "error" and s.failure_category == F.SIM_ERROR


def test_bad_input_is_an_input_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rocks]\nk = 7\n", encoding="utf-8")
    m = write_mission(tmp_path, "wait 1 min")
    s, _, _ = run(tmp_path, m, str(bad))
    assert s.status == "error" and s.failure_reason.startswith("bad input: ") and s.failure_category == F.INPUT_ERROR
    broken = tmp_path / "broken.r7"
    broken.write_text('mission "x"\ngoto (1 m, 1 m) within 0 cm\n', encoding="utf-8")
    s2, _, _ = run(tmp_path, broken, "run_clear", out="b")
    assert s2.status == "error" and "the mission does not compile" in s2.failure_reason
    assert s2.failure_category == F.INPUT_ERROR


# ---- every fail() of a behaviour names its category -------------------------------------------------------

def _uncategorised_fail_calls(root: Path = ROOT, package: str = "rocky7") -> list[tuple[str, str, int]]:
    """(file, class, line) of each ``self.fail(...)`` without a category inside a Behaviour subclass of the
    package ``root/package`` (imported by its module names)."""
    found = []
    for path in sorted((root / package).rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        if ".fail(" not in text:
            continue
        rel = path.relative_to(root).as_posix()
        mod = importlib.import_module(rel[:-3].replace("/", "."))
        behaviours = {name for name, obj in vars(mod).items()
                      if inspect.isclass(obj) and issubclass(obj, X.Behaviour) and obj.__module__ == mod.__name__}
        for node in ast.walk(ast.parse(text)):
            if not (isinstance(node, ast.ClassDef) and node.name in behaviours):
                continue
            for call in ast.walk(node):
                if (isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute) and call.func.attr == "fail"
                        and isinstance(call.func.value, ast.Name) and call.func.value.id == "self"
                        and len(call.args) < 2 and not any(k.arg == "category" for k in call.keywords)):
                    found.append((rel, node.name, call.lineno))
    return found


def test_every_fail_names_a_category():
    missing = _uncategorised_fail_calls()
    left = [m for m in missing if (m[0], m[1]) not in PENDING]
    stale = PENDING - {(m[0], m[1]) for m in missing}
    assert not stale, f"these classes now give every fail() a category: remove them from PENDING: {sorted(stale)}"
    assert not left, "fail() without a category (give it a rocky7.failures code): " + ", ".join(
        f"{f}:{line} ({cls})" for f, cls, line in left)


def test_the_scan_finds_an_uncategorised_fail(tmp_path, monkeypatch):
    """The scan itself, on a package written here: a behaviour's fail() without a category is found, one
    with a category is not, nor a fail() of a class that is no behaviour (rocky7/world/terrain_file.py has one)."""
    pkg = tmp_path / "fail_scan_probe"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "probe.py").write_text(
        "from rocky7.rover.executive import CommandBehaviour\n\n"
        "class Probe(CommandBehaviour):\n"
        "    def update(self):\n"
        "        if self.params:\n"
        "            return self.fail('no', 'sim.error')\n"
        "        return self.fail('why not')\n\n"
        "class Parser:\n"
        "    def fail(self, key):\n"
        "        return ValueError(key)\n"
        "    def read(self):\n"
        "        raise self.fail('k')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert _uncategorised_fail_calls(tmp_path, "fail_scan_probe") == [("fail_scan_probe/probe.py", "Probe", 7)]


def test_the_day_limit_of_a_run_without_a_time_budget_is_a_time_failure(tmp_path):
    """The run's own 24 h limit (MAX_MISSION_TIME), on the executive of a finished run with its clock set past it
    (a real day of waiting ends with an exhausted battery first, above)."""
    from rocky7.harness.run import RunArtifacts

    art = RunArtifacts()
    m = write_mission(tmp_path, "wait 1 min")
    s, _, _ = run(tmp_path, m, "run_clear", artifacts=art)
    assert s.status == "success" and art.executive._budget_exceeded() is None
    art.world.time = X.MAX_MISSION_TIME + 1.0
    why, category = art.executive._budget_exceeded()
    assert category == F.BUDGET_TIME and why == "mission ran 86401 s, beyond the 86400 s limit of a run without a time budget"
