"""``rocky7 terrain`` in-process through ``rocky7.cli.main``: files written, table printed, clear errors."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest

import rocky7.cli as cli
from rocky7.world.terrain import load_terrain


@pytest.fixture(autouse=True)
def only_present_subcommands(monkeypatch: pytest.MonkeyPatch) -> None:
    """Other engineers' sub-command modules may not exist yet in the shared tree: register those present."""
    present = tuple(m for m in cli.SUBCOMMAND_MODULES if importlib.util.find_spec(m) is not None)
    assert "rocky7.terrain_cli" in present
    monkeypatch.setattr(cli, "SUBCOMMAND_MODULES", present)


def test_writes_maps_and_table_and_says_where(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert cli.main(["terrain", "mars_nominal", "--seed", "3", "--resolution", "0.05", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    for f in ("rockmap.png", "relief.png", "rocks.csv"):
        assert (out / f).stat().st_size > 1000
        assert str(out / f) in text
    import matplotlib.image as mpimg

    img = mpimg.imread(out / "rockmap.png")
    assert img.shape[0] > 600 and img.shape[1] > 400
    # the table: one line per size bin with generated and model counts
    for label in ("0-7.5 cm", "7.5-15 cm", "15-30 cm", "30-60 cm"):
        assert label in text
    t = load_terrain("mars_nominal", 3, resolution=0.05)
    d = t.rock_diameter
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("15-30 cm"))
    assert int(line.split()[2]) == int(((d >= 0.15) & (d < 0.30)).sum())
    # the model's count for 15-30 cm: (4kq/pi)[e^{-qD}/D - q E1(qD)] differences x free area, by quadrature
    from scipy import integrate

    k, q = 0.05, 1.79 + 0.152 / 0.05
    per_m2 = integrate.quad(lambda x: k * q * np.exp(-q * x) / (np.pi * x * x / 4), 0.15, 0.30)[0]
    assert float(line.split()[3]) == pytest.approx(per_m2 * t.free_area(), abs=0.06)
    rows = list(csv.DictReader(open(out / "rocks.csv", encoding="utf-8")))
    assert len(rows) == len(t.rocks)
    assert float(rows[0]["diameter_m"]) == pytest.approx(t.rocks[0].diameter, abs=1e-4)
    assert set(rows[0]) == {"id", "x_m", "y_m", "diameter_m", "height_m", "material", "explicit", "size_bin"}


def test_vl2_shows_the_bin_above_60_cm(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["terrain", "vl2", "--resolution", "0.1", "-o", str(tmp_path)]) == 0
    assert ">= 60 cm" in capsys.readouterr().out


def test_a_terrain_file_path_and_positions(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "small.toml"
    p.write_text('[site]\nwidth = 4.0\nlength = 4.0\n[rocks]\nrandom = false\n'
                 '[[rock]]\nx = 2.0\ny = 2.0\ndiameter = 0.3\nheight = 0.1\nmaterial = "dolomite"\n')
    assert cli.main(["terrain", str(p), "--lander", "1", "1", "--start", "1", "2", "-o", str(tmp_path / "o")]) == 0
    text = capsys.readouterr().out
    assert "1 rocks" in text and "explicit rocks only" in text
    rows = list(csv.DictReader(open(tmp_path / "o" / "rocks.csv", encoding="utf-8")))
    assert rows[0]["material"] == "dolomite" and rows[0]["explicit"] == "1"


@pytest.mark.parametrize("argv, words", [
    (["terrain", "vl3"], ["vl3", "unknown terrain", "mars_nominal", "vl1", "vl2", "flat"]),
    (["terrain", "vl1", "--seed", "abc"], ["--seed", "abc"]),
    (["terrain", "vl1", "--seed", "-2"], ["--seed", "non-negative"]),
    (["terrain", "vl1", "--resolution", "fine"], ["--resolution", "fine"]),
    (["terrain", "vl1", "--resolution", "5"], ["--resolution", "between"]),
    (["terrain", "vl1", "--lander", "x", "1"], ["--lander", "'x'"]),
])
def test_bad_input_is_one_clear_message(argv: list[str], words: list[str], tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv + ["-o", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("rocky7: error: ")
    assert "Traceback" not in err
    for w in words:
        assert w in err, err


@pytest.mark.parametrize("text, key", [
    ("[site]\nwidth = = 3\n", "not valid TOML"),
    ("[rocks]\nkk = 0.1\n", "'rocks.kk'"),
    ("[[rock]]\nx = 1.0\ny = 1.0\ndiameter = -0.3\n", "'rock[0].diameter'"),
])
def test_bad_file_is_one_clear_message(text: str, key: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "broken.toml"
    p.write_text(text)
    assert cli.main(["terrain", str(p), "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert err.count("rocky7: error: ") == 1 and "broken.toml" in err and key in err and "Traceback" not in err


def test_unknown_option_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    """argparse handles unknown options: exit status 2 (usage, cli.py's convention), a message, no traceback."""
    with pytest.raises(SystemExit) as e:
        cli.main(["terrain", "vl1", "--colour", "red"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "unrecognized arguments: --colour" in err and "Traceback" not in err


def test_help_has_examples(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["terrain", "--help"])
    assert "examples:" in capsys.readouterr().out
