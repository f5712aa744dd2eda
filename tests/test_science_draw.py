"""The science pictures are written (spectrum vs match, arm pose, confusion matrix)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rocky7.draw.science import draw_arm_pose, draw_confusion, draw_spectrum_match
from rocky7.hardware.arm import PlanarPose
from rocky7.rover.arm import inverse_kinematics
from rocky7.science.library import load_library
from rocky7.science.matching import Matcher, confusion_table


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_science_pictures_are_written(tmp_path: Path) -> None:
    lib = load_library()
    m = Matcher(lib).match(lib.spectrum("illite") * 0.9)
    w, h = _png_size(draw_spectrum_match(lib.wavelengths, lib.spectrum("illite") * 0.9, m, lib,
                                         tmp_path / "s.png", true_material="illite"))
    assert w > 400 and h > 300
    goal, approach = np.array([0.5, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])
    sol = inverse_kinematics(goal, approach, PlanarPose(0, 0, 0, 0))
    w, h = _png_size(draw_arm_pose(sol.pose, sol.joints, tmp_path / "a.png", goal=goal, approach=approach))
    assert w > 600 and h > 300
    t = confusion_table(["basalt", "soil"], ["basalt", "basalt"], lib.names)
    w, h = _png_size(draw_confusion(t, tmp_path / "c.png"))
    assert w > 400 and h > 400
