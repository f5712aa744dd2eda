"""Every table of the report goes through one path, ``report._table``: each header and cell escaped, never
markup.  The reference here is the Jinja2 macro the tables were rendered with before (autoescaped, as the
report's environment): the same tables must give the same bytes, and hand-written HTML pins the format."""

from __future__ import annotations

import math

import jinja2
import numpy as np
import pandas as pd
import pytest

from rocky7.harness import report as R

# the macro of rocky7/harness/templates/table.html.j2 as it was (the report's tables until session 9)
_MACRO = """{%- macro table(header, rows, classes) -%}
<table class="{{ classes }}">
<thead><tr>{% for h in header %}<th>{{ h }}</th>{% endfor %}</tr></thead>
<tbody>
{% for row in rows %}<tr>{% for c in row %}{% if c.head %}<th>{{ c.text }}</th>{% else %}<td{% if c.cls %} class="{{ c.cls }}"{% endif %}>{% if c.href %}<a href="{{ c.href }}">{{ c.text }}</a>{% else %}{{ c.text }}{% endif %}</td>{% endif %}{% endfor %}</tr>
{% endfor %}</tbody>
</table>
{%- endmacro -%}"""


def _reference(df, *, index=False, classes="data", links=None, cell_classes=None) -> str:
    if df is None or df.empty:
        return ""
    links, cell_classes = links or {}, cell_classes or {}
    header = ([str(df.index.name or df.columns.name or "")] if index else []) + [str(c) for c in df.columns]
    rows = []
    for n, (label, values) in enumerate(zip(df.index, df.itertuples(index=False, name=None))):
        cells = [{"head": True, "text": R._fmt(label), "cls": "", "href": ""}] if index else []
        for col, v in zip(df.columns, values):
            text = "" if R._na(v) else R._fmt(v)
            cls = cell_classes[col][n] if col in cell_classes else ("num" if R._NUMBER.fullmatch(text) else "")
            cells.append({"head": False, "text": text, "cls": cls, "href": links[col][n] if col in links else ""})
        rows.append(cells)
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    return str(env.from_string(_MACRO).module.table(header, rows, classes))


def test_a_small_table_is_the_html_written_by_hand():
    df = pd.DataFrame({"a": [1, 2.5], "b <i>": ["x & y", float("nan")]})
    assert str(R._table(df)) == (
        '<table class="data">\n<thead><tr><th>a</th><th>b &lt;i&gt;</th></tr></thead>\n<tbody>\n'
        '<tr><td class="num">1</td><td>x &amp; y</td></tr>\n'
        '<tr><td class="num">2.5</td><td></td></tr>\n'
        "</tbody>\n</table>")


def test_links_classes_and_index_are_escaped_and_placed_as_written_by_hand():
    df = pd.DataFrame({"run": ["r1", "r2"], "status": ["ok", "bad"]}, index=pd.Index(["p", "q"], name="who"))
    html = str(R._table(df, index=True, classes='x"y', links={"run": ['a"b.html', ""]},
                        cell_classes={"status": ["s-ok", ""]}))
    assert html == (
        '<table class="x&#34;y">\n<thead><tr><th>who</th><th>run</th><th>status</th></tr></thead>\n<tbody>\n'
        '<tr><th>p</th><td><a href="a&#34;b.html">r1</a></td><td class="s-ok">ok</td></tr>\n'
        '<tr><th>q</th><td>r2</td><td>bad</td></tr>\n'
        "</tbody>\n</table>")


def _tables():
    rng = np.random.default_rng(7)
    words = ["<script>alert(1)</script>", "a&b", "'quoted'", '"dq"', "12", "-3.5e-07", ".5", "é ✓", "", "1.2.3"]
    n = 40
    yield pd.DataFrame({
        "int": rng.integers(-10**6, 10**6, n),
        "float": np.where(rng.random(n) < 0.2, np.nan, rng.normal(0, 1e4, n)),
        "text": rng.choice(words, n),
        "mixed": [None if i % 5 == 0 else (i if i % 2 else f"<{i}>") for i in range(n)],
        "nullable": pd.array([None if i % 3 == 0 else i for i in range(n)], dtype="Int64"),
        "flag": rng.random(n) < 0.5,
        "inf": [math.inf, -math.inf] * (n // 2),
    }), {}
    df = pd.DataFrame({"m": ["a", "b", "c"], "v": [1.0, 2.0, 3.0]}).set_index("m")
    df.columns.name = "cols<>"
    yield df, {"index": True}
    yield pd.DataFrame({"run": ["x", "y"], "status": ["success", "failed"]}), {
        "links": {"run": ["runs/x.html", "runs/y&z.html"]}, "cell_classes": {"status": ["status-success", "status-failed"]},
        "classes": "data wide"}
    yield pd.DataFrame([[1, 2], [3, 4]], columns=["dup", "dup"]), {}
    yield pd.DataFrame({"a": []}), {}


@pytest.mark.parametrize("case", range(5))
def test_the_tables_are_the_bytes_of_the_jinja_macro(case):
    df, kw = list(_tables())[case]
    assert str(R._table(df, **kw)) == _reference(df, **kw)


def test_a_table_is_markup_and_its_cells_are_never_markup():
    from markupsafe import Markup

    df = pd.DataFrame({"c": [Markup("<b>bold</b>")]})
    out = R._table(df)
    assert isinstance(out, Markup)
    assert "<b>" not in str(out) and "&lt;b&gt;bold&lt;/b&gt;" in str(out)
