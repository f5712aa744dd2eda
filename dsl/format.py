"""A pretty-printer for the AST: canonical mission text.

``parse(format(tree))`` gives the same tree (spans aside): the tests use
this as an oracle for the parser.  It is also a tidy-up tool:
``python -m dsl.format FILE`` prints the mission in canonical layout
(comments are not kept).
"""

from __future__ import annotations

import sys

from dsl import ast


def _str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def fmt_expr(e: ast.Expr) -> str:
    if isinstance(e, ast.Quantity):
        return e.text if e.unit is None else f"{e.text} {e.unit}"
    if isinstance(e, ast.Ref):
        return e.name
    if isinstance(e, ast.LanderRef):
        return "lander"
    if isinstance(e, ast.PointLit):
        s = f"({fmt_expr(e.x)}, {fmt_expr(e.y)})"
        return s + (f" {e.unit}" if e.unit else "")
    assert isinstance(e, ast.Offset)
    return f"{fmt_expr(e.base)} + {fmt_expr(e.delta)}"


def _within(e: ast.Expr | None) -> str:
    return f" within {fmt_expr(e)}" if e is not None else ""


def fmt_simple(st: ast.Simple, indent: str) -> list[str]:
    if isinstance(st, ast.Goto):
        return [f"goto {fmt_expr(st.point)}{_within(st.within)}"]
    if isinstance(st, ast.Path):
        return ["path " + " -> ".join(fmt_expr(p) for p in st.points) + _within(st.within)]
    if isinstance(st, ast.Face):
        return [f"face {fmt_expr(st.point)}"]
    if isinstance(st, ast.TurnTo):
        return [f"turn to {fmt_expr(st.heading)}"]
    if isinstance(st, ast.Localize):
        return ["localize"]
    if isinstance(st, ast.Image):
        return [f"image {st.kind}" + (f" at {fmt_expr(st.at)}" if st.at is not None else "")]
    if isinstance(st, ast.CalibrateSpectrometer):
        return ["calibrate spectrometer"]
    if isinstance(st, ast.Spectrometer):
        return [f"spectrometer {fmt_expr(st.target)}" + (f" approach {st.approach}" if st.approach else "")]
    if isinstance(st, ast.Laser):
        return [f"laser {fmt_expr(st.target)}"]
    if isinstance(st, ast.Dig):
        return [f"dig {fmt_expr(st.target)} depth {fmt_expr(st.depth)}"]
    if isinstance(st, ast.DumpSample):
        return ["dump sample"]
    if isinstance(st, ast.BurySeismometer):
        return [f"bury seismometer at {fmt_expr(st.at)}" + (f" depth {fmt_expr(st.depth)}" if st.depth else "")]
    if isinstance(st, ast.ReturnToLander):
        return ["return to lander" + _within(st.within)]
    if isinstance(st, ast.PanelTrackSun):
        return ["panel track sun"]
    if isinstance(st, ast.PanelTilt):
        return [f"panel tilt {fmt_expr(st.angle)}"]
    if isinstance(st, ast.Wait):
        return [f"wait {fmt_expr(st.duration)}"]
    if isinstance(st, ast.Call):
        return [f"{st.name}(" + ", ".join(fmt_expr(a) for a in st.args) + ")"]
    assert isinstance(st, ast.Repeat)
    return [f"repeat {st.count.text} {{"] + fmt_block(st.body, indent) + ["}"]


def fmt_policy(p: ast.Policy | None) -> str:
    if p is None:
        return ""
    if p.kind == "retry":
        assert p.retries is not None
        return f" or retry {p.retries.text}"
    return f" or {p.kind}"


def fmt_block(actions: tuple[ast.Action, ...], indent: str = "  ") -> list[str]:
    out = []
    for a in actions:
        lines = fmt_simple(a.stmt, indent)
        lines[-1] += fmt_policy(a.policy)
        out.extend(indent + line for line in lines)
    return out


def fmt_item(item: ast.Item) -> list[str]:
    if isinstance(item, ast.Action):
        return fmt_block((item,), "")
    if isinstance(item, ast.SiteMarsyard):
        return ["site marsyard"]
    if isinstance(item, ast.SiteSize):
        return [f"site {fmt_expr(item.width)} {item.sep} {fmt_expr(item.length)}"]
    if isinstance(item, ast.TerrainSetting):
        name = _str(item.name) if item.is_path else item.name
        return [f"terrain {name}" + (f" seed {item.seed.text}" if item.seed is not None else "")]
    if isinstance(item, ast.LanderSetting):
        return [f"lander at {fmt_expr(item.point)}"]
    if isinstance(item, ast.StartSetting):
        return [f"start at {fmt_expr(item.point)} heading {fmt_expr(item.heading)}"]
    if isinstance(item, ast.TimeSetting):
        return [f"time {item.text}"]
    if isinstance(item, ast.BudgetSetting):
        s = "budget"
        if item.time is not None:
            s += f" time {fmt_expr(item.time)}"
        if item.energy is not None:
            s += f" energy {fmt_expr(item.energy)}"
        return [s]
    if isinstance(item, ast.Let):
        return [f"let {item.name} = {fmt_expr(item.value)}"]
    if isinstance(item, ast.TargetPoint):
        return [f"target {item.name} = {fmt_expr(item.point)}"]
    if isinstance(item, ast.TargetRock):
        return [f"target {item.name} = rock near {fmt_expr(item.near)}{_within(item.within)}"]
    if isinstance(item, ast.Use):
        return [f"use {_str(item.path)}"]
    assert isinstance(item, ast.Define)
    params = ", ".join(p.name for p in item.params)
    return [f"define {item.name}({params}) {{"] + fmt_block(item.body) + ["}"]


def format_file(tree: ast.MissionFile | ast.LibraryFile) -> str:
    lines: list[str] = []
    if isinstance(tree, ast.MissionFile):
        lines.append(f"mission {_str(tree.title)}")
    for item in tree.items:
        lines.extend(fmt_item(item))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:  # pragma: no cover - a small developer tool
    from dsl.compiler import compile_file

    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m dsl.format FILE", file=sys.stderr)
        return 2
    r = compile_file(args[0])
    if r.ast is None:
        for d in r.diagnostics:
            print(d.format(), file=sys.stderr)
        return 1
    sys.stdout.write(format_file(r.ast))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
