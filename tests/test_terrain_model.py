"""The Golombek & Rapp (1997) rock population model, against independently computed values.

N(>=D) is checked against direct numerical integration of the number density
n(D) = -F'(D) / (pi D^2 / 4) (scipy.integrate.quad), not against the E1
closed form the code uses; q(k) against hand-worked numbers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from rocky7.world.rocks import RockModel


def n_density(d: float, k: float) -> float:
    """Rocks per m^2 per m of diameter: the fractional-area density k q e^{-qD} over the area pi D^2/4."""
    q = 1.79 + 0.152 / k
    return k * q * math.exp(-q * d) / (math.pi * d * d / 4.0)


def n_cumulative_quad(d: float, k: float) -> float:
    val, _err = integrate.quad(n_density, d, np.inf, args=(k,), limit=200)
    return val


@pytest.mark.parametrize("k, q", [(0.05, 1.79 + 3.04), (0.07, 1.79 + 0.152 / 0.07), (0.16, 1.79 + 0.95)])
def test_q_of_k_hand_worked(k: float, q: float) -> None:
    # 0.152 / 0.05 = 3.04, 0.152 / 0.16 = 0.95 (by hand)
    assert RockModel(k, 0.04, 0.6).q == pytest.approx(q, rel=1e-12)


@pytest.mark.parametrize("k", [0.05, 0.07, 0.16])
@pytest.mark.parametrize("d", [0.02, 0.04, 0.075, 0.15, 0.3, 0.6, 1.0])
def test_cumulative_number_matches_integrated_density(k: float, d: float) -> None:
    assert float(RockModel(k, 0.04, 0.6).cumulative_number(d)) == pytest.approx(n_cumulative_quad(d, k), rel=1e-7)


def test_cumulative_area_is_the_model() -> None:
    m = RockModel(0.16, 0.04, 1.0)
    # F(0) = k; F(1 m) = 0.16 * exp(-2.74) by hand
    assert float(m.cumulative_area(0.0)) == pytest.approx(0.16)
    assert float(m.cumulative_area(1.0)) == pytest.approx(0.16 * math.exp(-2.74), rel=1e-12)


def test_sampled_diameters_follow_the_truncated_model() -> None:
    """KS test of 20,000 inverse-transform samples against the CDF from numerical integration.

    Tolerance: p > 0.001 (a correct sampler fails 1 time in 1000; the draw is
    seeded, so the outcome is fixed) and the maximum CDF gap D_n below
    1.95 / sqrt(n), the 0.001 critical value.
    """
    k, dmin, dmax = 0.07, 0.04, 0.6
    m = RockModel(k, dmin, dmax)
    d = m.sample_diameters(np.random.default_rng(12345), 20_000)
    assert d.min() >= dmin and d.max() <= dmax
    n_lo, n_hi = n_cumulative_quad(dmin, k), n_cumulative_quad(dmax, k)
    grid = np.geomspace(dmin, dmax, 400)
    cdf_grid = np.array([(n_lo - n_cumulative_quad(g, k)) / (n_lo - n_hi) for g in grid])

    def cdf(x: np.ndarray) -> np.ndarray:
        return np.interp(np.log(x), np.log(grid), cdf_grid)

    res = stats.kstest(d, cdf)
    assert res.pvalue > 0.001
    assert res.statistic < 1.95 / math.sqrt(d.size)


def test_expected_count_per_bin_hand_check() -> None:
    """Mars nominal, 4-7.5 cm: N(0.04) - N(0.075) per m^2 from the integral, times 375 m^2."""
    m = RockModel(0.05, 0.04, 0.6)
    expect = (n_cumulative_quad(0.04, 0.05) - n_cumulative_quad(0.075, 0.05)) * 375.0
    assert float(m.number_between(0.04, 0.075)) * 375.0 == pytest.approx(expect, rel=1e-7)
    assert m.density * 375.0 == pytest.approx((n_cumulative_quad(0.04, 0.05) - n_cumulative_quad(0.6, 0.05)) * 375)
