"""Issue 14, the language's part: each failure found by hostile input, as a regression test named by
its class (numbers, files, cost), with the expected values worked out by hand from dsl/REFERENCE.md's
"Limits" table — never read back from the compiler."""

from __future__ import annotations

import json
import os
import socket
import tracemalloc
from pathlib import Path

import pytest

import dsl.parser as parser_mod
from dsl.compiler import compile_file, compile_text
from lang_util import TERRAINS
from rocky7.cli import main
from rocky7.commands import CommandQueue, FaultPolicy


def comp(body: str):
    return compile_text('mission "t"\n' + body + "\n", "t.r7", known_terrains=TERRAINS)


def errors(body: str) -> list[tuple[int, int, str, str]]:
    r = comp(body)
    return [(d.line, d.column, d.message, d.hint or "") for d in r.errors]


# ---- numbers ------------------------------------------------------------------------------------

LENGTH_HINT = "lengths are at most 1000 m either way"
ANGLE_HINT = "angles are at most 3600 deg (10 turns) either way"
DURATION_HINT = "durations are at most 1,000,000 s (about 11.6 days) either way"
ENERGY_HINT = "energies are at most 100,000 Wh either way"


@pytest.mark.parametrize("body, col, message, hint", [
    # the cases of issue 14 that crashed check (OverflowError, ValueError) or compile (QueueFormatError)
    ("repeat 1e999 { localize }", 8, "the repeat count `1e999` is more than 1,000,000", "1 to 1,000,000"),
    ("localize or retry 1e309", 19, "the number of retries `1e309` is more than 100", "1 to 100"),
    ("terrain flat seed 1e999", 19, "seed `1e999` is too large", "0 to 9,223,372,036,854,775,807"),
    ("turn to 1e999 deg", 9, "`1e999 deg` is out of range for an angle", ANGLE_HINT),
    ("wait 1e999 s", 6, "`1e999 s` is out of range for a duration", DURATION_HINT),
    ("budget time 1e999 s", 13, "`1e999 s` is out of range for a duration", DURATION_HINT),
    ("budget energy 1e999 Wh", 15, "`1e999 Wh` is out of range for an energy", ENERGY_HINT),
    ("start at (7 m, 7 m) heading 1e999 deg", 29, "`1e999 deg` is out of range for an angle", ANGLE_HINT),
    ("goto (7 m, 7 m) within 1e999 m", 24, "`1e999 m` is out of range for a length", LENGTH_HINT),
    ("let far = 1e999 m\ngoto (7 m, 7 m) within far", 11, "`1e999 m` is out of range for a length", LENGTH_HINT),
    ("goto (1e999, 2) m", 7, "`1e999 m` is out of range for a length", LENGTH_HINT),
    ("wait 1e308 h", 6, "`1e308 h` is out of range for a duration", DURATION_HINT),  # finite, inf once in SI
    ("wait " + "9" * 400 + " s", 6, "`" + "9" * 400 + " s` is out of range for a duration", DURATION_HINT),
    ("terrain flat seed 9223372036854775808", 19, "seed `9223372036854775808` is too large", "2^63 - 1"),
    ("repeat 2.5 { localize }", 8, "the repeat count must be a whole number ≥ 1, not `2.5`", "1 to 1,000,000"),
])
def test_numbers_out_of_range_are_errors_at_their_span(body, col, message, hint):
    got = errors(body)
    assert len(got) >= 1
    line, column, msg, h = got[0]
    assert (line, column, msg) == (2, col, message)
    assert hint in h


def test_numbers_site_of_1e999_is_two_errors_one_per_side():
    got = errors("site 1e999 m x 1e999 m")
    assert [(c, m) for _, c, m, _ in got] == [(6, "`1e999 m` is out of range for a length"),
                                              (16, "`1e999 m` is out of range for a length")]


@pytest.mark.parametrize("body", [
    "wait 1000000 s", "wait 16666 min", "turn to 3600 deg", "turn to -3600 deg", "goto (7 m, 7 m) within 1000 m",
    "budget energy 100000 Wh", "budget time 277 h", "repeat 1e6 { }", "localize or retry 100",
])
def test_numbers_at_the_edge_of_their_range_compile(body):
    r = comp(body)
    assert r.ok, [d.format() for d in r.diagnostics]
    json.loads(r.queue.to_json())


