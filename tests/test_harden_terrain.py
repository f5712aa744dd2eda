"""Issue 14, terrain files: each hostile terrain file of the issue is one clear error naming the file,
the key and its range (never a traceback, a MemoryError or minutes of work); names used in output
paths are safe; explicit rocks on the lander or the start are refused."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from rocky7.cli import main
from rocky7.errors import UserError
from rocky7.world import terrain_file as TF
from rocky7.world.terrain import load_terrain
from rocky7.world.terrain_file import read_terrain_file


def write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def refusal(path: Path, **kw) -> str:
    with pytest.raises(UserError) as err:
        load_terrain(path, 0, **kw)
    return str(err.value)


def golombek_rapp_count(k: float, d_min: float, d_max: float, area: float) -> float:
    """Expected rocks with d_min <= D < d_max on ``area`` m^2, from Golombek & Rapp (1997) worked here
    from the formula of terrains/README.md (not through rocky7.world.rocks):
    N(>=D) = (4 k q / pi) [exp(-q D) / D - q E1(q D)], q = 1.79 + 0.152 / k."""
    from scipy.special import exp1

    q = 1.79 + 0.152 / k

    def n(d: float) -> float:
        return 4 * k * q / math.pi * (math.exp(-q * d) / d - q * float(exp1(q * d)))

    return (n(d_min) - n(d_max)) * area


# ------------------------------------------------------------------------------------- numeric keys


def test_material_weights_of_1e308_are_out_of_range(tmp_path):
    m = refusal(write(tmp_path, "[rocks]\nmaterials = { basalt = 1e308, calcite = 1e308 }\n"))
    assert "bad.toml" in m and "'rocks.materials.basalt'" in m and "<= 1e+06" in m and "1e+308" in m


def test_large_weights_within_range_are_any_scale(tmp_path):
    """Weights are relative: 1e6 : 1e6 is 1 : 1 (the generator draws both; no overflow)."""
    p = write(tmp_path, "[site]\nwidth = 4.0\nlength = 4.0\nresolution = 0.1\n"
              "[rocks]\nk = 0.16\nmaterials = { basalt = 1e6, calcite = 1e6 }\n")
    t = load_terrain(p, 0, lander=(1, 1), start=(1, 2))
    mats = {r.material for r in t.rocks}
    assert len(t.rocks) > 20 and mats == {"basalt", "calcite"}


@pytest.mark.parametrize("text, key, words", [
    ("[site]\nwidth = 1e-9\nlength = 1e-9\n", "site.width", "must be >= 1 (range [1, 1000]), got 1e-09"),
    ("[site]\nwidth = 0.01\nlength = 0.01\nresolution = 1.0\n", "site.width", "must be >= 1"),
    # 10 cells across at least: a 2 m site allows 0.2 m cells
    ("[site]\nwidth = 2.0\nlength = 3.0\nresolution = 1.0\n", "site.resolution", "must be <= 0.2"),
    ("[keep_clear]\nlander_radius = 100.0\nstart_radius = 100.0\n[[rock]]\nx = 3.0\ny = 3.0\ndiameter = 0.3\n",
     "keep_clear.lander_radius", "must be <= 10 (range [0, 10]), got 100"),
    ('[soil]\nmaterial = "unobtainium"\n', "soil.material", "unknown material 'unobtainium'"),
    ('[terrain]\nname = "../../../x"\n', "terrain.name", "no separators, no '..'"),
    ('[terrain]\nname = "a/b"\n', "terrain.name", "no separators"),
    ('[terrain]\nname = ""\n', "terrain.name", "1 to 64 characters"),
])
def test_bad_values_name_the_file_key_and_range(tmp_path, text, key, words):
    with pytest.raises(UserError) as err:
        read_terrain_file(write(tmp_path, text))
    m = str(err.value)
    assert "bad.toml" in m and f"'{key}'" in m and words in m, m


def test_a_soil_of_a_library_rock_material_is_accepted(tmp_path):
    assert read_terrain_file(write(tmp_path, '[soil]\nmaterial = "basalt"\n')).soil_material == "basalt"


# ------------------------------------------------------------------------------------- the budget


def test_a_dense_model_is_refused_before_any_work(tmp_path):
    """k = 0.9, d_min = 4.2 mm on the default 15 x 25 m site: about 190,000 rocks by the formula
    (the issue's figure), over the 40,000 of the budget: refused at once, naming rocks.d_min."""
    p = write(tmp_path, "[rocks]\nk = 0.9\nd_min = 0.0042\n")
    expected = golombek_rapp_count(0.9, 0.0042, 0.60, 15 * 25)
    assert 180_000 < expected < 200_000
    t0 = time.perf_counter()
    m = refusal(p)
    assert time.perf_counter() - t0 < 5
    assert "bad.toml" in m and "'rocks.d_min'" in m and "40,000" in m
    said = float(m.split("about ")[1].split(" rocks")[0].replace(",", ""))
    assert said == pytest.approx(expected, rel=1e-3)


def test_twelve_thousand_explicit_rocks_are_refused_quickly(tmp_path):
    rocks = "".join(f"[[rock]]\nx = {0.5 + (i % 100) * 0.14:.2f}\ny = {0.5 + (i // 100) * 0.2:.2f}\ndiameter = 0.1\n"
                    for i in range(12_000))
    p = write(tmp_path, "[site]\nwidth = 15.0\nlength = 25.0\n[rocks]\nmodel = \"none\"\n" + rocks)
    t0 = time.perf_counter()
    m = refusal(p)
    assert time.perf_counter() - t0 < 10
    assert "bad.toml" in m and "'rock'" in m and "12,000 explicit rocks; at most 10,000" in m


def test_thousands_of_explicit_rocks_are_checked_for_overlap_in_a_blink(tmp_path):
    """5,000 explicit rocks on a grid 0.14 m apart, 0.1 m across: none overlap; then one moved onto its
    neighbour (0.05 m apart, radii 0.05 + 0.05) is found and named."""
    def text(shift: float) -> str:
        rows = []
        for i in range(5000):
            x = 0.5 + (i % 100) * 0.14 + (shift if i == 4321 else 0.0)
            rows.append(f"[[rock]]\nx = {x:.3f}\ny = {0.5 + (i // 100) * 0.2:.2f}\ndiameter = 0.1\n")
        return "[rocks]\nmodel = \"none\"\n" + "".join(rows)

    t0 = time.perf_counter()
    assert len(read_terrain_file(write(tmp_path, text(0.0))).explicit_rocks) == 5000
    assert time.perf_counter() - t0 < 5
    with pytest.raises(UserError) as err:
        read_terrain_file(write(tmp_path, text(-0.09)))  # rock 4321 to 0.05 m of rock 4320
    assert "'rock[4321]'" in str(err.value) and "overlaps rock[4320]" in str(err.value)


def test_a_huge_fine_grid_is_refused_with_the_resolution_it_needs(tmp_path):
    """1000 x 1000 m at 7 cm: round(1000 / 0.07) = 14,286 cells a side, 204,089,796 cells; the budget's
    30,000,000 cells (less the rocks' share) need cells of sqrt(1e6 / 30e6) = 0.183 m or more."""
    p = write(tmp_path, "[site]\nwidth = 1000.0\nlength = 1000.0\nresolution = 0.07\n[rocks]\nmodel = \"none\"\n")
    m = refusal(p)
    assert "bad.toml" in m and "'site.resolution'" in m and "204,089,796 cells" in m and ">= 0.183 m" in m


def test_a_resolution_given_instead_of_the_files_is_checked_too(tmp_path):
    p = write(tmp_path, "[site]\nwidth = 100.0\nlength = 100.0\n[rocks]\nmodel = \"none\"\n[soil]\nalbedo_texture = 0\n")
    m = refusal(p, resolution=0.001)  # 100,000 x 100,000 cells
    assert "bad.toml" in m and "site.resolution (given as 0.001 m)" in m and "10,000,000,000 cells" in m


def test_a_noise_wavelength_too_fine_for_the_site_is_refused(tmp_path):
    """A 0.5 mm relief wavelength on 15 x 25 m: a lattice 0.125 mm apart, 2.4e10 points."""
    p = write(tmp_path, "[[soil.relief]]\nwavelength = 0.0005\nrms = 0.01\n")
    m = refusal(p)
    assert "bad.toml" in m and "'soil.relief[0].wavelength'" in m and "must be >=" in m


def test_the_shipped_terrains_are_well_inside_the_budget():
    for name in TF.known_terrains():
        st = read_terrain_file(TF.resolve_terrain(name))
        cells = round(st.width / st.resolution) * round(st.length / st.resolution)
        assert cells / TF.MAX_CELLS + TF.expected_rocks(st, st.width, st.length) / TF.MAX_ROCKS < 0.25, name


# ------------------------------------------------------------------------------------- positions, names


@pytest.mark.parametrize("kw, what", [({"lander": (3.0, 3.0)}, "lander"), ({"start": (3.2, 3.0)}, "rover start")])
def test_an_explicit_rock_on_the_lander_or_the_start_is_refused(tmp_path, kw, what):
    p = write(tmp_path, "[site]\nwidth = 6.0\nlength = 6.0\n[[rock]]\nx = 1.0\ny = 1.0\ndiameter = 0.2\n"
              "[[rock]]\nx = 3.0\ny = 3.0\ndiameter = 0.3\n")
    base = {"lander": (5.0, 5.0), "start": (5.0, 4.0)}
    m = refusal(p, **{**base, **kw})
    assert "bad.toml" in m and "'rock[1]'" in m and f"lies on the {what}" in m
    load_terrain(p, 0, **base)  # both well away: fine


def test_a_rock_just_clear_of_the_start_disc_is_accepted(tmp_path):
    """Start radius 0.5 m, rock radius 0.15 m: centres 0.66 m apart clear it, 0.64 m do not."""
    p = write(tmp_path, "[site]\nwidth = 6.0\nlength = 6.0\n[[rock]]\nx = 3.0\ny = 3.0\ndiameter = 0.3\n")
    load_terrain(p, 0, lander=(5.0, 5.0), start=(3.66, 3.0))
    assert "lies on the rover start" in refusal(p, lander=(5.0, 5.0), start=(3.64, 3.0))


def test_a_rock_whose_rim_touches_the_start_disc_is_accepted_and_a_tiny_overlap_asks_for_a_millimetre(tmp_path):
    """Rim exactly on the disc: 0.3 + 0.2 + 0.5 = 1.0 m (in decimal; 5.55e-17 m short in binary floats, which
    was refused with "move the rock at least 5.55e-17 m further away")."""
    p = write(tmp_path, "[site]\nwidth = 6.0\nlength = 6.0\n[[rock]]\nx = 0.3\ny = 2.0\ndiameter = 0.4\n")
    load_terrain(p, 0, lander=(5.0, 5.0), start=(1.0, 2.0))
    assert "move the rock at least 0.001 m further away" in refusal(p, lander=(5.0, 5.0), start=(0.9999, 2.0))


def test_a_file_name_with_separators_or_markup_gives_a_safe_default_name(tmp_path):
    p = write(tmp_path, "[rocks]\nmodel = \"none\"\n", name="..<b>yard one<i>.toml")
    assert read_terrain_file(p).name == "_b_yard_one_i_"
    for text, safe in [("../../../x", "_____x"), ("..", "terrain"), ("a..b", "a_b"), ("x\\..\\y", "x___y"),
                       ("vl2", "vl2")]:
        assert TF.safe_name(text) == safe and TF.name_problem(safe) is None


# ------------------------------------------------------------------------------------- the command


def test_the_command_writes_inside_reports_whatever_the_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    p = write(tmp_path, "[site]\nwidth = 4.0\nlength = 4.0\nresolution = 0.1\n[rocks]\nmodel = \"none\"\n",
              name="..yard.toml")
    assert main(["terrain", str(p), "--lander", "1", "1", "--start", "1", "2"]) == 0
    out = tmp_path / "reports" / "terrain" / "yard-seed0"
    assert (out / "rockmap.png").is_file() and (out / "relief.png").is_file()


@pytest.mark.parametrize("text, words", [
    ("[site]\nwidth = 1e-9\nlength = 1e-9\n", "'site.width': must be >= 1"),
    ("[site]\nwidth = 0.01\nlength = 0.01\nresolution = 1.0\n", "'site.width': must be >= 1"),
    ("[site]\nwidth = 1.0\nlength = 1.0\n", "the default lander (7.5, 1.5) m lies outside its 1 x 1 m site"),
    ("[keep_clear]\nlander_radius = 100.0\n[[rock]]\nx = 3.0\ny = 3.0\ndiameter = 0.3\n", "<= 10"),
])
def test_the_command_gives_one_clear_error(tmp_path, capsys, text, words):
    p = write(tmp_path, text)
    assert main(["terrain", str(p), "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "bad.toml" in err and words in err and "Traceback" not in err


def test_keep_clear_discs_covering_the_whole_site(tmp_path, capsys):
    """10 m keep-clear discs over a 4 x 4 m site: no free area, no random rock, no division by zero."""
    p = write(tmp_path, "[site]\nwidth = 4.0\nlength = 4.0\nresolution = 0.1\n"
              "[keep_clear]\nlander_radius = 10.0\nstart_radius = 10.0\n")
    assert main(["terrain", str(p), "--lander", "2", "2", "--start", "2", "3", "-o", str(tmp_path / "o")]) == 0
    assert "0 rocks" in capsys.readouterr().out


def test_a_small_site_with_positions_off_it_draws_a_normal_picture(tmp_path, capsys):
    """The 1 x 1 m site with the start given 8 m away: the picture stays the map's size (the markers off
    the site are clipped), not the terabyte canvas of the issue's TypeError."""
    import matplotlib.image as mpimg

    p = write(tmp_path, "[site]\nwidth = 1.0\nlength = 1.0\n")
    assert main(["terrain", str(p), "--lander", "0.5", "0.5", "--start", "9", "9", "-o", str(tmp_path / "o")]) == 0
    for f in ("rockmap.png", "relief.png"):
        h, w = mpimg.imread(tmp_path / "o" / f).shape[:2]
        assert 300 < w < 1500 and 300 < h < 1500


@pytest.mark.parametrize("pos", [("1e30", "0.5"), ("18446744073709551616", "5"), ("1.7976931348623157e308", "1")])
def test_a_position_far_off_the_site_is_refused(tmp_path, capsys, pos):
    """Found by tests/fuzz/test_fuzz_terrain.py: a start at 1e30 m crashed matplotlib's text layout."""
    p = write(tmp_path, "[site]\nwidth = 4.0\nlength = 4.0\nresolution = 0.1\n")
    assert main(["terrain", str(p), "--lander", "1", "1", "--start", *pos, "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "start position" in err and "more than 100 m off the 4 x 4 m site" in err and "Traceback" not in err


def test_positions_up_to_100_m_off_the_site_still_draw(tmp_path):
    import matplotlib.image as mpimg

    p = write(tmp_path, "[site]\nwidth = 4.0\nlength = 4.0\nresolution = 0.1\n")
    assert main(["terrain", str(p), "--lander", "-100", "104", "--start", "104", "-100", "-o", str(tmp_path / "o")]) == 0
    for f in ("rockmap.png", "relief.png"):
        h, w = mpimg.imread(tmp_path / "o" / f).shape[:2]
        assert 300 < w < 1500 and 300 < h < 1500


@pytest.mark.parametrize("text, key", [
    ("[rocks]\nd_min = 5e-324\n", "rocks.d_min"),  # overflowed the model's N(>=D) to inf
    ("[[rock]]\nx = 2.0\ny = 2.0\ndiameter = 1e-300\n", "rock[0].diameter"),  # a degenerate hull (qhull error)
    ("[[rock]]\nx = 2.0\ny = 2.0\ndiameter = 0.3\nheight = 1e-300\n", "rock[0].height"),
    ("[rocks]\nheight_ratio_mean = 1e-300\nheight_ratio_min = 1e-300\nheight_ratio_sd = 0\n", "rocks.height_ratio_mean"),
    ("[[soil.relief]]\nwavelength = 5e-324\nrms = 0.01\n", "soil.relief[0].wavelength"),  # ZeroDivisionError
    ("[rocks]\nk = 5e-324\n", "rocks.k"),  # q = 1.79 + 0.152 / k overflowed: "about nan rocks"
    ("[soil]\nalbedo_texture_wavelength = 5e-324\n", "soil.albedo_texture_wavelength"),
])
def test_degenerate_rocks_are_refused(tmp_path, text, key):
    """Found by tests/fuzz/test_fuzz_terrain.py: rocks smaller than 1 mm (or flatter than 5 % of their
    diameter) made a degenerate convex hull and a traceback."""
    with pytest.raises(UserError) as err:
        read_terrain_file(write(tmp_path, text))
    assert f"'{key}'" in str(err.value) and "must be >=" in str(err.value)


def test_read_terrain_file_refuses_special_files_and_reads_under_its_cap(tmp_path) -> None:
    """issue 14, files: the terrain reader itself (not only the CLIs) takes only a regular file, under its cap."""
    import os

    from rocky7.errors import UserError
    from rocky7.safe_io import MAX_TERRAIN_FILE_BYTES
    from rocky7.world.terrain_file import read_terrain_file

    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (MAX_TERRAIN_FILE_BYTES + 1))
    for path, words in ((fifo, "named pipe"), (Path("/dev/zero"), "character device"), (tmp_path, "folder"),
                        (big, "larger than")):
        with pytest.raises(UserError) as err:
            read_terrain_file(path)  # returns at once: no read that never ends
        assert str(path) in str(err.value) and words in str(err.value)


def test_an_integer_beyond_any_float_is_one_clear_error(tmp_path):
    """TOML integers have no size limit: 1 followed by 400 zeros (401 digits) overflows float() (found by
    `make fuzz`: it was a traceback)."""
    p = write(tmp_path, "[soil]\nalbedo_texture = 1" + "0" * 400 + "\n")
    m = refusal(p)
    assert "bad.toml" in m and "soil.albedo_texture" in m and "must be finite, got an integer of about 401 digits" in m
