"""``rocky7 check`` and ``rocky7 compile``: the mission language on the command line.

Only the compiler is imported here (lark and the standard library), so
``rocky7 check`` starts in a fraction of a second.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
from pathlib import Path

CHECK_EPILOG = """\
examples:
  rocky7 check missions/dig.r7
  rocky7 check missions/*.r7 --strict     warnings fail too

Diagnostics read FILE:LINE:COL: error: MESSAGE, with the line, a caret and a hint.
exit status: 0 no errors (warnings allowed unless --strict), 1 errors, 2 usage
"""

COMPILE_EPILOG = """\
examples:
  rocky7 compile missions/dig.r7                 the command queue as JSON on stdout
  rocky7 compile missions/dig.r7 -o dig.json
  rocky7 compile missions/dig.r7 --dump ast      the output of one compiler stage

stages: tokens (lexer), ast (parser), checked (settings and names after checking), queue (default)
exit status: 0 compiled, 1 the mission has errors, 2 usage
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("check", help="check missions for errors, compiler-style",
                       description="Check mission files (.r7): syntax, names, units, ranges, sample flow, budgets.",
                       epilog=CHECK_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("files", nargs="+", metavar="FILE", help="mission files")
    p.add_argument("--strict", action="store_true", help="treat warnings as errors")
    p.add_argument("--json", action="store_true", help="diagnostics as JSON lines on stdout")
    p.set_defaults(func=run_check)

    c = sub.add_parser("compile", help="compile a mission to its command queue (JSON)",
                       description="Compile a mission file to the rover's command queue, as deterministic JSON.",
                       epilog=COMPILE_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("file", metavar="FILE", help="mission file")
    c.add_argument("-o", "--output", metavar="OUT", help="write the queue here instead of stdout")
    c.add_argument("--dump", choices=("tokens", "ast", "checked", "queue"), default="queue",
                   help="print the output of this stage instead (default: queue)")
    c.set_defaults(func=run_compile)


def _expand(files: list[str]) -> list[str]:
    """Shell globs are expanded by the shell; on a shell that did not (or in tests), expand them here."""
    out: list[str] = []
    for f in files:
        if any(ch in f for ch in "*?[") and not Path(f).exists():
            matches = sorted(glob.glob(f))
            out.extend(matches or [f])
        else:
            out.append(f)
    return out


def run_check(args: argparse.Namespace) -> int:
    from dsl.compiler import compile_file
    from rocky7.errors import UserError

    n_err = n_warn = 0
    files = _expand(args.files)
    for f in files:
        try:
            result = compile_file(f)
        except (OSError, UserError) as err:  # one file's trouble never stops the others being checked
            print(f"{f}:1:1: error: {err}", file=sys.stderr)
            n_err += 1
            continue
        for d in result.diagnostics:
            if args.json:
                print(json.dumps(d.to_dict(), ensure_ascii=False))
            else:
                print(d.format(), file=sys.stderr)
        n_err += len(result.errors)
        n_warn += len(result.warnings)
    if not args.json:
        verdict = "ok" if n_err == 0 and not (args.strict and n_warn) else "failed"
        print(f"checked {len(files)} file{'s' if len(files) != 1 else ''}: {n_err} error{'s' if n_err != 1 else ''}, "
              f"{n_warn} warning{'s' if n_warn != 1 else ''} — {verdict}", file=sys.stderr)
    if n_err or (args.strict and n_warn):
        return 1
    return 0


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def run_compile(args: argparse.Namespace) -> int:
    from dsl.compiler import compile_file

    if args.dump == "tokens":
        return _dump_tokens(args.file)
    result = compile_file(args.file)
    for d in result.diagnostics:
        print(d.format(), file=sys.stderr)
    if args.dump == "ast":
        if result.ast is None:
            return 1
        print(_pretty(result.ast))
        return 1 if result.errors else 0
    if args.dump == "checked":
        if result.checked is None:
            return 1
        ck = result.checked
        print(json.dumps({"settings": {k: v for k, v in vars(ck.settings).items() if k != "budget_span"},
                          "procedures": {n: [p.name for p in proc.decl.params] for n, proc in sorted(ck.procedures.items())},
                          "actions": len(ck.actions)}, indent=2, default=str))
        return 1 if result.errors else 0
    if result.queue is None:
        print(f"rocky7: {args.file}: not compiled ({len(result.errors)} error{'s' if len(result.errors) != 1 else ''})",
              file=sys.stderr)
        return 1
    text = result.queue.to_json()
    if args.output:
        out = Path(args.output)
        if out.exists() and (out.suffix == ".r7" or _same_file(out, Path(args.file))):
            from rocky7.errors import UserError

            # -o dig.r7 (a slip for -o dig.json) wrote the queue's JSON over the mission's source
            raise UserError(f"{args.output}: is a mission file; the queue would overwrite it",
                            hint="write the queue to a .json file, e.g. -o "
                                 f"{Path(args.file).with_suffix('.json').name}")
        try:
            Path(args.output).write_text(text, encoding="utf-8")
        except OSError as err:
            from rocky7.errors import UserError

            raise UserError(f"{args.output}: cannot write the queue: {err.strerror}") from None
        print(f"wrote {len(result.queue.commands)} commands to {args.output}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def _dump_tokens(file: str) -> int:
    from lark.exceptions import UnexpectedInput

    from dsl.includes import SourceError, read_source
    from dsl.parser import lark_parser

    try:
        text = read_source(Path(file))
    except SourceError as err:
        print(f"{file}:{err.line}:{err.column}: error: {err.message}", file=sys.stderr)
        return 1
    try:
        for tok in lark_parser().lex(text):
            print(f"{tok.line}:{tok.column}\t{tok.type}\t{tok.value!r}")
    except UnexpectedInput as err:
        print(f"{file}:{err.line}:{err.column}: error: unexpected character", file=sys.stderr)
        return 1
    return 0


def _pretty(root: object) -> str:
    """An indented dump of the AST.  Iterative (an explicit stack), so any nesting the compiler
    accepts prints: recursion here hit RecursionError at 300 nested `repeat`s (issue 14)."""
    from dsl import ast

    lines: list[str] = []
    todo: list[tuple[object, int]] = [(root, 0)]
    while todo:
        node, indent = todo.pop()
        if isinstance(node, str) and indent < 0:  # a field label, already indented
            lines.append(node)
            continue
        pad = "  " * indent
        if isinstance(node, tuple):
            todo.extend((n, indent) for n in reversed(node))
            continue
        if isinstance(node, ast.Span) or not hasattr(node, "__dataclass_fields__"):
            lines.append(pad + repr(node))
            continue
        fields = [f for f in node.__dataclass_fields__ if not f.endswith("span")]  # type: ignore[attr-defined]
        values = {f: getattr(node, f) for f in fields}
        simple = {f: v for f, v in values.items() if not hasattr(v, "__dataclass_fields__") and not isinstance(v, tuple)}
        span = getattr(node, "span", None)
        where = f" @{span.line}:{span.column}" if span is not None else ""
        lines.append(pad + type(node).__name__ + where
                     + (" " + " ".join(f"{k}={v!r}" for k, v in simple.items()) if simple else ""))
        nested: list[tuple[object, int]] = []
        for f in fields:
            if f in simple:
                continue
            nested.append((pad + f"  {f}:", -1))
            nested.append((values[f], indent + 2))
        todo.extend(reversed(nested))
    return "\n".join(lines)
