"""The results files: append-only JSON lines (a cut-short last line), CSV round trip, and every kind
of unreadable results file -> one clear message naming the file, exit 1."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from rocky7.cli import main
from rocky7.errors import UserError
from rocky7.harness import results as R
from rocky7.harness.summary import ROW_COLUMNS, RunSummary


def _row(seed: int, status: str = "success", **kw) -> dict:
    return RunSummary(mission="m.r7", terrain="vl1", seed=seed, perception="oracle", status=status,
                      run_dir=f"runs/m-vl1-seed{seed}-oracle", **kw).to_row()


def test_log_appends_and_reads_back(tmp_path):
    p = tmp_path / "results.jsonl"
    with R.ResultsLog(p) as log:
        log.append(_row(0))
        log.append(_row(1, "failed", failure_reason="no path", distance_m=1.5))
    lines = p.read_text().splitlines()
    assert len(lines) == 2
    assert json.loads(lines[1])["failure_reason"] == "no path"
    with R.ResultsLog(p) as log:
        assert [r["seed"] for r in log.rows] == [0, 1]


def test_cut_short_last_line_is_dropped_and_the_file_repaired(tmp_path):
    p = tmp_path / "results.jsonl"
    with R.ResultsLog(p) as log:
        log.append(_row(0))
    whole = p.read_bytes()
    p.write_bytes(whole + b'{"mission": "m.r7", "terr')  # killed while writing the second row
    with R.ResultsLog(p) as log:
        assert [r["seed"] for r in log.rows] == [0]
        log.append(_row(1))
    assert p.read_bytes() == whole + (json.dumps(_row(1)) + "\n").encode()


def test_damaged_line_in_the_middle_is_an_error(tmp_path):
    p = tmp_path / "results.jsonl"
    p.write_text(json.dumps(_row(0)) + "\nnot json\n" + json.dumps(_row(1)) + "\n")
    with pytest.raises(UserError, match=r"results.jsonl:2: not a results row"):
        R.read_results(p)


def test_one_writer_at_a_time(tmp_path):
    p = tmp_path / "results.jsonl"
    with R.ResultsLog(p):
        with pytest.raises(UserError, match="another batch is writing"):
            R.ResultsLog(p)


def test_csv_round_trip_keeps_values_and_types(tmp_path):
    rows = [_row(2, "failed", failure_reason="energy budget exceeded", failed_command=4, failed_op="dig",
                 failed_source="m.r7:9:1", burial_ok=False, path_efficiency=0.8125, seismometer_cover_m=0.05),
            _row(0, distance_m=3.25, energy_Wh=1.5, burial_ok=True),
            _row(1, "error", failure_reason="crash: ValueError: x")]
    df = R.rows_to_frame(rows)
    assert df["seed"].tolist() == [0, 1, 2]  # sorted
    assert list(df.columns) == list(ROW_COLUMNS)
    back = R.read_results(R.write_table(df, tmp_path / "results.csv"))
    pd.testing.assert_frame_equal(back, df)
    assert back.loc[2, "failed_command"] == 4
    assert back.loc[2, "burial_ok"] is False or bool(back.loc[2, "burial_ok"]) is False
    assert pd.isna(back.loc[1, "burial_ok"])
    assert back.loc[0, "distance_m"] == 3.25
    # a batch folder resolves to its table
    assert len(R.read_results(tmp_path)) == 3


BAD_FILES = [
    ("empty.csv", b"", "empty"),
    ("cols.csv", b"a,b\n1,2\n", "missing column(s) mission"),
    ("status.csv", b"mission,terrain,seed,perception,status\nm.r7,vl1,0,oracle,great\n", "row 1: status 'great'"),
    ("seed.csv", b"mission,terrain,seed,perception,status\nm.r7,vl1,zero,oracle,success\n", "wrong type"),
    ("dup.csv", b"mission,terrain,seed,perception,status\nm.r7,vl1,0,oracle,success\nm.r7,vl1,0,oracle,failed\n",
     "appears 2 times"),
    ("binary.csv", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", "not"),
    ("ragged.csv", b"mission,terrain,seed,perception,status\nm.r7,vl1,0,oracle,success,1,2,3\n", "not a valid CSV"),
    ("list.jsonl", b"[1, 2]\n", "not a results row"),
    ("noheader.csv", b"mission,terrain,seed,perception,status\n", "no rows"),
]


@pytest.mark.parametrize("name,data,words", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_unreadable_results_file_one_clear_message(tmp_path, capsys, name, data, words):
    p = tmp_path / name
    p.write_bytes(data)
    assert main(["report", str(p), "-o", str(tmp_path / "rep")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"rocky7: error: {p}")
    assert words in err
    assert "Traceback" not in err


def test_missing_results_and_folder_without_results(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope.csv")]) == 1
    assert "no such results file" in capsys.readouterr().err
    assert main(["report", str(tmp_path)]) == 1
    assert "no results.csv or results.jsonl" in capsys.readouterr().err
    good = tmp_path / "good.csv"
    R.write_table(R.rows_to_frame([_row(0)]), good)
    bad = tmp_path / "bad.csv"
    bad.write_text("x\n1\n")
    assert main(["compare", str(good), str(bad), "-o", str(tmp_path / "cmp")]) == 1
    assert f"{bad}: not a rocky7 results table" in capsys.readouterr().err


def test_report_of_a_table_without_run_folders(tmp_path):
    p = tmp_path / "results.csv"
    R.write_table(R.rows_to_frame([_row(0), _row(1, "failed", failure_reason="no path")]), p)
    assert main(["report", str(p)]) == 0
    index = (tmp_path / "report" / "index.html").read_text()
    assert "no path" in index and "No readings" in index
    page = (tmp_path / "report" / "runs" / "m-vl1-seed1-oracle.html").read_text()
    assert "run folder not found" in page
    assert Path(tmp_path / "report" / "runs" / "m-vl1-seed0-oracle.html").is_file()


def test_confusion_table_from_run_folders(tmp_path):
    """Readings come from a run folder's spectra.csv, or else from summary.json's extra["spectra"]."""
    rows = [_row(0), _row(1), _row(2)]
    r0 = tmp_path / "runs" / "m-vl1-seed0-oracle"
    r0.mkdir(parents=True)
    (r0 / "spectra.csv").write_text("true_material,predicted_material\nbasalt,basalt\nbasalt,andesite\n")
    r1 = tmp_path / "runs" / "m-vl1-seed1-oracle"
    r1.mkdir(parents=True)
    s1 = RunSummary(mission="m.r7", terrain="vl1", seed=1, perception="oracle", status="success",
                    extra={"spectra": [{"true_material": "andesite", "predicted_material": "andesite"},
                                       {"true_material": "basalt", "predicted_material": "basalt"}]})
    (r1 / "summary.json").write_text(s1.to_json())
    R.write_table(R.rows_to_frame(rows), tmp_path / "results.csv")
    from rocky7.harness.report import load_readings

    readings = load_readings(R.read_results(tmp_path), tmp_path)
    assert sorted(zip(readings["seed"], readings["true_material"], readings["predicted_material"])) == [
        (0, "basalt", "andesite"), (0, "basalt", "basalt"), (1, "andesite", "andesite"), (1, "basalt", "basalt")]
    assert main(["report", str(tmp_path)]) == 0
    index = (tmp_path / "report" / "index.html").read_text()
    conf = index.split('id="confusion-table"')[1].split("</table>")[0]
    # rows: andesite -> [andesite 1, basalt 0]; basalt -> [andesite 1, basalt 2]
    cells = re.findall(r"<td[^>]*>([^<]*)</td>", conf)
    assert cells == ["1", "0", "1", "2"]
    assert "4 readings" in index


def test_confusion_table_reads_the_science_handlers_spectra_csv(tmp_path):
    """The science handlers write `best_match` (rocky7/harness/judge.py SPECTRA_COLUMNS): the report reads it."""
    import csv

    from rocky7.harness.report import load_readings
    from rocky7.harness.judge import SPECTRA_COLUMNS

    r0 = tmp_path / "runs" / "m-vl1-seed0-oracle"
    r0.mkdir(parents=True)
    with open(r0 / "spectra.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=SPECTRA_COLUMNS)
        w.writeheader()
        for true, best in (("basalt", "basalt"), ("calcite", "chrysotile")):
            w.writerow({c: "" for c in SPECTRA_COLUMNS} | {"true_material": true, "best_match": best})
    R.write_table(R.rows_to_frame([_row(0)]), tmp_path / "results.csv")
    readings = load_readings(R.read_results(tmp_path), tmp_path)
    assert sorted(zip(readings["true_material"], readings["predicted_material"])) == [
        ("basalt", "basalt"), ("calcite", "chrysotile")]
