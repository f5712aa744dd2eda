"""The motion check's cell-key sets (rocky7/rover/motion_check.py): its sort-based ``_sorted_unique`` and binary-search
``_member`` give exactly NumPy's ``np.unique`` / ``np.union1d`` and ``np.isin``, which they replace for speed."""

from __future__ import annotations

import numpy as np
from hypothesis import given, strategies as st

from rocky7.rover.motion_check import _J0, _keys, _member, _merged, _sorted_unique
from rocky7.hardware.vehicle import Pose

KEYS = st.lists(st.integers(-(1 << 62), 1 << 62), max_size=60).map(lambda v: np.array(v, np.int64))
SMALL = st.lists(st.integers(-5, 5), max_size=60).map(lambda v: np.array(v, np.int64))  # many repeats


@given(st.one_of(KEYS, SMALL))
def test_sorted_unique_is_numpys_unique(a):
    got, want = _sorted_unique(a), np.unique(a)
    assert got.dtype == want.dtype and np.array_equal(got, want)


@given(st.one_of(KEYS, SMALL), st.one_of(KEYS, SMALL))
def test_member_is_numpys_isin_on_a_sorted_set(keys, cells):
    s = np.unique(cells)
    assert np.array_equal(_member(keys, s), np.isin(keys, s))


def test_merged_is_union1d_of_the_cells_within_the_radius():
    """Hand-made: cells (i, j) keyed as _keys does; the pose at cell (10, 10)'s centre, radius 3 cells' pitch."""
    from rocky7.rover.motion_check import SEEN_CELL

    def key(i, j):
        return (np.int64(i) << 32) + np.int64(j + _J0)

    old = np.array(sorted([key(10, 10), key(12, 10), key(20, 10)]), np.int64)  # the last 10 cells away
    new = np.array(sorted([key(10, 10), key(11, 11)]), np.int64)
    pose = Pose(10.5 * SEEN_CELL, 10.5 * SEEN_CELL, 0.0)
    got = _merged(old, new, pose, 3 * SEEN_CELL)
    assert np.array_equal(got, np.array(sorted([key(10, 10), key(11, 11), key(12, 10)]), np.int64))
    # _keys of points: the cells holding them, sorted, once each
    pts = (np.array([10.2, 10.7, 12.5, 10.4]) * SEEN_CELL, np.array([10.3, 10.9, 10.5, 10.1]) * SEEN_CELL)
    assert np.array_equal(_keys(*pts), np.array(sorted([key(10, 10), key(12, 10)]), np.int64))
