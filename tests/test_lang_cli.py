"""`rocky7 check` and `rocky7 compile` in-process through main([...]), and the start-up cost."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rocky7.cli import main
from rocky7.commands import CommandQueue

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "missions").glob("*.r7"))


@pytest.mark.parametrize("mission", MISSIONS)
def test_check_every_mission(mission, capsys):
    assert main(["check", mission]) == 0
    assert "checked 1 file: 0 errors, 0 warnings — ok" in capsys.readouterr().err


def test_check_many_files_and_glob(capsys):
    assert main(["check", "missions/*.r7"]) == 0
    assert f"checked {len(MISSIONS)} files: 0 errors" in capsys.readouterr().err


def test_check_reports_errors_and_exits_1(capsys):
    assert main(["check", "tests/bad/typos.r7", "missions/dig.r7"]) == 1
    err = capsys.readouterr().err
    assert "tests/bad/typos.r7:7:6: error: unknown name `pach`\n    goto pach within 40 cm\n         ^^^^\n" in err
    assert "checked 2 files: 5 errors, 1 warning — failed" in err


def test_warnings_fail_only_with_strict(tmp_path, capsys):
    m = tmp_path / "w.r7"
    m.write_text('mission "w"\nlet unused = 1 m\nlocalize\n')
    assert main(["check", str(m)]) == 0
    assert main(["check", "--strict", str(m)]) == 1
    assert "warning: name `unused` is never used" in capsys.readouterr().err


def test_check_json_output(capsys):
    assert main(["check", "--json", "tests/bad/syntax_unit.r7"]) == 1
    (line,) = capsys.readouterr().out.splitlines()
    d = json.loads(line)
    assert (d["file"], d["line"], d["column"], d["severity"], d["message"]) == (
        "tests/bad/syntax_unit.r7", 3, 26, "error", "unknown unit `ft`")


def test_check_missing_file(capsys):
    assert main(["check", "missions/nope.r7"]) == 1
    assert "missions/nope.r7:1:1: error: no such file" in capsys.readouterr().err


def test_compile_to_stdout_is_the_golden_queue(capsys):
    assert main(["compile", "missions/dig.r7"]) == 0
    out = capsys.readouterr().out
    assert out == (ROOT / "tests/golden/queues/dig.json").read_text(encoding="utf-8")


def test_compile_to_file(tmp_path, capsys):
    out = tmp_path / "q.json"
    assert main(["compile", "missions/marsyard_tour.r7", "-o", str(out)]) == 0
    q = CommandQueue.from_json(out.read_text(encoding="utf-8"))
    assert q.title == "MarsYard tour: the paper's typical test"
    assert f"wrote {len(q.commands)} commands to {out}" in capsys.readouterr().err


def test_compile_is_deterministic(capsys):
    main(["compile", "missions/spectro_survey.r7"])
    a = capsys.readouterr().out
    main(["compile", "missions/spectro_survey.r7"])
    assert capsys.readouterr().out == a


def test_compile_refuses_a_broken_mission(capsys):
    assert main(["compile", "tests/bad/sample_flow.r7"]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "not compiled (3 errors)" in captured.err


def test_compile_to_an_unwritable_place(capsys):
    assert main(["compile", "missions/dig.r7", "-o", "/nonexistent/dir/q.json"]) == 1
    assert "rocky7: error: /nonexistent/dir/q.json: cannot write the queue" in capsys.readouterr().err


@pytest.mark.parametrize("stage, expect", [("tokens", "GOTO\t'goto'"), ("ast", "MissionFile @1:1"),
                                           ("checked", '"terrain": "mars_nominal"')])
def test_dump_stages(stage, expect, capsys):
    assert main(["compile", "missions/dig.r7", "--dump", stage]) == 0
    assert expect in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["--help"], ["check", "--help"], ["compile", "--help"]])
def test_help_explains_itself(argv, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "examples:" in out and "exit status" in out


def test_no_command_is_usage_error(capsys):
    assert main([]) == 2
    assert "usage: rocky7" in capsys.readouterr().err


def test_bad_flag_is_usage_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["check", "--frobnicate", "missions/dig.r7"])
    assert e.value.code == 2


def test_check_does_not_import_the_simulator():
    """`rocky7 check` must start fast: none of the heavy libraries may be imported."""
    code = ("import sys; from rocky7.cli import main; rc = main(['check', 'missions/dig.r7']); "
            "heavy = ['numpy', 'cv2', 'trimesh', 'pymunk', 'pandas', 'matplotlib', 'scipy', 'jinja2']; "
            "print([m for m in heavy if m in sys.modules], rc)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[] 0"