@pytest.mark.parametrize("body", ["wait 1000001 s", "turn to 3601 deg", "goto (7 m, 7 m) within 1000.001 m",
                                  "budget energy 100001 Wh", "repeat 1000001 { }", "localize or retry 101"])
def test_numbers_just_past_their_range_are_errors(body):
    assert len(errors(body)) == 1


def test_numbers_seeds_are_exact_integers_never_floats():
    # 9007199254740993 = 2^53 + 1 is the first integer a float cannot hold (it reads as ...992)
    r = comp("terrain flat seed 9007199254740993")
    assert r.ok and r.queue.settings.seed == 2**53 + 1
    text = r.queue.to_json()
    assert '"seed": 9007199254740993' in text
    assert CommandQueue.from_json(text).settings.seed == 2**53 + 1
    top = comp(f"terrain flat seed {2**63 - 1}")
    assert top.ok and top.queue.settings.seed == 9_223_372_036_854_775_807


def test_numbers_counts_are_read_exactly():
    assert len(comp("repeat 3.0 { localize }").queue.commands) == 3
    assert len(comp("repeat 1e1 { localize }").queue.commands) == 10
    r = comp("localize or retry 2.0")
    assert r.queue.commands[0].on_fault == FaultPolicy("retry", 2)


# ---- files --------------------------------------------------------------------------------------


def test_files_devices_are_refused_without_reading_them():
    r = compile_file("/dev/zero")
    assert [(d.line, d.message) for d in r.errors] == [(1, "is a character device, not a mission file")]
    assert compile_file("/dev/urandom").errors[0].message == "is a character device, not a mission file"


def test_files_fifo_socket_and_symlink_loop_are_refused(tmp_path):
    fifo = tmp_path / "f.r7"
    os.mkfifo(fifo)
    assert compile_file(fifo).errors[0].message == "is a named pipe (FIFO), not a mission file"  # no hang
    sock = tmp_path / "s.r7"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock))
    s.close()
    assert compile_file(sock).errors[0].message in ("is a socket, not a mission file",)
    loop = tmp_path / "loop.r7"
    loop.symlink_to("loop.r7")
    assert compile_file(loop).errors[0].message == "a loop of symbolic links"
    link = tmp_path / "zero.r7"
    link.symlink_to("/dev/zero")
    assert compile_file(link).errors[0].message == "is a character device, not a mission file"


def test_files_the_size_cap_is_enforced_while_reading(tmp_path):
    # a sparse file: st_size says 4 MiB + 1, and reading it gives zeros; the cap trips at 4 MiB + 1 bytes
    big = tmp_path / "big.r7"
    with open(big, "wb") as f:
        f.truncate(4 * 2**20 + 1)
    assert compile_file(big).errors[0].message == "the file is larger than 4 MiB, the most a mission may be"
    ok = tmp_path / "ok.r7"
    ok.write_text('mission "t"\n' + "#" * (4 * 2**20 - 22) + "\nlocalize\n")  # 12 + … + 10 bytes: exactly the cap
    assert ok.stat().st_size == 4 * 2**20 and compile_file(ok).ok


def test_files_use_through_fifo_and_symlink_loop(tmp_path):
    os.mkfifo(tmp_path / "lib.r7")
    (tmp_path / "a.r7").symlink_to("b.r7")
    (tmp_path / "b.r7").symlink_to("a.r7")
    m = tmp_path / "m.r7"
    m.write_text('mission "t"\nuse "lib.r7"\nuse "a.r7"\nlocalize\n')
    got = [(d.line, d.column, d.message) for d in compile_file(m).errors]
    assert got == [(2, 5, "cannot use `lib.r7`: is a named pipe (FIFO), not a mission file"),
                   (3, 5, "cannot use `a.r7`: a loop of symbolic links")]


def _mission_with_terrain(folder: Path, name: str) -> Path:
    m = folder / "m.r7"
    m.write_text(f'mission "t"\nterrain "{name}"\nlocalize\n')
    return m


