"""Helpers for the language tests: compile a snippet, read its commands or diagnostics."""

from __future__ import annotations

from dsl.compiler import CompileResult, compile_text

TERRAINS = ["flat", "mars_nominal", "vl1", "vl2"]


def compile_src(body: str, *, header: str = 'mission "t"\n', file: str = "t.r7") -> CompileResult:
    return compile_text(header + body, file, known_terrains=TERRAINS)


def commands(body: str) -> list[dict]:
    r = compile_src(body)
    assert r.ok, "\n".join(d.format() for d in r.diagnostics)
    assert r.queue is not None
    return [c.to_dict() for c in r.queue.commands]


def diags(body: str, *, header: str = 'mission "t"\n') -> list[tuple[int, int, str, str]]:
    """(line, column, severity, message) of every diagnostic; line 1 is the header."""
    r = compile_src(body, header=header)
    return [(d.line, d.column, d.severity, d.message) for d in r.diagnostics]


def src(line: int, column: int, file: str = "t.r7") -> dict:
    return {"file": file, "line": line, "column": column}


ABORT = {"policy": "abort"}
