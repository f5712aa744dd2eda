"""Inverses as oracles: queue JSON write/read, and parse -> format -> parse."""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dsl import ast
from dsl.format import format_file
from dsl.parser import lark_parser, parse_text
from rocky7 import commands as cq

ROOT = Path(__file__).resolve().parents[1]

# ---- JSON round trip ---------------------------------------------------------------------------
finite = st.floats(allow_nan=False, allow_infinity=False, width=64, min_value=-1e9, max_value=1e9)
names = st.none() | st.text(min_size=1, max_size=12)
point = st.builds(cq.PointTarget, finite, finite, names)
rock = st.builds(cq.RockTarget, st.text(min_size=1, max_size=12), finite, finite, finite)
target = point | rock
params = st.one_of(
    st.builds(cq.Goto, target, finite),
    st.builds(cq.Turn, heading=finite, face=st.none()),
    st.builds(cq.Turn, heading=st.none(), face=target),
    st.builds(cq.Localize),
    st.builds(cq.Image, st.sampled_from(["closeup", "panorama", "stereo"]), st.none() | target),
    st.builds(cq.CalibrateSpectrometer),
    st.builds(cq.Spectrometer, target, st.sampled_from(["down", "side"])),
    st.builds(cq.Laser, target),
    st.builds(cq.Dig, target, finite),
    st.builds(cq.Dump),
    st.builds(cq.BurySeismometer, point, finite),
    st.builds(cq.Panel, st.just("track"), st.none()),
    st.builds(cq.Panel, st.just("tilt"), finite),
    st.builds(cq.Wait, finite),
)
policy = st.builds(cq.FaultPolicy, st.just("abort")) | st.builds(cq.FaultPolicy, st.just("skip")) | st.builds(
    cq.FaultPolicy, st.just("retry"), st.integers(1, 100))
span = st.builds(cq.SourceSpan, st.text(min_size=1, max_size=20), st.integers(1, 10**6), st.integers(1, 10**4))
command = st.builds(lambda i, p, pol, s, via: cq.Command(i, p, pol, s, tuple(via)),
                    st.integers(1, 10**6), params, policy, span, st.lists(span, max_size=3))
settings_ = st.builds(cq.Settings, site_width=finite, site_length=finite, terrain=st.text(max_size=20),
                      seed=st.integers(0, 2**63 - 1), lander=st.tuples(finite, finite),
                      start=st.tuples(finite, finite), start_heading=finite, local_time=finite,
                      budget_time=st.none() | finite, budget_energy=st.none() | finite)
queue = st.builds(lambda t, s, se, cmds: cq.CommandQueue(t, s, se, tuple(cmds)),
                  st.text(max_size=30), st.text(max_size=30), settings_, st.lists(command, max_size=6))


@settings(max_examples=200, deadline=None)
@given(queue)
def test_queue_json_round_trip_is_lossless(q):
    text = q.to_json()
    back = cq.CommandQueue.from_json(text)
    assert back == q  # (-0.0 is written 0.0, which compares equal)
    assert back.to_json() == text  # and writing again is byte-identical


def test_non_finite_numbers_are_refused():
    q = cq.CommandQueue("t", "s", cq.Settings(), (cq.Command(1, cq.Wait(math.inf), cq.FaultPolicy(),
                                                             cq.SourceSpan("f", 1, 1)),))
    with pytest.raises(cq.QueueFormatError):
        q.to_json()


@pytest.mark.parametrize("text, message", [
    ("[]", "a command queue is a JSON object"),
    ("{", "not JSON"),
    ('{"schema": "rocky7.queue/99"}', "unsupported queue schema"),
    ('{"schema": "rocky7.queue/1", "title": "t"}', "malformed command queue"),
])
def test_bad_queue_json_is_a_clear_error(text, message):
    with pytest.raises(cq.QueueFormatError, match=message):
        cq.CommandQueue.from_json(text)


def test_unknown_op_is_a_clear_error():
    good = cq.CommandQueue("t", "s", cq.Settings(), (cq.Command(1, cq.Localize(), cq.FaultPolicy(),
                                                                cq.SourceSpan("f", 1, 1)),)).to_json()
    with pytest.raises(cq.QueueFormatError, match="unknown op 'fly'"):
        cq.CommandQueue.from_json(good.replace('"localize"', '"fly"'))


# ---- parse -> format -> parse ----------------------------------------------------------------------
def strip(node):
    """The tree without its spans (positions change when the text is reformatted)."""
    if isinstance(node, tuple):
        return tuple(strip(n) for n in node)
    if is_dataclass(node) and not isinstance(node, ast.Span):
        return (type(node).__name__,) + tuple(
            strip(getattr(node, f.name)) for f in fields(node) if not f.name.endswith("span") and f.name != "file")
    return node


