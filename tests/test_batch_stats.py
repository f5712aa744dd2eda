"""Summaries: Wilson intervals against hand-computed values, success tables, failure ranking,
confusion table, seed syntax."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from rocky7.harness.batch import BatchPlan, parse_seeds
from rocky7.harness.stats import (
    confusion_table,
    failure_reasons,
    format_summary,
    mean_interval,
    metric_distributions,
    success_table,
    terrain_success,
    wilson_interval,
)


@pytest.mark.parametrize("k,n,lo,hi", [
    # hand-computed: p=k/n, z=1.959964, centre=(p+z^2/2n)/(1+z^2/n), half=z/(1+z^2/n)*sqrt(p(1-p)/n+z^2/4n^2)
    (7, 10, 0.3968, 0.8922),
    (0, 10, 0.0, 0.2775),
    (10, 10, 0.7225, 1.0),
    (1, 2, 0.0945, 0.9055),
    (50, 100, 0.4038, 0.5962),
    (1, 1, 0.2065, 1.0),
])
def test_wilson_interval_hand_values(k, n, lo, hi):
    got = wilson_interval(k, n)
    assert got[0] == pytest.approx(lo, abs=5e-5)
    assert got[1] == pytest.approx(hi, abs=5e-5)


def test_wilson_ends_are_exact_and_empty_is_nan():
    assert wilson_interval(0, 7)[0] == 0.0
    assert wilson_interval(7, 7)[1] == 1.0
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def _table(rows):
    base = {"perception": "oracle", "failure_reason": None, "failed_op": None, "failed_source": None,
            "distance_m": 1.0}
    return pd.DataFrame([{**base, **r} for r in rows])


def test_success_table_leaves_errors_out_of_the_rate():
    rows = ([{"mission": "m.r7", "terrain": "vl2", "seed": i, "status": "success"} for i in range(7)]
            + [{"mission": "m.r7", "terrain": "vl2", "seed": 7 + i, "status": "failed"} for i in range(3)]
            + [{"mission": "m.r7", "terrain": "vl2", "seed": 20, "status": "error"}]
            + [{"mission": "m.r7", "terrain": "vl1", "seed": 0, "status": "error"}])
    t = success_table(_table(rows)).set_index("terrain")
    assert t.loc["vl2", ["runs", "success", "failed", "error"]].tolist() == [11, 7, 3, 1]
    assert t.loc["vl2", "success_rate"] == pytest.approx(0.7)
    assert t.loc["vl2", "ci_low"] == pytest.approx(0.3968, abs=5e-5)
    assert t.loc["vl2", "ci_high"] == pytest.approx(0.8922, abs=5e-5)
    assert math.isnan(t.loc["vl1", "success_rate"])  # only an error: no rate at all
    ts = terrain_success(_table(rows)).set_index("terrain")
    assert ts.loc["vl2", "success"] == 7 and ts.loc["vl1", "error"] == 1


def test_failure_reasons_ranked_by_count():
    rows = ([{"mission": "a.r7", "terrain": "vl1", "seed": i, "status": "failed", "failure_reason": "no path",
              "failed_op": "goto", "failed_source": "a.r7:3:1"} for i in range(3)]
            + [{"mission": "a.r7", "terrain": "vl1", "seed": 9, "status": "error", "failure_reason": "crash: X"}]
            + [{"mission": "a.r7", "terrain": "vl1", "seed": 10, "status": "success"}])
    f = failure_reasons(_table(rows))
    assert f["failure_reason"].tolist() == ["no path", "crash: X"]
    assert f["runs"].tolist() == [3, 1]
    assert f.loc[0, "failed_source"] == "a.r7:3:1"
    assert f.loc[0, "share"] == pytest.approx(3 / 5)
    assert failure_reasons(_table(rows[-1:])).empty


def test_confusion_table_counts():
    readings = pd.DataFrame({"true_material": ["basalt", "basalt", "andesite", "basalt"],
                             "predicted_material": ["basalt", "andesite", "andesite", "basalt"]})
    c = confusion_table(readings)
    assert c.loc["basalt", "basalt"] == 2
    assert c.loc["basalt", "andesite"] == 1
    assert c.loc["andesite", "andesite"] == 1
    assert c.loc["andesite"].sum() == 1
    assert confusion_table(readings.iloc[0:0]).empty


def test_metric_distributions_skip_errors():
    rows = [{"mission": "m.r7", "terrain": "vl1", "seed": 0, "status": "success", "distance_m": 2.0},
            {"mission": "m.r7", "terrain": "vl1", "seed": 1, "status": "failed", "distance_m": 4.0},
            {"mission": "m.r7", "terrain": "vl1", "seed": 2, "status": "error", "distance_m": 100.0}]
    d = metric_distributions(_table(rows))
    r = d[d["metric"] == "distance_m"].iloc[0]
    assert (r["n"], r["mean"], r["min"], r["max"], r["median"]) == (2, 3.0, 2.0, 4.0, 3.0)
    assert r["std"] == pytest.approx(math.sqrt(2.0))


def test_mean_interval_student_t():
    # 1, 2, 3: mean 2, s = 1, t(0.975, 2) = 4.302653 -> half = 4.302653 / sqrt(3) = 2.484138
    m, lo, hi, n = mean_interval(pd.Series([1.0, 2.0, 3.0]))
    assert (m, n) == (2.0, 3)
    assert lo == pytest.approx(2 - 2.484138, abs=1e-5) and hi == pytest.approx(2 + 2.484138, abs=1e-5)


def test_format_summary_rounds_floats():
    t = pd.DataFrame({"terrain": ["vl1"], "success_rate": [2 / 3], "ci_low": [float("nan")]})
    assert format_summary(t) == "terrain,success_rate,ci_low\nvl1,0.6667,\n"


@pytest.mark.parametrize("text,seeds", [
    ("0-4", [0, 1, 2, 3, 4]), ("7", [7]), ("3,0-1,3", [0, 1, 3]), (" 2 - 3 ", [2, 3]), ("10-10", [10]),
])
def test_parse_seeds(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text,words", [
    ("", "no seeds"), ("a", "not a seed"), ("5-3", "backwards"), ("-2", "not a seed"), ("1,,2", "empty item"),
    ("1-2-3", "not a seed"), ("+4", "non-negative"), ("0-2000000", "more than"),
])
def test_parse_seeds_rejects(text, words):
    with pytest.raises(ValueError, match=words):
        parse_seeds(text)


def test_plan_is_every_combination_sorted():
    plan = BatchPlan(missions=("b.r7", "a.r7"), terrains=("vl2", "vl1"), seeds=(2, 0))
    specs = plan.specs()
    assert [(s.mission, s.terrain, s.seed) for s in specs] == [
        (m, t, s) for m in ("a.r7", "b.r7") for t in ("vl1", "vl2") for s in (0, 2)]
    names = plan.folder_names()
    assert len(set(names.values())) == 8
    assert names[specs[0]] == "a-vl1-seed0-stereo"
    # two missions with one file name get distinct folders
    same = BatchPlan(missions=("x/m.r7", "y/m.r7"), terrains=("vl1",), seeds=(0,)).folder_names()
    assert len(set(same.values())) == 2
