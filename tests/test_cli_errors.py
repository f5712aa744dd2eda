"""Every sub-command: an output path that cannot be written is one clear message and exit 1, never a traceback."""

from __future__ import annotations

import pytest

from rocky7.cli import main

BAD = "/proc/rocky7-cannot-write-here"


@pytest.mark.parametrize("argv", [
    ["stereo", "vl1", "--seed", "1", "--pose", "7", "5", "1.57", "-o", BAD],
    ["terrain", "flat", "-o", BAD],
    ["run", "tests/data/missions/batch_short.r7", "--terrain", "flat", "--perception", "oracle", "--out", BAD],
    ["batch", "tests/data/missions/batch_short.r7", "--terrains", "flat", "--seeds", "0", "--out", BAD, "-q"],
    ["compile", "missions/dig.r7", "-o", BAD + "/q.json"],
])
def test_unwritable_output_is_a_clear_error(argv, capsys):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "rocky7: error: " in err and BAD in err
    assert "Traceback" not in err


def test_run_with_a_bad_terrain_file_is_one_message_before_anything_runs(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n', encoding="utf-8")
    out = tmp_path / "run"
    assert main(["run", "missions/dig.r7", "--terrain", str(bad), "--no-progress", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {bad}: key 'name': unknown key" in err and "Traceback" not in err
    assert not out.exists()  # nothing ran
