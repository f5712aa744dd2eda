"""The stereo stages' reused memory (rocky7/rover/vision/buffers.py): a result someone keeps never
changes; one nobody keeps is reused; each thread has its own."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from rocky7.rover.vision.bandpass import bandpass
from rocky7.rover.vision.buffers import recycled, scratch
from rocky7.rover.vision.match import match


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


def test_a_kept_array_or_view_is_never_handed_out_again():
    a = recycled("test.keep", (5, 7), np.float32)
    a[:] = 1.0
    b = recycled("test.keep", (5, 7), np.float32)  # a is alive: a fresh one
    assert not np.shares_memory(a, b)
    view = a[2:, 1:]  # only a view of a survives: still not free
    addr = _address(a)
    del a
    c = recycled("test.keep", (5, 7), np.float32)
    assert not np.shares_memory(view, c) and (view == 1.0).all()
    del view, b, c
    d = recycled("test.keep", (5, 7), np.float32)  # nothing refers to the first any more: reused
    assert _address(d) == addr
    # another shape or dtype under the same tag is another array
    assert recycled("test.keep", (5, 8), np.float32).shape == (5, 8)
    assert recycled("test.keep", (5, 7), np.int16).dtype == np.int16


def test_scratch_is_one_array_per_tag_shape_and_thread():
    s = scratch("test.s", (4, 4), np.float32)
    assert scratch("test.s", (4, 4), np.float32) is s
    assert scratch("test.s", (4, 5), np.float32).shape == (4, 5)
    with ThreadPoolExecutor(1) as ex:
        other = ex.submit(scratch, "test.s", (4, 5), np.float32).result()
    assert not np.shares_memory(other, scratch("test.s", (4, 5), np.float32))


def test_match_results_kept_by_the_caller_do_not_change():
    rng = np.random.default_rng(0)
    L = rng.integers(0, 256, (30, 50)).astype(np.uint8)
    first = match(L, np.roll(L, -3, axis=1), 8, 5)
    want = {f: getattr(first, f).copy() for f in ("disparity", "best", "second", "cost_minus", "cost_plus",
                                                  "disparity_right", "vertex")}
    assert (first.disparity[5:-5, 20:-5] == 3).all()
    later = [match(L, np.roll(L, -k, axis=1), 8, 5) for k in (1, 2, 5, 6, 7, 1)]  # more than buffers.KEEP
    for f, v in want.items():
        np.testing.assert_array_equal(getattr(first, f), v)
    assert (later[2].disparity[5:-5, 20:-5] == 5).all() and (later[-1].disparity[5:-5, 20:-5] == 1).all()
    # a left-right mask kept by the caller is not overwritten by the next one
    from rocky7.rover.vision.confidence import left_right_check

    ok = left_right_check(first.disparity, first.disparity_right, 1)
    ok0 = ok.copy()
    other = left_right_check(later[0].disparity, later[2].disparity_right, 0)
    assert not np.shares_memory(ok, other) and (ok == ok0).all() and ok.mean() > 0.5 and other.mean() < 0.5
    # a band-passed image kept by the caller is not overwritten by the next one
    a = bandpass(L, 0.0, 2.0)
    a0 = a.copy()
    b = bandpass(np.roll(L, 9, axis=0), 0.0, 2.0)
    assert not np.shares_memory(a, b)
    np.testing.assert_array_equal(a, a0)


def test_a_match_nobody_keeps_is_reused():
    L = np.random.default_rng(1).integers(0, 256, (20, 40)).astype(np.uint8)
    addr = _address(match(L, L, 8, 5).best)  # the result is dropped at once
    assert _address(match(L, L, 8, 5).best) == addr
