"""Bad input never makes the compiler raise or hang: random text, mutated
missions, deep nesting, huge files, include cycles and escapes, non-UTF-8
and empty files.  Each either compiles or reports diagnostics."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dsl.compiler import CompileResult, compile_file, compile_text
from dsl.parser import KEYWORDS

from lang_util import TERRAINS

ROOT = Path(__file__).resolve().parents[1]
MISSION_TEXTS = [p.read_text(encoding="utf-8") for p in sorted((ROOT / "missions").glob("*.r7"))]


def _compiles_or_reports(text: str) -> CompileResult:
    t0 = time.perf_counter()
    r = compile_text(text, "fuzz.r7", base=ROOT / "missions" / "fuzz.r7", known_terrains=TERRAINS)
    # "never hangs": a generous bound, far above the milliseconds these take, so a busy machine cannot fail it
    assert time.perf_counter() - t0 < 60 or len(text) > 1_000_000
    assert isinstance(r, CompileResult)
    assert (r.queue is not None) == r.ok
    for d in r.diagnostics:
        assert d.file and d.line >= 1 and d.column >= 1 and d.message
        d.format()
    return r


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(max_size=400))
def test_random_text(text):
    _compiles_or_reports(text)


TOKENS = sorted(KEYWORDS) + ["(", ")", ",", "{", "}", "=", "+", "->", "1", "2.5", "-3", "1e-2", "10:00",
                               '"lib/science.r7"', '"x"', "p", "q", "survey", "\n", "#c\n"]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(TOKENS), max_size=60))
def test_random_token_soup(tokens):
    _compiles_or_reports('mission "soup"\n' + " ".join(tokens))


@st.composite
def mutated_mission(draw):
    text = draw(st.sampled_from(MISSION_TEXTS))
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["delete", "insert", "duplicate_line", "swap_lines", "replace_token"]))
        if not text:
            break
        i = draw(st.integers(0, len(text) - 1))
        if kind == "delete":
            j = draw(st.integers(i, min(len(text), i + 20)))
            text = text[:i] + text[j:]
        elif kind == "insert":
            text = text[:i] + draw(st.sampled_from(TOKENS)) + " " + text[i:]
        elif kind in ("duplicate_line", "swap_lines"):
            lines = text.splitlines()
            a = draw(st.integers(0, len(lines) - 1))
            b = draw(st.integers(0, len(lines) - 1))
            if kind == "duplicate_line":
                lines.insert(b, lines[a])
            else:
                lines[a], lines[b] = lines[b], lines[a]
            text = "\n".join(lines)
        else:
            words = text.split(" ")
            k = draw(st.integers(0, len(words) - 1))
            words[k] = draw(st.sampled_from(TOKENS))
            text = " ".join(words)
    return text


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_mission())
def test_mutated_missions(text):
    _compiles_or_reports(text)


def test_thousand_nested_repeats_compile():
    depth = 1000
    text = 'mission "deep"\n' + "repeat 1 {\n" * depth + "localize\n" + "}\n" * depth
    r = _compiles_or_reports(text)
    assert r.ok and [c.op for c in r.queue.commands] == ["localize"]
    assert r.queue.commands[0].src.line == depth + 2


def test_nesting_beyond_the_limit_is_a_diagnostic():
    depth = 6000
    text = 'mission "deeper"\n' + "repeat 1 {" * depth + "localize" + "}" * depth
    r = _compiles_or_reports(text)
    assert not r.ok and r.errors[0].message == "blocks nested 6000 deep; at most 1000 are allowed"


def test_expansion_limit_is_a_diagnostic():
    r = _compiles_or_reports('mission "big"\nrepeat 1000 { repeat 1000 { localize } }')
    assert [(d.line, d.column, d.message) for d in r.errors] == [
        (2, 1, "the mission expands to more than 250,000 commands")]


@pytest.mark.slow
def test_hundred_thousand_line_mission():
    lines = ['mission "long"'] + [f"goto ({1 + i % 13} m, {1 + (i // 13) % 23} m)" for i in range(100_000)]
    r = _compiles_or_reports("\n".join(lines))
    assert r.ok and len(r.queue.commands) == 100_000
    assert r.queue.commands[-1].src.line == 100_001


def test_include_cycle(tmp_path):
    (tmp_path / "m.r7").write_text('mission "m"\nuse "a.r7"\nlocalize\n')
    (tmp_path / "a.r7").write_text('use "b.r7"\nlet x = 1 m\n')
    (tmp_path / "b.r7").write_text('use "a.r7"\nlet y = 2 m\n')
    r = compile_file(tmp_path / "m.r7", known_terrains=TERRAINS)
    assert not r.ok
    (d,) = r.errors
    assert (Path(d.file).name, d.line, d.column) == ("b.r7", 1, 5)
    assert d.message.startswith("include cycle: ") and d.message.count("a.r7") == 2


def test_include_of_itself(tmp_path):
    (tmp_path / "m.r7").write_text('mission "m"\nuse "m.r7"\n')
    r = compile_file(tmp_path / "m.r7", known_terrains=TERRAINS)
    assert [e.message.split(":")[0] for e in r.errors] == ["include cycle"]


def test_include_that_climbs_out_of_the_mission_folder(tmp_path):
    (tmp_path / "secret.r7").write_text("let x = 1 m\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "m.r7").write_text('mission "m"\nuse "../secret.r7"\nuse "lib/../../secret.r7"\n')
    r = compile_file(tmp_path / "sub" / "m.r7", known_terrains=TERRAINS)
    assert [(d.line, d.column) for d in r.errors] == [(2, 5), (3, 5)]
    assert all("climbs out of" in d.message for d in r.errors)


def test_include_through_a_symlink_out_of_the_folder_is_refused(tmp_path):
    (tmp_path / "outside.r7").write_text("let x = 1 m\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "link.r7").symlink_to(tmp_path / "outside.r7")
    (tmp_path / "sub" / "m.r7").write_text('mission "m"\nuse "link.r7"\n')
    r = compile_file(tmp_path / "sub" / "m.r7", known_terrains=TERRAINS)
    assert len(r.errors) == 1 and "climbs out of" in r.errors[0].message


def test_diamond_include_is_read_once(tmp_path):
    (tmp_path / "m.r7").write_text('mission "m"\nuse "a.r7"\nuse "b.r7"\ngoto p\n')
    (tmp_path / "a.r7").write_text('use "c.r7"\n')
    (tmp_path / "b.r7").write_text('use "c.r7"\n')
    (tmp_path / "c.r7").write_text("target p = (1 m, 1 m)\n")
    r = compile_file(tmp_path / "m.r7", known_terrains=TERRAINS)
    assert r.ok, [d.format() for d in r.diagnostics]


def test_missing_library(tmp_path):
    (tmp_path / "m.r7").write_text('mission "m"\nuse "nope.r7"\n')
    r = compile_file(tmp_path / "m.r7", known_terrains=TERRAINS)
    assert [(d.line, d.column, d.message) for d in r.errors] == [(2, 5, "cannot use `nope.r7`: no such file")]


def test_library_with_an_action_or_header(tmp_path):
    (tmp_path / "m.r7").write_text('mission "m"\nuse "a.r7"\nuse "b.r7"\n')
    (tmp_path / "a.r7").write_text("let x = 1 m\ngoto (1 m, 1 m)\n")
    (tmp_path / "b.r7").write_text('mission "not a library"\n')
    r = compile_file(tmp_path / "m.r7", known_terrains=TERRAINS)
    msgs = sorted((Path(d.file).name, d.line, d.message) for d in r.errors)
    assert msgs == [("a.r7", 2, "`goto` is not allowed in a library file"),
                    ("b.r7", 1, "a file brought in with `use` has no `mission` header")]


def test_non_utf8_file(tmp_path):
    p = tmp_path / "m.r7"
    p.write_bytes(b'mission "m"\nlocalize # caf\xe9\n')
    r = compile_file(p)
    assert [(d.line, d.column, d.message) for d in r.errors] == [(2, 15, "the file is not UTF-8 text (byte 0xe9)")]


def test_binary_file(tmp_path):
    p = tmp_path / "m.r7"
    p.write_bytes(b"mission\x00\x01\x02")
    r = compile_file(p)
    assert r.errors[0].message == "the file contains a NUL byte: is it a binary file?"


def test_empty_file(tmp_path):
    p = tmp_path / "m.r7"
    p.write_text("")
    r = compile_file(p)
    assert [(d.line, d.column, d.message) for d in r.errors] == [(1, 1, "empty mission file")]


def test_missing_file_and_folder(tmp_path):
    assert compile_file(tmp_path / "none.r7").errors[0].message == "no such file"
    assert compile_file(tmp_path).errors[0].message == "is a folder, not a mission file"


def test_utf8_bom_and_crlf_are_accepted(tmp_path):
    p = tmp_path / "m.r7"
    p.write_bytes('\ufeffmission "m"\r\nlocalize\r\n'.encode("utf-8"))
    r = compile_file(p, known_terrains=TERRAINS)
    assert r.ok and r.queue.commands[0].src.line == 2
