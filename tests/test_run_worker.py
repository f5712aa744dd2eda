"""Where a run's figures are drawn (rocky7.draw.pictures): a background process writes the same files,
raises a drawing's error at close, and loses no picture when it dies."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rocky7.draw.pictures import BackgroundPictures, InlinePictures, make_pictures
from rocky7.draw.science_run import draw_hole
from rocky7.worker import WORKER_ENV
from rocky7.world.science import HolePatch


def _patch() -> HolePatch:
    before = np.zeros((30, 40), np.float32)
    after = before.copy()
    after[10:20, 15:25] -= 0.03  # a 3 cm deep square hole
    return HolePatch(before=before, after=after, x0=1.0, y0=2.0, resolution=0.01, x=1.2, y=2.15)


def die_in_a_child(path: str) -> None:
    """Draws nothing and kills the process when run in a worker; draws when run in the test."""
    if os.environ.get(WORKER_ENV) == "1":
        os._exit(3)
    Path(path).write_text("drawn here", encoding="utf-8")


def test_background_pictures_are_the_inline_pictures_byte_for_byte(tmp_path: Path) -> None:
    inline = InlinePictures()
    inline.draw(draw_hole, _patch(), tmp_path / "a.png", title="hole")
    inline.close()
    bg = BackgroundPictures()
    bg.draw(draw_hole, _patch(), tmp_path / "b.png", title="hole")
    bg.close()
    a, b = (tmp_path / "a.png").read_bytes(), (tmp_path / "b.png").read_bytes()
    assert a[:8] == b"\x89PNG\r\n\x1a\n" and len(a) > 10_000
    assert a == b


def test_a_drawing_error_is_raised_at_close_after_the_other_pictures(tmp_path: Path) -> None:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x", encoding="utf-8")
    bg = BackgroundPictures()
    bg.draw(draw_hole, _patch(), blocker / "hole.png")  # its folder cannot be made: a file is in the way
    bg.draw(draw_hole, _patch(), tmp_path / "ok.png")
    with pytest.raises(OSError):
        bg.close()
    assert (tmp_path / "ok.png").stat().st_size > 10_000  # the good picture was still written


def test_pictures_of_a_dead_worker_are_drawn_here(tmp_path: Path) -> None:
    bg = BackgroundPictures()
    bg.draw(die_in_a_child, str(tmp_path / "first.txt"))
    bg.draw(draw_hole, _patch(), tmp_path / "after.png")
    bg.close()
    assert (tmp_path / "first.txt").read_text(encoding="utf-8") == "drawn here"
    assert (tmp_path / "after.png").stat().st_size > 10_000


def test_make_pictures(monkeypatch: pytest.MonkeyPatch) -> None:
    assert isinstance(make_pictures("inline"), InlinePictures)
    with pytest.raises(ValueError, match="inline"):
        make_pictures("sideways")

    def no_children(self: BackgroundPictures, worker: object = None) -> None:
        raise AssertionError("daemonic processes are not allowed to have children")

    monkeypatch.setattr(BackgroundPictures, "__init__", no_children)
    assert isinstance(make_pictures("background"), InlinePictures)  # e.g. inside a batch worker


# --- `rocky7 run` with its worker (rocky7.worker) and without

def test_a_run_with_its_worker_is_the_run_without_byte_for_byte(tmp_path: Path) -> None:
    from run_util import write_mission

    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    m = write_mission(tmp_path, "goto (3 m, 2.5 m)\ndig (3.2 m, 2.5 m) depth 2 cm\n")
    for name, bg in (("inline", False), ("worker", True)):
        s = run_mission(RunSpec(str(m), terrain="flat", seed=1, perception="oracle"), tmp_path / name,
                        background=bg)
        assert s.status == "success", s.failure_reason
    files = sorted(p.name for p in (tmp_path / "inline").iterdir())
    assert files == sorted(p.name for p in (tmp_path / "worker").iterdir())
    assert {"hole-2.png", "arm-2.png", "trajectory.png", "events.jsonl"} <= set(files)
    for f in files:
        if f != "summary.json":  # it holds the wall time
            assert (tmp_path / "inline" / f).read_bytes() == (tmp_path / "worker" / f).read_bytes(), f


def test_a_bad_terrain_file_in_a_run_is_a_bad_input_error_with_its_whole_message(tmp_path: Path) -> None:
    from run_util import write_mission

    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[rocks]\nk = -1\n', encoding="utf-8")
    m = write_mission(tmp_path, "goto (3 m, 2 m)\n")
    reasons = []
    for name, bg in (("inline", False), ("worker", True)):
        s = run_mission(RunSpec(str(m), terrain=str(bad), seed=0, perception="oracle"), tmp_path / name,
                        background=bg)
        assert s.status == "error"
        reasons.append(s.failure_reason)
    assert reasons[0] == reasons[1] and reasons[0].startswith("bad input: ") and "bad.toml" in reasons[0]
    assert "known keys" in reasons[0]  # the hint too


def test_a_job_the_worker_cannot_read_is_an_error_at_close_and_the_next_job_still_runs(tmp_path: Path) -> None:
    from rocky7.worker import WorkerProcess

    w = WorkerProcess()
    try:
        bad = w.submit(_Unreadable().draw)  # pickles here, fails to unpickle in the worker
        good = w.submit(str.upper, "ok")
        assert bad is not None and good is not None
        with pytest.raises(RuntimeError, match="could not read a job"):
            bad.result()
        assert good.result() == (True, "OK")
    finally:
        w.close()


class _Unreadable:
    """An object whose unpickling fails (as a job whose module the worker cannot import would)."""

    def __reduce__(self):  # noqa: ANN204
        return (_fail, ())

    def draw(self) -> None:
        pass


def _fail() -> None:
    raise ImportError("no such module in the worker")


def test_run_says_when_it_compiled_a_kernel(tmp_path: Path, capsys: pytest.CaptureFixture,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    import rocky7.cache_files as cache_files
    import rocky7.run_cli as run_cli
    from rocky7.cli import main

    from run_util import write_mission

    m = write_mission(tmp_path, "goto (2.6 m, 2 m)\n")
    args = ["run", str(m), "--no-progress", "--no-worker", "--out", str(tmp_path / "r")]
    assert main(args) == 0
    capsys.readouterr()
    monkeypatch.setattr(run_cli, "_NOTED", set())
    monkeypatch.setattr(cache_files, "kernels_compiled_here", lambda: [])  # every kernel loaded from numba's cache
    assert main(args) == 0
    assert "rocky7: compiled" not in capsys.readouterr().err
    compiled = [cache_files.Kernel("the stereo matcher's kernel", None, seconds=3.25, cached=True),
                cache_files.Kernel("the rock rasteriser's kernel", None, seconds=2.5, cached=True)]
    monkeypatch.setattr(cache_files, "kernels_compiled_here", lambda: compiled)  # as on the first run after installing
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "rocky7: compiled the stereo matcher's kernel in 3.2 s (once: later runs load it from numba's " \
           "cache)" in err
    assert "rocky7: compiled the rock rasteriser's kernel in 2.5 s" in err
    assert err.count("rocky7: compiled") == 2  # each once

# --- no child outlives `rocky7 run` (issue 12)

def _group_members(pgid: int) -> list[str]:
    """Processes whose process group is ``pgid`` (zombies included), as "PID STATE NAME"."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
        except OSError:
            continue
        name, rest = stat.split("(", 1)[1].rsplit(")", 1)
        state, _ppid, pgrp = rest.split()[:3]
        if int(pgrp) == pgid:
            out.append(f"{d} {state} {name}")
    return out


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux's /proc to list a process group")
def test_rocky7_run_reaps_its_figure_worker_before_it_exits(tmp_path: Path) -> None:
    from run_util import write_mission

    m = write_mission(tmp_path, "goto (3 m, 2 m)\n")
    exe = Path(sys.executable).with_name("rocky7")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rocky7.cli"]
    p = subprocess.Popen([*cmd, "run", str(m), "--terrain", "flat", "--perception", "oracle", "--no-progress",
                          "--out", str(tmp_path / "run")], start_new_session=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err.decode()[-2000:]
    assert (tmp_path / "run" / "trajectory.png").stat().st_size > 0  # the worker did draw
    # the command's own process group (start_new_session: its pgid is its pid) is empty once it returned:
    # no worker, no zombie, no helper process left behind
    left = _group_members(p.pid)
    for _ in range(20):  # a process exiting at this very moment is given a moment to go
        if not left:
            break
        time.sleep(0.05)
        left = _group_members(p.pid)
    assert left == []


def test_the_worker_imports_this_rocky7_not_the_working_directorys(tmp_path: Path, monkeypatch) -> None:
    """`python -m rocky7.worker` would look in the working directory first: from a folder holding another
    checkout's `rocky7` package it ran that checkout's worker (here one that exits at once).  It is started with
    -P (Python 3.11+: no working directory on the path)."""
    from rocky7.worker import WorkerProcess

    (tmp_path / "rocky7").mkdir()
    (tmp_path / "rocky7" / "__init__.py").write_text("", encoding="utf-8")
    (tmp_path / "rocky7" / "worker.py").write_text("raise SystemExit(3)  # another checkout's worker\n",
                                                   encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    w = WorkerProcess()
    try:
        job = w.submit(str.upper, "ok")
        assert job is not None and job.result() == (True, "OK")
    finally:
        w.close()
