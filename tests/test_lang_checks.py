"""The error-location matrix: every static check of LANGUAGE.md, each broken
snippet asserted for its exact line, column, severity and message.

Line 1 of every snippet is `mission "t"`; the snippet starts on line 2.
"""

from __future__ import annotations

import pytest

from lang_util import compile_src, diags

E, W = "error", "warning"

CASES = [
    # ---- syntax ----------------------------------------------------------------------------
    ("unknown keyword", "spectromter (1 m, 1 m)", [(2, 1, E, "unknown keyword `spectromter`")]),
    ("unknown unit", "goto (1 km, 2 m)", [(2, 9, E, "unknown unit `km`")]),
    ("reserved word as a name", "let path = 3 m", [(2, 5, E, "`path` is a reserved word and cannot be used as a name")]),
    ("unknown statement", "frobnicate x", [(2, 1, E, "unknown statement `frobnicate`")]),
    ("semicolon", "localize;", [(2, 9, E, "unexpected `;`")]),
    ("unexpected character", "goto @", [(2, 6, E, "unexpected character `@`")]),
    ("unterminated string", 'use "lib.r7', [(2, 5, E, "unterminated string")]),
    ("missing brace", "repeat 2 { localize", [(2, 20, E, "unexpected end of file, expected a statement or `}`")]),
    ("declaration inside a block", "repeat 2 { let a = 1 m }", [(2, 12, E, "`let` is not allowed inside `{ }`")]),
    ("setting inside a procedure", "define d() { time 10:00 }", [(2, 14, E, "`time` is not allowed inside `{ }`")]),
    # ---- names -------------------------------------------------------------------------------
    ("unknown name", "target patch = (1 m, 1 m)\ngoto pach", [(2, 8, W, "target `patch` is never used"),
                                                             (3, 6, E, "unknown name `pach`")]),
    ("used before declared", "goto p\ntarget p = (1 m, 1 m)", [(2, 6, E, "`p` is used before it is declared")]),
    ("duplicate name", "target a = (1 m, 1 m)\nlet a = 2 m\ngoto a", [(3, 5, E, "`a` is already declared")]),
    ("duplicate parameter", "define d(p, p) { goto p }\nd((1 m, 1 m), (2 m, 2 m))",
     [(2, 13, E, "parameter `p` appears twice in `d`")]),
    ("wrong argument count", "define d(p) { goto p }\nd()", [(3, 1, E, "`d` takes 1 argument (p), given 0")]),
    ("unknown procedure", "define visit(p) { goto p }\nvisti((1 m, 1 m))",
     [(2, 8, W, "procedure `visit` is never used"), (3, 1, E, "unknown procedure `visti`")]),
    ("direct recursion", "define d() { d() }\nd()", [(2, 14, E, "recursive call of `d`: d → d")]),
    ("procedure used as a value", "define d() { localize }\ngoto d",
     [(3, 6, E, "`d` is a procedure, not a value")]),
    ("called before declared", "d()\ndefine d() { localize }", [(2, 1, E, "`d` is called before it is declared")]),
    # ---- quantities and kinds -------------------------------------------------------------------
    ("bare number", "wait 5", [(2, 6, E, "bare number `5`: the wait needs a unit")]),
    ("bare numbers in a point", "goto (1, 2)", [(2, 6, E, "bare numbers in the point `(1, 2)`: coordinates need a unit")]),
    ("wrong kind", "dig (1 m, 1 m) depth 3 deg", [(2, 22, E, "the dig depth is a length, but `3 deg` is an angle")]),
    ("wrong kind through a name", "let t = 5 s\nturn to t", [(3, 9, E, "the heading is an angle, but `t` is a duration")]),
    ("point where a quantity is needed", "wait (1 m, 1 m)", [(2, 6, E, "the wait is a duration, not a point")]),
    ("number where a point is needed", "goto 5 m", [(2, 6, E, "the goal of `goto` is a point, not a number")]),
    ("unit twice", "goto (1 m, 2) m", [(2, 7, E, "`1 m` has its own unit inside `( … ) m`")]),
    ("angle as a shared point unit", "goto (1, 2) deg", [(2, 6, E, "a point's coordinates are lengths, but `deg` is an angle unit")]),
    # ---- ranges ---------------------------------------------------------------------------------
    ("point outside the site", "goto (16 m, 2 m)", [(2, 6, E, "point (16 m, 2 m) is outside the site (15 m × 25 m)")]),
    ("offset outside the site", "goto lander + (0 m, -2 m)",
     [(2, 6, E, "point (7.5 m, -0.5 m) is outside the site (15 m × 25 m)")]),
    ("custom site size", "site 10 m x 10 m\ngoto (12 m, 2 m)", [(3, 6, E, "point (12 m, 2 m) is outside the site (10 m × 10 m)")]),
    ("dig too deep", "dig (1 m, 1 m) depth 12 cm", [(2, 22, E, "dig depth 12 cm is deeper than the arm reaches (10 cm)")]),
    ("dig depth not positive", "dig (1 m, 1 m) depth 0 cm", [(2, 22, E, "the dig depth must be positive")]),
    ("dig depth negative", "dig (1 m, 1 m) depth -2 cm", [(2, 22, E, "the dig depth must be positive")]),
    ("tolerance not positive", "goto (1 m, 1 m) within 0 m", [(2, 24, E, "the tolerance must be positive")]),
    ("path tolerance not positive", "path (1 m, 1 m) -> (2 m, 2 m) within -1 cm", [(2, 38, E, "the tolerance must be positive")]),
    ("return tolerance not positive", "return to lander within 0 cm", [(2, 25, E, "the tolerance must be positive")]),
    ("search radius not positive", "target r = rock near (1 m, 1 m) within 0 m\nspectrometer r",
     [(2, 40, E, "the search radius must be positive")]),
    ("burial too shallow", "bury seismometer at (1 m, 1 m) depth 3 cm",
     [(2, 38, E, "burial depth 3 cm is too shallow to cover the 5 cm seismometer")]),
    ("burial too deep", "bury seismometer at (1 m, 1 m) depth 11 cm",
     [(2, 38, E, "burial depth 11 cm is deeper than the arm digs (10 cm)")]),
    ("panel tilt beyond 90 deg", "panel tilt 100 deg", [(2, 12, E, "panel tilt 100 deg is beyond ±90 deg")]),
    ("wait not positive", "wait 0 s", [(2, 6, E, "the wait must be positive")]),
    ("repeat count not whole", "repeat 2.5 { localize }", [(2, 8, E, "the repeat count must be a whole number ≥ 1, not `2.5`")]),
    ("repeat count zero", "repeat 0 { localize }", [(2, 8, E, "the repeat count must be a whole number ≥ 1, not `0`")]),
    ("retry count zero", "localize or retry 0", [(2, 19, E, "the number of retries must be a whole number ≥ 1, not `0`")]),
    ("dig a rock target", "target r = rock near (3 m, 3 m)\ndig r depth 5 cm",
     [(3, 5, E, "where to dig must be a fixed point, but `r` is a rock target")]),
    ("offset from a rock target", "target r = rock near (3 m, 3 m)\ngoto r + (1 m, 0 m)",
     [(3, 6, E, "the base of an offset must be a fixed point, but `r` is a rock target")]),
    # ---- settings ---------------------------------------------------------------------------------
    ("unknown terrain", "terrain mars_nominl", [(2, 9, E, "unknown terrain `mars_nominl`")]),
    ("second setting", "time 10:00\ntime 11:00", [(3, 1, E, "second `time` setting")]),
    ("not a time of day", "time 25:00", [(2, 1, E, "`25:00` is not a time of day")]),
    ("seed not whole", "terrain vl1 seed 1.5", [(2, 18, E, "seed `1.5` is not a whole number ≥ 0")]),
    ("seed negative", "terrain vl1 seed -1", [(2, 18, E, "seed `-1` is not a whole number ≥ 0")]),
    ("site separator", "site 15 m by 25 m", [(2, 11, E, "expected `x` between the site's width and length, found `by`")]),
    ("site not positive", "site 0 m x 25 m", [(2, 6, E, "the site's width must be positive")]),
    ("budget not positive", "budget time 0 s", [(2, 13, E, "the time budget must be positive")]),
    ("budget of the wrong kind", "budget energy 5 s", [(2, 15, E, "the energy budget is an energy, but `5 s` is a duration")]),
    ("lander is the lander", "lander at lander", [(2, 11, E, "the lander position cannot refer to the lander itself")]),
    # ---- the sample and the seismometer ---------------------------------------------------------
    ("dump with no sample", "dump sample", [(2, 1, E, "`dump sample` with no sample held")]),
    ("dig while holding", "dig (1 m, 1 m) depth 5 cm\ndig (2 m, 2 m) depth 5 cm",
     [(3, 1, E, "`dig` while a sample is already held")]),
    ("second burial", "bury seismometer at (1 m, 1 m)\nbury seismometer at (2 m, 2 m)",
     [(3, 1, E, "a second `bury seismometer`")]),
    ("dig tracked through repeat", "repeat 2 { dig (1 m, 1 m) depth 5 cm }",
     [(2, 12, E, "`dig` while a sample is already held")]),
    ("dig and dump in a repeat is fine", "repeat 3 { dig (1 m, 1 m) depth 5 cm\n dump sample }", []),
    ("burial tracked through repeat", "repeat 2 { bury seismometer at (1 m, 1 m) }",
     [(2, 12, E, "a second `bury seismometer`")]),
    ("dump tracked through a call", "define drop() { dump sample }\ndrop()",
     [(2, 17, E, "`dump sample` with no sample held")]),
    ("call after dig is fine", "define drop() { dump sample }\ndig (1 m, 1 m) depth 5 cm\ndrop()", []),
    ("dig twice through two calls", "define take(p) { dig p depth 5 cm }\ntake((1 m, 1 m))\ntake((2 m, 2 m))",
     [(2, 18, E, "`dig` while a sample is already held")]),
    ("skipped dig makes the dump a maybe", "dig (1 m, 1 m) depth 5 cm or skip\ndump sample",
     [(3, 1, W, "`dump sample` may run with no sample held")]),
    ("skipped dump makes the next dig a maybe", "dig (1 m, 1 m) depth 5 cm\ndump sample or skip\ndig (1 m, 1 m) depth 5 cm",
     [(4, 1, W, "`dig` may run while a sample is still held")]),
    ("retried dig is certain", "dig (1 m, 1 m) depth 5 cm or retry 2\ndump sample", []),
    ("policy on a call reaches inside", "define take() { dig (1 m, 1 m) depth 5 cm }\ntake() or skip\ndump sample",
     [(4, 1, W, "`dump sample` may run with no sample held")]),
    ("skipped burial makes a second a maybe", "bury seismometer at (1 m, 1 m) or skip\nbury seismometer at (2 m, 2 m)",
     [(3, 1, W, "`bury seismometer` may run after the seismometer is already buried")]),
    # ---- warnings ----------------------------------------------------------------------------------
    ("unused name", "let d = 5 cm", [(2, 5, W, "name `d` is never used")]),
    ("unused target", "target t = (1 m, 1 m)", [(2, 8, W, "target `t` is never used")]),
    ("unused procedure", "define d() { localize }", [(2, 8, W, "procedure `d` is never used")]),
    ("unused parameter", "define d(p, q) { goto p }\nd((1 m, 1 m), 3 m)", [(2, 13, W, "parameter `q` of `d` is never used")]),
    ("time budget exceeded", "budget time 1 min\ngoto (7.5 m, 22.5 m)",
     [(2, 1, W, "the mission's estimated time, 1.1 min, exceeds the time budget of 1.0 min")]),
    ("energy budget exceeded", "budget energy 0.5 Wh\ngoto (7.5 m, 22.5 m)",
     [(2, 1, W, "the mission's estimated energy, 0.9 Wh, exceeds the energy budget of 0.5 Wh")]),
    ("budget met", "budget time 2 min energy 1 Wh\ngoto (7.5 m, 22.5 m)", []),
]


