"""Every statement of LANGUAGE.md compiles to the exact command queue.

Expected values are worked by hand: 60 cm = 0.6 m, 90 deg = pi/2 rad,
2 min = 120 s, and so on.
"""

from __future__ import annotations

import math

import pytest

from lang_util import ABORT, commands, compile_src, src

P = lambda x, y, name=None: {"kind": "point", "name": name, "x": x, "y": y}  # noqa: E731


def test_goto_default_tolerance_is_small_position_error():
    assert commands("goto (2 m, 3 m)") == [
        {"id": 1, "op": "goto", "target": P(2.0, 3.0), "tolerance": 0.25, "on_fault": ABORT, "src": src(2, 1)}
    ]


def test_goto_within_and_shared_unit_point():
    assert commands("goto (200, 350) cm within 60 cm") == [
        {"id": 1, "op": "goto", "target": P(2.0, 3.5), "tolerance": 0.6, "on_fault": ABORT, "src": src(2, 1)}
    ]


def test_path_becomes_successive_gotos_with_shared_tolerance():
    got = commands("path (1 m, 1 m) -> (2 m, 2 m) -> (3 m, 1 m) within 30 cm")
    assert [(c["op"], c["target"]["x"], c["target"]["y"], c["tolerance"], c["src"]["column"]) for c in got] == [
        ("goto", 1.0, 1.0, 0.3, 6), ("goto", 2.0, 2.0, 0.3, 20), ("goto", 3.0, 1.0, 0.3, 34)]
    assert [c["id"] for c in got] == [1, 2, 3]


def test_face_point_and_turn_to_heading():
    got = commands("face (7.5 m, 10 m)\nturn to 90 deg\nturn to -3.5 rad")
    assert got[0] == {"id": 1, "op": "turn", "heading": None, "face": P(7.5, 10.0), "on_fault": ABORT, "src": src(2, 1)}
    assert got[1]["heading"] == pytest.approx(math.pi / 2, rel=1e-15)
    # -3.5 rad wraps into (-pi, pi]: -3.5 + 2 pi
    assert got[2]["heading"] == pytest.approx(-3.5 + 2 * math.pi, rel=1e-15)


def test_localize():
    assert commands("localize") == [{"id": 1, "op": "localize", "on_fault": ABORT, "src": src(2, 1)}]


def test_images():
    got = commands("target r = rock near (5 m, 5 m)\nimage closeup at r\nimage closeup\nimage panorama\nimage stereo")
    rock = {"kind": "rock", "name": "r", "near": [5.0, 5.0], "within": 1.0}
    assert [(c["kind"], c["at"]) for c in got] == [("closeup", rock), ("closeup", None), ("panorama", None),
                                                  ("stereo", None)]


def test_calibrate_spectrometer_laser_and_spectrometer_default_approach():
    got = commands("target r = rock near (5 m, 5 m) within 2 m\ntarget g = (6 m, 6 m)\n"
                   "calibrate spectrometer\nlaser r\nspectrometer r\nspectrometer g\nspectrometer r approach down")
    rock = {"kind": "rock", "name": "r", "near": [5.0, 5.0], "within": 2.0}
    assert got[0] == {"id": 1, "op": "calibrate_spectrometer", "on_fault": ABORT, "src": src(4, 1)}
    assert got[1] == {"id": 2, "op": "laser", "target": rock, "on_fault": ABORT, "src": src(5, 1)}
    # default approach: from the side for a rock, straight down for a point on the ground
    assert [c["approach"] for c in got[2:]] == ["side", "down", "down"]
    assert got[3]["target"] == P(6.0, 6.0, "g")


def test_dig_and_dump():
    assert commands("dig (3 m, 4 m) depth 80 mm\ndump sample") == [
        {"id": 1, "op": "dig", "target": P(3.0, 4.0), "depth": 0.08, "on_fault": ABORT, "src": src(2, 1)},
        {"id": 2, "op": "dump", "on_fault": ABORT, "src": src(3, 1)},
    ]


def test_bury_default_depth_is_10_cm():
    got = commands("bury seismometer at (4 m, 4 m)\n")
    assert got == [{"id": 1, "op": "bury_seismometer", "at": P(4.0, 4.0), "depth": 0.1, "on_fault": ABORT,
                    "src": src(2, 1)}]
    assert commands("bury seismometer at (4 m, 4 m) depth 7 cm")[0]["depth"] == 0.07


def test_return_to_lander_goes_to_the_approach_point():
    # default lander (7.5, 1.5) and start (7.5, 2.5): the approach point is 1 m toward the start
    got = commands("return to lander")
    assert got[0]["target"] == P(7.5, 2.5, "lander") and got[0]["tolerance"] == 0.25
    # lander at (5, 5), start at (8, 9): 1 m along (3, 4)/5 -> (5.6, 5.8)
    got = commands("lander at (5 m, 5 m)\nstart at (8 m, 9 m) heading 0 deg\nreturn to lander within 50 cm")
    assert got[0]["target"] == P(5.6, 5.8, "lander") and got[0]["tolerance"] == 0.5


