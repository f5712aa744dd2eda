"""``rocky7 stereo``: the Fig. 8 set and the printed classification."""

import pytest

from rocky7.cli import main


@pytest.mark.parametrize("end", ["front", "rear"])
def test_stereo_writes_fig8(tmp_path, capsys, end):
    assert main(["stereo", "vl2", "--seed", "0", "--pose", "7.5", "5", "1.0", "--end", end, "-o", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name in ("fig8a_images.png", "fig8b_disparity.png", "fig8c_elevation.png", "fig8d_obstacles.png"):
        assert (tmp_path / name).stat().st_size > 5000
        assert str(tmp_path / name) in out
    for region in ("left", "centre", "right"):
        assert region in out


def test_stereo_pose_outside_the_site(tmp_path, capsys):
    assert main(["stereo", "flat", "--pose", "-3", "4", "0", "-o", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert "outside the site" in cap.err and "UNKNOWN" in cap.out


def test_stereo_unknown_terrain(tmp_path, capsys):
    assert main(["stereo", "no_such_terrain", "--pose", "1", "1", "0", "-o", str(tmp_path)]) == 1
    assert "rocky7: error:" in capsys.readouterr().err
