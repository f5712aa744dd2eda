"""Reading source files and resolving ``use`` (part of stage 2).

``use "FILE.r7"`` brings in the ``let``, ``target`` and ``define``
statements of another file.  The path is relative to the including file and
must stay inside that file's directory tree; include cycles are errors; a
file brought in twice (a diamond, not a cycle) is read once.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from dsl import ast
from dsl.diagnostics import ERROR, Diagnostic, Reporter, SourceSet
from dsl.parser import ParseFailure, parse_text
from rocky7.safe_io import UnsafeFile, read_bytes_capped

MAX_SOURCE_BYTES = 4 * 1024 * 1024  # [bytes] a mission or library larger than this is refused (dsl/REFERENCE.md, "Limits")


class SourceError(Exception):
    def __init__(self, message: str, hint: str | None = None, line: int = 1, column: int = 1) -> None:
        super().__init__(message)
        self.message, self.hint, self.line, self.column = message, hint, line, column


def read_source(path: Path) -> str:
    """The text of a mission file, or :class:`SourceError` saying what is wrong with it.

    Read through :mod:`rocky7.safe_io`: regular files only (no device, FIFO, socket or folder; a
    symlink loop is an error), at most :data:`MAX_SOURCE_BYTES`, the cap enforced while reading."""
    try:
        data = read_bytes_capped(path, MAX_SOURCE_BYTES, "mission")
    except UnsafeFile as err:
        hint = err.hint
        if err.message == "no such file":
            hint = "check the path; missions usually live in missions/"
        raise SourceError(err.message, hint) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        before = data[: err.start]
        line = before.count(b"\n") + 1
        col = err.start - (before.rfind(b"\n") + 1) + 1
        raise SourceError(f"the file is not UTF-8 text (byte 0x{data[err.start]:02x})",
                          "save the mission as UTF-8", line, col) from None
    if text.startswith("\ufeff"):
        text = text[1:]
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise SourceError("the file contains a NUL byte: is it a binary file?", "a mission is plain text", line, 1)
    return text


def display_path(path: Path) -> str:
    """Paths in diagnostics and the queue: relative to the working directory when below it."""
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return str(path)
    return str(path) if rel.startswith("..") else rel


@dataclass
class Resolved:
    libraries: dict[int, list[ast.Decl]] = field(default_factory=dict)  # id(Use) -> declarations, flattened


def resolve_uses(mission: ast.MissionFile, mission_path: Path, reporter: Reporter, sources: SourceSet) -> Resolved:
    out = Resolved()
    done: set[Path] = set()

    def bring(use: ast.Use, including: Path, chain: tuple[Path, ...]) -> list[ast.Decl]:
        try:
            base = including.parent.resolve()
            target = (base / use.path).resolve()
        except (OSError, RuntimeError):  # a symlink loop (RuntimeError before Python 3.13)
            reporter.error_at(use.path_span, f"cannot use `{use.path}`: a loop of symbolic links",
                              "point the link at a real file")
            return []
        if Path(use.path).is_absolute() or not target.is_relative_to(base):
            reporter.error_at(use.path_span, f"`use \"{use.path}\"` climbs out of `{display_path(including.parent) or '.'}`",
                              "a library must be in the including file's folder or below it")
            return []
        if target in chain:
            names = " → ".join(display_path(p) for p in chain[chain.index(target):] + (target,))
            reporter.error_at(use.path_span, f"include cycle: {names}", "remove one of the `use` statements")
            return []
        if target in done:
            return []
        try:
            text = read_source(target)
        except SourceError as err:
            reporter.error_at(use.path_span, f"cannot use `{use.path}`: {err.message}", err.hint)
            return []
        shown = display_path(target)
        sources.add(shown, text)
        done.add(target)
        try:
            lib = parse_text(text, shown, start="library")
        except ParseFailure as fail:
            d = fail.diagnostic
            reporter.items.append(d)
            return []
        assert isinstance(lib, ast.LibraryFile)
        decls: list[ast.Decl] = []
        for item in lib.items:
            if isinstance(item, ast.Use):
                decls.extend(bring(item, target, chain + (target,)))
            else:
                decls.append(item)
        return decls

    root = mission_path.resolve()
    for item in mission.items:
        if isinstance(item, ast.Use):
            out.libraries[id(item)] = bring(item, mission_path, (root,))
    return out


def source_diagnostic(file: str, err: SourceError, text_line: str = "") -> Diagnostic:
    return Diagnostic(file, err.line, err.column, err.line, err.column + 1, ERROR, err.message, err.hint, text_line)
