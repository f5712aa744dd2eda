"""Real small batches (the simulator's run_mission): 2 missions x 3 terrains x 3 seeds on 1 and 2
workers and on a Dask LocalCluster give identical tables; a crashing run is an error row shown in the
report; golden summary table; interruption and resume; time limit; a dying worker; bad input;
the report in a real browser (Chromium, headless)."""

from __future__ import annotations

import itertools
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
import zlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pandas as pd
import pytest

from rocky7.cli import main
from rocky7.harness import results as R
from rocky7.harness.batch import BatchPlan, run_batch
from rocky7.harness.stats import format_summary, success_table
from test_batch_runners import CRASH_SEED, CRASH_TERRAIN, crash_one, die_seed0, hang_seed0, order_noting, \
    slow_synthetic, synthetic_run

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ("tests/data/missions/batch_short.r7", "tests/data/missions/batch_turn.r7")
TERRAINS = ("mars_nominal", "vl1", "vl2")
SEEDS = (0, 1, 2)
PLAN = BatchPlan(missions=MISSIONS, terrains=TERRAINS, seeds=SEEDS, perception="oracle")


@pytest.fixture(scope="module")
def batches(tmp_path_factory):
    """The same batch (one run of it crashes on purpose) on 1 worker, 2 workers and a Dask LocalCluster."""
    from dask.distributed import LocalCluster

    base = tmp_path_factory.mktemp("batches")
    out = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)
        # The 1-worker batch uses one core: run it beside the others (a thread of this process) to keep
        # the suite short; each batch has its own folder, its own workers.
        with ThreadPoolExecutor(1) as side:
            one = side.submit(run_batch, PLAN, base / "one", jobs=1, run_fn=crash_one, progress=False)
            out["two"] = run_batch(PLAN, base / "two", jobs=2, run_fn=crash_one, progress=False, report=False)
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=None) as cluster:
                out["dask"] = run_batch(PLAN, base / "dask", scheduler=cluster.scheduler_address,
                                        run_fn=crash_one, progress=False, report=False)
            out["one"] = one.result()
    return out


@pytest.mark.slow
def test_every_combination_once(batches):
    df = R.read_results(batches["one"].results_csv)
    expected = sorted(itertools.product(MISSIONS, TERRAINS, SEEDS))
    assert list(zip(df["mission"], df["terrain"], df["seed"])) == expected
    assert set(df["perception"]) == {"oracle"}
    assert df["run_dir"].map(lambda d: (batches["one"].out_dir / d / "summary.json").is_file()).all()


@pytest.mark.slow
@pytest.mark.parametrize("other", ["two", "dask"])
def test_identical_tables_whatever_the_workers(batches, other):
    a = R.comparable(R.read_results(batches["one"].results_csv))
    b = R.comparable(R.read_results(batches[other].results_csv))
    pd.testing.assert_frame_equal(a, b)
    # and the simulator really ran: distances driven differ between terrains/seeds, are not all zero
    ok = a[a["status"] != "error"]
    assert (ok["distance_m"] > 0.5).all() and ok["distance_m"].nunique() > 1
    # byte-identical on one machine (issue 12): every run's event log and summary, in other processes
    one, two = batches["one"].out_dir, batches[other].out_dir
    for rel in ok["run_dir"]:
        assert (one / rel / "events.jsonl").read_bytes() == (two / rel / "events.jsonl").read_bytes(), rel
        sa, sb = (json.loads((d / rel / "summary.json").read_text()) for d in (one, two))
        for s in (sa, sb):
            s.pop("wall_time_s")
            assert Path(s.pop("run_dir")).name == Path(rel).name  # each batch's own folder
        assert sa == sb, rel


@pytest.mark.slow
def test_each_row_records_the_machine_that_produced_it(batches):
    from rocky7.provenance import machine_info

    df = R.read_results(batches["two"].results_csv)
    m = machine_info()
    assert m["cpu"] and m["numpy"][0].isdigit() and m["opencv"][0].isdigit()
    assert (df["machine_cpu"] == m["cpu"]).all()  # error rows too: the machine that tried
    assert (df["numpy_version"] == m["numpy"]).all() and (df["opencv_version"] == m["opencv"]).all()


