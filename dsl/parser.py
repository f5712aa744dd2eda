"""Stage 1 (text -> lark tree) and stage 2 (tree -> typed AST) of the compiler.

The grammar lives in ``dsl/grammar.lark`` and is loaded once per process
(LALR, basic lexer, positions propagated, tables cached on disk so that
``rocky7 check`` starts fast).  Syntax errors become :class:`Diagnostic`
objects with the exact line and column and, where it helps, a hint: an
unknown unit or keyword gets a "did you mean", a reserved word used as a
name says so.  Nothing from lark ever reaches the user.
"""

from __future__ import annotations

import re
import tempfile
import threading
from functools import lru_cache
from pathlib import Path

from lark import Lark, Token, Transformer
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken, VisitError

from dsl import ast
from dsl.diagnostics import ERROR, Diagnostic, did_you_mean

GRAMMAR_FILE = Path(__file__).with_name("grammar.lark")

UNITS = ("mm", "cm", "m", "deg", "rad", "s", "min", "h", "Wh")
STATEMENT_KEYWORDS = (
    "goto", "path", "face", "turn", "localize", "image", "calibrate", "spectrometer", "laser", "dig",
    "dump", "bury", "return", "panel", "wait", "repeat",
)
DECLARATION_KEYWORDS = ("let", "target", "define", "use")
SETTING_KEYWORDS = ("site", "terrain", "lander", "start", "time", "budget")
OTHER_KEYWORDS = (
    "mission", "marsyard", "seed", "at", "heading", "energy", "rock", "near", "within", "to",
    "closeup", "panorama", "stereo", "approach", "down", "side", "depth", "sample", "seismometer",
    "track", "sun", "tilt", "or", "skip", "retry", "abort",
)
KEYWORDS = frozenset(STATEMENT_KEYWORDS + DECLARATION_KEYWORDS + SETTING_KEYWORDS + OTHER_KEYWORDS + UNITS)

_FRIENDLY = {
    "NUMBER": "a number", "NAME": "a name", "STRING": 'a string "..."', "CLOCK": "a time HH:MM",
    "$END": "end of file",
}


MAX_STATEMENTS = 200_000  # statements and declarations in one file (dsl/REFERENCE.md, "Limits")

_OPTIONS = dict(parser="lalr", lexer="basic", start=["mission", "library"], maybe_placeholders=True)


@lru_cache(maxsize=None)
def lark_parser(strict: bool = False) -> Lark:
    """The grammar alone (trees, positions), built once.  ``strict=True`` makes any conflict an
    error (used by a test).  Used for lexing and error reports; missions are parsed by
    :func:`_ast_parser`."""
    if strict:
        return Lark(GRAMMAR_FILE.read_text(encoding="utf-8"), strict=True, propagate_positions=True, **_OPTIONS)
    return _open(propagate_positions=True)


def _open(**extra) -> Lark:
    try:
        return Lark.open_from_package("dsl", "grammar.lark", ("",), cache=_cache_path(extra), **_OPTIONS, **extra)
    except OSError:  # an unwritable temp dir: build without the cache
        return Lark.open_from_package("dsl", "grammar.lark", ("",), **_OPTIONS, **extra)


def _cache_path(extra: dict) -> str:
    tag = "-".join(sorted(k for k, v in extra.items() if v is True))
    return str(Path(tempfile.gettempdir()) / f"rocky7-dsl-grammar-{tag}.lark-cache")


_AST_LOCK = threading.Lock()


@lru_cache(maxsize=None)
def _ast_parser() -> tuple[Lark, "_ToAst"]:
    """Stage 1 and 2 in one pass: lark calls the AST builder as it reduces each rule (LALR,
    bottom-up, no tree and no recursion), keeping every token so that spans can be read off them;
    the builder drops keywords and punctuation before a rule sees its children."""
    builder = _ToAst()
    return _open(keep_all_tokens=True, transformer=builder), builder


# ---- stage 2: tree -> AST ----------------------------------------------------------------


def _tok_span(file: str, tok: Token) -> ast.Span:
    return ast.Span(file, tok.line, tok.column, tok.end_line, tok.end_column)


_ESCAPE = re.compile(r'\\(["\\])')


