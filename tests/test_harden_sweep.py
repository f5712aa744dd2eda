"""A hostile-user sweep over every sub-command: each input here once gave a traceback, a hang, an unclear
message or a lost result; now each is one clear ``rocky7: error: FILE...`` message and a non-zero exit."""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import pytest

from rocky7.cli import main
from rocky7.rover.calibration import DEFAULT_MODEL_PATH

REPO = Path(__file__).resolve().parent.parent


def clean(err: str) -> None:
    """No traceback: no "Traceback" and no line that is a bare Python exception (``KeyError: 'x'``)."""
    import re

    assert "Traceback" not in err and not re.search(r"(?m)^\w+(Error|Exception): ", err)


# ------------------------------------------------------------------------------- batch --time-limit


@pytest.mark.parametrize("value", ["inf", "1e10", "1e300"])
def test_a_time_limit_beyond_the_alarm_is_a_usage_error_not_every_run_an_error(value, tmp_path, capsys):
    """``--time-limit inf`` was accepted, and every run of the batch then ended with status error
    (OverflowError from setitimer in each run's error.log)."""
    out = tmp_path / "b"
    with pytest.raises(SystemExit) as ex:
        main(["batch", "tests/data/missions/batch_short.r7", "--terrains", "flat", "--seeds", "0", "--jobs", "1",
              "--perception", "oracle", "--time-limit", value, "--out", str(out), "-q"])
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert "argument --time-limit: must be at most 1e+09 seconds" in err and "leave --time-limit out" in err
    clean(err)
    assert not out.exists()  # nothing ran


def test_a_time_limit_of_a_billion_seconds_is_still_accepted():
    from rocky7.batch_cli import _positive

    assert _positive("1e9") == 1e9 and _positive("30") == 30.0


# ------------------------------------------------------------------------- figures: a damaged figures.npz


def _recorded_run(tmp_path: Path) -> Path:
    """A run folder with a recording of one figure (figures.json naming an array in figures.npz)."""
    import numpy as np

    from rocky7.draw.recorded import FIGURES_JSON, FIGURES_NPZ, SCHEMA

    run = tmp_path / "runs" / "r1"
    run.mkdir(parents=True)
    doc = {"schema": SCHEMA, "figures": [{"fn": "rocky7.draw.science_figs:draw_nothing", "args": [{"__array__": "a0"}],
                                          "kwargs": {}}]}
    (run / FIGURES_JSON).write_text(json.dumps(doc), encoding="utf-8")
    buf = run / FIGURES_NPZ
    np.savez(buf, a0=np.arange(100.0))
    return run