@pytest.mark.slow
def test_crashing_run_is_an_error_row_and_the_batch_goes_on(batches):
    o = batches["one"]
    df = R.read_results(o.results_csv)
    err = df[df["status"] == "error"]
    assert list(zip(err["terrain"], err["seed"])) == [(CRASH_TERRAIN, CRASH_SEED)] * 2
    assert err["failure_reason"].str.contains("injected crash for the batch test").all()
    assert (df["status"] != "error").sum() == 16
    log = (o.out_dir / err["run_dir"].iloc[0] / "error.log").read_text()
    assert "Traceback" in log and "RuntimeError: injected crash" in log
    # the report shows it: overview counts, failure table, the run's page with its traceback
    index = o.report_index.read_text()
    assert "injected crash for the batch test" in index
    page = (o.report_index.parent / "runs" / (Path(err["run_dir"].iloc[0]).name + ".html")).read_text()
    assert 'id="error-log"' in page and "RuntimeError: injected crash" in page
    assert 'class="status-error"' in page


@pytest.mark.slow
def test_golden_summary_table(batches, golden):
    df = R.read_results(batches["one"].results_csv)
    table = success_table(df)
    golden("batch/success_table.csv", format_summary(table))
    # independent of the golden: 3 runs per cell, the crash only on vl1
    assert (table["runs"] == 3).all()
    assert table.set_index(["mission", "terrain"])["error"].to_dict() == {
        (m, t): int(t == CRASH_TERRAIN) for m in MISSIONS for t in TERRAINS}


@pytest.mark.slow
def test_report_pages(batches):
    o = batches["one"]
    index = o.report_index.read_text()
    assert index.count("<svg") >= 2  # terrain chart + at least one metric plot
    for section in ('id="success-table"', 'id="failure-table"', 'id="runs-table"', 'id="terrain-chart"'):
        assert section in index
    _no_external_assets(index)
    pages = sorted((o.report_index.parent / "runs").glob("*.html"))
    assert len(pages) == 18
    ok = R.read_results(o.results_csv).query("status == 'success'").iloc[0]
    page = (o.report_index.parent / "runs" / (Path(ok["run_dir"]).name + ".html")).read_text()
    assert "data:image/png;base64," in page  # the trajectory picture, embedded
    assert 'id="events-table"' in page and "<table" in page.split('id="events-table"')[1]
    _no_external_assets(page)


def _no_external_assets(page: str) -> None:
    """Self-contained: nothing is loaded from elsewhere (no src/href to a URL or file, no script)."""
    import re

    refs = re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', page) + re.findall(r"url\(([^)]*)\)", page)
    external = [r for r in refs if not (r.startswith(("data:", "#")) or r.endswith(".html"))]
    assert external == []
    assert "<script" not in page and "@import" not in page


@pytest.mark.slow
def test_report_command_and_compare(batches, tmp_path, capsys):
    o = batches["one"]
    assert main(["report", str(o.out_dir), "-o", str(tmp_path / "rep")]) == 0
    assert (tmp_path / "rep" / "index.html").is_file()
    assert main(["compare", str(o.out_dir), str(batches["two"].out_dir), "-o", str(tmp_path / "cmp")]) == 0
    out = capsys.readouterr().out
    assert " *" not in out.split("* :")[0]  # the same batch twice: nothing marked
    assert (tmp_path / "cmp" / "compare.html").is_file()


# ------------------------------------------------------------------------------------------ interruption


def _rows(p: Path) -> list[str]:
    return [ln for ln in p.read_text().splitlines() if ln.strip()] if p.exists() else []


@pytest.mark.slow
def test_interrupted_batch_resumes_every_run_exactly_once(tmp_path):
    out = tmp_path / "b"
    cmd = [sys.executable, "-m", "rocky7.cli", "batch", MISSIONS[0], "--terrains", "vl2", "--seeds", "0-5",
           "--jobs", "1", "--perception", "oracle", "--out", str(out), "--quiet", "--no-report"]
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    jsonl = out / "results.jsonl"
    deadline = time.monotonic() + 120
    while len(_rows(jsonl)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the batch and its workers, without warning
    proc.wait()
    before = _rows(jsonl)
    assert 2 <= len(before) < 6, proc.stderr.read().decode()
    with open(jsonl, "ab") as fh:  # and as if the kill had come in the middle of writing a row
        fh.write(b'{"mission": "tests/data/missions/batch_short.r7", "terrain": "vl2", "se')
    assert main(cmd[3:]) == 0
    after = _rows(jsonl)
    assert after[: len(before)] == before  # nothing recorded before is lost or rewritten
    keys = [(json.loads(r)["terrain"], json.loads(r)["seed"]) for r in after]
    assert sorted(keys) == [("vl2", s) for s in range(6)]  # every run exactly once
    df = R.read_results(out)
    assert df["seed"].tolist() == list(range(6))
    # running the finished batch again runs nothing
    mtime = jsonl.stat().st_mtime_ns
    assert main(cmd[3:]) == 0
    assert _rows(jsonl) == after and jsonl.stat().st_mtime_ns == mtime


def test_resume_runs_only_what_is_missing(tmp_path):
    plan = BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=tuple(range(4)), perception="oracle")
    first = run_batch(BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=(0, 2), perception="oracle"),
                      tmp_path, jobs=1, run_fn=slow_synthetic, progress=False, report=False)
    assert first.ran == 2
    second = run_batch(plan, tmp_path, jobs=2, run_fn=synthetic_run, progress=False, report=False)
    assert (second.ran, second.skipped) == (2, 2)
    assert second.table["seed"].tolist() == [0, 1, 2, 3]