def test_files_terrain_file_must_be_inside_the_mission_folder_or_terrains(tmp_path, monkeypatch):
    inner = tmp_path / "mission"
    (inner / "yards").mkdir(parents=True)
    (inner / "yards" / "mine.toml").write_text("[site]\nwidth = 10.0\n")
    (tmp_path / "outside.toml").write_text("")
    (inner / "link.toml").symlink_to(tmp_path / "outside.toml")
    terrains = tmp_path / "terrains"
    terrains.mkdir()
    (terrains / "shared.toml").write_text("")
    monkeypatch.setenv("ROCKY7_TERRAINS", str(terrains))
    assert compile_file(_mission_with_terrain(inner, "yards/mine.toml")).ok
    assert compile_file(_mission_with_terrain(inner, str(terrains / "shared.toml"))).ok
    assert compile_file(_mission_with_terrain(inner, "../terrains/shared.toml")).ok
    outside = "is outside the mission's folder and the terrains folder"
    for name in ("../outside.toml", "link.toml", "/etc/passwd", "/dev/zero"):
        errs = compile_file(_mission_with_terrain(inner, name)).errors
        assert len(errs) == 1 and (errs[0].line, errs[0].column) == (2, 9), name
        assert outside in errs[0].message or "character device" in errs[0].message, errs[0].message


def test_files_terrain_file_is_validated_when_the_mission_is_checked(tmp_path):
    (tmp_path / "bad.toml").write_text("[site]\nwidth = -3\n")
    errs = compile_file(_mission_with_terrain(tmp_path, "bad.toml")).errors
    # the key's own message is rocky7/world/terrain_file.py's; here: where it lands and that it names the key
    assert [(e.line, e.column) for e in errs] == [(2, 9)]
    assert errs[0].message.startswith("terrain file `bad.toml`: key 'site.width': ") and errs[0].message.endswith("got -3")
    os.mkfifo(tmp_path / "pipe.toml")
    errs = compile_file(_mission_with_terrain(tmp_path, "pipe.toml")).errors
    assert errs[0].message == "terrain file `pipe.toml`: is a named pipe (FIFO), not a terrain file"


def test_files_one_bad_file_never_stops_a_multi_file_check(tmp_path, capsys):
    fifo = tmp_path / "f.r7"
    os.mkfifo(fifo)
    code = main(["check", "/dev/zero", str(fifo), "missions/dig.r7", str(tmp_path / "none.r7")])
    err = capsys.readouterr().err
    assert code == 1
    assert "checked 4 files: 3 errors, 0 warnings — failed" in err
    assert "/dev/zero:1:1: error: is a character device" in err and "named pipe" in err and "no such file" in err


def test_files_batch_of_dev_zero_is_a_clear_error(capsys):
    assert main(["batch", "/dev/zero", "--seeds", "0"]) == 1
    err = capsys.readouterr().err
    assert "/dev/zero:1:1: error: is a character device, not a mission file" in err
    assert "Traceback" not in err


def test_files_terrain_command_refuses_a_fifo_named_like_a_terrain(tmp_path, capsys):
    fifo = tmp_path / "yard.toml"
    os.mkfifo(fifo)
    assert main(["terrain", str(fifo)]) == 1
    assert "Traceback" not in capsys.readouterr().err


# ---- cost ---------------------------------------------------------------------------------------


def _lets_and_actions(n: int) -> str:
    lets = [f"let d{i} = {1 + i % 9} cm" for i in range(n)]
    acts = [f"goto ({1 + i % 13} m, {1 + i % 23} m) within d{i}" for i in range(n)]
    return 'mission "cost"\n' + "\n".join(lets + acts) + "\n"


def _peak_mb(text: str) -> float:
    tracemalloc.start()
    try:
        r = compile_text(text, "t.r7", known_terrains=None)
        assert r.ok, [d.format() for d in r.diagnostics[:3]]
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def test_cost_memory_grows_linearly_with_lets_and_actions():
    # issue 14: 8,000 lets + 8,000 actions took 1.67 GB (a copy of every name per action). Linear growth
    # gives a ratio near 4 for 4x the input, quadratic near 16.
    small, large = _peak_mb(_lets_and_actions(300)), _peak_mb(_lets_and_actions(1200))
    assert large / small < 6, (small, large)
    assert large < 40


def test_cost_a_one_megabyte_title_is_cheap():
    title = "x" * 1_000_000
    tracemalloc.start()
    try:
        r = compile_text(f'mission "{title}"\nlocalize\n', "t.r7", known_terrains=None)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert r.ok and r.queue.title == title
    assert peak < 40e6  # a 10 MB title took 3.4 GB: the STRING regex kept a mark per character


def test_cost_escapes_in_strings_still_read():
    r = compile_text('mission "a \\"b\\" \\\\ c"\nlocalize\n', "t.r7", known_terrains=None)
    assert r.queue.title == 'a "b" \\ c'


