"""rocky7 compare: two batches side by side; a difference is marked exactly when the 95 % intervals
do not overlap (Wilson for success rates, Student t for metric means)."""

from __future__ import annotations

import pytest

from rocky7.cli import main
from rocky7.harness import results as R
from rocky7.harness.compare import compare_metrics, compare_success
from rocky7.harness.summary import RunSummary


def _batch(path, counts, terrain="vl2", mission="missions/dig.r7", perception="stereo", dist=None):
    """counts: (successes, failures); dist: distances driven, one per run."""
    s, f = counts
    rows = []
    for i in range(s + f):
        rows.append(RunSummary(mission=mission, terrain=terrain, seed=i, perception=perception,
                               status="success" if i < s else "failed",
                               distance_m=(dist[i] if dist else 1.0), run_dir=f"runs/r{i}").to_row())
    path.mkdir(parents=True, exist_ok=True)
    R.write_table(R.rows_to_frame(rows), path / "results.csv")
    return path


def test_non_overlapping_wilson_intervals_are_marked(tmp_path):
    # 2/20 -> [0.0279, 0.3010]; 18/20 -> [0.6990, 0.9721]: disjoint
    a = R.read_results(_batch(tmp_path / "a", (2, 18)))
    b = R.read_results(_batch(tmp_path / "b", (18, 2), perception="oracle", mission="/elsewhere/dig.r7"))
    c = compare_success(a, b)
    assert len(c) == 1  # matched by the mission's file name
    r = c.iloc[0]
    assert (r["n_a"], r["n_b"]) == (20, 20)
    assert r["ci_high_a"] == pytest.approx(0.3010, abs=5e-5) and r["ci_low_b"] == pytest.approx(0.6990, abs=5e-5)
    assert bool(r["significant"]) and r["difference"] == pytest.approx(0.8)


def test_overlapping_intervals_are_not_marked(tmp_path):
    # 7/10 -> [0.3968, 0.8922]; 9/10 -> [0.5958, 0.9821]: overlap, although 0.7 != 0.9
    a = R.read_results(_batch(tmp_path / "a", (7, 3)))
    b = R.read_results(_batch(tmp_path / "b", (9, 1)))
    r = compare_success(a, b).iloc[0]
    assert r["ci_low_b"] == pytest.approx(0.5958, abs=5e-5)
    assert not bool(r["significant"])


def test_metric_means_compared_with_t_intervals(tmp_path):
    # A: 1,2,3 -> 2 +- 2.4841; B: 10,11,12 -> 11 +- 2.4841: disjoint.  C: 3,4,5 -> 4 +- 2.48: overlaps A
    a = R.read_results(_batch(tmp_path / "a", (3, 0), dist=[1.0, 2.0, 3.0]))
    b = R.read_results(_batch(tmp_path / "b", (3, 0), dist=[10.0, 11.0, 12.0]))
    c = R.read_results(_batch(tmp_path / "c", (3, 0), dist=[3.0, 4.0, 5.0]))
    ab = compare_metrics(a, b).set_index("metric").loc["distance_m"]
    assert ab["mean_a"] == 2.0 and ab["ci_high_a"] == pytest.approx(4.484138, abs=1e-5)
    assert bool(ab["significant"])
    assert not bool(compare_metrics(a, c).set_index("metric").loc["distance_m", "significant"])


def test_compare_command_writes_the_page_and_states_the_rule(tmp_path, capsys):
    a = _batch(tmp_path / "stereo", (2, 18))
    b = _batch(tmp_path / "oracle", (18, 2), perception="oracle")
    assert main(["compare", str(a), str(b), "-o", str(tmp_path / "cmp")]) == 0
    out = capsys.readouterr().out
    line = [ln for ln in out.splitlines() if ln.startswith("dig")][0]
    assert line.endswith("+0.80 *")
    page = (tmp_path / "cmp" / "compare.html").read_text()
    assert "do not overlap" in page and "Wilson" in page and 'class="sig"' in page
    assert "stereo (stereo)" in page and "oracle (oracle)" in page