def _unescape(s: str) -> str:
    """A STRING token's text without its quotes, ``\\"`` and ``\\\\`` read (the only escapes the grammar
    has).  One regular-expression pass: linear, and fast for a megabyte title."""
    return _ESCAPE.sub(r"\1", s[1:-1])


# tokens whose meaning is in the rule itself (keywords, punctuation): dropped before a rule sees them
_MEANINGFUL = frozenset({"NUMBER", "STRING", "NAME", "CLOCK", "SKIP", "RETRY", "ABORT", "CLOSEUP", "PANORAMA",
                         "STEREO", "DOWN", "SIDE"} | {"U_" + u.upper() for u in UNITS})


def _first(c: object) -> tuple[int, int] | None:
    if isinstance(c, Token):
        return (c.line, c.column)
    if isinstance(c, tuple):
        for x in c:
            p = _first(x)
            if p:
                return p
        return None
    span = getattr(c, "span", None)
    return (span.line, span.column) if span is not None and span.line else None


def _last(c: object) -> tuple[int, int] | None:
    if isinstance(c, Token):
        return (c.end_line, c.end_column)
    if isinstance(c, tuple):
        for x in reversed(c):
            p = _last(x)
            if p:
                return p
        return None
    span = getattr(c, "span", None)
    return (span.end_line, span.end_column) if span is not None and span.line else None


def _rule(fn):
    """Give a rule method its span and only the children that mean something."""

    def wrapper(self: "_ToAst", children: list) -> object:
        start = end = None
        for c in children:
            start = _first(c)
            if start:
                break
        for c in reversed(children):
            end = _last(c)
            if end:
                break
        if start and end:
            span = ast.Span(self.file, start[0], start[1], end[0], end[1])
        else:
            span = ast.Span(self.file, 1, 1, 1, 1)
        kept = [c for c in children if not (isinstance(c, Token) and c.type not in _MEANINGFUL)]
        return fn(self, span, kept)

    wrapper.__name__ = fn.__name__
    return wrapper


class TooManyStatements(Exception):
    def __init__(self, span: ast.Span) -> None:
        super().__init__(span)
        self.span = span


