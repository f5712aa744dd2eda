"""Mission runs end to end: dig.r7's driving part on `flat` and `mars_nominal` (stereo), determinism from the
seed, the run folder's contents, the science ops that are not yet supported, and `rocky7 run` in-process."""

from __future__ import annotations

import json
import math

import pytest

from rocky7.cli import main
from rocky7.commands import CommandQueue
from rocky7.harness.summary import RunSummary
from rocky7.rover import executive as X
from run_util import ROOT, RUN_FILES, nav_states, read_events, run, trajectory

SCIENCE_OPS = ("calibrate_spectrometer", "spectrometer", "laser", "dig", "dump", "bury_seismometer", "image")


def driving_part(tmp_path):
    """dig.r7 without its science statements (image, dig, dump): localize, goto patch, return to lander."""
    src = (ROOT / "missions" / "dig.r7").read_text(encoding="utf-8").splitlines()
    keep = [ln for ln in src if not ln.strip().startswith(("image", "dig ", "dump"))]
    p = tmp_path / "dig_drive.r7"
    p.write_text("\n".join(keep) + "\n", encoding="utf-8")
    return p


def check_folder(d, s):
    for f in RUN_FILES:
        assert (d / f).is_file() and (d / f).stat().st_size > 0, f
    assert (d / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert RunSummary.from_json((d / "summary.json").read_text()) == s
    q = CommandQueue.from_json((d / "queue.json").read_text())
    assert len(q.commands) == s.commands_total
    for e in read_events(d):
        assert {"t", "machine", "event", "command", "src"} <= set(e)
        if e["command"] is not None:
            assert e["src"].startswith(str(q.source)) and e["src"].count(":") >= 2


@pytest.mark.slow
@pytest.mark.parametrize("terrain", ["flat", "mars_nominal"])
def test_dig_driving_part_is_deterministic(tmp_path, terrain):
    m = driving_part(tmp_path)
    a, ev, da = run(tmp_path, m, terrain, perception="stereo", seed=7, out="a")
    b, _, db = run(tmp_path, m, terrain, perception="stereo", seed=7, out="b")
    assert a.status == "success", a.failure_reason
    assert (da / "events.jsonl").read_bytes() == (db / "events.jsonl").read_bytes()
    assert (da / "trajectory.csv").read_bytes() == (db / "trajectory.csv").read_bytes()
    check_folder(da, a)
    assert a.commands_done == a.commands_total == 3 and a.stereo_frames > 10
    # out to the patch (8.5, 4.5) and back to the lander's approach point (7.5, 2.5): at least the two
    # straight lines less the two tolerances (0.4 m and 0.25 m)
    line = math.hypot(1.0, 2.0)
    assert a.distance_m > 2 * line - 0.65
    tr = trajectory(da)
    assert math.hypot(tr[-1, 2] - 7.5, tr[-1, 3] - 2.5) < 0.25 + 0.15
    assert 0 < a.path_efficiency <= 1.0
    assert a.energy_Wh > 0 and a.sim_time_s > 60
    assert nav_states(ev).count("arrived") == 2
    # another seed is another run
    c, _, dc = run(tmp_path, m, terrain, perception="stereo", seed=8, out="c")
    assert (dc / "events.jsonl").read_bytes() != (da / "events.jsonl").read_bytes()


def test_dig_stops_at_the_first_science_op_until_its_handler_exists(tmp_path, monkeypatch):
    for op in SCIENCE_OPS:
        monkeypatch.delitem(X._REGISTRY, op, raising=False)
    monkeypatch.setattr(X, "HANDLER_MODULES", ())
    s, ev, d = run(tmp_path, ROOT / "missions" / "dig.r7", "flat", seed=7)
    assert s.status == "failed"
    assert s.failure_reason == "not yet supported: image (the science issue)"
    assert (s.failed_command, s.failed_op) == (3, "image")
    assert s.failed_source.endswith("dig.r7:16:1")
    assert s.commands_done == 2 and s.commands_total == 6
    check_folder(d, s)
    last = [e for e in ev if e["machine"] == "executive"][-1]
    assert last["to"] == "aborted" and last["src"] == s.failed_source


def test_cli_run_prints_a_summary_and_the_folder(tmp_path, capsys):
    m = driving_part(tmp_path)
    out = tmp_path / "cli"
    code = main(["run", str(m), "--terrain", "flat", "--perception", "oracle", "--out", str(out), "--no-progress"])
    text = capsys.readouterr().out
    assert code == 0
    assert "status      success" in text and "commands    3/3 done" in text
    assert "oracle (ground truth)" in text and f"run folder  {out}/" in text
    assert json.loads((out / "summary.json").read_text())["status"] == "success"


def test_cli_run_failed_mission_exits_1_with_the_reason(tmp_path, capsys, monkeypatch):
    monkeypatch.delitem(X._REGISTRY, "image", raising=False)
    monkeypatch.setattr(X, "HANDLER_MODULES", ())
    code = main(["run", str(ROOT / "missions" / "dig.r7"), "--terrain", "flat", "--perception", "oracle",
                 "--out", str(tmp_path / "f"), "--no-progress"])
    assert code == 1
    assert "failed: not yet supported: image (the science issue)" in capsys.readouterr().out


def test_cli_run_bad_input_exits_1_without_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.r7"
    bad.write_text('mission "x"\ngoto (1 m, 2 m) within 20\n', encoding="utf-8")
    assert main(["run", str(bad), "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert "bad.r7:2:" in err and "Traceback" not in err
    m = driving_part(tmp_path)
    assert main(["run", str(m), "--terrain", "no_such_terrain", "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("rocky7: error:") and "no_such_terrain" in err and "Traceback" not in err
    assert main(["run", str(m), "--seed", "-3", "--no-progress"]) == 1
    assert main(["run", str(m), "--fault", "warp_drive=1", "--no-progress"]) == 1
    assert "unknown fault" in capsys.readouterr().err