def test_cost_statement_cap_stops_the_parse(monkeypatch):
    monkeypatch.setattr(parser_mod, "MAX_STATEMENTS", 10)
    r = comp("\n".join(["localize"] * 12))
    assert [(d.line, d.message) for d in r.errors] == [(12, "more than 10 statements in one file")]


def test_cost_a_path_of_too_many_way_points_is_refused(monkeypatch):
    import dsl.check

    assert dsl.check.MAX_PATH_POINTS == 10_000  # dsl/REFERENCE.md, "Limits"
    monkeypatch.setattr(dsl.check, "MAX_PATH_POINTS", 50)
    pts = " -> ".join(["(1 m, 1 m)"] * 51)
    assert [(c, m) for _, c, m, _ in errors(f"path {pts}")] == [(1, "a `path` of 51 way-points; at most 50 are allowed")]
    assert comp("path " + " -> ".join(["(1 m, 1 m)"] * 50)).ok


def test_cost_a_chain_of_procedures_is_linear_and_capped():
    def chain(n: int) -> str:
        procs = ["define p0() {\n  localize\n}"] + [f"define p{i}() {{\n  p{i - 1}()\n}}" for i in range(1, n)]
        return "\n".join(procs) + f"\np{n - 1}()"

    ok = comp(chain(100))  # 100 calls deep: the limit
    assert ok.ok and len(ok.queue.commands) == 1 and len(ok.queue.commands[0].via) == 100
    deep = comp(chain(101))
    assert any(d.message == "procedure calls nested more than 100 deep" for d in deep.errors)


def test_cost_call_site_records_are_capped():
    def nest(count: int) -> str:
        body = f"define a() {{\n  repeat {count} {{ localize }}\n}}\n"
        for name, inner in zip("bcde", "abcd"):
            body += f"define {name}() {{\n  {inner}()\n}}\n"
        return body + "e()"

    # each of 250,000 commands made inside 5 nested calls records 5 call sites: 1,250,000 > 1,000,000
    r = comp(nest(250_000))
    assert [d.message for d in r.errors] == ["the mission's commands record more than 1,000,000 call sites"]
    small = comp(nest(1_000))  # 5,000 records
    assert small.ok and len(small.queue.commands) == 1_000
    assert all(len(c.via) == 5 for c in small.queue.commands)


def test_cost_diagnostics_are_capped_with_a_count_of_the_rest():
    r = comp("\n".join(f"goto nowhere{i}" for i in range(1_200)))
    assert len(r.errors) == 1_001
    assert r.errors[-1].message == "200 more diagnostics not shown (at most 1,000 are)"


def test_cost_dump_ast_of_deep_nesting(tmp_path, capsys):
    depth = 1_000
    m = tmp_path / "deep.r7"
    m.write_text('mission "t"\n' + "repeat 1 {\n" * depth + "localize\n" + "}\n" * depth)
    assert main(["compile", str(m), "--dump", "ast"]) == 0
    out = capsys.readouterr().out
    assert out.count("Repeat @") == depth and out.count("Localize @") == 1
    # the innermost statement is indented 2 spaces per level of fields: Action -> stmt -> Repeat -> body
    assert max(len(line) - len(line.lstrip()) for line in out.splitlines()) >= 4 * depth


# ---- a small site: the default lander and start inside it (issue 14, terrain files' last case) -----

def test_a_small_site_checks_the_default_lander_and_start() -> None:
    assert errors("site 1 m x 1 m") == [
        (2, 1, "the default lander position (7.5 m, 1.5 m) is outside this site (1 m × 1 m)",
         "give `lander at` a point inside the site"),
        (2, 1, "the default start position (7.5 m, 2.5 m) is outside this site (1 m × 1 m)",
         "give `start at` a point inside the site")]
    # LANGUAGE.md: the default start is 1 m north of the lander, so a lander inside a 2 m site is enough
    assert errors("site 2 m x 2 m\nlander at (1 m, 0.5 m)") == []
    r = comp("site 2 m x 2 m\nlander at (1 m, 0.5 m)")
    assert tuple(r.queue.settings.start) == (1.0, 1.5)
    assert errors("site 2 m x 2 m\nlander at (1 m, 1.5 m)") == [
        (2, 1, "the default start position (1 m, 2.5 m) is outside this site (2 m × 2 m)",
         "give `start at` a point inside the site")]
