"""One error model for the whole compiler.

Every problem in a mission, syntax or meaning, becomes a :class:`Diagnostic`
and is printed the same way (LANGUAGE.md, "Diagnostics")::

    missions/dig.r7:12:9: error: unknown unit `km`
        goto (1 km, 2 m)
                ^^
      hint: did you mean `m`?  lengths take mm, cm or m
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Iterable

from dsl.ast import Span

ERROR = "error"
WARNING = "warning"


SHOWN_LINE = 200  # [characters] of a source line shown under a diagnostic, at most (a window round the caret)
SHOWN_QUOTE = 60  # [characters] of a `quoted` piece of source in a message, at most


def _window(src: str, start: int, width: int) -> tuple[str, int, int]:
    """A long source line cut to a window of SHOWN_LINE characters round the caret (``…`` where it is cut):
    a 3 MB line once came back as a 6 MB diagnostic.  Short lines unchanged."""
    if len(src) <= SHOWN_LINE:
        return src, start, width
    lo = max(0, min(start - SHOWN_LINE // 4, len(src) - SHOWN_LINE))
    hi = lo + SHOWN_LINE
    text = ("…" if lo else "") + src[lo:hi] + ("…" if hi < len(src) else "")
    col = start - lo + (1 if lo else 0)
    return text, col, max(1, min(width, hi - start))


def _clip_quoted(message: str) -> str:
    """A `quoted` piece of the source longer than SHOWN_QUOTE characters shortened, saying how long it was."""
    if len(message) <= 2 * SHOWN_QUOTE:
        return message
    import re

    return re.sub(r"`([^`]{%d,})`" % (SHOWN_QUOTE + 1),
                  lambda m: f"`{m.group(1)[:SHOWN_QUOTE - 20]}…` ({len(m.group(1)):,} characters)", message)


@dataclass(frozen=True)
class Diagnostic:
    file: str
    line: int
    column: int
    end_line: int
    end_column: int
    severity: str  # "error" | "warning"
    message: str
    hint: str | None = None
    source_line: str = ""

    @property
    def is_error(self) -> bool:
        return self.severity == ERROR

    def format(self) -> str:
        head = f"{self.file}:{self.line}:{self.column}: {self.severity}: {_clip_quoted(self.message)}"
        lines = [head]
        if self.source_line:
            src = self.source_line.rstrip("\r\n").expandtabs(1)
            start = max(self.column - 1, 0)
            if self.end_line == self.line and self.end_column > self.column:
                width = self.end_column - self.column
            else:
                width = max(len(src) - start, 1)
            width = max(1, min(width, max(len(src) - start, 1)))
            src, start, width = _window(src, start, width)
            lines.append("    " + src)
            lines.append("    " + " " * start + "^" * width)
        if self.hint:
            lines.append(f"  hint: {self.hint}")
        return "\n".join(lines)

    def sort_key(self) -> tuple:
        return (self.file, self.line, self.column, self.severity, self.message)

    def to_dict(self) -> dict:
        return {
            "file": self.file, "line": self.line, "column": self.column,
            "end_line": self.end_line, "end_column": self.end_column,
            "severity": self.severity, "message": self.message, "hint": self.hint,
        }


class SourceSet:
    """The text of every file read in one compilation, for caret lines."""

    def __init__(self) -> None:
        self._lines: dict[str, list[str]] = {}

    def add(self, file: str, text: str) -> None:
        self._lines[file] = text.splitlines()

    def line(self, file: str, line: int) -> str:
        lines = self._lines.get(file)
        if not lines or not 1 <= line <= len(lines):
            return ""
        return lines[line - 1]


MAX_DIAGNOSTICS = 1_000  # kept per compilation; past it they are counted, not kept (dsl/REFERENCE.md, "Limits")


class Reporter:
    """Collects diagnostics; ``error_at`` is the one way a semantic error is made.

    At most :data:`MAX_DIAGNOSTICS` are kept; the rest are counted (``dropped``) and :meth:`sorted`
    ends with one diagnostic saying how many were left out, so a mission with 100,000 mistakes
    costs linear time and memory."""

    def __init__(self, sources: SourceSet) -> None:
        self.sources = sources
        self._seen: set[tuple] = set()
        self.items: list[Diagnostic] = []
        self.dropped = 0
        self._dropped_error: Span | None = None

    @property
    def full(self) -> bool:
        """True once no more diagnostics are kept (a caller may then skip computing hints)."""
        return len(self.items) >= MAX_DIAGNOSTICS

    def _add(self, severity: str, span: Span, message: str, hint: str | None) -> None:
        key = (span.file, span.line, span.column, severity, message)
        if key in self._seen:  # a procedure body expanded twice reports once
            return
        if self.full:
            self.dropped += 1
            if severity == ERROR and self._dropped_error is None:
                self._dropped_error = span
            return
        self._seen.add(key)
        self.items.append(
            Diagnostic(
                span.file, span.line, span.column, span.end_line, span.end_column,
                severity, message, hint, self.sources.line(span.file, span.line),
            )
        )

    def error_at(self, span: Span, message: str, hint: str | None = None) -> None:
        self._add(ERROR, span, message, hint)

    def warning_at(self, span: Span, message: str, hint: str | None = None) -> None:
        self._add(WARNING, span, message, hint)

    @property
    def has_errors(self) -> bool:
        return self._dropped_error is not None or any(d.is_error for d in self.items)

    def sorted(self) -> list[Diagnostic]:
        out = sorted(self.items, key=Diagnostic.sort_key)
        if self.dropped:
            last = out[-1]
            severity = ERROR if self._dropped_error is not None else WARNING
            out.append(Diagnostic(last.file, last.line, last.column, last.line, last.column, severity,
                                  f"{self.dropped:,} more diagnostics not shown (at most {MAX_DIAGNOSTICS:,} are)",
                                  "fix the ones shown and check again"))
        return out


def did_you_mean(word: str, candidates: Iterable[str]) -> str | None:
    """A "did you mean" hint from the closest candidates, or None."""
    close = difflib.get_close_matches(word, sorted(set(candidates)), n=3, cutoff=0.6)
    if not close:
        return None
    return "did you mean " + " or ".join(f"`{c}`" for c in close) + "?"