def test_panel_and_wait():
    got = commands("panel track sun\npanel tilt 30 deg\nwait 2 min\nwait 1.5 h\nwait 10 s")
    assert got[0] == {"id": 1, "op": "panel", "mode": "track", "tilt": None, "on_fault": ABORT, "src": src(2, 1)}
    assert got[1]["mode"] == "tilt" and got[1]["tilt"] == pytest.approx(math.pi / 6, rel=1e-15)
    assert [c["duration"] for c in got[2:]] == [120.0, 5400.0, 10.0]


def test_repeat_copies_its_body():
    got = commands("repeat 3 { localize\n wait 1 s }")
    assert [c["op"] for c in got] == ["localize", "wait"] * 3
    assert [c["id"] for c in got] == [1, 2, 3, 4, 5, 6]
    assert {c["src"]["line"] for c in got} == {2, 3}


def test_define_and_call_substitute_arguments_and_record_call_site():
    got = commands("define visit(p, tol) {\n  goto p within tol\n  image closeup at p\n}\n"
                   "visit((2 m, 2 m), 40 cm)\nvisit((3 m, 1 m), 1 m)")
    where = [(c.get("target") or c["at"]) for c in got]
    assert [(w["x"], w["y"]) for w in where] == [(2.0, 2.0)] * 2 + [(3.0, 1.0)] * 2
    assert got[0]["tolerance"] == 0.4 and got[2]["tolerance"] == 1.0
    assert got[0]["src"] == src(3, 3) and got[0]["via"] == [src(6, 1)]
    assert got[2]["via"] == [src(7, 1)]


def test_nested_calls_record_every_call_site():
    got = commands("define a(p) { goto p }\ndefine b(q) { a(q) }\nb((1 m, 1 m))")
    assert got[0]["src"] == src(2, 15) and got[0]["via"] == [src(4, 1), src(3, 15)]


def test_let_quantities_and_points_and_offsets():
    got = commands("let d = 6 cm\nlet here = (5 m, 5 m)\ndig here + (10 cm, -20 cm) depth d\n"
                   "goto lander + (0 m, 2 m)")
    assert got[0]["target"] == P(5.1, 4.8) and got[0]["depth"] == 0.06
    assert got[1]["target"] == P(7.5, 3.5)


def test_fault_policies():
    got = commands("localize or skip\nlocalize or retry 3\nlocalize or abort\nlocalize")
    assert [c["on_fault"] for c in got] == [{"policy": "skip"}, {"policy": "retry", "retries": 3}, ABORT, ABORT]


def test_policy_on_a_call_or_repeat_is_the_default_inside():
    got = commands("define d() { localize\n localize or abort }\nd() or skip\nrepeat 2 { wait 1 s } or retry 1")
    assert [c["on_fault"]["policy"] for c in got] == ["skip", "abort", "retry", "retry"]


def test_settings_resolve_to_si():
    r = compile_src("site 20 m x 30 m\nterrain vl2 seed 42\nlander at (10 m, 2 m)\n"
                    "start at (10 m, 3.5 m) heading 45 deg\ntime 13:30\nbudget time 2 h energy 80 Wh\n")
    assert r.ok, [d.format() for d in r.diagnostics]
    s = r.queue.to_dict()["settings"]
    assert s == {"site": {"width": 20.0, "length": 30.0}, "terrain": "vl2", "seed": 42, "lander": [10.0, 2.0],
                 "start": {"x": 10.0, "y": 3.5, "heading": pytest.approx(math.pi / 4, rel=1e-15)}, "local_time": 48600.0,
                 "budget": {"time": 7200.0, "energy": 80.0}}


def test_default_settings():
    s = compile_src("").queue.to_dict()["settings"]
    assert s == {"site": {"width": 15.0, "length": 25.0}, "terrain": "mars_nominal", "seed": 0,
                 "lander": [7.5, 1.5], "start": {"x": 7.5, "y": 2.5, "heading": pytest.approx(math.pi / 2, rel=1e-15)},
                 "local_time": 36000.0, "budget": {"time": None, "energy": None}}


def test_site_marsyard_is_15_by_25():
    s = compile_src("site marsyard").queue.to_dict()["settings"]
    assert s["site"] == {"width": 15.0, "length": 25.0}


def test_terrain_file_path_is_relative_to_the_mission(tmp_path):
    (tmp_path / "my.toml").write_text("")
    m = tmp_path / "m.r7"
    m.write_text('mission "t"\nterrain "my.toml" seed 2\n')
    from dsl.compiler import compile_file

    r = compile_file(m)
    assert r.ok and r.queue.settings.terrain == str(tmp_path / "my.toml")


def test_queue_header():
    d = compile_src("localize", header='mission "A \\"quoted\\" title"\n').queue.to_dict()
    assert d["schema"] == "rocky7.queue/1" and d["title"] == 'A "quoted" title' and d["source"] == "t.r7"


@pytest.mark.parametrize("text", ["12", "0.25", "-3.5", "1e-2", "2.", ".5"])
def test_number_forms(text):
    got = commands(f"let x = {text} m\ngoto (7 m, 7 m) within 1 m\nwait 1 s")
    assert got  # the number lexes as one token; its value is checked where it is used
    r = compile_src(f"goto (7 m, 7 m) within {text} m")
    v = float(text)
    assert r.ok == (v > 0)
    if v > 0:
        assert r.queue.commands[0].params.tolerance == pytest.approx(v)
