"""The mission compiler, in numbered stages.

    1. read    bytes -> text              dsl.includes.read_source  (UTF-8, size, NUL checks)
    2. parse   text -> AST                dsl.parser.parse_text      (lark LALR, typed frozen nodes)
       use     AST -> AST + libraries     dsl.includes.resolve_uses  (cycles, folder escape)
    3. check   AST -> Checked             dsl.check.Checker          (names, units, ranges, flow)
    4. lower   Checked -> CommandQueue    dsl.lower.Lowerer          (define/repeat/path expanded)
       budget  CommandQueue -> warnings   dsl.estimate.estimate

:func:`compile_file` runs them all and never raises on bad input: every
problem is a :class:`~dsl.diagnostics.Diagnostic`.  ``rocky7 compile --dump
STAGE`` prints the output of a stage for debugging.

The stages recurse over nested blocks; they run in a worker thread with a
large stack so that 1,000 nested ``repeat`` blocks compile.
"""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, TypeVar

from dsl import ast
from dsl.check import Checked, Checker
from dsl.diagnostics import ERROR, Diagnostic, Reporter, SourceSet
from dsl.estimate import estimate
from dsl.includes import SourceError, display_path, read_source, resolve_uses, source_diagnostic
from dsl.lower import MAX_CALL_RECORDS, MAX_COMMANDS, Lowerer, TooManyCommands, count_commands
from dsl.parser import ParseFailure, parse_text
from dsl.terrains import known_terrain_names
from rocky7.commands import CommandQueue

MAX_NESTING = 1_000  # blocks nested deeper than this are refused (dsl/REFERENCE.md, "Limits"): at 5,000 `--dump ast` alone printed 300 MB

T = TypeVar("T")


@dataclass
class CompileResult:
    file: str
    queue: CommandQueue | None
    diagnostics: list[Diagnostic] = field(default_factory=list)
    ast: ast.MissionFile | None = None
    checked: Checked | None = None

    @property
    def errors(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.is_error]

    @property
    def warnings(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if not d.is_error]

    @property
    def ok(self) -> bool:
        return not self.errors


def _with_big_stack(fn: Callable[[], T]) -> T:
    result: list[T] = []
    failure: list[BaseException] = []

    def target() -> None:
        try:
            result.append(fn())
        except BaseException as err:  # noqa: BLE001 - re-raised in the caller's thread
            failure.append(err)

    old_limit = sys.getrecursionlimit()
    old_size = threading.stack_size()
    try:
        threading.stack_size(512 * 1024 * 1024)
        sys.setrecursionlimit(max(old_limit, 60_000))
        t = threading.Thread(target=target, name="rocky7-compile")
        t.start()
        t.join()
    finally:
        threading.stack_size(old_size)
        sys.setrecursionlimit(old_limit)
    if failure:
        raise failure[0]
    return result[0]


def _nesting_depth(mission: ast.MissionFile) -> tuple[int, ast.Span | None]:
    deepest, where = 0, None
    todo = [(a, 0) for a in mission.items if isinstance(a, ast.Action)]
    todo += [(a, 0) for d in mission.items if isinstance(d, ast.Define) for a in d.body]
    while todo:
        a, depth = todo.pop()
        if depth > deepest:
            deepest, where = depth, a.span
        if isinstance(a.stmt, ast.Repeat):
            todo.extend((b, depth + 1) for b in a.stmt.body)
    return deepest, where


