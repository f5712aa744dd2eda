"""Stage 1 (text -> lark tree) and stage 2 (tree -> typed AST) of the compiler.

The grammar lives in ``dsl/grammar.lark`` and is loaded once per process
(LALR, basic lexer, positions propagated, tables cached on disk so that
``rocky7 check`` starts fast).  Syntax errors become :class:`Diagnostic`
objects with the exact line and column and, where it helps, a hint: an
unknown unit or keyword gets a "did you mean", a reserved word used as a
name says so.  Nothing from lark ever reaches the user.
"""

from __future__ import annotations

import tempfile
from functools import lru_cache
from pathlib import Path

from lark import Lark, Token, Transformer_NonRecursive, Tree, v_args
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


def _cache_path() -> str:
    return str(Path(tempfile.gettempdir()) / "rocky7-dsl-grammar.lark-cache")


@lru_cache(maxsize=None)
def lark_parser(strict: bool = False) -> Lark:
    """The one grammar, built once.  ``strict=True`` makes any conflict an error (used by a test)."""
    options = dict(
        parser="lalr", lexer="basic", start=["mission", "library"], propagate_positions=True,
        maybe_placeholders=True,
    )
    if strict:
        return Lark(GRAMMAR_FILE.read_text(encoding="utf-8"), strict=True, **options)
    try:
        return Lark.open_from_package("dsl", "grammar.lark", ("",), cache=_cache_path(), **options)
    except OSError:  # an unwritable temp dir: build without the cache
        return Lark.open_from_package("dsl", "grammar.lark", ("",), **options)


# ---- stage 2: tree -> AST ----------------------------------------------------------------


def _tok_span(file: str, tok: Token) -> ast.Span:
    return ast.Span(file, tok.line, tok.column, tok.end_line, tok.end_column)


def _unescape(s: str) -> str:
    body = s[1:-1]
    out, i = [], 0
    while i < len(body):
        c = body[i]
        if c == "\\" and i + 1 < len(body):
            out.append(body[i + 1])
            i += 2
        else:
            out.append(c)
            i += 1
    return "".join(out)


