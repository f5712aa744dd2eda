"""Off-line calibration recovers the true cameras; the committed model file is that calibration.

Bounds: focal length within 0.5 %, principal point within 1.5 px, the projection of
rays 10-55 deg off the axis within 1 px of the true lens at 320 x 240 (half a pixel at the
processing level; measured 0.3-0.9 px, mostly from the principal point) (the distortion coefficients
themselves trade off against each other, the projection does not), baseline within 2 %
(1 mm), the rotation between the cameras within 0.4 deg: one pixel at 160 x 120 is
0.6 deg, so the rectified rows stay aligned to a fraction of a pixel."""

import math

import numpy as np
import pytest

from rocky7.rover import calibration as cal
from rocky7.vision_cli import register  # noqa: F401  (the CLI module imports without numpy work)
from rocky7.world import camera as cam


def lens_projection_error(K, D, true_cam):
    th = np.radians(np.linspace(10, 55, 10))
    phi = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    T, P = np.meshgrid(th, phi)
    rays = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    est = cam.FisheyeCamera(true_cam.width, true_cam.height, K[0, 0], K[1, 1], K[0, 2], K[1, 2], tuple(D))
    return float(np.abs(est.project(rays) - true_cam.project(rays)).max())


def check_pair(p, truth):
    for c, t in ((p.left, truth.left), (p.right, truth.right)):
        assert c.K[0, 0] == pytest.approx(t.fx, rel=0.005)
        assert c.K[1, 1] == pytest.approx(t.fy, rel=0.005)
        assert abs(c.K[0, 2] - t.cx) < 1.5 and abs(c.K[1, 2] - t.cy) < 1.5
        assert lens_projection_error(c.K, c.D, t) < 1.0
        assert c.rms < 0.3
    rl = truth.right_from_left
    assert p.baseline == pytest.approx(truth.baseline, rel=0.02)
    dR = p.R @ rl[:3, :3].T
    assert math.degrees(math.acos(np.clip((np.trace(dR) - 1) / 2, -1, 1))) < 0.4
    assert np.dot(p.T, rl[:3, 3]) / (np.linalg.norm(p.T) * np.linalg.norm(rl[:3, 3])) > 0.999


def test_committed_model_matches_the_true_cameras():
    model = cal.load_model()
    for end in ("front", "rear"):
        check_pair(model[end], cam.TRUE_PAIRS[end])


@pytest.mark.slow
def test_calibrate_command_writes_a_model(tmp_path, capsys):
    from rocky7.cli import main

    out = tmp_path / "model.json"
    assert main(["calibrate", "-o", str(out), "--views", "24", "--seed", "7"]) == 0
    text = capsys.readouterr().out
    assert "RMS" in text and str(out) in text
    model = cal.load_model(out)
    for end in ("front", "rear"):
        check_pair(model[end], cam.TRUE_PAIRS[end])


def test_bad_model_file(tmp_path):
    from rocky7.errors import UserError

    with pytest.raises(UserError, match="not found"):
        cal.load_model(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "something else"}')
    with pytest.raises(UserError, match="schema"):
        cal.load_model(bad)
    bad.write_text("{not json")
    with pytest.raises(UserError, match="cannot read"):
        cal.load_model(bad)


def test_an_unwritable_model_path_is_a_clear_error():
    from rocky7.errors import UserError
    from rocky7.rover.calibration import load_model, save_model

    with pytest.raises(UserError, match="cannot write the camera model"):
        save_model(load_model(), "/proc/rocky7-camera-model.json")
