"""The scoops' modes (section 2): clamshell, gripper with tongs, calibration target, spectrometer aperture."""

from __future__ import annotations

import math

import pytest

from rocky7.hardware.scoops import (
    APERTURE_ANGLE, SCOOP_CAPACITY, Holding, ScoopFault, ScoopMode, ScoopState, jaw_opening,
)


def test_stowed_state_is_a_closed_clamshell_with_the_aperture_shut() -> None:
    s = ScoopState()
    assert s.mode is ScoopMode.CLAMSHELL_CLOSED and not s.aperture_open


def test_scoop_then_dump_moves_the_sample() -> None:
    s = ScoopState().open_clamshell()
    assert s.mode is ScoopMode.CLAMSHELL_OPEN
    s = s.scoop(25e-6)
    assert s.holding is Holding.SOIL and s.mode is ScoopMode.CLAMSHELL_CLOSED and s.sample_volume == 25e-6
    s, vol = s.dump()
    assert vol == 25e-6 and s.holding is Holding.NOTHING


def test_scoop_is_limited_to_the_capacity() -> None:
    assert ScoopState().open_clamshell().scoop(1.0).sample_volume == SCOOP_CAPACITY


def test_cannot_grasp_while_holding_soil() -> None:
    s = ScoopState().open_clamshell().scoop(10e-6)
    with pytest.raises(ScoopFault, match="holding soil"):
        s.to_gripper()
    with pytest.raises(ScoopFault, match="holding soil"):
        s.grasp(0.03)
    with pytest.raises(ScoopFault, match="dump"):
        s.open_clamshell()


def test_gripper_takes_the_5_cm_seismometer_but_not_a_6_cm_rock() -> None:
    g = ScoopState().to_gripper()
    assert g.mode is ScoopMode.GRIPPER
    assert jaw_opening(g.relative) == pytest.approx(2 * 0.045 * math.sin(math.radians(40)))  # 5.79 cm
    held = g.grasp(0.05, Holding.SEISMOMETER)
    assert held.holding is Holding.SEISMOMETER
    assert jaw_opening(held.relative) == pytest.approx(0.05)  # the jaws closed on the cylinder
    with pytest.raises(ScoopFault, match="does not fit"):
        g.grasp(0.06)
    assert held.release().holding is Holding.NOTHING


def test_grasp_needs_the_gripper_mode() -> None:
    with pytest.raises(ScoopFault, match="not a gripper"):
        ScoopState().grasp(0.03)


def test_calibration_target_full_turn_needs_empty_scoops() -> None:
    s = ScoopState().deploy_target()
    assert s.target_deployed
    with pytest.raises(ScoopFault, match="already"):
        s.deploy_target()
    assert not s.stow_target().target_deployed
    with pytest.raises(ScoopFault, match="soil"):
        ScoopState().open_clamshell().scoop(1e-6).deploy_target()
    with pytest.raises(ScoopFault, match="full turn"):
        ScoopState().point(2 * math.pi)


@pytest.mark.parametrize("offset_deg, is_open", [(0.0, True), (1.9, True), (-1.9, True), (2.1, False),
                                                 (-2.5, False), (45.0, False), (180.0, False)])
def test_aperture_open_iff_relative_angle_within_tolerance(offset_deg: float, is_open: bool) -> None:
    s = ScoopState(relative=APERTURE_ANGLE + math.radians(offset_deg))
    assert s.aperture_open is is_open


def test_aperture_is_shut_in_every_holding_mode() -> None:
    assert not ScoopState().open_clamshell().scoop(1e-6).aperture_open
    assert not ScoopState().to_gripper().grasp(0.05, Holding.SEISMOMETER).aperture_open
    assert not ScoopState().to_gripper().grasp(0.001).aperture_open
    with pytest.raises(ScoopFault):
        ScoopState().open_clamshell().scoop(1e-6).open_aperture()
    s = ScoopState().open_aperture()
    assert s.aperture_open and s.mode is ScoopMode.APERTURE and not s.close_aperture().aperture_open


def test_scoop_angles_are_mean_and_difference() -> None:
    a, b = ScoopState(sigma=0.2, relative=0.6).scoop_angles
    assert (a, b) == pytest.approx((0.5, -0.1))