class _ToAst(Transformer):
    def __init__(self, file: str = "") -> None:
        super().__init__()
        self.file = file
        self.statements = 0  # statements and declarations so far in this file

    def _count(self, span: ast.Span) -> None:
        self.statements += 1
        if self.statements > MAX_STATEMENTS:  # stop parsing here: the cost of the rest is not paid
            raise TooManyStatements(span)

    # files
    @_rule
    def mission(self, span, c):
        title, *items = c
        return ast.MissionFile(_unescape(title), tuple(items), self.file, span)

    @_rule
    def library(self, span, c):
        return ast.LibraryFile(tuple(c), self.file, span)

    # settings
    @_rule
    def site_marsyard(self, span, c):
        return ast.SiteMarsyard(span)

    @_rule
    def site_size(self, span, c):
        w, sep, l = c
        return ast.SiteSize(w, str(sep), _tok_span(self.file, sep), l, span)

    @_rule
    def seed(self, span, c):
        tok = c[0]
        return ast.Quantity(float(tok), None, str(tok), _tok_span(self.file, tok))

    @_rule
    def terrain(self, span, c):
        name, seed = c
        is_path = name.type == "STRING"
        text = _unescape(name) if is_path else str(name)
        return ast.TerrainSetting(text, is_path, seed, _tok_span(self.file, name), span)

    @_rule
    def lander(self, span, c):
        return ast.LanderSetting(c[0], span)

    @_rule
    def start_pose(self, span, c):
        return ast.StartSetting(c[0], c[1], span)

    @_rule
    def clock(self, span, c):
        return ast.TimeSetting(str(c[0]), span)

    @_rule
    def budget_time(self, span, c):
        return ("time", c[0])

    @_rule
    def budget_energy(self, span, c):
        return ("energy", c[0])

    @_rule
    def budget(self, span, c):
        d = dict(x for x in c if x is not None)
        return ast.BudgetSetting(d.get("time"), d.get("energy"), span)

    # declarations
    @_rule
    def let(self, span, c):
        self._count(span)
        return ast.Let(str(c[0]), c[1], _tok_span(self.file, c[0]), span)

    @_rule
    def target_point(self, span, c):
        self._count(span)
        return ast.TargetPoint(str(c[0]), c[1], _tok_span(self.file, c[0]), span)

    @_rule
    def target_rock(self, span, c):
        self._count(span)
        return ast.TargetRock(str(c[0]), c[1], c[2], _tok_span(self.file, c[0]), span)

    @_rule
    def params(self, span, c):
        return tuple(ast.Param(str(t), _tok_span(self.file, t)) for t in c)

    @_rule
    def define(self, span, c):
        self._count(span)
        name, params, body = c
        return ast.Define(str(name), params or (), body, _tok_span(self.file, name), span)

    @_rule
    def use(self, span, c):
        self._count(span)
        return ast.Use(_unescape(c[0]), _tok_span(self.file, c[0]), span)

    # actions
    @_rule
    def action(self, span, c):
        self._count(span)
        return ast.Action(c[0], c[1], span)

    @_rule
    def policy(self, span, c):
        kind = str(c[0])
        retries = None
        if kind == "retry":
            tok = c[1]
            retries = ast.Quantity(float(tok), None, str(tok), _tok_span(self.file, tok))
        return ast.Policy(kind, retries, span)

    @_rule
    def block(self, span, c):
        return tuple(c)

    @_rule
    def within(self, span, c):
        return c[0]

    @_rule
    def goto(self, span, c):
        return ast.Goto(c[0], c[1], span)

    @_rule
    def path(self, span, c):
        *points, within = c
        return ast.Path(tuple(points), within, span)

    @_rule
    def face(self, span, c):
        return ast.Face(c[0], span)

    @_rule
    def turn_to(self, span, c):
        return ast.TurnTo(c[0], span)

    @_rule
    def localize(self, span, c):
        return ast.Localize(span)

    @_rule
    def image(self, span, c):
        kind = str(c[0])
        at = c[1] if len(c) > 1 else None
        return ast.Image(kind, at, span)

    @_rule
    def calibrate(self, span, c):
        return ast.CalibrateSpectrometer(span)

    @_rule
    def approach(self, span, c):
        return str(c[0])

    @_rule
    def spectrometer(self, span, c):
        return ast.Spectrometer(c[0], c[1], span)

    @_rule
    def laser(self, span, c):
        return ast.Laser(c[0], span)

    @_rule
    def dig(self, span, c):
        return ast.Dig(c[0], c[1], span)

    @_rule
    def dump(self, span, c):
        return ast.DumpSample(span)

    @_rule
    def bury_depth(self, span, c):
        return c[0]

    @_rule
    def bury(self, span, c):
        return ast.BurySeismometer(c[0], c[1], span)

    @_rule
    def return_to_lander(self, span, c):
        return ast.ReturnToLander(c[0], span)

    @_rule
    def panel_track(self, span, c):
        return ast.PanelTrackSun(span)

    @_rule
    def panel_tilt(self, span, c):
        return ast.PanelTilt(c[0], span)

    @_rule
    def wait(self, span, c):
        return ast.Wait(c[0], span)

    @_rule
    def repeat(self, span, c):
        tok, body = c
        count = ast.Quantity(float(tok), None, str(tok), _tok_span(self.file, tok))
        return ast.Repeat(count, body, span)

    @_rule
    def args(self, span, c):
        return tuple(c)

    @_rule
    def call(self, span, c):
        name, args = c
        return ast.Call(str(name), args or (), _tok_span(self.file, name), span)

    # expressions
    @_rule
    def quantity(self, span, c):
        tok = c[0]
        unit = str(c[1]) if len(c) > 1 else None
        return ast.Quantity(float(tok), unit, str(tok), span)

    @_rule
    def ref(self, span, c):
        return ast.Ref(str(c[0]), span)

    @_rule
    def lander_ref(self, span, c):
        return ast.LanderRef(span)

    @_rule
    def point_lit(self, span, c):
        unit = str(c[2]) if len(c) > 2 else None
        return ast.PointLit(c[0], c[1], unit, span)

    @_rule
    def offset(self, span, c):
        return ast.Offset(c[0], c[1], span)