def _sources():
    files = sorted((ROOT / "missions").rglob("*.r7")) + sorted((ROOT / "tests" / "bad").rglob("*.r7"))
    return [p for p in files if p.stat().st_size]


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_format_then_parse_gives_the_same_tree(path):
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        pytest.skip("not UTF-8 (tested elsewhere)")
    start = "library" if "lib" in path.parts else "mission"
    try:
        tree = parse_text(text, "a.r7", start=start)
    except Exception:  # noqa: BLE001 - broken on purpose
        pytest.skip("does not parse (tested in the golden diagnostics)")
    again = parse_text(format_file(tree), "b.r7", start=start)
    assert strip(again) == strip(tree)


num = st.sampled_from(["1", "2.5", "0.25", "12", "1e-2", "-3"])
unit_len = st.sampled_from(["mm", "cm", "m"])
name = st.sampled_from(["a", "patch", "r1", "_x"])
qty = st.builds(lambda n, u: f"{n} {u}", num, st.sampled_from(["mm", "cm", "m", "deg", "rad", "s", "min", "h", "Wh"]))
pt = st.one_of(
    st.builds(lambda x, y, u: f"({x}, {y}) {u}", num, num, unit_len),
    st.builds(lambda x, ux, y, uy: f"({x} {ux}, {y} {uy})", num, unit_len, num, unit_len),
    name, st.just("lander"),
    st.builds(lambda n, x, y: f"{n} + ({x}, {y}) m", name | st.just("lander"), num, num),
)
val = qty | pt
pol = st.sampled_from(["", " or skip", " or abort", " or retry 3"])
simple = st.one_of(
    st.builds(lambda p, w: f"goto {p}" + (f" within {w}" if w else ""), pt, st.none() | qty),
    st.builds(lambda ps: "path " + " -> ".join(ps), st.lists(pt, min_size=2, max_size=4)),
    st.builds(lambda p: f"face {p}", pt), st.builds(lambda q: f"turn to {q}", qty),
    st.just("localize"), st.just("image panorama"), st.just("image stereo"),
    st.builds(lambda p: f"image closeup at {p}", pt), st.just("calibrate spectrometer"),
    st.builds(lambda p, a: f"spectrometer {p}" + a, pt, st.sampled_from(["", " approach down", " approach side"])),
    st.builds(lambda p: f"laser {p}", pt), st.builds(lambda p, q: f"dig {p} depth {q}", pt, qty),
    st.just("dump sample"), st.builds(lambda p: f"bury seismometer at {p}", pt),
    st.just("return to lander"), st.just("panel track sun"), st.builds(lambda q: f"panel tilt {q}", qty),
    st.builds(lambda q: f"wait {q}", qty), st.builds(lambda n, a: f"{n}(" + ", ".join(a) + ")", name, st.lists(val, max_size=3)),
)
action = st.builds(lambda s, p: s + p, simple, pol)
block = st.recursive(st.lists(action, max_size=3),
                     lambda inner: st.lists(action | st.builds(lambda b, p: "repeat 2 {\n" + "\n".join(b) + "\n}" + p, inner, pol),
                                            max_size=3), max_leaves=8)
decl = st.one_of(
    st.builds(lambda n, v: f"let {n} = {v}", name, val),
    st.builds(lambda n, p: f"target {n} = {p}", name, pt),
    st.builds(lambda n, p: f"target {n} = rock near {p} within 2 m", name, pt),
    st.builds(lambda n, b: f"define {n}(p, q) {{\n" + "\n".join(b) + "\n}", name, block),
    st.just('use "lib/x.r7"'), st.just("site marsyard"), st.just("site 15 m x 25 m"), st.just("terrain vl1 seed 4"),
    st.just('terrain "t.toml"'), st.just("time 09:30"), st.just("budget time 1 h energy 5 Wh"),
    st.just("budget energy 5 Wh"), st.builds(lambda p: f"lander at {p}", pt),
    st.builds(lambda p, q: f"start at {p} heading {q}", pt, qty),
)
program = st.builds(lambda items: 'mission "gen \\"q\\""\n' + "\n".join(items),
                    st.lists(decl | action | block.map(lambda b: "\n".join(b)), max_size=8))


@settings(max_examples=200, deadline=None)
@given(program)
def test_format_parse_property(text):
    tree = parse_text(text, "a.r7")
    assert strip(parse_text(format_file(tree), "b.r7")) == strip(tree)


def test_grammar_has_no_conflicts():
    """lark's strict mode turns any shift/reduce conflict or terminal collision into an error."""
    assert lark_parser(strict=True) is not None
