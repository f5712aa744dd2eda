"""Generated rock populations match the Golombek & Rapp model (over several seeds).

The model's predictions here are computed independently of the code: the
number density n(D) = k q e^{-qD} / (pi D^2 / 4) integrated numerically
(scipy.integrate.quad), times the site area outside the keep-clear discs
(computed analytically for the two default discs, which overlap).
The rocks do not depend on the grid resolution (tested in
test_terrain_determinism.py), so a coarse 10 cm grid keeps these tests fast.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from rocky7.world.terrain import load_terrain

SEEDS = range(5)
RES = 0.10  # [m] coarse grid: the rock population does not depend on it
pytestmark = pytest.mark.slow  # the 15 yards of the shared fixture take ~10 s together
BINS = [(0.04, 0.075), (0.075, 0.15), (0.15, 0.30), (0.30, 0.60)]


def q_of(k: float) -> float:
    return 1.79 + 0.152 / k


def n_between(a: float, b: float, k: float) -> float:
    q = q_of(k)
    return integrate.quad(lambda d: k * q * math.exp(-q * d) / (math.pi * d * d / 4), a, b, limit=200)[0]


def lens_union_area(r1: float, r2: float, dist: float) -> float:
    """Area of the union of two discs (closed form of the lens)."""
    if dist >= r1 + r2:
        return math.pi * (r1 * r1 + r2 * r2)
    a1 = r1 * r1 * math.acos((dist * dist + r1 * r1 - r2 * r2) / (2 * dist * r1))
    a2 = r2 * r2 * math.acos((dist * dist + r2 * r2 - r1 * r1) / (2 * dist * r2))
    a3 = 0.5 * math.sqrt((-dist + r1 + r2) * (dist + r1 - r2) * (dist - r1 + r2) * (dist + r1 + r2))
    lens = a1 + a2 - a3
    return math.pi * (r1 * r1 + r2 * r2) - lens


# default lander (7.5, 1.5) r = 0.75 m and start (7.5, 2.5) r = 0.5 m: 1 m apart
FREE_AREA = 15.0 * 25.0 - lens_union_area(0.75, 0.5, 1.0)


@pytest.fixture(scope="module")
def yards() -> dict[str, list]:
    return {name: [load_terrain(name, s, resolution=RES) for s in SEEDS] for name in ("mars_nominal", "vl1", "vl2")}


def test_free_area_is_the_site_minus_the_keep_clear_discs(yards: dict[str, list]) -> None:
    for t in yards["vl1"]:
        assert t.free_area() == pytest.approx(FREE_AREA, abs=0.01)


@pytest.mark.parametrize("name", ["mars_nominal", "vl1", "vl2"])
def test_counts_per_size_bin_within_poisson_intervals(name: str, yards: dict[str, list]) -> None:
    """Counts per bin, pooled over 5 seeds, lie in the model's two-sided 99.9 % Poisson interval.

    Why Poisson: the total is drawn Poisson and diameters are independent, so
    the count in each bin is Poisson with mean (model density in the bin) x
    (free area) x (seeds) exactly (Poisson thinning), provided every drawn rock
    found a place (asserted).  99.9 % per bin keeps the chance that a correct
    generator fails any of the 15 bin tests near 1.5 % (and the seeds are
    fixed, so the outcome never changes); a 5 % error in a bin's mean is
    already several standard deviations for the three smaller bins.
    """
    ts = yards[name]
    k = ts[0].settings.k
    assert all(t.stats["unplaced_random_rocks"] == 0 for t in ts)
    d = np.concatenate([t.rock_diameter for t in ts])
    for lo, hi in BINS + ([(0.60, ts[0].settings.d_max)] if ts[0].settings.d_max > 0.6 else []):
        mu = n_between(lo, hi, k) * FREE_AREA * len(ts)
        got = int(((d >= lo) & (d < hi)).sum())
        lo95, hi95 = stats.poisson.interval(0.999, mu)
        assert lo95 <= got <= hi95, f"{name} {lo}-{hi} m: {got} rocks, model {mu:.1f} ({lo95:.0f}-{hi95:.0f})"


@pytest.mark.parametrize("name", ["mars_nominal", "vl1", "vl2"])
def test_diameters_pass_a_ks_test_against_the_model(name: str, yards: dict[str, list]) -> None:
    """KS test of all pooled diameters against the truncated model CDF; p > 0.001 (fixed seeds)."""
    ts = yards[name]
    st = ts[0].settings
    d = np.concatenate([t.rock_diameter for t in ts])
    grid = np.geomspace(st.d_min, st.d_max, 300)
    total = n_between(st.d_min, st.d_max, st.k)
    cdf_grid = np.array([n_between(st.d_min, g, st.k) / total if g > st.d_min else 0.0 for g in grid])
    res = stats.kstest(d, lambda x: np.interp(np.log(x), np.log(grid), cdf_grid))
    assert res.pvalue > 0.001, res


@pytest.mark.parametrize("name", ["mars_nominal", "vl1", "vl2"])
@pytest.mark.parametrize("dthr", [0.04, 0.075, 0.15, 0.30])
def test_cumulative_fractional_area_matches_the_model(name: str, dthr: float, yards: dict[str, list]) -> None:
    """Generated cover of rocks >= D (each pi D^2 / 4) against F_k(D) - F_k(d_max), within 4 sigma.

    sigma is the standard deviation of the compound-Poisson area sum over the
    pooled seeds: Var = area x seeds x integral of (pi D^2 / 4)^2 n(D) dD,
    computed by quadrature.  4 sigma: a correct generator fails with
    probability 6e-5 per case; an error of 10 % in k is ~5 sigma at D = 4 cm
    for every type.
    """
    ts = yards[name]
    st = ts[0].settings
    k, q = st.k, q_of(st.k)
    d = np.concatenate([t.rock_diameter for t in ts])
    area = FREE_AREA * len(ts)
    got = float(np.sum(np.pi * d[d >= dthr] ** 2 / 4)) / area
    model = k * (math.exp(-q * dthr) - math.exp(-q * st.d_max))
    var = integrate.quad(lambda x: (math.pi * x * x / 4) ** 2 * k * q * math.exp(-q * x) / (math.pi * x * x / 4),
                         dthr, st.d_max)[0] * area
    sigma = math.sqrt(var) / area
    assert abs(got - model) <= 4 * sigma, f"{name} D>={dthr}: {got:.4f} vs {model:.4f} (sigma {sigma:.4f})"


def test_vl2_rockier_than_vl1_rockier_than_nominal(yards: dict[str, list]) -> None:
    """Per seed: rock cover, count of rocks >= 15 cm, and rock cells of the raster all increase
    nominal < VL1 < VL2."""
    for s in range(len(SEEDS)):
        nom, v1, v2 = (yards[n][s] for n in ("mars_nominal", "vl1", "vl2"))

        def cover(t) -> float:  # noqa: ANN001
            return float(np.sum(np.pi * t.rock_diameter ** 2 / 4)) / (t.width * t.length)

        assert cover(nom) < cover(v1) < cover(v2)
        assert (nom.rock_diameter >= 0.15).sum() < (v1.rock_diameter >= 0.15).sum() < (v2.rock_diameter >= 0.15).sum()
        assert (nom.rock_id >= 0).mean() < (v1.rock_id >= 0).mean() < (v2.rock_id >= 0).mean()


def test_rocks_do_not_overlap_and_keep_clear_zones_are_free(yards: dict[str, list]) -> None:
    """Brute-force pairwise check of the rock discs (independent of the KD-tree placement)."""
    for t in yards["vl2"][:2]:
        x, y, r = t.rock_x, t.rock_y, t.rock_diameter / 2
        for i0 in range(0, x.size, 500):
            dx = x[i0 : i0 + 500, None] - x[None]
            dy = y[i0 : i0 + 500, None] - y[None]
            gap = np.hypot(dx, dy) - r[i0 : i0 + 500, None] - r[None]
            idx = np.arange(i0, min(i0 + 500, x.size))
            gap[np.arange(idx.size), idx] = np.inf
            assert gap.min() >= t.settings.min_gap - 1e-9
        for (cx, cy), cr in ((t.lander, t.lander_radius), (t.start, t.start_radius)):
            assert (np.hypot(x - cx, y - cy) - r).min() >= cr - 1e-9
        assert (x - r).min() >= 0 and (x + r).max() <= t.width and (y - r).min() >= 0 and (y + r).max() <= t.length


def test_keep_clear_zones_follow_the_lander_and_start() -> None:
    t = load_terrain("vl2", 3, resolution=RES, lander=(3.0, 20.0), start=(4.5, 20.0))
    r = t.rock_diameter / 2
    assert (np.hypot(t.rock_x - 3.0, t.rock_y - 20.0) - r).min() >= t.lander_radius
    assert (np.hypot(t.rock_x - 4.5, t.rock_y - 20.0) - r).min() >= t.start_radius
    # the default lander spot now may hold rocks: the zone moved
    assert t.lander == (3.0, 20.0) and t.start == (4.5, 20.0)


def test_height_ratio_distribution() -> None:
    """Heights / diameters: mean within 0.02 of the file's 0.5 (n ~ 8000: standard error ~0.001) and all
    within the file's bounds [0.2, 0.9]."""
    t = load_terrain("vl2", 0, resolution=RES)
    ratio = t.rock_height / t.rock_diameter
    assert abs(ratio.mean() - 0.5) < 0.02
    assert ratio.min() >= 0.2 - 1e-12 and ratio.max() <= 0.9 + 1e-12


def test_materials_follow_the_weights() -> None:
    """Mars nominal: basalt weight 0.85; with n ~ 1700 rocks the binomial sd is 0.009: within 0.04."""
    t = load_terrain("mars_nominal", 0, resolution=RES)
    mats = [r.material for r in t.rocks]
    assert abs(mats.count("basalt") / len(mats) - 0.85) < 0.04
    assert set(mats) <= {"basalt", "calcite", "dolomite", "siderite", "chalcedony", "chlorite", "antigorite",
                         "chrysotile", "illite"}
