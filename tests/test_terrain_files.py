"""Terrain files: every shipped file loads; bad files and names give one clear message (file + key)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rocky7.errors import UserError
from rocky7.world.terrain import known_terrains, load_terrain, terrains_dir
from rocky7.world.terrain_file import ROCK_MATERIALS, read_terrain_file

SHIPPED = sorted(p.stem for p in terrains_dir().glob("*.toml"))


def test_the_four_terrain_types_ship() -> None:
    assert {"flat", "mars_nominal", "vl1", "vl2"} <= set(SHIPPED)
    assert known_terrains() == SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_terrain_loads(name: str) -> None:
    t = load_terrain(name, 0, resolution=0.1)
    assert t.name == name
    assert (t.width, t.length) == (15.0, 25.0)  # section 6: 15 x 25 m
    assert t.heights.shape == (250, 150)
    for r in t.rocks:
        assert r.material in ROCK_MATERIALS
    assert 0.0 <= t.settings.dust_coating <= 1.0


def test_the_k_values_are_the_projects_settings() -> None:
    ks = {n: read_terrain_file(terrains_dir() / f"{n}.toml").k for n in ("mars_nominal", "vl1", "vl2")}
    assert ks == {"mars_nominal": 0.05, "vl1": 0.07, "vl2": 0.16}


def test_flat_is_level_and_rockless() -> None:
    t = load_terrain("flat", 0, resolution=0.1)
    assert t.rocks == [] and float(abs(t.heights).max()) == 0.0
    assert t.nearest_rock(1.0, 1.0) is None and t.rocks_in_region(0, 0, 15, 25) == []


def test_a_path_is_used_as_is_and_the_env_variable_moves_the_folder(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    p = tmp_path / "mine.toml"
    p.write_text('[site]\nwidth = 3.0\nlength = 2.0\nresolution = 0.05\n[rocks]\nk = 0.1\n')
    t = load_terrain(str(p), 1)
    assert (t.name, t.width, t.length, t.heights.shape) == ("mine", 3.0, 2.0, (40, 60))
    monkeypatch.setenv("ROCKY7_TERRAINS", str(tmp_path))
    assert known_terrains() == ["mine"]
    assert load_terrain("mine", 1).heights.tobytes() == t.heights.tobytes()


def message(tmp_path: Path, text: str, **kw: object) -> str:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(UserError) as err:
        load_terrain(p, 0, **kw)
    return str(err.value)


def test_malformed_toml_names_the_file_and_line(tmp_path: Path) -> None:
    m = message(tmp_path, "[site]\nwidth = = 3\n")
    assert "bad.toml" in m and "not valid TOML" in m and "line 2" in m


def test_unknown_key_names_the_key_and_suggests(tmp_path: Path) -> None:
    m = message(tmp_path, "[rocks]\nkk = 0.1\n")
    assert "bad.toml" in m and "'rocks.kk'" in m and "unknown key" in m and "did you mean 'k'" in m
    m = message(tmp_path, "[sight]\nwidth = 3\n")
    assert "'sight'" in m and "did you mean 'site'" in m


def test_negative_diameter_names_the_rock(tmp_path: Path) -> None:
    m = message(tmp_path, '[[rock]]\nx = 1.0\ny = 1.0\ndiameter = -0.2\n')
    assert "bad.toml" in m and "'rock[0].diameter'" in m and "must be >= 0.001" in m and "-0.2" in m


@pytest.mark.parametrize("text, key, words", [
    ("[rocks]\nk = 1.5\n", "rocks.k", "must be < 1"),
    ("[rocks]\nk = \"a lot\"\n", "rocks.k", "must be a number"),
    ("[rocks]\nd_min = 0.5\nd_max = 0.2\n", "rocks.d_max", "larger than rocks.d_min"),
    ("[rocks]\nmaterials = { granite = 1.0 }\n", "rocks.materials.granite", "unknown material"),
    ("[rocks]\nmodel = \"powerlaw\"\n", "rocks.model", "unknown model"),
    ("[site]\nresolution = 0\n", "site.resolution", "must be >="),
    ("[soil]\ndust_coating = 2\n", "soil.dust_coating", "must be <= 1"),
    ("[[soil.relief]]\nwavelength = 1.0\n", "soil.relief[0].rms", "missing"),
    ("[[rock]]\nx = 1.0\ny = 1.0\n", "rock[0].diameter", "missing"),
    ("[[rock]]\nx = 14.9\ny = 1.0\ndiameter = 0.5\n", "rock[0].x", "does not fit"),
    ("[[rock]]\nx = 1\ny = 1\ndiameter = 0.5\n[[rock]]\nx = 1.2\ny = 1\ndiameter = 0.5\n", "rock[1]", "overlaps"),
    ("site = 3\n", "site", "must be a table"),
    ("[rocks]\nrandom = 1\n", "rocks.random", "true or false"),
])
def test_bad_values_name_the_key(tmp_path: Path, text: str, key: str, words: str) -> None:
    m = message(tmp_path, text)
    assert "bad.toml" in m and f"'{key}'" in m and words in m, m


def test_unknown_name_lists_the_known_terrains() -> None:
    with pytest.raises(UserError) as err:
        load_terrain("vl3")
    m = str(err.value)
    assert "vl3" in m and "unknown terrain" in m
    for name in ("flat", "mars_nominal", "vl1", "vl2"):
        assert name in m
    assert "did you mean" in m


def test_missing_path_and_non_utf8(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="no such terrain file"):
        load_terrain(tmp_path / "nope.toml")
    p = tmp_path / "bin.toml"
    p.write_bytes(b"\xff\xfe[site]\n")
    with pytest.raises(UserError, match="bin.toml: not UTF-8"):
        load_terrain(p)


@pytest.mark.parametrize("kw, words", [
    ({"seed": -1}, "seed must be a non-negative integer"),
    ({"seed": 1.5}, "seed must be a non-negative integer"),
    ({"resolution": 0.0}, "resolution must be between"),
    ({"lander": (float("nan"), 1.0)}, "lander position must be finite"),
    ({"start": "here"}, "start must be a point"),
])
def test_bad_arguments_are_user_errors(kw: dict, words: str) -> None:
    with pytest.raises(UserError) as err:
        load_terrain("flat", **kw)
    assert words in str(err.value)


def test_a_model_asking_for_millions_of_rocks_is_refused(tmp_path: Path) -> None:
    """k = 0.5 down to 1 mm on 15 x 25 m: N(>=1 mm) ~ 1300 per m^2 (q = 2.094 /m: (4kq/pi) x (1000 - q E1(qD))
    by hand), ~490,000 rocks, over the 200,000 limit: a clear refusal, not minutes of work."""
    p = tmp_path / "dense.toml"
    p.write_text("[rocks]\nk = 0.5\nd_min = 0.001\n")
    with pytest.raises(UserError) as err:
        load_terrain(p, 0, resolution=0.5)
    assert "dense.toml" in str(err.value) and "rocks" in str(err.value) and "d_min" in str(err.value)
