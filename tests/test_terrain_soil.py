"""The soil API: digging removes a known volume, refuses at rock; deposits conserve volume."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rocky7.world.terrain import NoSoilHere, RockInTheWay, load_terrain

YARD = """
[site]
width = 4.0
length = 4.0
resolution = 0.01
[rocks]
random = false
[[rock]]
x = 2.0
y = 2.0
diameter = 0.40
height = 0.20
material = "basalt"
[[rock]]
x = 3.0
y = 1.0
diameter = 0.20
height = 0.04
burial = 0.8
material = "basalt"
"""


@pytest.fixture()
def yard(tmp_path: Path):  # noqa: ANN201
    p = tmp_path / "yard.toml"
    p.write_text(YARD)
    return load_terrain(p, 0, lander=(0.5, 0.5), start=(0.5, 1.5))


def disc_cells(t, x: float, y: float, r: float) -> np.ndarray:  # noqa: ANN001
    i = np.arange(t.nx)
    j = np.arange(t.ny)
    return np.hypot((i[None, :] + 0.5) * t.resolution - x, (j[:, None] + 0.5) * t.resolution - y) <= r


def test_dig_removes_depth_over_the_disc(yard) -> None:  # noqa: ANN001
    """A 5 cm radius, 3 cm deep dig on level soil: each cell centre within 5 cm drops 3 cm; the volume is
    (number of such cells) x 1 cm^2 x 3 cm, which for a 5 cm disc is close to pi r^2 x depth."""
    t = yard
    before = t.heights.astype(float).copy()
    sel = disc_cells(t, 1.0, 3.0, 0.05)
    vol = t.remove_soil(1.0, 3.0, 0.05, 0.03)
    assert vol == pytest.approx(sel.sum() * 1e-4 * 0.03, rel=1e-12)
    assert vol == pytest.approx(np.pi * 0.05 ** 2 * 0.03, rel=0.03)
    after = t.heights.astype(float)
    np.testing.assert_allclose(after[sel], before[sel] - 0.03, atol=1e-7)
    np.testing.assert_array_equal(after[~sel], before[~sel])
    # the change of the height field's volume is the volume returned
    assert (before - after).sum() * 1e-4 == pytest.approx(vol, rel=1e-5)
    assert float(t.height_at(1.0, 3.0)) == pytest.approx(-0.03, abs=1e-6)


def test_dig_into_an_exposed_rock_refuses_and_changes_nothing(yard) -> None:  # noqa: ANN001
    """A disc that reaches the easternmost cell of the 40 cm rock is refused; nothing changes."""
    t = yard
    jj, ii = np.nonzero(t.rock_id == 0)
    k = int(np.argmax(ii))
    ex, ey = (ii[k] + 0.5) * t.resolution, (jj[k] + 0.5) * t.resolution
    before = t.heights.copy()
    with pytest.raises(RockInTheWay) as err:
        t.remove_soil(ex + 0.03, ey, 0.04, 0.02)  # the rock cell is 3 cm from the centre, inside the 4 cm disc
    assert err.value.rock.id == 0
    np.testing.assert_array_equal(t.heights, before)
    # the same hole moved 2 cm further east misses the rock: allowed, even 10 cm deep (the buried part
    # tapers under the footprint)
    assert t.remove_soil(ex + 0.05 + t.resolution, ey, 0.04, 0.10) > 0


RELIEF = """
[site]
width = 3.0
length = 3.0
resolution = 0.01
[rocks]
k = 0.16
[[soil.relief]]
wavelength = 0.3
rms = 0.03
"""


def test_dig_onto_the_buried_part_of_a_rock_refuses(tmp_path: Path) -> None:
    """With rough soil some soil cells lie over a rock's body (the soil is higher than the rock there).
    Such a cell is found by ray casting the rock mesh (independently of the terrain's own test): a dig
    there shallower than the soil above the rock is allowed, one deeper is refused."""
    p = tmp_path / "rough.toml"
    p.write_text(RELIEF)
    t = load_terrain(p, 2, lander=(0.3, 0.3), start=(0.3, 1.0))
    found = None
    for r in sorted(t.rocks, key=lambda r: -r.diameter)[:40]:
        (x0, y0, _), (x1, y1, _) = r.mesh.bounds
        jj, ii = np.mgrid[int(y0 / 0.01) : int(y1 / 0.01) + 1, int(x0 / 0.01) : int(x1 / 0.01) + 1]
        sel = t.rock_id[jj, ii] == -1
        jj, ii = jj[sel], ii[sel]
        xs, ys = (ii + 0.5) * 0.01, (jj + 0.5) * 0.01
        loc, ray, _ = r.mesh.ray.intersects_location(np.stack([xs, ys, np.full(xs.size, 10.0)], 1),
                                                     np.tile([0, 0, -1.0], (xs.size, 1)), multiple_hits=False)
        cover = t.soil[jj[ray], ii[ray]] - loc[:, 2]  # soil above the rock's top there
        ok = np.flatnonzero(cover > 0.004)
        if ok.size:  # a 4 mm disc at a cell centre digs that one (soil) cell only
            q = ok[0]
            found = (r, xs[ray[q]], ys[ray[q]], float(cover[q]))
        if found:
            break
    assert found is not None, "no soil cell over a rock on this rough yard"
    r, x, y, cover = found
    assert t.remove_soil(x, y, 0.004, cover / 2) > 0  # a scratch above the rock
    with pytest.raises(RockInTheWay) as err:
        t.remove_soil(x, y, 0.004, cover)  # down to and past the rock
    assert err.value.rock.id == r.id


def test_deposit_conserves_volume_and_makes_a_mound(yard) -> None:  # noqa: ANN001
    t = yard
    before = t.heights.astype(float).copy()
    t.deposit_soil(1.0, 1.0, 0.08, 2.0e-4)
    after = t.heights.astype(float)
    assert (after - before).sum() * 1e-4 == pytest.approx(2.0e-4, rel=1e-4)
    centre = float(t.height_at(1.0, 1.0))
    edge = float(t.height_at(1.07, 1.0))
    assert centre > edge > 0  # a mound, highest in the middle
    assert np.all(after[~disc_cells(t, 1.0, 1.0, 0.08)] == before[~disc_cells(t, 1.0, 1.0, 0.08)])


def test_dig_then_dump_returns_the_surface_volume(yard) -> None:  # noqa: ANN001
    t = yard
    before = t.heights.astype(float).sum()
    v = t.remove_soil(3.0, 3.0, 0.04, 0.05)
    t.deposit_soil(1.0, 3.0, 0.1, v)
    assert t.heights.astype(float).sum() == pytest.approx(before, abs=0.05)  # sum of heights [m]: cells x 1e-4 m^3
    assert (t.heights.astype(float).sum() - before) * 1e-4 == pytest.approx(0.0, abs=1e-8)


def test_deposit_beside_a_rock_goes_on_soil_only(yard) -> None:  # noqa: ANN001
    t = yard
    rock_cells = t.rock_id == 0
    before = t.heights.copy()
    t.deposit_soil(2.0, 2.0, 0.3, 1e-3)
    np.testing.assert_array_equal(t.heights[rock_cells], before[rock_cells])
    assert (t.heights.astype(float) - before.astype(float)).sum() * 1e-4 == pytest.approx(1e-3, rel=1e-4)
    with pytest.raises(NoSoilHere):
        t.deposit_soil(2.0, 2.0, 0.05, 1e-4)  # all rock under a 5 cm disc at the 40 cm rock's centre


def test_bad_arguments(yard) -> None:  # noqa: ANN001
    with pytest.raises(ValueError):
        yard.remove_soil(1.0, 1.0, 0.0, 0.01)
    with pytest.raises(ValueError):
        yard.remove_soil(1.0, 1.0, 0.05, -0.01)
    with pytest.raises(ValueError):
        yard.deposit_soil(1.0, 1.0, 0.05, -1.0)
    assert yard.remove_soil(50.0, 50.0, 0.05, 0.01) == 0.0  # outside the site: nothing to dig


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_OPS = st.lists(st.tuples(st.sampled_from(["dig", "dump"]), st.floats(0.2, 3.8), st.floats(0.2, 3.8),
                          st.floats(0.005, 0.2), st.floats(0.001, 0.1)), min_size=1, max_size=12)


@settings(max_examples=25, deadline=None)
@given(ops=_OPS)
def test_soil_volume_bookkeeping_property(ops: list) -> None:
    """Any sequence of digs and dumps: the height field's volume changes by exactly (dumped - dug), refused
    digs change nothing, and rock cells never change."""
    t = _yard_once()
    h0 = t.heights.astype(float).copy()
    rock = t.rock_id >= 0
    net = 0.0
    for op, x, y, radius, amount in ops:
        if op == "dig":
            try:
                net -= t.remove_soil(x, y, radius, amount)
            except RockInTheWay:
                pass
        else:
            vol = amount * 1e-2  # up to 1 litre
            try:
                t.deposit_soil(x, y, radius, vol)
                net += vol
            except NoSoilHere:
                pass
    h1 = t.heights.astype(float)
    assert (h1 - h0).sum() * t.resolution ** 2 == pytest.approx(net, abs=1e-7 + 1e-4 * abs(net))
    np.testing.assert_array_equal(h1[rock], h0[rock])


_YARD_FILE: list[Path] = []


def _yard_once():  # noqa: ANN202
    """A fresh 2 cm copy of YARD for each example (one file, written once)."""
    import tempfile

    if not _YARD_FILE:
        d = Path(tempfile.mkdtemp(prefix="rocky7-soil-"))
        (d / "yard.toml").write_text(YARD.replace("resolution = 0.01", "resolution = 0.02"))
        _YARD_FILE.append(d / "yard.toml")
    return load_terrain(_YARD_FILE[0], 0, lander=(0.5, 0.5), start=(0.5, 1.5))