@pytest.mark.parametrize("name, body, expected", CASES, ids=[c[0] for c in CASES])
def test_diagnostic(name, body, expected):
    assert diags(body) == expected


def test_all_semantic_errors_of_a_file_are_reported():
    body = "goto (20 m, 1 m)\nwait 5\ndig (1 m, 1 m) depth 20 cm\nturn to 3 m\ngoto nowhere"
    got = diags(body)
    assert [(l, c) for l, c, _, _ in got] == [(2, 6), (3, 6), (4, 22), (5, 9), (6, 6)]
    assert all(s == "error" for _, _, s, _ in got)


def test_hints():
    r = compile_src("target patch = (1 m, 1 m)\ngoto pach\nwait 5\ndig patch depth 12 cm\nspectromter patch")
    hints = {d.line: d.hint for d in r.diagnostics}
    assert hints[6] == "did you mean `spectrometer` or `seismometer`?"


def test_semantic_hints():
    r = compile_src("target patch = (1 m, 1 m)\ngoto pach\nwait 5\nterrain vl3")
    hints = {d.line: d.hint for d in r.diagnostics}
    assert hints[3] == "did you mean `patch`?"
    assert hints[4] == "write e.g. `5 s`; duration takes s, min or h"
    assert hints[5] == "did you mean `vl2` or `vl1`? known terrains: flat, mars_nominal, vl1, vl2"
    r = compile_src("goto (1 km, 1 m)")
    assert r.diagnostics[0].hint == "did you mean `m`?"