@pytest.mark.parametrize("damage", ["cut", "flipped"])
def test_a_damaged_figures_npz_is_one_message_naming_it(damage, tmp_path, capsys):
    """A cut-short figures.npz raised zipfile.BadZipFile (neither ValueError nor OSError): a traceback."""
    run = _recorded_run(tmp_path)
    npz = run / "figures.npz"
    data = npz.read_bytes()
    if damage == "cut":
        npz.write_bytes(data[:300])
    else:  # the central directory's compression method of the only member
        b = bytearray(data)
        cd = b.rfind(b"PK\x01\x02")
        b[cd + 10] = 0x63
        npz.write_bytes(bytes(b))
    assert main(["figures", str(run)]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {npz}: cannot be read (" in err and "hint: draw the run again" in err
    clean(err)


# ------------------------------------------------------------------------------------ stereo --model


def _model(tmp_path: Path, edit=None, text: str | None = None, name: str = "model.json") -> Path:
    p = tmp_path / name
    if text is not None:
        p.write_text(text, encoding="utf-8")
        return p
    doc = json.loads(DEFAULT_MODEL_PATH.read_text(encoding="utf-8"))
    if edit is not None:
        edit(doc)
    p.write_text(json.dumps(doc), encoding="utf-8")
    return p


def _stereo(model: Path | str, tmp_path: Path) -> list[str]:
    return ["stereo", "flat", "--pose", "7.5", "3", "1.57", "--model", str(model), "-o", str(tmp_path / "so")]


def _size(d, v):
    d["pairs"]["front"]["image_size"] = v


def _k(d, v):
    d["pairs"]["front"]["left"]["K"][0][0] = v


@pytest.mark.parametrize("edit, words", [
    (lambda d: _size(d, [100000, 100000]), "pair 'front': image_size 100000 x 100000: each side must be from 1 to 4096 px"),
    (lambda d: _size(d, [0, -5]), "pair 'front': image_size 0 x -5"),
    (lambda d: _size(d, [5]), "malformed camera model: missing or bad list index out of range"),
    (lambda d: _k(d, float("nan")), "pair 'front': left K holds a number that is not finite"),
    (lambda d: _k(d, 0.0), "pair 'front': left K: the focal lengths (K[0][0], K[1][1]) must be positive"),
    (lambda d: d.update(pairs=[]), "malformed camera model: 'pairs' must be an object of stereo pairs"),
    (lambda d: d["pairs"].pop("front"), "holds no front stereo pair (it has: rear)"),
])
def test_a_camera_model_with_bad_values_is_one_message(edit, words, tmp_path, capsys):
    """An image size of 100000 px asked OpenCV for 40 GB (cv2.error traceback), 0 px failed an OpenCV
    assertion, a NaN or zero focal length ran on and classified garbage, a model without the pair asked for
    raised KeyError."""
    m = _model(tmp_path, edit)
    assert main(_stereo(m, tmp_path)) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {m}: {words}" in err and "hint: give a model file written by `rocky7 calibrate`" in err
    clean(err)
    assert not (tmp_path / "so").exists()


def test_a_deeply_nested_camera_model_is_one_message(tmp_path, capsys):
    """``[[[[...`` 100,000 deep raised RecursionError out of json.loads."""
    m = _model(tmp_path, text="[" * 100_000)
    assert main(_stereo(m, tmp_path)) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {m}: cannot read camera model: maximum recursion depth" in err
    clean(err)


def test_a_camera_model_that_is_a_fifo_is_refused_at_once(tmp_path, capsys):
    """A FIFO nobody writes hung ``rocky7 stereo --model`` forever (Path.read_text blocks on it)."""
    fifo = tmp_path / "model.json"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    assert main(_stereo(fifo, tmp_path)) == 1
    assert time.monotonic() - t0 < 30
    err = capsys.readouterr().err
    assert f"rocky7: error: {fifo}: is a named pipe (FIFO), not a camera model file" in err
    clean(err)


def test_a_camera_model_that_is_a_device_is_refused(tmp_path, capsys):
    assert main(_stereo("/dev/zero", tmp_path)) == 1
    err = capsys.readouterr().err
    assert "rocky7: error: /dev/zero: is a character device, not a camera model file" in err
    clean(err)


def test_the_shipped_camera_models_still_load():
    from rocky7.rover.calibration import load_model
    from rocky7.world.lander_camera import LANDER_MODEL_PATH

    assert set(load_model()) == {"front", "rear"}
    assert set(load_model(LANDER_MODEL_PATH)) == {"lander"}


# --------------------------------------------------------------------------------------- terrain TOML


@pytest.mark.parametrize("text", [
    "x = " + "[" * 200_000 + "]" * 200_000 + "\n",
    "x = " + "{a=" * 50_000 + "1" + "}" * 50_000 + "\n",
])
def test_a_deeply_nested_terrain_file_is_one_message(text, tmp_path, capsys):
    """tomllib parses nested arrays and inline tables recursively: RecursionError, a traceback from
    ``rocky7 terrain``; ``rocky7 check`` of a mission naming the file blamed the mission ("the mission is
    nested too deeply") at its line 1."""
    t = tmp_path / "deep.toml"
    t.write_text(text, encoding="utf-8")
    assert main(["terrain", str(t), "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {t}: not valid TOML: arrays or inline tables nested too deeply" in err
    clean(err)
    mission = tmp_path / "m.r7"
    mission.write_text('mission "m"\nterrain "deep.toml"\n', encoding="utf-8")
    assert main(["check", str(mission)]) == 1
    err = capsys.readouterr().err
    assert f"{mission}:2:9: error: terrain file `deep.toml`: not valid TOML: arrays or inline tables nested" in err
    assert "the mission is nested too deeply" not in err
    clean(err)


@pytest.mark.parametrize("text, line", [
    ("a." * 500_000 + "b = 1\n", 1),  # tomllib: hours (its time grows with the square of the key's parts)
    ("[" + "a." * 100_000 + "b]\n", 1),  # 30 s
    ('[terrain]\nname = "x"\n' + "a . " * 40 + "b = 1\n", 3),
])
def test_a_terrain_file_with_a_very_long_dotted_key_is_refused_at_once(text, line, tmp_path, capsys):
    t = tmp_path / "dots.toml"
    t.write_text(text, encoding="utf-8")
    t0 = time.monotonic()
    assert main(["terrain", str(t), "-o", str(tmp_path / "out")]) == 1
    assert time.monotonic() - t0 < 20
    err = capsys.readouterr().err
    assert f"rocky7: error: {t}:{line}: a dotted key of more than 32 parts" in err
    assert "hint: terrain keys have at most three parts" in err
    clean(err)


def test_dotted_keys_of_a_few_parts_and_dotted_strings_still_read(tmp_path):
    from rocky7.world.terrain_file import read_terrain_file

    text = (REPO / "terrains" / "mars_nominal.toml").read_text(encoding="utf-8")
    text = text.replace('name = "mars_nominal"', 'name = "ok"').replace('description = "', 'description = "a.b.c.d.e.f ')
    text = text.replace("[site]\nwidth = 15.0", "[site]\n'width' = 15.0")  # a quoted key
    t = tmp_path / "ok.toml"
    t.write_text(text.replace('[terrain]\nname = "ok"\n', '[terrain]\n"name" = "ok"\n'), encoding="utf-8")
    s = read_terrain_file(t)
    assert s.name == "ok" and s.width == 15.0
    assert s.description.startswith("a.b.c.d.e.f ")


# --------------------------------------------------------------------------- batch: one folder per run


def _summaries(out: Path) -> dict[str, dict]:
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text(encoding="utf-8").splitlines()]
    return {r["run_dir"]: json.loads((out / r["run_dir"] / "summary.json").read_text(encoding="utf-8")) for r in rows}


def test_two_terrains_of_one_stem_get_two_run_folders(tmp_path):
    """``--terrains flat,other/flat.toml``: both runs went to runs/dig-flat-seed0-stereo, the second's files
    over the first's, and both rows named that one folder."""
    from test_batch_runners import synthetic_run

    from rocky7.harness.batch import BatchPlan, run_batch

    plan = BatchPlan(missions=("m/dig.r7",), terrains=("flat", "other/flat.toml"), seeds=(0,))
    run_batch(plan, tmp_path, jobs=1, run_fn=synthetic_run, progress=False, report=False)
    s = _summaries(tmp_path)
    assert len(s) == 2
    assert sorted(v["terrain"] for v in s.values()) == ["flat", "other/flat.toml"]
    assert all(d.startswith("runs/dig-flat-seed0-stereo-") for d in s)


def test_a_second_batch_command_into_the_folder_keeps_the_first_ones_run_folders(tmp_path):
    """``rocky7 batch a/dig.r7 --out X`` then ``rocky7 batch b/dig.r7 --out X``: each plan alone has one
    mission of stem dig, so b's run took a's folder and overwrote it (a's row then named b's files)."""
    from test_batch_runners import synthetic_run

    from rocky7.harness.batch import BatchPlan, run_batch

    for m in ("a/dig.r7", "b/dig.r7"):
        run_batch(BatchPlan(missions=(m,), terrains=("flat",), seeds=(0, 1)), tmp_path, jobs=1,
                  run_fn=synthetic_run, progress=False, report=False)
    s = _summaries(tmp_path)
    assert len(s) == 4
    for d, summ in s.items():  # each row's folder holds that row's run
        assert summ["run_dir"].endswith(d)
    by_mission = {(v["mission"], v["seed"]): d for d, v in s.items()}
    assert by_mission[("a/dig.r7", 0)] == "runs/dig-flat-seed0-stereo"  # the first command's names unchanged
    assert by_mission[("b/dig.r7", 0)].startswith("runs/dig-flat-seed0-stereo-")
    assert len(set(by_mission.values())) == 4
    # run again: nothing runs, every row keeps its folder
    again = run_batch(BatchPlan(missions=("b/dig.r7",), terrains=("flat",), seeds=(0, 1)), tmp_path, jobs=1,
                      run_fn=synthetic_run, progress=False, report=False)
    assert again.ran == 0 and _summaries(tmp_path) == s


def test_run_folder_names_without_a_clash_are_unchanged():
    from rocky7.harness.batch import BatchPlan

    names = BatchPlan(missions=("missions/dig.r7", "x/dig.r7", "missions/seismometer.r7"), terrains=("vl1", "vl2"),
                      seeds=(0, 3), perception="oracle").folder_names()
    assert "seismometer-vl2-seed3-oracle" in names.values()
    assert sum(n.startswith("dig-") and n.endswith("-vl1-seed0-oracle") for n in names.values()) == 2
    assert len(set(names.values())) == len(names)


# ------------------------------------------------------------------------------------------------ seeds

BIG = "99999999999999999999999"
SEED_RANGE = "a seed is a whole number from 0 to 9,223,372,036,854,775,807 (2^63 - 1)"


def test_a_batch_seed_beyond_int64_is_a_usage_error_before_anything_runs(tmp_path, capsys):
    """``--seeds 99999999999999999999999`` ran the run (20 s), then writing the table raised OverflowError
    (a traceback), and the row it left in results.jsonl made every later report refuse the folder."""
    out = tmp_path / "b"
    with pytest.raises(SystemExit) as ex:
        main(["batch", "tests/data/missions/batch_short.r7", "--terrains", "flat", "--seeds", BIG, "--out", str(out),
              "-q"])
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert f"argument --seeds: '{BIG}': {SEED_RANGE}" in err
    clean(err)
    assert not out.exists()


def test_the_largest_seed_is_still_a_seed():
    from rocky7.harness.batch import parse_seeds

    assert parse_seeds("9223372036854775806-9223372036854775807") == [2**63 - 2, 2**63 - 1]


@pytest.mark.parametrize("argv", [
    ["run", "tests/data/missions/batch_short.r7", "--perception", "oracle", "--no-progress", "--seed", BIG],
    ["terrain", "flat", "--seed", BIG],
])
def test_a_seed_beyond_int64_is_refused_by_run_and_terrain(argv, tmp_path, capsys):
    assert main(argv + ["--out" if argv[0] == "run" else "-o", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: --seed: {SEED_RANGE}, got {BIG}" in err
    clean(err)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, words", [
    (["calibrate", "--seed", "-1"], "argument --seed: expected a non-negative integer, got -1"),  # was a traceback
    (["stereo", "flat", "--pose", "7.5", "3", "1.57", "--seed", BIG], f"argument --seed: {SEED_RANGE}"),
])
def test_a_bad_seed_of_calibrate_or_stereo_is_a_usage_error(argv, words, tmp_path, capsys):
    with pytest.raises(SystemExit) as ex:
        main(argv + ["-o", str(tmp_path / "out")])
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert words in err
    clean(err)


@pytest.mark.parametrize("value", ["nan", "inf", "1e300", "-3600", "86401"])
def test_a_stereo_time_outside_the_day_is_refused(value, tmp_path, capsys):
    """``--time nan`` rendered with no sun and went on (exit 0, a RuntimeWarning, every region unknown)."""
    assert main(["stereo", "flat", "--pose", "7.5", "3", "1.57", f"--time={value}", "-o", str(tmp_path / "so")]) == 1
    err = capsys.readouterr().err
    assert "the local solar time is from 0 to 86400 s after midnight" in err and "hint: e.g. --time 36000" in err
    clean(err)
    assert not (tmp_path / "so").exists()


def test_run_out_that_is_a_file_is_one_message(tmp_path, capsys):
    """Was ``rocky7: error: FILE: File exists`` with the hint "check the path and its permissions"."""
    f = tmp_path / "afile"
    f.write_text("keep me\n", encoding="utf-8")
    assert main(["run", "tests/data/missions/batch_short.r7", "--perception", "oracle", "--no-progress",
                 "--no-worker", "--out", str(f)]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {f}: exists and is not a folder\n  hint: give another --out" in err
    clean(err)
    assert f.read_text(encoding="utf-8") == "keep me\n"


def test_run_default_folders_of_other_options_do_not_replace_each_other(tmp_path, monkeypatch):
    """`rocky7 run` without --out writes reports/runs/MISSION-TERRAIN-SEED: a stereo run of a mission, terrain
    and seed replaced the folder of its oracle run (and a faulted run the clean one's).  The options that are
    not the defaults now name the folder; the default run's folder is the one it always was."""
    from rocky7.harness.run import default_run_dir
    from rocky7.harness.summary import RunSpec

    root = Path("reports/runs")
    stereo = RunSpec("missions/dig.r7", terrain="vl2", seed=4)
    assert default_run_dir(stereo, "vl2", 4) == root / "dig-vl2-4"
    assert default_run_dir(RunSpec("missions/dig.r7", terrain="vl2", seed=4, perception="oracle"), "vl2", 4) \
        == root / "dig-vl2-4-oracle"
    both = RunSpec("missions/dig.r7", terrain="vl2", seed=4, perception="oracle", localization="beacon")
    assert default_run_dir(both, "terrains/vl2.toml", 4, faults=True) == root / "dig-vl2-4-oracle-beacon-faults"
    # through the CLI: an oracle run, then the same run with the default perception, in a folder of their own
    monkeypatch.chdir(tmp_path)
    mission = REPO / "tests" / "data" / "missions" / "batch_short.r7"
    assert main(["run", str(mission), "--perception", "oracle", "--no-progress", "--no-worker"]) in (0, 1)
    made = sorted(p.name for p in (tmp_path / "reports" / "runs").iterdir())
    assert len(made) == 1 and made[0].endswith("-oracle")
    first = (tmp_path / "reports" / "runs" / made[0] / "summary.json").read_bytes()
    assert main(["run", str(mission), "--no-progress", "--no-worker"]) in (0, 1)
    after = sorted(p.name for p in (tmp_path / "reports" / "runs").iterdir())
    assert len(after) == 2 and made[0] in after and made[0][: -len("-oracle")] in after
    assert (tmp_path / "reports" / "runs" / made[0] / "summary.json").read_bytes() == first  # not replaced


@pytest.mark.parametrize("value", ["abc", "nan", "inf", "-5", ""])
def test_a_bad_terrain_cache_size_in_the_environment_is_one_message(value, monkeypatch, capsys):
    """ROCKY7_TERRAIN_CACHE_MB that is not a number of megabytes (0 or more) was quietly ignored ("abc": the
    default) or worse ("nan": the cache never trimmed, every comparison with NaN false).  Every command now says
    so before any work, naming the variable; a size, 0 included, is taken."""
    monkeypatch.setenv("ROCKY7_TERRAIN_CACHE_MB", value)
    assert main(["check", str(REPO / "missions" / "dig.r7")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"rocky7: error: ROCKY7_TERRAIN_CACHE_MB={value!r}: the terrain cache's size is a number "
                          "of megabytes, 0 or more") and "hint: unset it" in err
    clean(err)
    for ok in ("0", "250", "1e3"):
        monkeypatch.setenv("ROCKY7_TERRAIN_CACHE_MB", ok)
        assert main(["check", str(REPO / "missions" / "dig.r7")]) == 0


# ------------------------------------------------------------------- a mission off a smaller --terrain


def test_a_goal_off_the_site_of_a_smaller_terrain_says_so(tmp_path, capsys):
    """A mission checked on the default 15 x 25 m site, run with ``--terrain`` of a 9 x 5 m site: the plan
    check said "rocks taller than 16 cm close it off" of a goal on a terrain without a rock."""
    text = (REPO / "terrains" / "flat.toml").read_text(encoding="utf-8")
    text = text.replace('name = "flat"', 'name = "small"')
    import re

    text = re.sub(r"(?m)^width = [0-9.]+", "width = 9.0", text)
    text = re.sub(r"(?m)^length = [0-9.]+", "length = 5.0", text)
    small = tmp_path / "small.toml"
    small.write_text(text, encoding="utf-8")
    mission = tmp_path / "far.r7"
    mission.write_text('mission "far"\ngoto (7.5 m, 20 m)\ndig (14 m, 24 m) depth 5 cm\n', encoding="utf-8")
    assert main(["run", str(mission), "--terrain", str(small), "--perception", "oracle", "--no-progress",
                 "--no-worker", "--out", str(tmp_path / "run")]) == 1
    out = capsys.readouterr().out
    assert f"{mission}:2:1: goto: the goal (7.5, 20) m lies outside the terrain's 9 x 5 m site" in out
    assert f"{mission}:3:1: dig: (14, 24) m lies outside the terrain's 9 x 5 m site" in out
    assert "close it off" not in out


# ---------------------------------------------------------------------------------------- run --fault


@pytest.mark.parametrize("spec, words", [
    ("stalled_wheel=1.5", "stalled_wheel must be 0..5, got '1.5'"),  # was "invalid literal for int() with base 10"
    ("after=soon", "after must be a number (s), got 'soon'"),  # was "could not convert string to float"
    ("stalled_wheel=1,stalled_wheel=2", "stalled_wheel is given twice"),  # the last one quietly won
    ("lander_fix_lost=on", "lander_fix_lost takes no value, or one of 1, true, yes, 0, false, no; got 'on'"),  # no fault
])
def test_a_bad_fault_spec_is_one_message_before_the_run(spec, words, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "tests/data/missions/batch_short.r7", "--perception", "oracle", "--no-progress", "--no-worker",
                 "--fault", spec, "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: --fault: {words}\n  hint: e.g. --fault stalled_wheel=1,after=20" in err
    clean(err)
    assert not out.exists()


def test_good_fault_specs_read_as_before():
    from rocky7.world.sim import FaultInjection

    f = FaultInjection.parse("stalled_wheel=1, after=20, lander_fix_lost, beacon_lost=no, blind_camera")
    assert (f.stalled_wheel, f.after, f.lander_fix_lost, f.beacon_lost, f.blind_camera) == (1, 20.0, True, False, "front")
    assert FaultInjection.parse("gyro_bias_jump=0.01,lander_fix_lost=YES").lander_fix_lost is True


# ------------------------------------------------------------------ batch: resuming over results.jsonl


def _synthetic_batch(out: Path, seeds: tuple[int, ...] = (0, 1)):
    from test_batch_runners import synthetic_run

    from rocky7.harness.batch import BatchPlan, run_batch

    return run_batch(BatchPlan(missions=("m/dig.r7",), terrains=("flat",), seeds=seeds), out, jobs=1,
                     run_fn=synthetic_run, progress=False, report=False)


@pytest.mark.parametrize("row, words", [
    ({"mission": "m/dig.r7", "terrain": "flat", "seed": "abc", "perception": "stereo", "status": "success"},
     "row 3: seed 'abc' is of the wrong type"),  # was ValueError from int() in the run keys
    ({"status": "success"}, "row 3: mission is missing"),  # was KeyError: 'mission'
    ({"mission": "m/dig.r7", "terrain": "flat", "seed": 7, "perception": "stereo", "status": "success",
      "distance_m": "far"}, "row 3: distance_m 'far' is of the wrong type"),  # was pandas' ValueError
])
def test_resuming_a_batch_over_a_bad_row_is_one_message_naming_it(row, words, tmp_path):
    from rocky7.errors import UserError

    _synthetic_batch(tmp_path)
    log = tmp_path / "results.jsonl"
    before = log.read_bytes() + (json.dumps(row) + "\n").encode()
    log.write_bytes(before)
    with pytest.raises(UserError) as err:
        _synthetic_batch(tmp_path, (0, 1, 2))
    assert str(err.value).startswith(f"{log}: {words}")
    assert "fix or remove those rows" in str(err.value)
    assert log.read_bytes() == before  # nothing written, nothing dropped


def test_resuming_a_bad_row_through_the_command_is_no_traceback(tmp_path, capsys):
    _synthetic_batch(tmp_path)
    with (tmp_path / "results.jsonl").open("a", encoding="utf-8") as fh:
        fh.write('{"status": "success"}\n')
    assert main(["batch", "tests/data/missions/batch_short.r7", "--terrains", "flat", "--seeds", "0", "--jobs", "1",
                 "--perception", "oracle", "--out", str(tmp_path), "-q", "--no-report"]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {tmp_path / 'results.jsonl'}: row 3: mission is missing" in err
    clean(err)


def test_a_whole_last_row_without_its_newline_is_kept_not_run_again(tmp_path):
    """An editor that drops the file's last newline: the batch took that row for one cut short by a kill,
    dropped it and ran its run again."""
    _synthetic_batch(tmp_path)
    log = tmp_path / "results.jsonl"
    log.write_bytes(log.read_bytes().rstrip(b"\n"))
    again = _synthetic_batch(tmp_path, (0, 1, 2))
    assert (again.ran, again.skipped) == (1, 2)
    lines = log.read_text(encoding="utf-8").splitlines()
    assert len(lines) == 3 and sorted(json.loads(x)["seed"] for x in lines) == [0, 1, 2]


def test_a_last_row_cut_short_is_still_dropped_and_run_again(tmp_path):
    _synthetic_batch(tmp_path)
    (tmp_path / "results.csv").unlink()  # a batch killed while writing a row never wrote its table
    log = tmp_path / "results.jsonl"
    data = log.read_bytes()
    log.write_bytes(data[: len(data) - 40])
    again = _synthetic_batch(tmp_path)
    assert (again.ran, again.skipped) == (1, 1)
    assert len(log.read_text(encoding="utf-8").splitlines()) == 2


# -------------------------------------------------------------- figures: a recording with bad values


def _trajectory_recording(tmp_path: Path) -> Path:
    """A run folder holding the recording of one trajectory picture, as a batch run writes it."""
    import numpy as np

    from rocky7.draw.recorded import RecordedPictures
    from rocky7.draw.run_figs import draw_trajectory
    from rocky7.draw.terrain_maps import RockMapView
    from rocky7.harness.judge import TrajectoryRecord

    run = tmp_path / "run"
    run.mkdir()
    view = RockMapView(name="flat", seed=0, width=15.0, length=25.0, rock_x=np.array([3.0]), rock_y=np.array([4.0]),
                       rock_diameter=np.array([0.3]), explicit=(), lander=(7.5, 1.5), lander_radius=0.75,
                       start=(7.5, 2.5))
    rows = [TrajectoryRecord(time=float(t), command=1, true_x=7.5, true_y=2.5 + 0.1 * t, true_heading=1.57,
                             true_tilt=0.0, est_x=7.5, est_y=2.5 + 0.1 * t, est_heading=1.57, est_tilt=0.0)
            for t in range(3)]
    pics = RecordedPictures(run)
    pics.draw(draw_trajectory, view, rows, run / "trajectory.png")
    pics.close()
    return run


@pytest.mark.parametrize("old, new, words", [
    ('"width":15.0', '"width":"wide"', "RockMapView.width: 'wide' is not a number"),  # matplotlib ConversionError
    ('"width":15.0', '"width":1e+308', "RockMapView.width: 1e+308 is outside (0, 1000]"),  # numpy: size exceeded
    ('"width":15.0', '"width":NaN', "RockMapView.width: nan is outside (0, 1000]"),  # axis limits NaN
    ('"true_x":7.5', '"true_x":"x"', "TrajectoryRecord.true_x: 'x' is not a number"),  # float('x')
    ('"lander":{"__tuple__":[7.5,1.5]}', '"lander":{"__tuple__":[]}',
     "draw_trajectory cannot draw the recorded values (ValueError: not enough values to unpack"),
])
def test_a_recording_with_values_of_the_wrong_kind_is_one_message(old, new, words, tmp_path, capsys):
    """Each of these raised out of the drawing function (matplotlib, numpy): a traceback from
    ``rocky7 figures``; a width of 1e9 m asked numpy for gigabytes of tick positions."""
    run = _trajectory_recording(tmp_path)
    fj = run / "figures.json"
    text = fj.read_text(encoding="utf-8")
    assert old in text
    fj.write_text(text.replace(old, new, 1), encoding="utf-8")
    assert main(["figures", str(run)]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {fj}: " in err and words in err and "hint: draw the run again" in err
    clean(err)
    assert not (run / "trajectory.png").exists()


def test_an_intact_recording_still_draws(tmp_path, capsys):
    run = _trajectory_recording(tmp_path)
    assert main(["figures", str(run)]) == 0
    assert (run / "trajectory.png").stat().st_size > 1000


@pytest.mark.parametrize("summary", ['{"extra": {"spectra": 5}}', '{"extra": [1, 2]}', '[1]',
                                     '{"extra": {"spectra": [{"true": {"a": 1}, "predicted": [1]}]}}'])
def test_a_run_whose_summary_json_is_damaged_does_not_stop_the_report(summary, tmp_path, capsys):
    """``"spectra": 5`` in a run's summary.json: TypeError ('int' object is not iterable) out of the report's
    spectrometer table, a traceback instead of the report."""
    _synthetic_batch(tmp_path)
    run = next((tmp_path / "runs").iterdir())
    (run / "summary.json").write_text(summary, encoding="utf-8")
    assert main(["report", str(tmp_path), "--jobs", "1"]) == 0
    clean(capsys.readouterr().err)
    assert (tmp_path / "report" / "index.html").is_file()


# ------------------------------------------------------------------- outputs that would overwrite input


def test_compile_output_onto_the_mission_is_refused_and_the_mission_kept(tmp_path, capsys):
    """``rocky7 compile dig.r7 -o dig.r7`` (meant: dig.json) wrote the queue's JSON over the mission."""
    m = tmp_path / "dig.r7"
    text = (REPO / "missions" / "dig.r7").read_text(encoding="utf-8")
    m.write_text(text, encoding="utf-8")
    link = tmp_path / "queue.json"
    link.symlink_to(m)
    for out in (m, link):
        assert main(["compile", str(m), "-o", str(out)]) == 1
        err = capsys.readouterr().err
        assert f"rocky7: error: {out}: is a mission file; the queue would overwrite it" in err
        assert "hint: write the queue to a .json file, e.g. -o dig.json" in err
        clean(err)
    assert m.read_text(encoding="utf-8") == text
    assert main(["compile", str(m), "-o", str(tmp_path / "dig.json")]) == 0  # and a new or old .json is written
    assert main(["compile", str(m), "-o", str(tmp_path / "dig.json")]) == 0


def test_calibrate_output_onto_a_file_that_is_no_camera_model_is_refused_at_once(tmp_path, capsys):
    """``rocky7 calibrate -o missions/dig.r7`` calibrated for minutes, then wrote the model over the mission."""
    m = tmp_path / "dig.r7"
    m.write_text('mission "x"\n', encoding="utf-8")
    t0 = time.monotonic()
    assert main(["calibrate", "-o", str(m)]) == 1
    assert time.monotonic() - t0 < 20  # before any calibration session
    err = capsys.readouterr().err
    assert f"rocky7: error: {m}: exists and is not a camera model; calibrate would overwrite it" in err
    clean(err)
    assert m.read_text(encoding="utf-8") == 'mission "x"\n'
    assert main(["calibrate", "-o", str(tmp_path)]) == 1
    assert f"rocky7: error: {tmp_path}: is a folder, not a camera model file" in capsys.readouterr().err


def test_run_out_into_a_batch_or_one_of_its_run_folders_is_refused(tmp_path, capsys):
    """``rocky7 run ... --out BATCH/runs/NAME`` replaced the batch run's files and deleted its recorded pictures
    (figures.json, figures.npz): the batch's row then described another run."""
    _synthetic_batch(tmp_path)
    run = next((tmp_path / "runs").iterdir())
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    argv = ["run", "tests/data/missions/batch_short.r7", "--perception", "oracle", "--no-progress", "--no-worker"]
    assert main(argv + ["--out", str(run)]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {run}: is a run folder of the batch {tmp_path.resolve()}; a run into it would replace" in err
    assert "it runs only what is missing" in err
    clean(err)
    assert {p.name: p.read_bytes() for p in run.iterdir()} == before
    assert main(argv + ["--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {tmp_path}: is a batch folder (it holds its results)" in err
    clean(err)


# ------------------------------------------------------------------- diagnostics of very long lines


@pytest.mark.parametrize("line, words", [
    ("goto " + "z" * 2_000_000, "unknown name `" + "z" * 40 + "…` (2,000,000 characters)"),
    ("let " + "a" * 3_000_000 + " = 1 m", "name `" + "a" * 40 + "…` (3,000,000 characters) is never used"),
    # the quoted quantity is the number and its unit
    ("wait " + "9" * 1_000_000 + " s", "`" + "9" * 40 + "…` (1,000,002 characters) is out of range for a duration"),
])
def test_a_diagnostic_of_a_megabyte_line_is_a_few_hundred_characters(line, words, tmp_path, capsys):
    """The whole line came back, twice (the line and its caret line), and the name or number once more in the
    message: a 2 MB name was a 6 MB diagnostic."""
    m = tmp_path / "long.r7"
    m.write_text(f'mission "x"\n{line}\n', encoding="utf-8")
    main(["check", str(m)])
    err = capsys.readouterr().err
    assert words in err
    assert max(len(x) for x in err.splitlines()) < 300
    shown, caret = err.splitlines()[1:3]
    assert shown.endswith("…") and caret.strip().startswith("^")
    clean(err)


def test_a_caret_far_along_a_long_line_points_at_its_text():
    from dsl.diagnostics import Diagnostic

    src = "x" * 1000 + " BAD " + "y" * 1000
    out = Diagnostic("f.r7", 1, 1002, 1, 1005, "error", "bad", None, src).format().splitlines()
    i = out[2].index("^")
    assert out[1][i:i + 3] == "BAD" and out[2][i:] == "^^^" and out[1].startswith("    …")
    short = Diagnostic("f.r7", 1, 1, 1, 3, "error", "short `ab`", None, "ab cd").format()
    assert short == "f.r7:1:1: error: short `ab`\n    ab cd\n    ^^"  # short lines as before


def test_a_batch_into_a_folder_whose_table_holds_runs_its_log_lacks_keeps_the_table(tmp_path):
    """results.jsonl deleted (or only results.csv copied into the folder), then more seeds: the table was
    written again from the log alone, the earlier runs' rows lost without a word."""
    from rocky7.errors import UserError

    _synthetic_batch(tmp_path, (0, 1, 2))
    csv = tmp_path / "results.csv"
    table = csv.read_bytes()
    (tmp_path / "results.jsonl").unlink()
    with pytest.raises(UserError) as err:
        _synthetic_batch(tmp_path, (3,))
    assert str(err.value).startswith(f"{csv}: holds 3 runs that {tmp_path / 'results.jsonl'}, the batch's log, does "
                                     "not; writing the table again from the log would lose them")
    assert "hint: restore results.jsonl" in str(err.value)
    assert csv.read_bytes() == table


def test_a_batch_that_grows_or_meets_a_damaged_table_goes_on(tmp_path):
    _synthetic_batch(tmp_path, (0, 1))
    assert _synthetic_batch(tmp_path, (0, 1, 2)).ran == 1  # the log holds every row of the table
    csv = tmp_path / "results.csv"
    csv.write_text(csv.read_text(encoding="utf-8")[:100], encoding="utf-8")  # cut short: written again from the log
    again = _synthetic_batch(tmp_path, (0, 1, 2))
    assert again.ran == 0 and len(csv.read_text(encoding="utf-8").splitlines()) == 4


# ---------------------------------------------------------------------------------------- empty paths


@pytest.mark.parametrize("argv, words", [
    (["check", ""], "'':1:1: error: the mission's path is empty\n  hint: name a mission file"),
    (["compile", ""], "'':1:1: error: the mission's path is empty"),
    (["run", "", "--perception", "oracle", "--no-progress"], "'':1:1: error: the mission's path is empty"),
    (["batch", "", "--seeds", "0", "-q"], "rocky7: error: '': the mission does not compile"),
    (["terrain", ""], "rocky7: error: '': the terrain's name or path is empty\n  hint: name a terrain (flat, "),
    (["stereo", "", "--pose", "1", "1", "1"], "rocky7: error: '': the terrain's name or path is empty"),
])
def test_an_empty_path_is_named_as_such(argv, words, tmp_path, capsys, monkeypatch):
    """``rocky7 check ""`` said ``:1:1: error: is a folder, not a mission file`` (Path("") is the current folder):
    no file named, and the wrong fault."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("ROCKY7_TERRAINS", str(REPO / "terrains"))
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert words in err and "is a folder" not in err
    clean(err)


def test_a_results_table_cut_inside_its_header_says_what_to_do(tmp_path, capsys):
    _synthetic_batch(tmp_path)
    csv = tmp_path / "results.csv"
    csv.write_bytes(csv.read_bytes()[:300])  # only the start of the header line
    (tmp_path / "results.jsonl").unlink()
    assert main(["report", str(tmp_path), "--jobs", "1"]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {csv}: the results table has no rows\n  hint: a batch writes one row per run" in err
    assert "run the same `rocky7 batch` command again" in err
    clean(err)


def test_error_rows_only_in_the_table_do_not_stop_the_batch(tmp_path):
    """``--retry-errors`` takes the error rows out of the log before it runs them again; interrupted, it leaves
    them in results.csv only, and the next batch command must go on."""
    _synthetic_batch(tmp_path, (0, 1))
    log = tmp_path / "results.jsonl"
    rows = [json.loads(x) for x in log.read_text(encoding="utf-8").splitlines()]
    rows[0]["status"] = "error"
    log.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
    _synthetic_batch(tmp_path, (0, 1))  # the table now holds the error row
    log.write_text(json.dumps(rows[1]) + "\n", encoding="utf-8")  # as --retry-errors leaves it
    assert _synthetic_batch(tmp_path, (0, 1)).ran == 1


@pytest.mark.parametrize("argv, flag", [
    (["run", "tests/data/missions/batch_short.r7", "--perception", "oracle", "--no-progress", "--no-worker", "--out"],
     "--out"),
    (["batch", "tests/data/missions/batch_short.r7", "--terrains", "flat", "--seeds", "0", "-q", "--out"], "--out"),
    (["terrain", "flat", "-o"], "-o"),
])
def test_an_output_folder_that_is_a_dangling_link_is_named_as_such(argv, flag, tmp_path, capsys):
    """Was ``rocky7: error: LINK: File exists`` and "check the path and its permissions"."""
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "missing" / "x")
    assert main(argv + [str(link)]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: {link}: is a symbolic link to {tmp_path / 'missing' / 'x'}, which does not exist" in err
    assert f"hint: create the folder it points to, or give another {flag}" in err
    clean(err)


# ------------------------------------------------- session 22: the sweep's "found, not fixed", now fixed


@pytest.mark.parametrize("cmd", [["batch", "tests/data/missions/batch_short.r7", "-q"], ["report", "nothing"]])
def test_jobs_beyond_four_a_processor_is_a_usage_error_before_any_work(cmd, tmp_path, capsys, monkeypatch):
    """``--jobs 1000`` started a thousand worker processes of about 350 MB each (a batch of 1000 runs)."""
    import rocky7.cli_args as A

    monkeypatch.setattr(A, "usable_cpus", lambda: 2)
    monkeypatch.chdir(REPO)
    with pytest.raises(SystemExit) as ex:
        main([*cmd, "--jobs", "9", "--out", str(tmp_path / "b")])
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert "argument --jobs/-j: 9 local worker processes: at most 8 here (4 for each of the 2 processors" in err
    assert "--scheduler tcp://HOST:PORT" in err
    clean(err)
    assert not (tmp_path / "b").exists()
    assert A.jobs_type("8") == 8 and A.jobs_type("1") == 1  # four a processor is still allowed


def test_a_thousand_jobs_is_refused_on_this_machine_too(capsys):
    with pytest.raises(SystemExit):
        main(["batch", "tests/data/missions/batch_short.r7", "--jobs", "1000", "-q"])
    assert "at most" in capsys.readouterr().err


def test_calibrate_views_beyond_its_cap_is_one_message_before_any_rendering(tmp_path, capsys):
    """``calibrate --views 1000000`` rendered for days (about 0.25 s a view) before writing anything."""
    t0 = time.perf_counter()
    assert main(["calibrate", "-o", str(tmp_path / "m.json"), "--views", "1000000"]) == 1
    err = capsys.readouterr().err
    assert "rocky7: error: --views 1000000: at most 1000 target poses per pair" in err and "hint: " in err
    clean(err)
    assert time.perf_counter() - t0 < 30 and not (tmp_path / "m.json").exists()


@pytest.mark.parametrize("kind, words", [("file", "is not a folder"), ("none", "does not exist")])
def test_a_terrains_folder_in_the_environment_that_is_no_folder_is_one_message(kind, words, tmp_path, monkeypatch,
                                                                               capsys):
    """``ROCKY7_TERRAINS`` naming a file said only ``mars_nominal: unknown terrain; known terrains: (none found
    in README.md)``, and ``rocky7 check`` said nothing of it."""
    target = tmp_path / "terrains.toml"
    if kind == "file":
        target.write_text("[terrain]\n", encoding="utf-8")
    monkeypatch.setenv("ROCKY7_TERRAINS", str(target))
    monkeypatch.chdir(REPO)
    assert main(["check", "missions/dig.r7"]) == 1
    err = capsys.readouterr().err
    assert f"rocky7: error: ROCKY7_TERRAINS={target}: {words}; it names the folder of terrain files" in err
    assert "hint: unset it" in err
    clean(err)


def test_a_terrains_folder_in_the_environment_is_still_used(tmp_path, monkeypatch, capsys):
    shutil.copytree(REPO / "terrains", tmp_path / "t")
    monkeypatch.setenv("ROCKY7_TERRAINS", str(tmp_path / "t"))
    monkeypatch.chdir(REPO)
    assert main(["check", "missions/dig.r7"]) == 0


@pytest.mark.parametrize("size", [(640, 480), (160, 120)])
def test_a_camera_model_of_another_image_size_is_refused_by_stereo(size, tmp_path, capsys):
    """A model calibrated for other images ran, and every look read UNKNOWN ("left image is not a 480 x 640
    uint8 array"), with exit status 0."""
    doc = json.loads(DEFAULT_MODEL_PATH.read_text(encoding="utf-8"))
    for pair in doc["pairs"].values():
        pair["image_size"] = list(size)
    model = tmp_path / "model.json"
    model.write_text(json.dumps(doc), encoding="utf-8")
    assert main(["stereo", "flat", "--pose", "2", "2", "0", "--model", str(model), "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert (f"rocky7: error: {model}: its front pair is calibrated for {size[0]} x {size[1]} images; the rover's "
            "front cameras give 320 x 240") in err
    clean(err)
    assert not (tmp_path / "o").exists()
