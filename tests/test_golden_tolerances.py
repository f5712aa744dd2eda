"""The run-summary comparison itself (issue 12): goldens that pin behaviour, not the CPU.

Discrete fields compare exactly; every float within the tolerance declared for it in
``rocky7.harness.summary.SUMMARY_TOLERANCES``; a float without a declared tolerance is a difference; golden
files store floats rounded to a tenth of their tolerance or finer.
"""

from __future__ import annotations

import copy
import json
import math
import typing
from dataclasses import fields
from pathlib import Path

import pytest

from rocky7.harness.summary import (
    MACHINE_FIELDS,
    SUMMARY_TOLERANCES,
    RunSummary,
    Tolerance,
    compare_summaries,
    golden_document,
    within_tolerance,
)

GOLDEN_RUNS = sorted((Path(__file__).parent / "golden" / "runs").glob("*.json"))


def _floats(doc: dict, prefix: str = "") -> list[tuple[list, str]]:
    """(path of keys, tolerance name) of every float in a summary document."""
    out = []
    for k, v in doc.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out += [([k] + p, n) for p, n in _floats(v, name + ".")]
        elif isinstance(v, list):
            out += [([k, i], name) for i, x in enumerate(v) if isinstance(x, float)]
        elif isinstance(v, float):
            out.append(([k], name))
    return out


def _get(doc: dict, path: list):
    for k in path:
        doc = doc[k]
    return doc


def _set(doc: dict, path: list, value) -> None:
    for k in path[:-1]:
        doc = doc[k]
    doc[path[-1]] = value


def test_every_float_field_of_the_summary_declares_a_tolerance_or_is_a_machine_field() -> None:
    hints = typing.get_type_hints(RunSummary)
    for f in fields(RunSummary):
        if "float" in str(hints[f.name]):
            assert f.name in SUMMARY_TOLERANCES or f.name in MACHINE_FIELDS, f.name
    for name, tol in SUMMARY_TOLERANCES.items():
        assert tol.abs_ > 0 and tol.reason.startswith("["), name  # a size and a reason, with its unit first
        assert 10.0 ** -tol.decimals <= tol.abs_ / 10.0, name  # rounding uses at most a tenth of it


def test_golden_runs_exist_and_store_rounded_floats() -> None:
    assert len(GOLDEN_RUNS) >= 12
    for path in GOLDEN_RUNS:
        doc = json.loads(path.read_text())
        for k in MACHINE_FIELDS:
            assert k not in doc, (path.name, k)
        for keys, name in _floats(doc):
            v = _get(doc, keys)
            d = SUMMARY_TOLERANCES[name].decimals
            assert v == round(v, d), (path.name, name, v)  # readable precision, not 17 digits


@pytest.mark.parametrize("path", GOLDEN_RUNS, ids=lambda p: p.stem)
def test_perturbations_within_tolerance_pass_and_beyond_fail(path: Path) -> None:
    doc = json.loads(path.read_text())
    assert compare_summaries(doc, copy.deepcopy(doc)) == []
    floats = _floats(doc)
    assert floats, "a run summary has float fields"
    for keys, name in floats:
        tol = SUMMARY_TOLERANCES[name]
        v = _get(doc, keys)
        allowed = tol.abs_ + tol.rel * abs(v)
        for sign in (+1, -1):
            inside = copy.deepcopy(doc)
            _set(inside, keys, v + sign * 0.9 * allowed)
            assert compare_summaries(doc, inside) == [], (name, "0.9 x tolerance must pass")
            outside = copy.deepcopy(doc)
            _set(outside, keys, v + sign * 1.1 * allowed)
            diffs = compare_summaries(doc, outside)
            assert len(diffs) == 1 and diffs[0].startswith(name), diffs
            assert "tolerance" in diffs[0]


def test_discrete_fields_compare_exactly() -> None:
    doc = json.loads(GOLDEN_RUNS[0].read_text())
    for key, value in (("status", "failed"), ("commands_done", doc["commands_done"] + 1),
                       ("collisions", doc["collisions"] + 1), ("stereo_frames", doc["stereo_frames"] + 1),
                       ("failed_source", "missions/dig.r7:9:1"), ("burial_ok", not doc["burial_ok"])):
        other = copy.deepcopy(doc)
        other[key] = value
        assert len(compare_summaries(doc, other)) == 1, key
    other = copy.deepcopy(doc)
    other["extra"]["events"] += 1
    assert compare_summaries(doc, other) == ["extra.events: expected %d, got %d" % (doc["extra"]["events"],
                                                                                     other["extra"]["events"])]
    # an integer where a float was (or None where a number was) is a change of kind, not a rounding
    other = copy.deepcopy(doc)
    other["path_efficiency"] = None
    assert len(compare_summaries(doc, other)) == 1


def test_a_float_without_a_declared_tolerance_fails() -> None:
    doc = json.loads(GOLDEN_RUNS[0].read_text())
    other = copy.deepcopy(doc)
    doc["extra"]["new_metric_m"] = 1.5
    other["extra"]["new_metric_m"] = 1.5
    diffs = compare_summaries(doc, other)
    assert diffs == ["extra.new_metric_m: a float field without a declared tolerance (add it to SUMMARY_TOLERANCES)"]
    with pytest.raises(KeyError):
        golden_document(RunSummary("m", "t", 0, "oracle", "success", extra={"new_metric_m": 1.5}))


def test_the_two_machines_of_issue_12_agree_and_no_string_compares_floats() -> None:
    # the values of issue 12: the last digits of sim_time, 0.2 mm of distance, 0.25 mm of localization error
    a = {"sim_time_s": 263.42037004805366, "distance_m": 5.7219, "final_localization_error_m": 0.0611}
    b = {"sim_time_s": 263.4203700480536, "distance_m": 5.7221, "final_localization_error_m": 0.06135}
    assert compare_summaries(a, b) == []
    assert within_tolerance("sim_time_s", 263.42, 263.42 + 0.049)
    assert not within_tolerance("sim_time_s", 263.42, 263.42 + 0.051)
    assert within_tolerance("extra.seismometer_xy_m[1]", 4.0, 4.0019)
    with pytest.raises(KeyError):
        within_tolerance("no_such_field", 1.0, 1.0)


def test_tolerance_arithmetic_by_hand() -> None:
    t = Tolerance(0.002, 0.01, "[m] test")
    assert t.decimals == 4  # 10^-4 <= 0.002 / 10
    assert t.allows(10.0, 10.0 + 0.002 + 0.1 - 1e-9)  # 0.002 + 0.01 x 10
    assert not t.allows(10.0, 10.0 + 0.103)
    assert t.allows(math.inf, math.inf) and not t.allows(1.0, math.nan)
    assert t.describe() == "0.002 + 0.01 x |value|"
