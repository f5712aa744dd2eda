"""Fuzz: mutated terrain files through the real `rocky7 terrain` (issue 14).

Every case: exit 0, 1 or 2, no traceback, no hang, peak memory under TERRAIN_PEAK_MB; and whatever the
file names itself, nothing is written outside the output folder (``reports/terrain/`` of the case's
working folder).  Two families: the shipped and test terrain files after random text edits
(:func:`fuzzkit.mutate_text` with TOML tokens), and one key of a valid file set to an extreme or wrong
value (every key of the format, every kind of value).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from fuzzkit import (EXTREME_NUMBERS, MARKUP, PATH_TRICKS, TIMEOUT_S, assert_all_clean, fuzz_cases, fuzz_rng,
                     large_run, mutate_text, run_cli_many)

ROOT = Path(__file__).resolve().parents[2]
BASES = sorted((ROOT / "terrains").glob("*.toml")) + sorted((ROOT / "tests" / "data" / "terrains").glob("*.toml"))
# A terrain may use 2 GB by its stated budget (terrains/README.md, Limits), plus the CLI's imports.
TERRAIN_PEAK_MB = 2600
# A terrain within the budget generates in about 30 s (and is drawn after): a case's own limit.
TERRAIN_CASE_S = 90.0
# In the normal suite the cases use a coarse grid (fast); `make fuzz` also keeps the files' own grids.
FAST_GRID = ["--resolution", "0.1"]

TOML_TOKENS = (
    "\n[[rock]]\nx = 7.5\ny = 1.5\ndiameter = 0.5\n", "\n[[rock]]\nx = 1e308\ny = -1\ndiameter = 1e-300\n",
    "\n[terrain]\nname = \"../../../x\"\n", "\nname = \"/tmp/evil\"\n", "\n[site]\nwidth = 1e-9\n",
    "\n[keep_clear]\nlander_radius = 100\n", "\nmaterials = { basalt = 1e308 }\n", "\nmaterial = \"unobtainium\"\n",
    "\n[[soil.relief]]\nwavelength = 1e-6\nrms = 1\n", "k = 0.9\nd_min = 0.0042\n", "= =", "[[", "]]", "\"\"\"",
    "\n[rocks]\n", "\n[site]\n", "inf", "nan", "-inf", "1e999", "true", "[1, 2]", "{}", "\"text\"",
)

# every key of the format (terrains/README.md) and the values it is tried with
KEYS = [
    ("terrain", "name"), ("terrain", "description"), ("site", "width"), ("site", "length"), ("site", "resolution"),
    ("rocks", "model"), ("rocks", "k"), ("rocks", "d_min"), ("rocks", "d_max"), ("rocks", "random"),
    ("rocks", "min_gap"), ("rocks", "height_ratio_mean"), ("rocks", "height_ratio_sd"), ("rocks", "height_ratio_min"),
    ("rocks", "height_ratio_max"), ("rocks", "burial_min"), ("rocks", "burial_max"), ("rocks", "shape_points"),
    ("rocks", "shape_jitter"), ("rocks", "albedo_sd"), ("rocks", "materials"), ("soil", "material"),
    ("soil", "albedo"), ("soil", "albedo_texture"), ("soil", "albedo_texture_wavelength"), ("soil", "dust_coating"),
    ("keep_clear", "lander_radius"), ("keep_clear", "start_radius"),
    ("soil.relief", "wavelength"), ("soil.relief", "rms"),
    ("rock", "x"), ("rock", "y"), ("rock", "diameter"), ("rock", "height"), ("rock", "material"), ("rock", "burial"),
]
TOML_NUMBERS = ("1e308", "-1e308", "1.7976931348623157e308", "5e-324", "1e-9", "0", "-0.0", "-1", "0.0042", "0.9",
                "1000", "1001", "9223372036854775807", "200", "201", "7", "inf", "-inf", "nan", "1e3")
TOML_VALUES = TOML_NUMBERS + tuple(f'"{t}"' for t in MARKUP[:3] + PATH_TRICKS[:4]) + (
    "true", "[]", "[1, 2]", "{}", "{ basalt = 1e308 }", "{ basalt = 0 }", "{ unobtainium = 1 }", '"soil"', '"basalt"',
    '"none"', '"golombek_rapp"')


def _key_file(section: str, key: str, value: str) -> str:
    """A small valid terrain (4 x 6 m, one explicit rock, one relief band) with one key set to ``value``."""
    tables = {
        "terrain": {"name": '"fuzz"'},
        "site": {"width": "4.0", "length": "6.0", "resolution": "0.05"},
        "rocks": {"k": "0.07"},
        "soil": {"albedo": "0.25"},
        "keep_clear": {"lander_radius": "0.75"},
    }
    arrays = {"soil.relief": {"wavelength": "1.0", "rms": "0.01"}, "rock": {"x": "3.0", "y": "4.5", "diameter": "0.3"}}
    (tables if section in tables else arrays)[section][key] = value
    text = "".join(f"[{t}]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items()) for t, kv in tables.items())
    return text + "".join(f"[[{t}]]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items()) for t, kv in arrays.items())


def _mutated_files(files: Path, work: Path, rng) -> list[list[str]]:
    cases = []
    for n in range(fuzz_cases(6)):
        base = BASES[int(rng.integers(0, len(BASES)))]
        p = files / f"m{n}.toml"
        p.write_text(mutate_text(base.read_text(encoding="utf-8"), rng, extra_tokens=TOML_TOKENS), encoding="utf-8")
        args = ["terrain", str(p), "--seed", str(int(rng.integers(0, 5))), "--lander", "2", "1", "--start", "2", "2"]
        if not large_run() or n % 2:
            args += FAST_GRID
        if n % 3 == 0:
            args += ["-o", str(work / "out" / f"m{n}")]
        cases.append(args)
    return cases


def _one_key(files: Path, work: Path, rng) -> list[list[str]]:
    cases = []
    for n in range(fuzz_cases(20)):
        section, key = KEYS[int(rng.integers(0, len(KEYS)))]
        value = TOML_VALUES[int(rng.integers(0, len(TOML_VALUES)))]
        p = files / f"k{n}.toml"
        p.write_text(_key_file(section, key, value), encoding="utf-8")
        cases.append(["terrain", str(p), "--lander", "1", "1", "--start", "1", "2", *FAST_GRID[: 2 * (n % 2)]])
    return cases


def _command_line(files: Path, work: Path, rng) -> list[list[str]]:
    """--seed, --resolution, --lander, --start given extreme numbers, on a small terrain."""
    p = files / "small.toml"
    p.write_text(_key_file("terrain", "name", '"small"'), encoding="utf-8")
    cases = []
    for _ in range(fuzz_cases(8)):
        x = lambda: EXTREME_NUMBERS[int(rng.integers(0, len(EXTREME_NUMBERS)))]  # noqa: E731
        flag = int(rng.integers(0, 4))
        if flag == 0:
            args = ["terrain", str(p), "--lander", "1", "1", "--start", "1", "2", *FAST_GRID, "--seed", x()]
        elif flag == 1:
            args = ["terrain", str(p), "--lander", "1", "1", "--start", "1", "2", "--resolution", x()]
        elif flag == 2:
            args = ["terrain", str(p), "--start", "1", "2", *FAST_GRID, "--lander", x(), x()]
        else:
            args = ["terrain", str(p), "--lander", "1", "1", *FAST_GRID, "--start", x(), x()]
        cases.append(args)
    return cases


FAMILIES = {"mutated": _mutated_files, "one_key": _one_key, "command_line": _command_line}


@pytest.fixture(scope="module")
def outcome(tmp_path_factory):
    """Every family's cases run in one child (imports paid once), in a working folder of their own."""
    tmp_path = tmp_path_factory.mktemp("fuzz_terrain")
    files, work = tmp_path / "files", tmp_path / "work"
    files.mkdir()
    work.mkdir()
    cases = [(name, args) for name, make in FAMILIES.items()
             for args in make(files, work, fuzz_rng(f"test_fuzz_terrain.{name}"))]
    results = run_cli_many([a for _, a in cases], cwd=work, case_timeout=TERRAIN_CASE_S, address_space_mb=8192,
                           total_timeout=len(cases) * TERRAIN_CASE_S + TIMEOUT_S)
    return tmp_path, [(name, r) for (name, _), r in zip(cases, results)]


def _check(outcome, family: str) -> None:
    tmp_path, results = outcome
    mine = [r for name, r in results if name == family]
    assert mine
    assert_all_clean(mine, peak_rss_mb=TERRAIN_PEAK_MB, note=family)


def test_mutated_terrain_files(outcome):
    _check(outcome, "mutated")


def test_one_key_set_to_an_extreme_or_wrong_value(outcome):
    _check(outcome, "one_key")


def test_extreme_command_line_values(outcome):
    _check(outcome, "command_line")


def test_nothing_is_written_outside_the_output_folders(outcome):
    """Whatever a file calls itself (terrain.name = "../../../x" among the tokens), its maps land in
    reports/terrain/ of the working folder, or in the -o folder given."""
    tmp_path, results = outcome
    work = tmp_path / "work"
    assert any(r.returncode == 0 for _, r in results)  # some cases did write maps
    stray = [p for p in work.rglob("*") if p.is_file()
             and not p.relative_to(work).as_posix().startswith(("reports/terrain/", "out/"))]
    assert stray == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["files", "work"]
