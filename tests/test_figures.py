"""Figures that cost nothing until someone looks (issue 17): a batch's runs record what their pictures need
(rocky7/draw/recorded.py) and the report draws them.

* The report's pages hold the same pictures as before for the same batch: the same files, the same pixel
  sizes, the content within a tolerance of the pictures today's code drew (tests/golden/report_pictures/,
  made with main's code at c7104dc, re-made on the nav2 branch (issue 13: batch_short now reaches its goal on
  this seed, dig drives another way; and on the nav3 branch: dig drives a shorter way, its close-up and hole
  from there; session 7: batch_short's path straighter with the final approach, same outcome), from the batch below: ``rocky7 batch missions/dig.r7
  tests/data/missions/batch_short.r7 --terrains mars_nominal --seeds 0 --perception oracle``).
* A run drawn later from its folder (``rocky7 figures``) gives the trajectory picture drawn during the run,
  byte for byte.
* A second report of the same runs draws nothing again; a recording that names a function outside
  rocky7.draw, or a path outside its folder, is refused with one message naming the file.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from rocky7.cli import main
from rocky7.harness.batch import BatchPlan, run_batch
from rocky7.harness.run import run_mission
from rocky7.harness.summary import RunSpec

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "golden" / "report_pictures"
MISSIONS = ("missions/dig.r7", "tests/data/missions/batch_short.r7")


def _page_images(page: Path) -> dict[str, np.ndarray]:
    html = page.read_text(encoding="utf-8")
    found = re.findall(r'<img src="data:image/png;base64,([^"]+)" alt="([^"]+)">', html)
    return {alt: cv2.imdecode(np.frombuffer(base64.b64decode(data), np.uint8), cv2.IMREAD_COLOR) for data, alt in found}


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    out = tmp_path_factory.mktemp("figbatch")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(ROOT)
        o = run_batch(BatchPlan(missions=MISSIONS, terrains=("mars_nominal",), seeds=(0,), perception="oracle"),
                      out / "b", jobs=2, progress=False)
    return o


@pytest.mark.slow
def test_batch_runs_record_their_pictures_rather_than_draw_them(batch):
    for d in sorted((batch.out_dir / "runs").iterdir()):
        names = {p.name for p in d.iterdir()}
        assert {"figures.json", "figures.npz"} <= names, d.name
        assert "trajectory.png" not in names and "arm-4.png" not in names and "hole-4.png" not in names
    dig = batch.out_dir / "runs" / "dig-mars_nominal-seed0-oracle"
    assert (dig / "closeup-3.png").is_file()  # an image the rover took: a plain image write, still in the run
    doc = json.loads((dig / "figures.json").read_text())
    assert sorted(e["fn"].split(":")[1] for e in doc["figures"]) == ["draw_arm_pose", "draw_hole", "draw_trajectory"]


@pytest.mark.slow
def test_report_pages_hold_the_pictures_drawn_before(batch):
    pages = batch.report_index.parent / "runs"
    for ref_dir in sorted(REFERENCE.iterdir()):
        imgs = _page_images(pages / f"{ref_dir.name}.html")
        ref = {p.name: cv2.imread(str(p), cv2.IMREAD_COLOR) for p in sorted(ref_dir.glob("*.png"))}
        assert list(imgs) == sorted(ref, key=lambda n: (n != "trajectory.png", n)), ref_dir.name  # same files, order
        for name, want in ref.items():
            got = imgs[name]
            assert got.shape == want.shape, (ref_dir.name, name)
            diff = np.abs(got.astype(np.int16) - want.astype(np.int16))
            # the same drawing: at most a few anti-aliased pixels apart
            assert diff.mean() < 0.5 and (diff > 64).mean() < 0.002, (ref_dir.name, name, diff.mean())


@pytest.mark.slow
def test_a_second_report_draws_nothing_again(batch, tmp_path):
    from rocky7.harness.report import FIGURE_CACHE, write_report

    cache = batch.report_index.parent / FIGURE_CACHE
    drawn = {p: p.stat().st_mtime_ns for p in cache.rglob("*.png")}
    assert len(drawn) == 4  # dig: arm, hole, trajectory; batch_short: trajectory
    write_report(batch.out_dir, batch.report_index.parent)
    assert {p: p.stat().st_mtime_ns for p in cache.rglob("*.png")} == drawn


def test_a_run_drawn_later_gives_the_picture_drawn_during_the_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    spec = RunSpec(mission=MISSIONS[1], terrain="vl1", seed=2, perception="oracle")
    run_mission(spec, tmp_path / "now")
    run_mission(spec, tmp_path / "later", figures="record")
    assert not (tmp_path / "later" / "trajectory.png").exists()
    assert main(["figures", str(tmp_path / "later")]) == 0
    assert "trajectory.png" in capsys.readouterr().out
    assert (tmp_path / "later" / "trajectory.png").read_bytes() == (tmp_path / "now" / "trajectory.png").read_bytes()
    # the report's way (the rock map kept across runs of a terrain and seed) gives the same pixels
    from rocky7.draw import run_figs
    from rocky7.draw.recorded import draw_recorded

    for n in range(2):  # the second over the kept map
        draw_recorded(tmp_path / "later", tmp_path / f"shared{n}",
                      substitute={run_figs.draw_trajectory: run_figs.draw_trajectory_shared})
        a = cv2.imread(str(tmp_path / f"shared{n}" / "trajectory.png"))
        b = cv2.imread(str(tmp_path / "now" / "trajectory.png"))
        assert a.shape == b.shape and np.array_equal(a, b)


def test_a_hostile_recording_is_refused_naming_the_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    d = tmp_path / "run"
    run_mission(RunSpec(mission=MISSIONS[1], terrain="vl1", seed=2, perception="oracle"), d, figures="record")
    doc = json.loads((d / "figures.json").read_text())
    first = doc["figures"][0]
    for bad, said in ((dict(first, fn="os:system"), "not a drawing function of rocky7.draw"),
                      (dict(first, fn="rocky7.draw.run_figs:np.savetxt"), "not a drawing function of rocky7.draw"),
                      (dict(first, args=[first["args"][0], first["args"][1], str(tmp_path / "escape.png")]),
                       "not a path inside its folder"),
                      (dict(doc["figures"][0], args=[{"__path__": "../../escape.png"}]), "leaves its folder"),
                      (dict(doc["figures"][0], args=[{"__dataclass__": "subprocess:Popen", "fields": {}}]),
                       "outside rocky7")):
        (d / "figures.json").write_text(json.dumps({**doc, "figures": [bad]}))
        assert main(["figures", str(d)]) == 1
        err = capsys.readouterr().err
        assert "figures.json" in err and said in err and "Traceback" not in err
    assert not (tmp_path / "escape.png").exists()
    assert main(["figures", str(tmp_path)]) == 1  # no recording there
    assert "holds no recorded pictures" in capsys.readouterr().err


def _write_marker(path: Path) -> None:
    path.write_text("drawn")


def test_what_cannot_be_recorded_is_drawn_at_once(tmp_path):
    """A drawing function outside rocky7.draw, or an argument of a kind the recording cannot hold, means the
    picture is drawn at once (as before), never lost; close() then writes only what was recorded."""
    from rocky7.draw.recorded import RecordedPictures

    pics = RecordedPictures(tmp_path)
    pics.draw(_write_marker, tmp_path / "a.txt")  # not a rocky7.draw function
    assert (tmp_path / "a.txt").read_text() == "drawn"
    pics.close()
    assert not (tmp_path / "figures.json").exists()
    from rocky7.draw.science_run import draw_hole

    pics = RecordedPictures(tmp_path)
    with pytest.raises(AttributeError):  # an object the recording cannot hold: drawn now, and it fails now
        pics.draw(draw_hole, object(), tmp_path / "b.png")


def test_draw_many_hands_out_groups_and_returns_each_pairs_outcome_in_order(tmp_path):
    """Six recordings in three groups (a report's terrain-and-seed keys) on two processes: every pair's
    outcome comes back at its own place (here each folder's own reason: none holds a recording)."""
    from rocky7.draw.recorded import draw_many

    pairs = [(tmp_path / f"run{n}", tmp_path / "cache" / f"d{n}") for n in range(6)]
    for folder, _ in pairs:
        folder.mkdir()
    why = draw_many(pairs, jobs=2, groups=["a", "a", "b", "c", "c", "c"])
    assert len(why) == 6
    for n, reason in enumerate(why):
        assert reason is not None and f"run{n}" in reason and all(f"run{m}" not in reason for m in range(6) if m != n)
    assert why == draw_many(pairs, jobs=1)