@v_args(meta=True)
class _ToAst(Transformer_NonRecursive):
    def __init__(self, file: str) -> None:
        super().__init__()
        self.file = file

    def _s(self, meta) -> ast.Span:
        if getattr(meta, "empty", True):
            return ast.Span(self.file, 1, 1, 1, 1)
        return ast.Span(self.file, meta.line, meta.column, meta.end_line, meta.end_column)

    # files
    def mission(self, meta, c):
        title, *items = c
        return ast.MissionFile(_unescape(title), tuple(items), self.file, self._s(meta))

    def library(self, meta, c):
        return ast.LibraryFile(tuple(c), self.file, self._s(meta))

    # settings
    def site_marsyard(self, meta, c):
        return ast.SiteMarsyard(self._s(meta))

    def site_size(self, meta, c):
        w, sep, l = c
        return ast.SiteSize(w, str(sep), _tok_span(self.file, sep), l, self._s(meta))

    def seed(self, meta, c):
        tok = c[0]
        return ast.Quantity(float(tok), None, str(tok), _tok_span(self.file, tok))

    def terrain(self, meta, c):
        name, seed = c
        is_path = name.type == "STRING"
        text = _unescape(name) if is_path else str(name)
        return ast.TerrainSetting(text, is_path, seed, _tok_span(self.file, name), self._s(meta))

    def lander(self, meta, c):
        return ast.LanderSetting(c[0], self._s(meta))

    def start_pose(self, meta, c):
        return ast.StartSetting(c[0], c[1], self._s(meta))

    def clock(self, meta, c):
        return ast.TimeSetting(str(c[0]), self._s(meta))

    def budget_time(self, meta, c):
        return ("time", c[0])

    def budget_energy(self, meta, c):
        return ("energy", c[0])

    def budget(self, meta, c):
        d = dict(x for x in c if x is not None)
        return ast.BudgetSetting(d.get("time"), d.get("energy"), self._s(meta))

    # declarations
    def let(self, meta, c):
        return ast.Let(str(c[0]), c[1], _tok_span(self.file, c[0]), self._s(meta))

    def target_point(self, meta, c):
        return ast.TargetPoint(str(c[0]), c[1], _tok_span(self.file, c[0]), self._s(meta))

    def target_rock(self, meta, c):
        return ast.TargetRock(str(c[0]), c[1], c[2], _tok_span(self.file, c[0]), self._s(meta))

    def params(self, meta, c):
        return tuple(ast.Param(str(t), _tok_span(self.file, t)) for t in c)

    def define(self, meta, c):
        name, params, body = c
        return ast.Define(str(name), params or (), body, _tok_span(self.file, name), self._s(meta))

    def use(self, meta, c):
        return ast.Use(_unescape(c[0]), _tok_span(self.file, c[0]), self._s(meta))

    # actions
    def action(self, meta, c):
        return ast.Action(c[0], c[1], self._s(meta))

    def policy(self, meta, c):
        kind = str(c[0])
        retries = None
        if kind == "retry":
            tok = c[1]
            retries = ast.Quantity(float(tok), None, str(tok), _tok_span(self.file, tok))
        return ast.Policy(kind, retries, self._s(meta))

    def block(self, meta, c):
        return tuple(c)

    def within(self, meta, c):
        return c[0]

    def goto(self, meta, c):
        return ast.Goto(c[0], c[1], self._s(meta))

    def path(self, meta, c):
        *points, within = c
        return ast.Path(tuple(points), within, self._s(meta))

    def face(self, meta, c):
        return ast.Face(c[0], self._s(meta))

    def turn_to(self, meta, c):
        return ast.TurnTo(c[0], self._s(meta))

    def localize(self, meta, c):
        return ast.Localize(self._s(meta))

    def image(self, meta, c):
        kind = str(c[0])
        at = c[1] if len(c) > 1 else None
        return ast.Image(kind, at, self._s(meta))

    def calibrate(self, meta, c):
        return ast.CalibrateSpectrometer(self._s(meta))

    def approach(self, meta, c):
        return str(c[0])

    def spectrometer(self, meta, c):
        return ast.Spectrometer(c[0], c[1], self._s(meta))

    def laser(self, meta, c):
        return ast.Laser(c[0], self._s(meta))

    def dig(self, meta, c):
        return ast.Dig(c[0], c[1], self._s(meta))

    def dump(self, meta, c):
        return ast.DumpSample(self._s(meta))

    def bury_depth(self, meta, c):
        return c[0]

    def bury(self, meta, c):
        return ast.BurySeismometer(c[0], c[1], self._s(meta))

    def return_to_lander(self, meta, c):
        return ast.ReturnToLander(c[0], self._s(meta))

    def panel_track(self, meta, c):
        return ast.PanelTrackSun(self._s(meta))

    def panel_tilt(self, meta, c):
        return ast.PanelTilt(c[0], self._s(meta))

    def wait(self, meta, c):
        return ast.Wait(c[0], self._s(meta))

    def repeat(self, meta, c):
        tok, body = c
        count = ast.Quantity(float(tok), None, str(tok), _tok_span(self.file, tok))
        return ast.Repeat(count, body, self._s(meta))

    def args(self, meta, c):
        return tuple(c)

    def call(self, meta, c):
        name, args = c
        return ast.Call(str(name), args or (), _tok_span(self.file, name), self._s(meta))

    # expressions
    def unit(self, meta, c):
        return str(c[0])

    def quantity(self, meta, c):
        tok, unit = c
        return ast.Quantity(float(tok), unit, str(tok), self._s(meta))

    def ref(self, meta, c):
        return ast.Ref(str(c[0]), self._s(meta))

    def lander_ref(self, meta, c):
        return ast.LanderRef(self._s(meta))

    def point_lit(self, meta, c):
        return ast.PointLit(c[0], c[1], c[2], self._s(meta))

    def offset(self, meta, c):
        return ast.Offset(c[0], c[1], self._s(meta))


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


def parse_text(text: str, file: str, *, start: str = "mission") -> ast.MissionFile | ast.LibraryFile:
    """Parse ``text`` (the contents of ``file``) into the AST; raise :class:`ParseFailure` on a syntax error."""
    parser = lark_parser()
    try:
        tree: Tree = parser.parse(text, start=start)
    except UnexpectedInput as err:
        raise ParseFailure(_syntax_diagnostic(parser, err, text, file, start)) from None
    try:
        return _ToAst(file).transform(tree)
    except VisitError as err:  # a defect in this module, not the user's: still no lark traceback
        raise ParseFailure(Diagnostic(file, 1, 1, 1, 1, ERROR, f"internal compiler error: {err.orig_exc!r}")) from None
