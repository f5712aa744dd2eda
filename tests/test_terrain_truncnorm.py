"""The rock height/diameter ratios: rocky7.world.rocks.truncated_normal is scipy.stats.truncnorm, bit for bit.

(It exists so that terrain generation, and so every `rocky7 run`, does not import scipy.stats.)"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import truncnorm

from rocky7.world.rocks import truncated_normal

ROOT = Path(__file__).resolve().parents[1]


def _scipy(seed, mean, sd, lo, hi, n):
    return truncnorm.rvs((lo - mean) / sd, (hi - mean) / sd, loc=mean, scale=sd, size=n,
                         random_state=np.random.default_rng(seed))


RANDOM_ROCK_FILES = [p for p in sorted((ROOT / "terrains").glob("*.toml"))
                     if "height_ratio_sd" in tomllib.loads(p.read_text()).get("rocks", {})]


def test_the_rocky_terrains_are_covered():
    assert {p.stem for p in RANDOM_ROCK_FILES} >= {"mars_nominal", "vl1", "vl2"}


@pytest.mark.parametrize("path", RANDOM_ROCK_FILES, ids=lambda p: p.stem)
def test_identical_to_scipy_for_every_terrain_file(path):
    r = tomllib.loads(path.read_text())["rocks"]
    args = (r["height_ratio_mean"], r["height_ratio_sd"], r["height_ratio_min"], r["height_ratio_max"], 5000)
    rng = np.random.default_rng(3)
    ours = truncated_normal(rng, *args)
    theirs = _scipy(3, *args)
    assert ours.tobytes() == theirs.tobytes()
    # and the generator has moved on exactly as far: the next draw is the same
    assert rng.uniform() == np.random.default_rng(3).uniform(size=5001)[-1]


@settings(max_examples=100, deadline=None)
@given(st.floats(-2, 2), st.floats(0.01, 2), st.floats(-3, 3), st.floats(0.05, 4), st.integers(0, 2**32 - 1))
def test_identical_to_scipy_for_any_interval(mean, sd, lo_z, width_z, seed):
    lo = mean + lo_z * sd
    hi = lo + width_z * sd
    ours = truncated_normal(np.random.default_rng(seed), mean, sd, lo, hi, 64)
    np.testing.assert_array_equal(ours, _scipy(seed, mean, sd, lo, hi, 64))
    assert np.all((ours >= lo - 1e-12) & (ours <= hi + 1e-12))