def test_formatted_diagnostic_has_source_line_caret_and_hint():
    r = compile_src("target patch = (1 m, 1 m)\ndig patch depth 12 cm")
    assert r.diagnostics[0].format() == (
        "t.r7:3:17: error: dig depth 12 cm is deeper than the arm reaches (10 cm)\n"
        "    dig patch depth 12 cm\n"
        "                    ^^^^^\n"
        "  hint: Rocky 7's scoops dig at most 10 cm below the surface (paper, section 2)"
    )


def test_warnings_do_not_stop_compilation():
    r = compile_src("let unused = 1 m\nlocalize")
    assert r.ok and r.queue is not None and len(r.warnings) == 1


@pytest.mark.parametrize("body, expected", [
    # 5 cm from the burial point (hand-worked: hypot(0.05, 0) = 0.05 m)
    ("bury seismometer at (5 m, 5 m)\ndig (5.05 m, 5 m) depth 5 cm\n",
     [(3, 1, "warning", "`dig` 5 cm from where the seismometer is buried (line 2): the scoop would take away the soil "
       "that covers it")]),
    # through a name, an offset and a procedure: 6 cm, 8 cm
    ("target spot = (5 m, 5 m)\ndefine scoop(p) {\n  dig p depth 5 cm\n}\nbury seismometer at spot\n"
     "scoop(spot + (6 cm, 0 cm))\ndump sample\ndig spot + (0 cm, -8 cm) depth 3 cm\n",
     [(4, 3, "warning", "`dig` 6 cm from where the seismometer is buried (line 6): the scoop would take away the soil "
       "that covers it"),
      (9, 1, "warning", "`dig` 8 cm from where the seismometer is buried (line 6): the scoop would take away the soil "
       "that covers it")]),
    # a burial that may not have happened still warns
    ("bury seismometer at (5 m, 5 m) or skip\ndig (5 m, 5.1 m) depth 5 cm\n",
     [(3, 1, "warning", "`dig` 10 cm from where the seismometer is buried (line 2): the scoop would take away the soil "
       "that covers it")]),
])
def test_a_dig_over_the_buried_seismometer_warns(body, expected):
    assert diags(body) == expected


@pytest.mark.parametrize("body", [
    "bury seismometer at (5 m, 5 m)\ndig (5.11 m, 5 m) depth 5 cm\n",  # 11 cm away
    "dig (5 m, 5 m) depth 5 cm\ndump sample\nbury seismometer at (5 m, 5 m)\n",  # the dig before the burial
    "target r = rock near (5 m, 5 m)\nbury seismometer at (5 m, 5 m)\nimage closeup at r\n",
])
def test_a_dig_away_from_or_before_the_burial_does_not_warn(body):
    assert diags(body) == []
