"""Issue 14, results and reports: every value written into HTML is escaped; a row's run folder must lie
inside the batch folder and its page shows only that folder's own files; every column is checked
against its kind with one message naming the file and each bad row; bad input never replaces a good
report; `rocky7 report` and `rocky7 compare` exit 1 with a message on each kind of corrupted results."""

from __future__ import annotations

import json
import os
import time
from html.parser import HTMLParser
from pathlib import Path

import pytest

from rocky7.cli import main
from rocky7.harness import results as R
from rocky7.harness.summary import RunSummary

SCRIPT = "<script>alert(1)</script>"
IMG = '"><img src=x onerror=alert(2)>'


class Tags(HTMLParser):
    """Every start tag a browser's tokenizer would see, with its attributes."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def tags(text: str) -> list[tuple[str, dict[str, str | None]]]:
    p = Tags()
    p.feed(text)
    return p.tags


def row(seed: int, status: str = "success", **kw) -> dict:
    base = dict(mission="m.r7", terrain="vl1", seed=seed, perception="oracle", status=status,
                run_dir=f"runs/m-vl1-seed{seed}-oracle", commands_done=2, commands_total=3, distance_m=1.5,
                energy_Wh=0.25)
    base.update(kw)
    return RunSummary(**base).to_row()


def batch(folder: Path, rows: list[dict], *, folders: bool = True) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    R.write_table(R.rows_to_frame(rows), folder / "results.csv")
    if folders:
        for r in rows:
            if r["run_dir"]:
                (folder / r["run_dir"]).mkdir(parents=True, exist_ok=True)
    return folder


def report(path: Path, out: Path, capsys) -> tuple[int, str]:
    code = main(["report", str(path), "-o", str(out)])
    return code, capsys.readouterr().err


# ------------------------------------------------------------------------------------- escaping


def test_markup_in_every_text_field_is_text_on_every_page(tmp_path, capsys):
    rows = [row(0, mission=f"{SCRIPT}.r7", terrain=IMG, status="failed", failure_reason=f"bad {SCRIPT}",
                failed_op=IMG, failed_source=f"{SCRIPT}:1:1", run_dir=f"runs/{IMG}"),
            row(1, perception="stereo", mission="plain.r7")]
    b = batch(tmp_path / "b", rows)
    (b / "runs" / IMG / "error.log").write_text(f"crash {SCRIPT}\n")
    (b / "runs" / IMG / "events.jsonl").write_text(json.dumps({"event": SCRIPT, IMG: 1}) + "\n")
    code, err = report(b, tmp_path / "rep", capsys)
    assert code == 0, err
    pages = [tmp_path / "rep" / "index.html", *sorted((tmp_path / "rep" / "runs").glob("*.html"))]
    assert len(pages) == 3
    for page in pages:
        text = page.read_text()
        assert "<script" not in text and "<img src=x" not in text, page
        found = {t for t, _ in tags(text)}
        assert "script" not in found and "img" not in found, page  # no image on these runs: none at all
        assert all(not k.startswith("on") for _, attrs in tags(text) for k in attrs), page
    index = pages[0].read_text()
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in index and "&lt;img src=x onerror=alert(2)&gt;" in index
    run_page = next(p for p in pages[1:] if "seed0" not in p.name and "plain" not in p.read_text()).read_text()
    assert "crash &lt;script&gt;" in run_page  # the error log, escaped


def test_no_table_is_written_unescaped():
    root = Path(__file__).resolve().parents[1] / "rocky7"
    for p in root.rglob("*.py"):
        assert "escape=False" not in p.read_text(), p


def test_links_of_the_runs_table_point_at_the_run_pages(tmp_path, capsys):
    """Two rows whose run folders share a name get two pages, and each link finds its page."""
    rows = [row(0, run_dir="runs/a/same"), row(1, run_dir="runs/b/same")]
    b = batch(tmp_path / "b", rows)
    assert report(b, tmp_path / "rep", capsys)[0] == 0
    hrefs = [a["href"] for t, a in tags((tmp_path / "rep" / "index.html").read_text()) if t == "a" and
             str(a.get("href", "")).startswith("runs/")]
    assert sorted(hrefs) == ["runs/same-2.html", "runs/same.html"]
    for h in hrefs:
        assert (tmp_path / "rep" / h).is_file()


# ------------------------------------------------------------------------------------- run folders


@pytest.mark.parametrize("run_dir", ["/", "/etc", "../elsewhere", "runs/../../elsewhere", ".", "runs/x/../..",
                                     "runs/a\x00b"])
def test_a_run_dir_outside_the_batch_is_refused_naming_the_row(tmp_path, capsys, run_dir):
    rows = [row(0), row(1, run_dir=run_dir)]
    b = batch(tmp_path / "b", rows, folders=False)
    t0 = time.perf_counter()
    code, err = report(b, tmp_path / "rep", capsys)
    assert code == 1 and time.perf_counter() - t0 < 10
    assert str(b / "results.csv") in err and "row 2: run_dir" in err and "inside the batch folder" in err
    assert not (tmp_path / "rep").exists()


def test_a_symlinked_run_folder_leading_out_is_refused(tmp_path, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "error.log").write_text("SECRET LOG\n")
    b = batch(tmp_path / "b", [row(0)], folders=False)
    (b / "runs").mkdir()
    (b / "runs" / "m-vl1-seed0-oracle").symlink_to(outside)
    code, err = report(b, tmp_path / "rep", capsys)
    assert code == 1 and "row 1: run_dir 'runs/m-vl1-seed0-oracle'" in err


def test_a_page_shows_only_its_own_folders_files(tmp_path, capsys):
    """Inside the run folder: a real picture (shown), a symlink to a picture elsewhere, a symlinked
    sub-folder, a symlinked error.log and events.jsonl, a FIFO named like a picture: none followed."""
    import base64

    outside = tmp_path / "outside"
    (outside / "deep").mkdir(parents=True)
    png = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg==")
    (outside / "secret.png").write_bytes(png + b"SECRET")
    (outside / "deep" / "other.png").write_bytes(png + b"SECRET2")
    (outside / "error.log").write_text("SECRET LOG\n")
    (outside / "events.jsonl").write_text('{"event": "SECRET EVENT"}\n')
    b = batch(tmp_path / "b", [row(0)])
    rd = b / "runs" / "m-vl1-seed0-oracle"
    (rd / "trajectory.png").write_bytes(png)
    (rd / "link.png").symlink_to(outside / "secret.png")
    (rd / "sub").symlink_to(outside / "deep")
    (rd / "error.log").symlink_to(outside / "error.log")
    (rd / "events.jsonl").symlink_to(outside / "events.jsonl")
    os.mkfifo(rd / "fifo.png")
    code, err = report(b, tmp_path / "rep", capsys)
    assert code == 0, err
    page = (tmp_path / "rep" / "runs" / "m-vl1-seed0-oracle.html").read_text()
    imgs = [a for t, a in tags(page) if t == "img"]
    assert [a["alt"] for a in imgs] == ["trajectory.png"]
    assert imgs[0]["src"] == "data:image/png;base64," + base64.b64encode(png).decode()
    secret = base64.b64encode(png + b"SECRET").decode()[:-8]
    assert "SECRET" not in page and secret not in page


# ------------------------------------------------------------------------------------- column kinds

HEADER = "mission,terrain,seed,perception,status,commands_done,commands_total,distance_m,energy_Wh,max_tilt_rad"
GOOD = "m.r7,vl1,0,oracle,success,2,3,1.5,0.25,0.1"

BAD_ROWS = [
    ("seed 1e23", "m.r7,vl1,1e23,oracle,success,2,3,1.5,0.25,0.1", "seed '1e23' is of the wrong type"),
    ("seed 10^23", "m.r7,vl1,100000000000000000000000,oracle,success,2,3,1.5,0.25,0.1",
     "seed 100000000000000000000000 is out of range"),
    ("seed negative", "m.r7,vl1,-1,oracle,success,2,3,1.5,0.25,0.1", "seed -1 is out of range"),
    ("seed fraction", "m.r7,vl1,1.5,oracle,success,2,3,1.5,0.25,0.1", "seed '1.5' is of the wrong type"),
    ("negative distance", "m.r7,vl1,1,oracle,success,2,3,-1.5,0.25,0.1", "distance_m -1.5 is out of range"),
    ("negative energy", "m.r7,vl1,1,oracle,success,2,3,1.5,-0.25,0.1", "energy_Wh -0.25 is out of range"),
    ("infinite energy", "m.r7,vl1,1,oracle,success,2,3,1.5,inf,0.1", "energy_Wh inf is not finite"),
    ("nan distance", "m.r7,vl1,1,oracle,success,2,3,nan,0.25,0.1", "distance_m nan is not finite"),
    ("tilt over pi", "m.r7,vl1,1,oracle,success,2,3,1.5,0.25,4", "max_tilt_rad 4 is out of range"),
    ("done > total", "m.r7,vl1,1,oracle,success,5,3,1.5,0.25,0.1", "commands_done 5 is more than commands_total 3"),
    ("negative count", "m.r7,vl1,1,oracle,success,-2,3,1.5,0.25,0.1", "commands_done -2 is out of range"),
    ("text count", "m.r7,vl1,1,oracle,success,two,3,1.5,0.25,0.1", "commands_done 'two' is of the wrong type"),
    ("perception", "m.r7,vl1,1,psychic,success,2,3,1.5,0.25,0.1", "perception 'psychic' is not one of"),
    ("status", "m.r7,vl1,1,oracle,<b>ok</b>,2,3,1.5,0.25,0.1", "status '<b>ok</b>' is not one of"),
    ("cut short", "m.r7,vl1,1,oracle", "row 2: 4 fields, the header has 10"),
    ("empty mission", ",vl1,1,oracle,success,2,3,1.5,0.25,0.1", "mission is missing"),
]


@pytest.mark.parametrize("what, line, words", BAD_ROWS, ids=[b[0] for b in BAD_ROWS])
def test_a_bad_row_is_named_with_what_is_wrong(tmp_path, capsys, what, line, words):
    p = tmp_path / "results.csv"
    p.write_text(f"{HEADER}\n{GOOD}\n{line}\n")
    for cmd in (["report", str(p), "-o", str(tmp_path / "rep")],
                ["compare", str(p), str(p), "-o", str(tmp_path / "cmp")]):
        assert main(cmd) == 1
        err = capsys.readouterr().err
        assert err.startswith(f"rocky7: error: {p}: row 2") and words in err, err
        assert "Traceback" not in err and "OverflowError" not in err
    assert not (tmp_path / "rep").exists() and not (tmp_path / "cmp").exists()


def test_json_lines_are_checked_the_same_way(tmp_path, capsys):
    good = row(0)
    bad = [dict(good, seed=1e23), dict(good, seed=10**23), dict(good, seed=True), dict(good, seed=2, distance_m=-3.0),
           dict(good, seed=3, commands_done=9), dict(good, seed=4, mission=["a", "list"]),
           {k: v for k, v in dict(good, seed=5).items() if k != "status"}]
    p = tmp_path / "results.jsonl"
    p.write_text("".join(json.dumps(r) + "\n" for r in [good, *bad]))
    assert main(["report", str(p), "-o", str(tmp_path / "rep")]) == 1
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert lines[0] == f"rocky7: error: {p}: 7 bad rows:"
    for n, words in [(2, "seed 1e+23 is of the wrong type"), (3, "seed 100000000000000000000000 is out of range"),
                     (4, "seed True is of the wrong type"), (5, "distance_m -3 is out of range"),
                     (6, "commands_done 9 is more than commands_total 3"), (7, "mission is of the wrong type"),
                     (8, "status is missing")]:
        assert any(ln.strip().startswith(f"row {n}: ") and words in ln for ln in lines), (n, err)


def test_a_seed_at_the_top_of_the_range_is_kept_exactly(tmp_path):
    p = tmp_path / "results.csv"
    top = 2**63 - 1
    p.write_text(f"{HEADER}\nm.r7,vl1,{top},oracle,success,2,3,1.5,0.25,0.1\n")
    assert int(R.read_results(p)["seed"].iloc[0]) == top


# ------------------------------------------------------------------------------------- files and folders


def test_bad_input_leaves_a_good_report_as_it_was(tmp_path, capsys):
    b = batch(tmp_path / "b", [row(0), row(1)])
    assert report(b, b / "report", capsys)[0] == 0
    before = {p: p.read_bytes() for p in (b / "report").rglob("*") if p.is_file()}
    assert len(before) == 3
    text = (b / "results.csv").read_text().splitlines()
    (b / "results.csv").write_text("\n".join(text[:2] + [text[2].replace(",1,", ",1e23,", 1)]) + "\n")
    code, err = report(b, b / "report", capsys)
    assert code == 1 and "row 2: seed" in err
    assert {p: p.read_bytes() for p in (b / "report").rglob("*") if p.is_file()} == before
    assert [p.name for p in b.iterdir() if p.name.startswith(".")] == []  # no temporary folder left


def test_a_new_report_replaces_the_old_pages(tmp_path, capsys):
    b = batch(tmp_path / "b", [row(0), row(1)])
    assert report(b, b / "report", capsys)[0] == 0
    batch(b, [row(0)])  # the table now holds one run
    assert report(b, b / "report", capsys)[0] == 0
    assert sorted(p.name for p in (b / "report" / "runs").iterdir()) == ["m-vl1-seed0-oracle.html"]


def test_a_folder_that_is_not_a_report_is_never_replaced(tmp_path, capsys):
    b = batch(tmp_path / "b", [row(0)])
    mine = tmp_path / "mine"
    (mine / "runs").mkdir(parents=True)
    (mine / "runs" / "thesis.tex").write_text("precious")
    code, err = report(b, mine, capsys)
    assert code == 1 and "not a run page" in err
    assert (mine / "runs" / "thesis.tex").read_text() == "precious"
    code, err = report(b, b, capsys)  # the batch folder itself
    assert code == 1 and "must not hold the batch folder" in err
    assert (b / "results.csv").is_file() and (b / "runs" / "m-vl1-seed0-oracle").is_dir()


@pytest.mark.parametrize("kind", ["fifo", "dev_zero", "folder_link_loop"])
def test_special_results_files_are_refused_at_once(tmp_path, capsys, kind):
    p = tmp_path / "results.csv"
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "dev_zero":
        p.symlink_to("/dev/zero")
    else:
        p.symlink_to(p)
    t0 = time.perf_counter()
    for cmd in (["report", str(p), "-o", str(tmp_path / "rep")], ["compare", str(p), str(p), "-o", str(tmp_path / "c")]):
        assert main(cmd) == 1
        err = capsys.readouterr().err
        assert err.startswith(f"rocky7: error: {p}") and "Traceback" not in err
    assert time.perf_counter() - t0 < 10


def test_absurdly_nested_json_is_a_clear_error(tmp_path, capsys):
    p = tmp_path / "results.jsonl"
    p.write_text(json.dumps(row(0)) + "\n" + "[" * 200_000 + "]" * 200_000 + "\n")
    assert main(["report", str(p), "-o", str(tmp_path / "rep")]) == 1
    err = capsys.readouterr().err
    assert f"{p}:2: not a results row" in err and "Traceback" not in err


def test_a_fifo_named_results_jsonl_in_the_batch_folder_is_refused_not_read_forever(tmp_path) -> None:
    """issue 14, files: ResultsLog opens results.jsonl for appending and reads it back; a named pipe there
    would block that read forever."""
    import os

    from rocky7.errors import UserError
    from rocky7.harness.results import ResultsLog

    os.mkfifo(tmp_path / "results.jsonl")
    with pytest.raises(UserError, match="not a regular file"):
        ResultsLog(tmp_path / "results.jsonl")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "results.jsonl").mkdir()
    with pytest.raises(UserError, match="is a folder"):
        ResultsLog(tmp_path / "sub" / "results.jsonl")
    with ResultsLog(tmp_path / "ok" / "results.jsonl") as log:  # a new one is made as before
        log.append({"mission": "m"})
    assert (tmp_path / "ok" / "results.jsonl").read_text() == '{"mission": "m"}\n'
