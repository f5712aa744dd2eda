"""The spectrometer model: spot from the arm pose, sun illumination, noise, calibration and its faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rocky7.hardware.arm import ArmJoints, PlanarPose, forward_kinematics
from rocky7.hardware.scoops import ScoopState
from rocky7.science.library import load_library
from rocky7.science.spectrometer import (
    SKY_DIFFUSE,
    Spectrometer,
    SpectrometerConfig,
    SpectrometerFault,
    SpectrometerFaultReason,
    Target,
    illumination,
    instrument_response,
    spot_on_plane,
)
from rocky7.hardware.sun import SunModel

LIB = load_library()
UP = np.array([0.0, 0.0, 1.0])
READY = ScoopState().open_aperture()  # aperture open, target stowed
WHITE = ScoopState().deploy_target().open_aperture()


def _calibrated(sp: Spectrometer, rng: np.random.Generator, time: float = 12 * 3600.0):
    dark = sp.dark_reference(ScoopState(), rng)
    return sp.calibrate(WHITE, dark, UP, np.array([0, 0, -1.0]), time, rng)


def test_spot_size_from_the_fibre_cone_at_normal_and_oblique_view() -> None:
    s = spot_on_plane(np.array([0, 0, 0.05]), np.array([0, 0, -1.0]), np.zeros(3), UP)
    assert s.distance == pytest.approx(0.05)
    assert s.minor_diameter == pytest.approx(0.001 + 2 * 0.05 * math.tan(math.asin(0.22)))  # 23.5 mm
    np.testing.assert_allclose(s.centre, [0, 0, 0], atol=1e-12)
    v = np.array([math.sin(math.radians(60)), 0, -math.cos(math.radians(60))])  # 60 deg from the normal
    s60 = spot_on_plane(-0.05 * v, v, np.zeros(3), UP)
    assert s60.major_diameter == pytest.approx(s60.minor_diameter / 0.5)
    assert s60.emission_angle == pytest.approx(math.radians(60))
    with pytest.raises(ValueError):
        spot_on_plane(np.array([0, 0, 0.05]), np.array([0, 0, 1.0]), np.zeros(3), UP)


def test_spot_from_the_arm_pose_looking_straight_down() -> None:
    arm = forward_kinematics(PlanarPose(0, 0, 0, 0), ArmJoints(0.0, math.radians(30), math.radians(60)))
    assert arm.approach == pytest.approx([0, 0, -1], abs=1e-12)  # theta + sigma = 90 deg
    s = spot_on_plane(arm.tool, arm.approach, np.zeros(3), UP)
    assert s.distance == pytest.approx(0.23 - 0.33 * math.sin(math.radians(30)))  # 6.5 cm above the ground


def test_illumination_follows_the_cosine_of_incidence_and_the_sun_model() -> None:
    assert illumination(UP, UP) == pytest.approx(1 + SKY_DIFFUSE)
    tilted = np.array([math.sin(math.radians(60)), 0, math.cos(math.radians(60))])
    assert illumination(UP, tilted) == pytest.approx(0.5 + SKY_DIFFUSE)
    assert illumination(np.array([0, 0, -1.0]), UP) == 0.0  # night
    assert illumination(np.array([1.0, 0, 0.1]), np.array([-1.0, 0, 0])) == pytest.approx(SKY_DIFFUSE)  # shadow
    sun = SunModel()
    assert illumination(sun.direction(12 * 3600.0), UP) == pytest.approx(
        math.sin(sun.elevation(12 * 3600.0)) + SKY_DIFFUSE)


def test_full_signal_gives_the_stated_snr() -> None:
    c = SpectrometerConfig(snr=100.0, dark=400.0, read_noise=30.0)
    n = c.full_signal
    assert n / math.sqrt(n + 400.0 + 900.0) == pytest.approx(100.0)


def test_response_is_low_at_the_band_ends() -> None:
    r = instrument_response(LIB.wavelengths)
    assert r.max() == pytest.approx(1.0) and r[0] < 0.5 and r[-1] < 0.5


def test_noise_free_reading_returns_the_true_reflectance() -> None:
    sp = Spectrometer(LIB, SpectrometerConfig(snr=1e7, read_noise=0.0, dark=0.0))
    rng = np.random.default_rng(1)
    cal = _calibrated(sp, rng)
    r = sp.measure(READY, cal, Target({"siderite": 1.0}), UP, 12 * 3600.0, rng)
    np.testing.assert_allclose(r.reflectance, LIB.spectrum("siderite"), atol=1e-4)


def test_white_target_noise_matches_the_snr() -> None:
    """Reading the white target itself: R = 0.99 (S - D)/(W - D); S and W each have SNR ~ snr at the
    peak, so the relative noise is ~ sqrt(2) / snr (the dark is small)."""
    sp = Spectrometer(LIB, SpectrometerConfig(snr=200.0))
    white = 0.99 * np.ones(LIB.wavelengths.size)
    r = sp.simulate_readings(white, 4000, np.random.default_rng(2))
    peak = int(np.argmax(sp.response))
    assert r[:, peak].mean() == pytest.approx(0.99, rel=2e-3)
    assert r[:, peak].std() / 0.99 == pytest.approx(math.sqrt(2) / 200.0, rel=0.1)


def test_a_target_lit_obliquely_reads_scaled_by_the_illumination_ratio() -> None:
    sp = Spectrometer(LIB, SpectrometerConfig(snr=1e7, read_noise=0.0, dark=0.0))
    rng = np.random.default_rng(3)
    cal = _calibrated(sp, rng)
    tilted = (math.sin(math.radians(60)), 0.0, math.cos(math.radians(60)))
    r = sp.measure(READY, cal, Target({"calcite": 1.0}, normal=tilted), UP, 12 * 3600.0, rng)
    ratio = (0.5 + SKY_DIFFUSE) / (1 + SKY_DIFFUSE)
    np.testing.assert_allclose(r.reflectance, ratio * LIB.spectrum("calcite"), atol=1e-4)


def test_dust_coating_mixes_soil_linearly_and_area_fractions_mix_materials() -> None:
    t = Target({"basalt": 1.0}, dust_coating=0.25).reflectance(LIB)
    np.testing.assert_allclose(t, 0.75 * LIB.spectrum("basalt") + 0.25 * LIB.spectrum("soil"))
    t = Target({"calcite": 3.0, "soil": 1.0}).reflectance(LIB)
    np.testing.assert_allclose(t, 0.75 * LIB.spectrum("calcite") + 0.25 * LIB.spectrum("soil"))


def test_reading_without_calibration_is_a_typed_fault() -> None:
    sp = Spectrometer(LIB)
    with pytest.raises(SpectrometerFault) as info:
        sp.measure(READY, None, Target({"basalt": 1.0}), UP, 0.0, np.random.default_rng(0))
    assert info.value.reason is SpectrometerFaultReason.NOT_CALIBRATED


@pytest.mark.parametrize("scoops, time, reason", [
    (ScoopState(), 12 * 3600.0, SpectrometerFaultReason.APERTURE_CLOSED),
    (WHITE, 12 * 3600.0, SpectrometerFaultReason.TARGET_DEPLOYED),
    (READY, 12 * 3600.0 + 1801.0, SpectrometerFaultReason.STALE_CALIBRATION),
])
def test_reading_faults(scoops: ScoopState, time: float, reason: SpectrometerFaultReason) -> None:
    sp = Spectrometer(LIB)
    rng = np.random.default_rng(0)
    cal = _calibrated(sp, rng)
    with pytest.raises(SpectrometerFault) as info:
        sp.measure(scoops, cal, Target({"basalt": 1.0}), UP, time, rng)
    assert info.value.reason is reason


def test_calibration_faults() -> None:
    sp = Spectrometer(LIB)
    rng = np.random.default_rng(0)
    with pytest.raises(SpectrometerFault) as info:
        sp.dark_reference(READY, rng)
    assert info.value.reason is SpectrometerFaultReason.APERTURE_OPEN
    dark = sp.dark_reference(ScoopState(), rng)
    with pytest.raises(SpectrometerFault) as info:
        sp.calibrate(READY, dark, UP, np.array([0, 0, -1.0]), 0.0, rng)
    assert info.value.reason is SpectrometerFaultReason.TARGET_NOT_DEPLOYED
    with pytest.raises(SpectrometerFault) as info:
        sp.calibrate(WHITE, dark, np.array([0, 0.3, -1.0]), np.array([0, 0, -1.0]), 0.0, rng)
    assert info.value.reason is SpectrometerFaultReason.NO_SUNLIGHT


def test_same_seed_same_reading() -> None:
    sp = Spectrometer(LIB)
    a = sp.simulate_readings(LIB.spectrum("illite"), 5, np.random.default_rng(7))
    b = sp.simulate_readings(LIB.spectrum("illite"), 5, np.random.default_rng(7))
    assert np.array_equal(a, b)


def test_calibration_sequence_leaves_the_scoops_ready_and_needs_them_empty() -> None:
    from rocky7.hardware.scoops import ScoopFault
    from rocky7.science.spectrometer import calibration_sequence

    sp = Spectrometer(LIB, SpectrometerConfig(snr=1e7, read_noise=0.0, dark=0.0))
    rng = np.random.default_rng(4)
    scoops, cal = calibration_sequence(sp, ScoopState(), UP, np.array([0, 0, -1.0]), 100.0, rng)
    assert scoops.aperture_open and not scoops.target_deployed and cal.time == 100.0
    r = sp.measure(scoops, cal, Target({"chalcedony": 1.0}), UP, 200.0, rng)
    np.testing.assert_allclose(r.reflectance, LIB.spectrum("chalcedony"), atol=1e-4)
    with pytest.raises(ScoopFault, match="soil"):
        calibration_sequence(sp, ScoopState().open_clamshell().scoop(1e-6), UP, np.array([0, 0, -1.0]), 0.0, rng)


def test_disc_overlap_fraction_hand_cases() -> None:
    from rocky7.science.spectrometer import disc_overlap_fraction

    assert disc_overlap_fraction(np.zeros(2), 0.02, np.zeros(2), 0.10) == 1.0  # spot inside a big rock
    assert disc_overlap_fraction(np.zeros(2), 0.04, np.zeros(2), 0.02) == pytest.approx(0.25)  # small pebble
    assert disc_overlap_fraction(np.zeros(2), 0.02, np.array([1.0, 0.0]), 0.10) == 0.0
    # equal circles (radius r) a distance r apart: lens area = (2 pi / 3 - sqrt(3) / 2) r^2
    assert disc_overlap_fraction(np.zeros(2), 0.02, np.array([0.01, 0.0]), 0.02) == pytest.approx(
        (2 * math.pi / 3 - math.sqrt(3) / 2) / math.pi)
    # centre on a straight-ish edge of a huge rock: half the spot
    assert disc_overlap_fraction(np.zeros(2), 0.02, np.array([100.0, 0.0]), 200.0) == pytest.approx(0.5, abs=1e-4)