def compile_text(text: str, file: str, *, base: Path | None = None,
                 known_terrains: list[str] | None | bool = True) -> CompileResult:
    """Compile mission ``text`` shown as ``file``; ``base`` is the mission's path (for ``use`` and terrain files).

    ``known_terrains``: True (default) checks ``terrain NAME`` against the files in ``terrains/``; a list
    checks against those names; None or False does not check names.
    """
    terrains = known_terrain_names() if known_terrains is True else (known_terrains or None)
    mission_path = base if base is not None else Path(file)

    def stages() -> CompileResult:
        sources = SourceSet()
        sources.add(file, text)
        rep = Reporter(sources)
        try:
            mission = parse_text(text, file, start="mission")
        except ParseFailure as fail:
            return CompileResult(file, None, [fail.diagnostic])
        assert isinstance(mission, ast.MissionFile)
        depth, where = _nesting_depth(mission)
        if depth > MAX_NESTING and where is not None:
            rep.error_at(where, f"blocks nested {depth} deep; at most {MAX_NESTING} are allowed",
                         "flatten the nesting: `repeat 2 { repeat 3 { … } }` is `repeat 6 { … }`")
            return CompileResult(file, None, rep.sorted(), mission)
        resolved = resolve_uses(mission, mission_path, rep, sources)
        checker = Checker(rep, terrains, mission_path.parent)
        checked = checker.check(mission, resolved.libraries)
        result = CompileResult(file, None, [], mission, checked)
        if not rep.has_errors:
            try:
                count_commands(checked)
                queue = Lowerer(checked).run(mission.title, file)
            except TooManyCommands as err:
                if err.what == "commands":
                    rep.error_at(err.span, f"the mission expands to more than {MAX_COMMANDS:,} commands",
                                 "a command queue that long cannot be uplinked; reduce the `repeat` counts")
                else:
                    rep.error_at(err.span, f"the mission's commands record more than {MAX_CALL_RECORDS:,} call sites",
                                 "each command made inside nested procedure calls records every call it came "
                                 "through; nest fewer calls or repeat less inside them (dsl/REFERENCE.md, \"Limits\")")
            else:
                result.queue = queue
                _budget_warnings(queue, checked, rep)
        result.diagnostics = rep.sorted()
        return result

    try:
        return _with_big_stack(stages)
    except RecursionError:
        d = Diagnostic(file, 1, 1, 1, 1, ERROR, "the mission is nested too deeply to compile",
                       "flatten nested `repeat` blocks and procedure calls")
        return CompileResult(file, None, [d])
    except MemoryError:
        d = Diagnostic(file, 1, 1, 1, 1, ERROR, "the mission is too large to compile in memory")
        return CompileResult(file, None, [d])


def _budget_warnings(queue: CommandQueue, checked: Checked, rep: Reporter) -> None:
    s = checked.settings
    if s.budget_span is None:
        return
    est = estimate(queue)
    how = ("the estimate is a lower bound: straight-line driving at 30 cm/s plus each operation's nominal "
           "duration, at 48 W (dsl/REFERENCE.md)")
    if s.budget_time is not None and est.time > s.budget_time:
        rep.warning_at(s.budget_span, f"the mission's estimated time, {format_duration(est.time)}, exceeds the time budget of "
                       f"{format_duration(s.budget_time)}", how)
    if s.budget_energy is not None and est.energy > s.budget_energy:
        rep.warning_at(s.budget_span, f"the mission's estimated energy, {est.energy:.1f} Wh, exceeds the energy budget of "
                       f"{s.budget_energy:g} Wh", how)


def format_duration(t: float, second_digits: int = 0) -> str:
    """A duration for people: hours, minutes or seconds, whichever reads best."""
    if t >= 3600:
        return f"{t / 3600:.2f} h"
    if t >= 60:
        return f"{t / 60:.1f} min"
    return f"{t:.{second_digits}f} s"


def compile_file(path: str | Path, *, known_terrains: list[str] | None | bool = True) -> CompileResult:
    """Compile a mission file.  Never raises on bad input."""
    p = Path(path)
    shown = display_path(p) if p.is_absolute() else str(path)
    if not str(path):  # Path("") is ".", the current folder: "<nothing>:1:1: error: is a folder"
        return CompileResult(repr(str(path)), None, [source_diagnostic(repr(str(path)), SourceError(
            "the mission's path is empty", "name a mission file, e.g. missions/dig.r7"))])
    try:
        text = read_source(p)
    except SourceError as err:
        return CompileResult(shown, None, [source_diagnostic(shown, err)])
    return compile_text(text, shown, base=p, known_terrains=known_terrains)
