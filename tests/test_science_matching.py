"""Spectral matching: identity, dust-aware fits, accuracy at the modelled noise, confusion, confidence."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from rocky7.science.library import load_library
from rocky7.science.matching import METHODS, Matcher, accuracy_by_material, confusion_table
from rocky7.science.spectrometer import Spectrometer, SpectrometerConfig

LIB = load_library()
N_PER_MATERIAL = 300


def _trial(snr: float, dust: float, seed: int, method: str = "sam+dust", n: int = N_PER_MATERIAL):
    """Noisy readings of every material through the spectrometer model; returns (true, identified)."""
    rng = np.random.default_rng(seed)
    sp = Spectrometer(LIB, SpectrometerConfig(snr=snr))
    m = Matcher(LIB, method)
    true, got = [], []
    for name in LIB.names:
        truth = (1 - dust) * LIB.spectrum(name) + dust * LIB.spectrum("soil")
        idx = m.identify(sp.simulate_readings(truth, n, rng))
        true += [name] * n
        got += [m.names[i] for i in idx]
    return true, got


@pytest.mark.parametrize("method", METHODS)
def test_every_library_spectrum_matches_itself_at_any_scale(method: str) -> None:
    m = Matcher(LIB, method)
    for name in LIB.names:
        for scale in (1.0, 0.4):
            r = m.match(scale * LIB.spectrum(name))
            assert r.name == name and r.score == pytest.approx(0.0, abs=1e-6)
            assert r.ranked[0][0] == name and len(r.ranked) == len(LIB.names)
            assert r.margin > 0


def test_dust_aware_match_finds_the_rock_under_the_dust_and_estimates_the_fraction() -> None:
    m = Matcher(LIB, "sam+dust")
    for name in LIB.names:
        if name == "soil":
            continue
        r = m.match(0.8 * (0.6 * LIB.spectrum(name) + 0.4 * LIB.spectrum("soil")))
        assert r.name == name and r.dust_fraction == pytest.approx(0.4, abs=1e-6)


def test_plain_spectral_angle_is_fooled_by_dust() -> None:
    true, got = _trial(snr=1e6, dust=0.4, seed=0, method="sam", n=5)
    assert np.mean(np.array(true) == np.array(got)) < 0.9  # the reason for the dust-aware default


def test_accuracy_per_material_at_the_default_noise_meets_the_bound() -> None:
    """Default instrument (SNR 250 at the white peak, one scan), clean and 30 % dust-coated targets.
    Bound: >= 97 % for every material.  The closest pair is calcite / chrysotile (0.55 deg apart), then
    calcite / dolomite (1.6 deg); antigorite and chrysotile are NOT near-identical in this range
    (antigorite is dark, 0.16; chrysotile bright, 0.89; 6.5 deg apart)."""
    for dust, seed in ((0.0, 11), (0.3, 12)):
        true, got = _trial(SpectrometerConfig().snr, dust, seed)
        table = confusion_table(true, got, LIB.names)
        assert isinstance(table, pd.DataFrame) and table.shape == (10, 10)
        assert (table.sum(axis=1) == N_PER_MATERIAL).all()
        acc = accuracy_by_material(table)
        assert (acc >= 0.97).all(), acc[acc < 0.97]


def test_accuracy_falls_as_noise_rises() -> None:
    accs = []
    for snr, seed in ((250.0, 1), (50.0, 2), (15.0, 3)):
        true, got = _trial(snr, 0.0, seed, n=150)
        accs.append(float(np.mean(np.array(true) == np.array(got))))
    assert accs[0] > accs[1] > accs[2]
    assert accs[0] >= 0.97 and accs[2] < 0.7


def test_confidence_is_calibrated_against_accuracy() -> None:
    """Mean confidence of the chosen material ~ the fraction identified correctly (within 0.08)."""
    rng = np.random.default_rng(5)
    m = Matcher(LIB)
    for snr in (50.0, 25.0):
        sp = Spectrometer(LIB, SpectrometerConfig(snr=snr))
        hits, conf = [], []
        for i, name in enumerate(LIB.names):
            sc, _ = m.scores(sp.simulate_readings(LIB.spectrum(name), 200, rng))
            best = sc.argmin(axis=1)
            hits.append(best == i)
            conf.append(m.confidences(sc)[np.arange(best.size), best])
        assert abs(np.mean(np.concatenate(conf)) - np.mean(np.concatenate(hits))) < 0.08


def test_a_spectrum_unlike_any_material_gets_low_confidence() -> None:
    wl = LIB.wavelengths
    odd = 0.3 + 0.2 * np.sin(wl / 25.0)  # a wiggle no mineral has
    r = Matcher(LIB).match(odd)
    assert r.confidence < 0.9 and r.score > math.radians(5)


def test_confusion_table_counts_by_hand() -> None:
    t = confusion_table(["calcite", "calcite", "soil"], ["calcite", "chrysotile", "soil"], LIB.names)
    assert t.loc["calcite", "calcite"] == 1 and t.loc["calcite", "chrysotile"] == 1 and t.loc["soil", "soil"] == 1
    assert t.to_numpy().sum() == 3
    acc = accuracy_by_material(t)
    assert acc["calcite"] == 0.5 and acc["soil"] == 1.0 and np.isnan(acc["basalt"])


def test_unknown_method_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown matching method"):
        Matcher(LIB, "neural")
