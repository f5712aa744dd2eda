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
# Each number is drawn mostly from values valid where it stands (so that many missions are accepted
# and the property has something to say), sometimes from the edges of dsl/REFERENCE.md's ranges
# (accepted, and the extremes that reach `compile`), sometimes from anything at all.

wild = st.one_of(st.sampled_from(GRAMMAR_EXTREMES), st.integers(-(10**30), 10**30).map(str),
                 st.floats(allow_nan=False, allow_infinity=False).map(lambda f: repr(f).replace("e+", "e")))


def mix(sane, edges, anything, n: int = 30):
    """Out of n draws about n-3 sane, 2 an edge value, 1 anything at all."""
    return st.integers(0, n - 1).flatmap(lambda k: anything if k == 0 else edges if k <= 2 else sane)


def num(sane, *edges: str):
    return mix(sane, st.sampled_from(edges) if edges else sane, wild)


unit_any = st.sampled_from(["mm", "cm", "m", "deg", "rad", "s", "min", "h", "Wh", ""])


def q(sane_num, sane_unit: str, *edges: str):
    """A quantity: mostly `N sane_unit`, or an edge (written with its unit), or any number with any unit."""
    return mix(sane_num.map(lambda n: f"{n} {sane_unit}"),
               st.sampled_from(edges) if edges else sane_num.map(lambda n: f"{n} {sane_unit}"),
               st.builds(lambda n, u: f"{n} {u}".strip(), wild, unit_any))


coord = num(st.integers(0, 15).map(str), "0", "15", "0.0", "1e-320")
length = q(st.integers(1, 99).map(str), "cm", "1000 m", "-1000 m", "1e5 cm", "1e-320 m", "5e-324 mm")
angle = q(st.integers(-720, 720).map(str), "deg", "3600 deg", "-3600 deg", "62.83185307179586 rad", "1e-320 rad")
duration = q(st.integers(1, 600).map(str), "s", "1000000 s", "16666 min", "277 h", "1e-300 s")
energy = q(st.integers(1, 200).map(str), "Wh", "100000 Wh", "1e-300 Wh")
count = num(st.integers(1, 3).map(str), "1000000", "1e6", "3.0", "1e0")
seed = num(st.integers(0, 99).map(str), "9223372036854775807", "9007199254740993", "0", "1e18")
depth = q(st.integers(5, 10).map(str), "cm", "0.1 m", "100 mm")
small_coord = num(st.integers(0, 5).map(str), "0", "1e-320")
PREAMBLE = ("target t1 = (5 m, 5 m)\ntarget rock1 = rock near (6 m, 6 m) within 1 m\nlet a = 30 cm\nlet b = 90 deg\n"
            "define go1(p, q) {\n  goto p within q\n}\ndefine go2(p) {\n  face p\n}\n")
point = st.one_of(
    st.builds(lambda x, y: f"({x}, {y}) m", coord, coord), st.builds(lambda x, y: f"({x} m, {y} m)", coord, coord),
    st.sampled_from(["t1", "t1", "rock1"]), st.just("lander"),
    st.builds(lambda x, y: f"t1 + ({x}, {y}) m", small_coord, small_coord),
)
value = st.one_of(length, angle, duration, energy, point)
policy = st.sampled_from(["", "", " or skip", " or abort"]) | count.map(lambda n: f" or retry {n}")
within = st.none() | length
simple = st.one_of(
    st.builds(lambda p, w: f"goto {p}" + (f" within {w}" if w else ""), point, within),
    st.builds(lambda ps, w: "path " + " -> ".join(ps) + (f" within {w}" if w else ""),
              st.lists(point, min_size=2, max_size=4), within),
    st.builds(lambda p: f"face {p}", point), st.builds(lambda a: f"turn to {a}", angle),
    st.just("localize"), st.builds(lambda p: f"image closeup at {p}", point), st.just("image panorama"),
    st.just("calibrate spectrometer"), st.builds(lambda p: f"spectrometer {p}", point),
    st.builds(lambda p: f"laser {p}", point), st.builds(lambda p, d: f"dig {p} depth {d}\ndump sample", point, depth),
    st.builds(lambda p, d: f"bury seismometer at {p} depth {d}", point, depth),
    st.builds(lambda w: "return to lander" + (f" within {w}" if w else ""), within),
    st.just("panel track sun"), st.builds(lambda a: f"panel tilt {a}", q(st.integers(-90, 90).map(str), "deg", "1.5707963267948966 rad")), st.builds(lambda d: f"wait {d}", duration),
    st.builds(lambda p, w: f"go1({p}, {w})", point, length), st.builds(lambda p: f"go2({p})", point),
    st.builds(lambda w: f"goto t1 within {w}", st.sampled_from(["a", "b"])),
)
action = st.builds(lambda s, p: s + p, simple, policy)
block = st.recursive(
    st.lists(action, max_size=3),
    lambda inner: st.lists(action | st.builds(lambda n, b, p: f"repeat {n} {{\n" + "\n".join(b) + "\n}" + p,
                                              count, inner, policy), max_size=3),
    max_leaves=8)
site_len = q(st.integers(15, 40).map(str), "m", "1000 m")
settings_ = st.tuples(   # each setting at most once
    st.none() | st.builds(lambda w, l: f"site {w} x {l}", site_len, site_len) | st.just("site marsyard"),
    st.none() | st.builds(lambda t, s: f"terrain {t}" + (f" seed {s}" if s else ""), st.sampled_from(TERRAINS),
                          st.none() | seed),
    st.none() | st.builds(lambda x, y: f"lander at ({x}, {y}) m", coord, coord),
    st.none() | st.builds(lambda x, y, h: f"start at ({x}, {y}) m heading {h}", coord, coord, angle),
    st.none() | st.sampled_from(["time 09:30", "time 23:59", "time 00:00"]),
    st.none() | st.builds(lambda t, e: f"budget time {t} energy {e}", duration, energy),
).map(lambda xs: [x for x in xs if x])
decl = st.one_of(
    st.builds(lambda n, v: f"let {n} = {v}", st.sampled_from(["n1", "n2"]), value),
    st.builds(lambda n, p: f"target {n} = {p}", st.sampled_from(["n3", "n4"]), point),
    st.builds(lambda n, p, w: f"target {n} = rock near {p} within {w}", st.sampled_from(["n5"]), point, length),
    st.builds(lambda n, b: f"define {n}(p, q) {{\n" + "\n".join(b) + "\n}", st.sampled_from(["n6", "n7"]), block),
)
mission = st.builds(lambda sets, items: 'mission "fuzz"\n' + "\n".join(sets) + "\n" + PREAMBLE + "\n".join(items) + "\n",
                    settings_, st.lists(st.one_of(decl, action, action, action, block.map("\n".join)), min_size=1, max_size=10))


@hypothesis_settings(80)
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