# ---- stage 1 with error conversion -------------------------------------------------------------


class ParseFailure(Exception):
    def __init__(self, diagnostic: Diagnostic) -> None:
        super().__init__(diagnostic.message)
        self.diagnostic = diagnostic


def _describe_expected(parser: Lark, expected: set[str]) -> str:
    names = []
    for term in sorted(expected):
        if term in _FRIENDLY:
            names.append(_FRIENDLY[term])
            continue
        try:
            pat = parser.get_terminal(term).pattern
        except KeyError:
            names.append(term.lower())
            continue
        names.append(f"`{pat.value}`" if pat.type == "str" else term.lower())
    statementish = sum(1 for n in names if n.strip("`") in STATEMENT_KEYWORDS)
    if statementish >= 5:
        rest = [n for n in names if n.strip("`") not in STATEMENT_KEYWORDS + DECLARATION_KEYWORDS + SETTING_KEYWORDS
                and n != "a name"]
        names = ["a statement"] + rest
    names = sorted(set(names), key=lambda n: (n != "a statement", n))
    if len(names) > 8:
        names = names[:8] + ["…"]
    if len(names) == 1:
        return names[0]
    return ", ".join(names[:-1]) + " or " + names[-1]


def _tokens_before(parser: Lark, text: str, line: int, column: int) -> tuple[Token | None, Token | None]:
    """The two tokens before (line, column): (the one before the previous, the previous)."""
    before = prev = None
    try:
        for tok in parser.lex(text):
            if (tok.line, tok.column) >= (line, column):
                break
            before, prev = prev, tok
    except UnexpectedInput:
        pass
    return before, prev


def _unknown_unit(tok: Token) -> tuple[str, str]:
    hint = did_you_mean(str(tok), UNITS) or (
        "units: mm, cm, m (length); deg, rad (angle); s, min, h (duration); Wh (energy)")
    return f"unknown unit `{tok}`", hint