def test_the_runs_of_one_terrain_and_seed_run_one_after_another(tmp_path):
    """The batch hands its runs out terrain and seed first (batch.run_order), so every mission on a terrain and
    seed follows the first, which generated the terrain, and reads it from the terrain cache; the table keeps
    mission order.  On one worker the runs start in the order they are handed out."""
    plan = BatchPlan(missions=("b.r7", "a.r7"), terrains=("vl2", "vl1"), seeds=(1, 0), perception="oracle")
    o = run_batch(plan, tmp_path, jobs=1, run_fn=order_noting, progress=False, report=False)
    started = [tuple(ln.split()) for ln in (tmp_path / "started.txt").read_text(encoding="utf-8").splitlines()]
    assert started == [("vl1", "0", "a.r7"), ("vl1", "0", "b.r7"), ("vl1", "1", "a.r7"), ("vl1", "1", "b.r7"),
                       ("vl2", "0", "a.r7"), ("vl2", "0", "b.r7"), ("vl2", "1", "a.r7"), ("vl2", "1", "b.r7")]
    assert list(zip(o.table["mission"], o.table["terrain"], o.table["seed"])) == [
        ("a.r7", "vl1", 0), ("a.r7", "vl1", 1), ("a.r7", "vl2", 0), ("a.r7", "vl2", 1),
        ("b.r7", "vl1", 0), ("b.r7", "vl1", 1), ("b.r7", "vl2", 0), ("b.r7", "vl2", 1)]


# ------------------------------------------------------------------------------- limits and dead workers


def test_run_over_its_time_limit_is_an_error_row(tmp_path):
    plan = BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=(0, 1), perception="oracle", time_limit=0.5)
    t0 = time.monotonic()
    o = run_batch(plan, tmp_path, jobs=2, run_fn=hang_seed0, progress=False, report=False)
    assert time.monotonic() - t0 < 30
    df = o.table.set_index("seed")
    assert df.loc[0, "status"] == "error"
    assert df.loc[0, "failure_reason"] == "wall-time limit of 0.5 s exceeded"
    assert df.loc[0, "wall_time_s"] >= 0.5
    assert "RunTimeout" in (tmp_path / df.loc[0, "run_dir"] / "error.log").read_text()
    expected = synthetic_run(plan.specs()[1], None)
    assert df.loc[1, "status"] == expected.status and df.loc[1, "distance_m"] == expected.distance_m


def test_a_dying_worker_is_found_and_recorded(tmp_path):
    plan = BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=(0, 1, 2, 3), perception="oracle")
    o = run_batch(plan, tmp_path, jobs=2, run_fn=die_seed0, progress=False, report=False)
    df = o.table.set_index("seed")
    assert df.loc[0, "status"] == "error"
    assert "worker process died" in df.loc[0, "failure_reason"]
    for s in (1, 2, 3):
        exp = synthetic_run(plan.specs()[s], None)
        assert (df.loc[s, "status"], df.loc[s, "sim_time_s"]) == (exp.status, exp.sim_time_s)


# ------------------------------------------------------------------------------------------- bad input


def _known_terrains() -> list[str]:
    return sorted(p.stem for p in (ROOT / "terrains").glob("*.toml"))


