"""Failures by category in the batch tables (issue 13): the report's grouping (a golden table), the
success rate over feasible runs beside the raw one, the new columns in results.csv (an old batch
without them still loads), the report page and `rocky7 compare`."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from rocky7.cli import main
from rocky7.harness import results as R
from rocky7.harness.compare import compare_failures
from rocky7.harness.stats import failure_categories, format_summary, success_table, terrain_success
from rocky7.harness.summary import RunSummary


def _row(mission: str, seed: int, status: str = "success", terrain: str = "vl1", **kw) -> dict:
    return RunSummary(mission=mission, terrain=terrain, seed=seed, perception="oracle", status=status,
                      run_dir=f"runs/{mission[:-3]}-{terrain}-{seed}", **kw).to_row()


def _fail(mission: str, seed: int, category: str | None, reason: str, src: str, op: str, status: str = "failed",
          **kw) -> dict:
    return _row(mission, seed, status, failure_category=category, failure_reason=reason, failed_source=src,
                failed_op=op, **kw)


def _batch() -> pd.DataFrame:
    """14 runs: 4 succeed; 10 do not, in 4 categories, one of them over 2 source lines, one uncategorised."""
    rows = [_row("dig.r7", s) for s in range(3)] + [_row("tour.r7", 0)]
    rows += [_fail("dig.r7", 10 + k, "nav.collision", f"4 motions stopped without progress (collision: chassis hit "
                   f"rock {n})", "dig.r7:12:1", "goto") for k, n in enumerate((21, 7, 21))]
    rows += [_fail("tour.r7", 20, "nav.collision", "4 motions stopped without progress (collision: chassis hit rock 3)",
                   "tour.r7:30:5", "goto")]
    rows += [_fail("dig.r7", 30 + k, "plan.infeasible", "dig: the scoop met rock 481 after 0.0 of 5.0 cm",
                   "dig.r7:17:1", "dig", plan_feasible=False, plan_issues="dig.r7:17:1: dig: (8.5, 4.5) m is on rock 481")
             for k in range(2)]
    rows += [_fail("dig.r7", 40, "budget.time", "time budget exceeded: 1900 s > 1800 s", "dig.r7:20:1", "dump")]
    rows += [_fail("tour.r7", 41 + k, "sim.error", "simulation error: ZeroDivisionError: x", "", "", "error")
             for k in range(2)]
    rows += [_fail("tour.r7", 50, None, "no way to the goal found", "tour.r7:33:6", "goto")]
    return R.rows_to_frame(rows)


def test_failures_group_by_category_then_source_line(golden):
    f = failure_categories(_batch())
    # by hand: nav.collision 4 runs (3 at dig.r7:12:1 with two distinct rocks' texts, 1 at tour.r7:30:5), then
    # plan.infeasible 2 and sim.error 2 (ties by name), then budget.time 1 and uncategorised 1
    assert f["failure_category"].tolist() == ["nav.collision", "nav.collision", "plan.infeasible", "sim.error",
                                              "budget.time", "uncategorised"]
    assert f["failed_source"].tolist() == ["dig.r7:12:1", "tour.r7:30:5", "dig.r7:17:1", "", "dig.r7:20:1",
                                           "tour.r7:33:6"]
    assert f["runs"].tolist() == [3, 1, 2, 2, 1, 1] and f["category_runs"].tolist() == [4, 4, 2, 2, 1, 1]
    assert f.loc[0, "share"] == pytest.approx(3 / 14)
    # one row for the cause, the texts (rock numbers and all) as examples, the commonest first
    assert f.loc[0, "reasons"] == ("4 motions stopped without progress (collision: chassis hit rock 21) (x2) | "
                                   "4 motions stopped without progress (collision: chassis hit rock 7)")
    assert f.loc[0, "examples"] == "dig vl1 seed 10; dig vl1 seed 11; dig vl1 seed 12"
    golden("batch/failure_categories.csv", format_summary(f))
    b = _batch()
    assert failure_categories(b[b["status"] == "success"]).empty


def test_success_over_feasible_runs_beside_the_raw_rate():
    t = success_table(_batch()).set_index("mission")
    # dig.r7: 3 success, 6 failed (2 of them infeasible), no error -> raw 3/9, feasible 3/7
    d = t.loc["dig.r7"]
    assert (d["success"], d["failed"], d["feasible"]) == (3, 6, 7)
    assert d["success_rate"] == pytest.approx(3 / 9) and d["feasible_rate"] == pytest.approx(3 / 7)
    # Wilson 3/7 by hand: p = 0.428571, z^2 = 3.841459, denominator 1 + z^2/7 = 1.548780;
    # centre (p + z^2/14) / 1.548780 = 0.453881; half 1.959964 / 1.548780 * sqrt(p(1-p)/7 + z^2/196) = 0.295661
    assert d["feasible_ci_low"] == pytest.approx(0.158220, abs=5e-6)
    assert d["feasible_ci_high"] == pytest.approx(0.749542, abs=5e-6)
    # tour.r7: 1 success, 2 failed, 2 errors, every plan feasible (not judged: counted feasible)
    assert t.loc["tour.r7", "feasible"] == 3 and t.loc["tour.r7", "feasible_rate"] == pytest.approx(1 / 3)
    ts = terrain_success(_batch()).set_index("terrain")
    assert ts.loc["vl1", "feasible"] == 10 and ts.loc["vl1", "feasible_rate"] == pytest.approx(4 / 10)


def test_results_round_trip_the_new_columns_and_an_old_batch_still_loads(tmp_path):
    df = _batch()
    back = R.read_results(R.write_table(df, tmp_path / "results.csv"))
    pd.testing.assert_frame_equal(back, df)
    assert back["plan_feasible"].dtype == "boolean" and back["failure_category"].dtype == "string"
    old = tmp_path / "old.csv"
    old.write_text("mission,terrain,seed,perception,status,failure_reason\nm.r7,vl1,0,oracle,success,\n"
                   "m.r7,vl1,1,oracle,failed,no path\n", encoding="utf-8")
    o = R.read_results(old)
    assert o["failure_category"].isna().all() and o["plan_feasible"].isna().all()
    assert failure_categories(o)["failure_category"].tolist() == ["uncategorised"]
    assert success_table(o).loc[0, "feasible_rate"] == pytest.approx(0.5)
    bad = tmp_path / "bad.csv"
    bad.write_text("mission,terrain,seed,perception,status,plan_feasible\nm.r7,vl1,0,oracle,success,maybe\n")
    with pytest.raises(Exception, match="plan_feasible: not a boolean: 'maybe'"):
        R.read_results(bad)


def test_the_report_shows_the_category_table(tmp_path):
    p = tmp_path / "results.csv"
    R.write_table(_batch(), p)
    assert main(["report", str(p), "-o", str(tmp_path / "rep")]) == 0
    index = (tmp_path / "rep" / "index.html").read_text(encoding="utf-8")
    table = index.split('id="failure-table"')[1].split("</table>")[0]
    # the categories in their rank order, each cause once
    pos = [table.index(f"<td>{c}</td>") for c in ("nav.collision", "plan.infeasible", "sim.error", "budget.time",
                                                  "uncategorised")]
    assert pos == sorted(pos)
    assert table.count("<td>nav.collision</td>") == 2  # two source lines
    assert "Failures by category, then by source line" in index and "feasible_rate" in index
    page = (tmp_path / "rep" / "runs" / "dig-vl1-30.html").read_text(encoding="utf-8")
    assert '<span class="note" id="category">[plan.infeasible]</span>' in page
    assert "dig.r7:17:1: dig: (8.5, 4.5) m is on rock 481" in page.split('id="plan-issues"')[1]


def test_compare_ranks_failures_by_category(tmp_path):
    a = _batch()
    b = R.rows_to_frame([_row("dig.r7", s) for s in range(3)]
                        + [_fail("dig.r7", 10, "nav.collision", "collision: chassis hit rock 2", "other/dig.r7:12:1",
                                 "goto"),
                           _fail("dig.r7", 11, "dig.rock", "the scoop met a 12 cm rock", "dig.r7:17:1", "dig")])
    c = compare_failures(a, b)
    # the source lines are compared by file name: dig.r7:12:1 is one row for both sides
    first = c.iloc[0]
    assert (first["failure_category"], first["failed_source"], first["runs_a"], first["runs_b"]) == (
        "nav.collision", "dig.r7:12:1", 3, 1)
    assert first["share_a"] == pytest.approx(3 / 14) and first["share_b"] == pytest.approx(1 / 5)
    assert first["difference"] == pytest.approx(1 / 5 - 3 / 14)
    assert "A: " in first["reasons"] and "B: collision: chassis hit rock 2" in first["reasons"]
    assert c["failure_category"].tolist()[:2] == ["nav.collision", "nav.collision"]  # 5 runs over both sides
    d = c.set_index(["failure_category", "failed_source"])
    assert d.loc[("dig.rock", "dig.r7:17:1"), "runs_a"] == 0 and d.loc[("dig.rock", "dig.r7:17:1"), "runs_b"] == 1
    pa, pb = tmp_path / "a.csv", tmp_path / "b.csv"
    R.write_table(a, pa)
    R.write_table(b, pb)
    assert main(["compare", str(pa), str(pb), "-o", str(tmp_path / "cmp")]) == 0
    page = (tmp_path / "cmp" / "compare.html").read_text(encoding="utf-8")
    assert 'id="compare-failures"' in page and "dig.rock" in page
    assert not math.isnan(first["share_a"])


def test_the_batch_command_prints_the_feasible_rate_and_the_categories(capsys):
    from rocky7.batch_cli import _print_failures

    _print_failures(_batch())
    out = capsys.readouterr().out.splitlines()
    # 4 success, 8 failed (2 errors apart): 4/12; without the 2 infeasible runs 4/10
    assert out == ["success: 4/12 runs, 33%; over the 10 whose plan is feasible on their seed: 40%",
                   "failures by category: nav.collision 4, plan.infeasible 2, sim.error 2, budget.time 1, "
                   "uncategorised 1"]