def _syntax_diagnostic(parser: Lark, err: UnexpectedInput, text: str, file: str, start: str) -> Diagnostic:
    lines = text.splitlines()

    def diag(line: int, col: int, end_col: int, message: str, hint: str | None = None) -> Diagnostic:
        src = lines[line - 1] if 1 <= line <= len(lines) else ""
        return Diagnostic(file, line, col, line, end_col, ERROR, message, hint, src)

    if isinstance(err, UnexpectedCharacters):
        line, col = err.line, err.column
        ch = text[err.pos_in_stream] if 0 <= err.pos_in_stream < len(text) else ""
        if ch == '"':
            return diag(line, col, col + 1, "unterminated string",
                        'a string ends with `"` on the same line; write `\\"` for a quote inside it')
        if ch == ";":
            return diag(line, col, col + 1, "unexpected `;`",
                        "there is no `;` in the language: put the next statement on its own line")
        shown = ch if ch.isprintable() else repr(ch)
        return diag(line, col, col + 1, f"unexpected character `{shown}`",
                    "names use letters, digits and `_`; comments start with `#`")

    if isinstance(err, UnexpectedEOF) or (isinstance(err, UnexpectedToken) and err.token.type == "$END"):
        line = max(len(lines), 1)
        col = len(lines[-1]) + 1 if lines else 1
        expected = getattr(err, "expected", None) or set()
        before, prev = _tokens_before(parser, text, 10**9, 0)
        if prev is not None and prev.type == "NAME" and before is not None and before.type == "NUMBER":
            return diag(prev.line, prev.column, prev.end_column, *_unknown_unit(prev))
        if start == "mission" and not text.strip():
            return diag(1, 1, 1, "empty mission file",
                        'a mission file starts with `mission "TITLE"`, then its statements')
        what = _describe_expected(parser, set(expected)) if expected else "more input"
        hint = "a `{` has no matching `}`" if "RBRACE" in expected else None
        return diag(line, col, col, f"unexpected end of file, expected {what}", hint)

    assert isinstance(err, UnexpectedToken)
    tok = err.token
    line, col = tok.line, tok.column
    end_col = tok.end_column if tok.end_line == tok.line else col + 1
    value = str(tok)
    expected = set(err.expected)
    before, prev = _tokens_before(parser, text, line, col)

    if start == "mission" and prev is None and value != "mission":
        return diag(line, col, end_col, f'a mission file starts with `mission "TITLE"`, found `{value}`',
                    "put the mission's title on the first line, e.g. mission \"Dig near the lander\"")
    if start == "library" and value == "mission":
        return diag(line, col, end_col, "a file brought in with `use` has no `mission` header",
                    "a library holds only `let`, `target` and `define` statements")
    if tok.type == "NAME" and prev is not None and prev.type == "NUMBER":
        return diag(line, col, end_col, *_unknown_unit(tok))
    if (prev is not None and prev.type == "NAME" and before is not None and before.type == "NUMBER"
            and "LPAR" in expected and tok.type != "LPAR"):  # `within 2 ft` then the next statement
        return diag(prev.line, prev.column, prev.end_column, *_unknown_unit(prev))
    if prev is not None and prev.type == "NAME" and "LPAR" in expected and tok.type != "LPAR":
        pl, pc = prev.line, prev.column
        hint = did_you_mean(str(prev), KEYWORDS)
        if hint:
            return diag(pl, pc, prev.end_column, f"unknown keyword `{prev}`", hint)
        return diag(pl, pc, prev.end_column, f"unknown statement `{prev}`",
                    f"a procedure call is written `{prev}(…)`; statements start with a keyword such as goto, dig or image")
    if tok.type == "NAME" and value not in KEYWORDS and expected and "NAME" not in expected:
        hint = did_you_mean(value, KEYWORDS)
        if hint:
            return diag(line, col, end_col, f"unknown keyword `{value}`", hint)
    if value in KEYWORDS and "NAME" in expected and len(expected) <= 3:
        return diag(line, col, end_col, f"`{value}` is a reserved word and cannot be used as a name",
                    f"choose another name, e.g. `{value}_1`")
    if start == "library" and value in STATEMENT_KEYWORDS + SETTING_KEYWORDS:
        return diag(line, col, end_col, f"`{value}` is not allowed in a library file",
                    "a file brought in with `use` holds only `let`, `target` and `define` statements")
    if value in DECLARATION_KEYWORDS + SETTING_KEYWORDS and "RBRACE" in expected:
        return diag(line, col, end_col, f"`{value}` is not allowed inside `{{ }}`",
                    "settings and declarations belong at the top level of the file; blocks hold actions only")
    hint = None
    if tok.type == "NAME" and "NAME" not in expected:
        hint = did_you_mean(value, KEYWORDS)
    return diag(line, col, end_col, f"unexpected `{value}`, expected {_describe_expected(parser, expected)}", hint)


def _too_many(span: ast.Span, text: str) -> Diagnostic:
    line = text.split("\n", span.line)[span.line - 1] if span.line >= 1 else ""
    return Diagnostic(span.file, span.line, span.column, span.line, span.column + 1, ERROR,
                      f"more than {MAX_STATEMENTS:,} statements in one file",
                      "split the mission, or use `repeat` and `define` for repeated work (dsl/REFERENCE.md, \"Limits\")",
                      line)


def parse_text(text: str, file: str, *, start: str = "mission") -> ast.MissionFile | ast.LibraryFile:
    """Parse ``text`` (the contents of ``file``) into the AST; raise :class:`ParseFailure` on a syntax error."""
    parser, builder = _ast_parser()
    with _AST_LOCK:
        builder.file = file
        builder.statements = 0
        try:
            return parser.parse(text, start=start)
        except UnexpectedInput as err:
            raise ParseFailure(_syntax_diagnostic(lark_parser(), err, text, file, start)) from None
        except TooManyStatements as err:
            raise ParseFailure(_too_many(err.span, text)) from None
        except VisitError as err:  # a defect in this module, not the user's: still no lark traceback
            if isinstance(err.orig_exc, TooManyStatements):
                raise ParseFailure(_too_many(err.orig_exc.span, text)) from None
            raise ParseFailure(Diagnostic(file, 1, 1, 1, 1, ERROR, f"internal compiler error: {err.orig_exc!r}")) from None
