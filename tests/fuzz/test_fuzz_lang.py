"""Fuzzing the mission language (issue 14): grammar-generated missions with extreme numbers, random
bytes and mutated missions through the real `rocky7 check` and `rocky7 compile`.

The property: nothing `check` accepts can make `compile` fail — a mission without errors always has a
queue, whose JSON has only finite numbers and reads back to the same queue.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from dsl.compiler import compile_text
from fuzzkit import (
    EXTREME_NUMBERS, ROOT, assert_all_clean, fuzz_cases, hypothesis_settings, mutate_text, random_bytes,
    run_cli_many,
)
from rocky7.commands import CommandQueue

TERRAINS = ["flat", "mars_nominal", "vl1", "vl2"]
NUMBER = re.compile(r"-?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")
GRAMMAR_EXTREMES = [x for x in EXTREME_NUMBERS if NUMBER.fullmatch(x)]

# ---- missions from the grammar, with extreme numbers ---------------------------------------------------

small = st.integers(0, 24).map(str)
number = st.one_of(small, small, small, st.sampled_from(GRAMMAR_EXTREMES),
                   st.integers(-(10**30), 10**30).map(str),
                   st.floats(allow_nan=False, allow_infinity=False).map(lambda f: repr(f).replace("e+", "e")),
                   st.sampled_from(["1000", "1000.0001", "3600", "3601", "1000000", "1000001", "100000", "2.5",
                                    "9223372036854775807", "9223372036854775808", "9007199254740993"]))
unit = st.sampled_from(["mm", "cm", "m", "m", "m", "deg", "rad", "s", "min", "h", "Wh", ""])
qty = st.builds(lambda n, u: f"{n} {u}".strip(), number, unit)
names = st.sampled_from(["a", "b", "p", "q", "t1", "rock1"])
point = st.one_of(
    st.builds(lambda x, y, u: f"({x}, {y}) {u}", number, number, st.sampled_from(["m", "cm", "mm", "deg"])),
    st.builds(lambda x, y: f"({x}, {y})", qty, qty),
    names, st.just("lander"),
    st.builds(lambda x, y: f"lander + ({x}, {y}) m", number, number),
)
value = st.one_of(qty, point)
policy = st.sampled_from(["", "", " or skip", " or abort"]) | number.map(lambda n: f" or retry {n}")
simple = st.one_of(
    st.builds(lambda p, w: f"goto {p}" + (f" within {w}" if w else ""), point, st.none() | qty),
    st.builds(lambda ps, w: "path " + " -> ".join(ps) + (f" within {w}" if w else ""),
              st.lists(point, min_size=2, max_size=4), st.none() | qty),
    st.builds(lambda p: f"face {p}", point), st.builds(lambda q: f"turn to {q}", qty),
    st.just("localize"), st.builds(lambda p: f"image closeup at {p}", point), st.just("image panorama"),
    st.just("calibrate spectrometer"), st.builds(lambda p: f"spectrometer {p}", point),
    st.builds(lambda p: f"laser {p}", point), st.builds(lambda p, d: f"dig {p} depth {d}", point, qty),
    st.just("dump sample"), st.builds(lambda p, d: f"bury seismometer at {p} depth {d}", point, qty),
    st.builds(lambda w: "return to lander" + (f" within {w}" if w else ""), st.none() | qty),
    st.just("panel track sun"), st.builds(lambda q: f"panel tilt {q}", qty), st.builds(lambda q: f"wait {q}", qty),
    st.builds(lambda n, a: f"{n}(" + ", ".join(a) + ")", names, st.lists(value, max_size=2)),
)
action = st.builds(lambda s, p: s + p, simple, policy)
block = st.recursive(
    st.lists(action, max_size=3),
    lambda inner: st.lists(action | st.builds(lambda n, b, p: f"repeat {n} {{\n" + "\n".join(b) + "\n}" + p,
                                              number, inner, policy), max_size=3),
    max_leaves=8)
setting = st.one_of(
    st.builds(lambda w, l: f"site {w} x {l}", qty, qty), st.just("site marsyard"),
    st.builds(lambda t, s: f"terrain {t}" + (f" seed {s}" if s else ""), st.sampled_from(TERRAINS), st.none() | number),
    st.builds(lambda p: f"lander at {p}", point), st.builds(lambda p, h: f"start at {p} heading {h}", point, qty),
    st.sampled_from(["time 09:30", "time 23:59", "time 24:00"]),
    st.builds(lambda t, e: f"budget time {t} energy {e}", qty, qty),
)
decl = st.one_of(
    st.builds(lambda n, v: f"let {n} = {v}", names, value),
    st.builds(lambda n, p: f"target {n} = {p}", names, point),
    st.builds(lambda n, p, w: f"target {n} = rock near {p} within {w}", names, point, qty),
    st.builds(lambda n, b: f"define {n}(p, q) {{\n" + "\n".join(b) + "\n}", names, block),
)
mission = st.builds(lambda items: 'mission "fuzz"\n' + "\n".join(items) + "\n",
                    st.lists(st.one_of(setting, decl, action, block.map("\n".join)), max_size=10))


@hypothesis_settings(150)
@given(mission)
def test_property_what_check_accepts_compiles(text):
    r = compile_text(text, "fuzz.r7", known_terrains=TERRAINS)  # never raises
    for d in r.diagnostics:
        assert d.line >= 1 and d.column >= 1 and d.message
    if r.ok:  # check accepts: compile must give a queue whose JSON is finite and reads back to itself
        assert r.queue is not None
        out = r.queue.to_json()
        assert "Infinity" not in out and "NaN" not in out
        doc = json.loads(out)
        assert doc["schema"] == "rocky7.queue/1"
        assert CommandQueue.from_json(out).to_json() == out


# ---- the real CLI on random bytes and mutated missions -------------------------------------------------

DUMPS = (["check"], ["compile"], ["compile", "--dump", "tokens"], ["compile", "--dump", "ast"],
         ["compile", "--dump", "checked"], ["check", "--json"])


def _cases(files: list[Path], rng) -> list[list[str]]:
    out = []
    for f in files:
        for _ in range(2):
            cmd = DUMPS[int(rng.integers(0, len(DUMPS)))]
            out.append([cmd[0], str(f), *cmd[1:]])
    return out


def test_fuzz_random_bytes(tmp_path, rng):
    files = []
    for i in range(fuzz_cases(30)):
        data = random_bytes(rng, 2048)
        if i % 3 == 0:
            data = b'mission "fuzz"\n' + data
        f = tmp_path / f"r{i}.r7"
        f.write_bytes(data)
        files.append(f)
    assert_all_clean(run_cli_many(_cases(files, rng), cwd=tmp_path), note="random bytes")


def test_fuzz_mutated_missions(tmp_path, rng):
    seeds = sorted((ROOT / "missions").glob("*.r7"))
    texts = [p.read_text(encoding="utf-8") for p in seeds]
    files = []
    for i in range(fuzz_cases(60)):
        text = mutate_text(texts[i % len(texts)], rng)
        f = tmp_path / f"m{i}.r7"
        f.write_text(text, encoding="utf-8")
        files.append(f)
    assert_all_clean(run_cli_many(_cases(files, rng), cwd=tmp_path), note="mutated missions")


def test_fuzz_extreme_numbers_in_every_number_of_a_mission(tmp_path, rng):
    """Each number of missions/*.r7 replaced, one at a time, by each of a few extreme values."""
    files = []
    for p in sorted((ROOT / "missions").glob("*.r7")):
        text = p.read_text(encoding="utf-8")
        spots = [m for m in NUMBER.finditer(text) if not text[max(0, m.start() - 1)].isalnum()]
        for k in range(fuzz_cases(8)):
            m = spots[int(rng.integers(0, len(spots)))]
            x = EXTREME_NUMBERS[int(rng.integers(0, len(EXTREME_NUMBERS)))]
            f = tmp_path / f"{p.stem}-{k}.r7"
            f.write_text(text[:m.start()] + x + text[m.end():], encoding="utf-8")
            files.append(f)
    assert_all_clean(run_cli_many([["compile", str(f)] for f in files], cwd=tmp_path), note="extreme numbers")


def test_fuzz_deep_nesting_every_stage(tmp_path):
    """Nesting at the limit (1,000 blocks) and past it, through every stage of the real CLI."""
    for depth in (1_000, 1_001):
        (tmp_path / f"n{depth}.r7").write_text('mission "t"\n' + "repeat 1 {\n" * depth + "localize\n" + "}\n" * depth)
    cases = [[*cmd[:1], str(tmp_path / "n1000.r7"), *cmd[1:]] for cmd in DUMPS]
    cases += [["check", str(tmp_path / "n1001.r7")], ["compile", str(tmp_path / "n1001.r7"), "--dump", "ast"]]
    results = run_cli_many(cases, cwd=tmp_path, case_timeout=30)
    assert_all_clean(results, note="deep nesting")
    by = {(r.args[1], tuple(r.args[2:]), r.args[0]): r for r in results}
    assert by[(str(tmp_path / "n1000.r7"), ("--dump", "ast"), "compile")].returncode == 0
    assert by[(str(tmp_path / "n1001.r7"), (), "check")].returncode == 1