def test_unknown_terrain_lists_the_known_ones(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["batch", MISSIONS[0], "--terrains", "vl1,vl9", "--seeds", "0", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("rocky7: error: unknown terrain 'vl9'; known terrains: " + ", ".join(_known_terrains()))
    assert not out.exists()


def test_mission_that_does_not_compile_refuses_to_start(tmp_path, capsys):
    bad = "tests/bad/syntax_keyword.r7"
    out = tmp_path / "b"
    assert main(["batch", MISSIONS[0], bad, "--terrains", "vl1", "--seeds", "0", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}: the mission does not compile, so the batch did not start" in err
    assert f"{bad}:" in err.split("did not start:")[1] and ": error:" in err.split("did not start:")[1]
    assert not out.exists()
    assert main(["batch", "tests/data/missions/nope.r7", "--seeds", "0", "--out", str(out)]) == 1
    assert "nope.r7" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("seeds", ["0-x", "5-3", "", "1,,2", "-1"])
def test_bad_seed_syntax_is_a_usage_error(seeds, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["batch", MISSIONS[0], f"--seeds={seeds}"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "usage: rocky7 batch" in err and "--seeds" in err and "A-B" in err


@pytest.mark.parametrize("args", [["--jobs", "0"], ["--time-limit", "-3"], ["--perception", "lidar"]])
def test_bad_options_are_usage_errors(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["batch", MISSIONS[0], *args])
    assert exc.value.code == 2


def test_unreachable_scheduler_is_a_clear_error(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a port with nobody listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "b"
    code = main(["batch", MISSIONS[0], "--terrains", "vl1", "--seeds", "0", "--out", str(out),
                 "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"])
    assert code == 1
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------- real browser

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
CHROME_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars"]


def _chromium(args: list[str], profile: Path) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, *CHROME_FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
                           *args], capture_output=True, timeout=120)


def _console_errors(stderr: bytes) -> list[str]:
    # Chromium logs the page's console as "...:CONSOLE(line)] "message", source: URL (line)"
    lines = stderr.decode("utf-8", "replace").splitlines()
    return [ln for ln in lines if "CONSOLE" in ln or "Uncaught" in ln or "Failed to load resource" in ln]


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", data[16:24])
    return w, h


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian package `chromium`): "
                    "the report is not opened in a real browser")
def test_report_renders_in_chromium(batches, tmp_path):
    o = batches["one"]
    rep = o.report_index.parent
    df = R.read_results(o.results_csv)
    ok = df.query("status == 'success'").iloc[0]
    run_page = rep / "runs" / (Path(ok["run_dir"]).name + ".html")
    # control: the console check sees what a page logs (so an empty list below means something)
    control = tmp_path / "control.html"
    control.write_text('<!DOCTYPE html><html><head><link rel="icon" href="data:,"></head><body>'
                       '<script>console.error("control message")</script></body></html>')
    res = _chromium(["--dump-dom", control.as_uri()], tmp_path / "prof-control")
    assert any("control message" in ln for ln in _console_errors(res.stderr))
    shots = ROOT / "reports" / "test-screenshots"
    shots.mkdir(parents=True, exist_ok=True)
    for name, page, must in [
        ("overview", o.report_index, ['id="success-table"', 'id="runs-table"', "<svg"]),
        ("run", run_page, ['id="summary-table"', 'id="events-table"', '<img src="data:image/png;base64,']),
    ]:
        dom = _chromium(["--dump-dom", page.as_uri()], tmp_path / f"prof-{name}")
        assert dom.returncode == 0, dom.stderr.decode()[-2000:]
        text = dom.stdout.decode("utf-8")
        for m in must:
            assert m in text, f"{name}: {m} not in the page the browser built"
        assert "<table" in text.split(must[0])[1][:500]  # the table is there, parsed as a table
        assert _console_errors(dom.stderr) == [], f"{name}: console errors"
        shot = tmp_path / f"{name}.png"
        res = _chromium([f"--screenshot={shot}", "--window-size=1280,1600", page.as_uri()], tmp_path / f"shot-{name}")
        assert res.returncode == 0 and shot.is_file(), res.stderr.decode()[-2000:]
        assert _console_errors(res.stderr) == [], f"{name}: console errors"
        assert _png_size(shot) == (1280, 1600)
        assert len(zlib.compress(shot.read_bytes())) > 20_000  # a page with plots, not a blank image
        shutil.copy(shot, shots / f"batch-report-{name}.png")


def test_a_rocky7_folder_in_the_working_directory_does_not_shadow_the_workers_code(tmp_path):
    """`rocky7 batch` started where another checkout's `rocky7` package lies: Python 3.11's fork server puts the
    working directory first on its path (CPython gh-117378), so what it preloaded came from there and every worker
    ran that code; here the other checkout's harness cannot be imported, so no worker could read its run function
    (every run an error).  The pool now preloads nothing when the working directory holds such a package, the
    workers import after they have the parent's path, and the runs are those of the same batch run elsewhere.  (In
    a process of its own: a process's fork server is started once, by its first pool.)"""
    other = tmp_path / "other_checkout"
    (other / "rocky7" / "harness").mkdir(parents=True)
    (other / "rocky7" / "__init__.py").write_text("", encoding="utf-8")
    (other / "rocky7" / "harness" / "__init__.py").write_text("", encoding="utf-8")
    (other / "rocky7" / "harness" / "summary.py").write_text('raise ImportError("the other checkout")\n',
                                                             encoding="utf-8")
    exe = Path(sys.executable).parent / "rocky7"  # the console script: its own folder first on its path
    tables = {}
    for name, cwd in (("clean", tmp_path), ("shadowed", other)):
        out = tmp_path / name
        subprocess.run([str(exe), "batch", str(ROOT / MISSIONS[0]), "--terrains", "mars_nominal", "--seeds", "0-1",
                        "--perception", "oracle", "--jobs", "2", "--no-report", "--quiet", "--out", str(out)],
                       cwd=cwd, check=True, capture_output=True, timeout=600)
        tables[name] = pd.read_csv(out / "results.csv")
    cols = ["mission", "terrain", "seed", "status", "failure_reason", "sim_time_s"]
    assert (tables["shadowed"]["status"] == "success").all(), tables["shadowed"]["failure_reason"].tolist()
    pd.testing.assert_frame_equal(tables["shadowed"][cols], tables["clean"][cols])


def test_the_batch_records_its_code_and_says_when_a_resumed_folder_was_made_by_other_code(tmp_path):
    """batch.json records the code that ran (the package's version; from a git checkout its commit, as git itself
    reports it, and whether rocky7/ or dsl/ differ from it).  A batch resumed in a folder whose runs other code made
    says so (the table then mixes the two), still runs, and records the other code as earlier; the same code resumed
    says nothing of it.  The report's header names both."""
    from importlib import metadata

    from test_batch_runners import synthetic_run

    said: list[str] = []
    plan = BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=(0, 1), perception="oracle")
    run_batch(plan, tmp_path, jobs=1, run_fn=synthetic_run, progress=False, report=False, log=said.append)
    doc = json.loads((tmp_path / "batch.json").read_text(encoding="utf-8"))
    code = doc["code"]
    assert code["version"] == metadata.version("rocky7")
    git = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if git.returncode == 0 and (ROOT / "rocky7").resolve() == Path(__import__("rocky7").__file__).resolve().parent:
        assert code["commit"] == git.stdout.strip() and isinstance(code["modified"], bool)
    more = BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=(0, 1, 2), perception="oracle")
    run_batch(more, tmp_path, jobs=1, run_fn=synthetic_run, progress=False, report=False, log=said.append)
    assert not any("were made by" in m for m in said)  # the same code
    doc["code"] = {"version": "0.0.1", "commit": "0" * 40, "modified": False}
    (tmp_path / "batch.json").write_text(json.dumps(doc), encoding="utf-8")
    again = BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=(0, 1, 2, 3), perception="oracle")
    o = run_batch(again, tmp_path, jobs=1, run_fn=synthetic_run, progress=False, report=False, log=said.append)
    warned = [m for m in said if "were made by" in m]
    assert len(warned) == 1 and "the 3 runs of it" in warned[0] and "rocky7 0.0.1 (commit 00000000)" in warned[0]
    assert "use a new --out" in warned[0] and o.ran == 1
    doc = json.loads((tmp_path / "batch.json").read_text(encoding="utf-8"))
    assert doc["code"] == code and doc["earlier_code"] == [{"version": "0.0.1", "commit": "0" * 40, "modified": False}]
    # the report says which code ran the batch, and that it holds runs of the other too
    from rocky7.harness.report import write_report

    index = write_report(tmp_path, tmp_path / "report").read_text(encoding="utf-8")
    made = index.split('<span id="made-by">')[1].split("</span>")[0]
    assert made.startswith(f"run by rocky7 {code['version']}")
    assert made.endswith("; earlier runs by rocky7 0.0.1 (commit 00000000)")
