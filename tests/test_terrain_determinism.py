"""Determinism: the same name and seed give byte-identical terrains, in this process and in another."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from rocky7.world.terrain import load_terrain

RES = 0.05  # [m] a coarse grid keeps these fast; determinism does not depend on it


def digest(t) -> str:  # noqa: ANN001
    h = hashlib.sha256()
    for a in (t.heights, t.rock_id, t.albedo):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("name", ["mars_nominal", "vl2"])
def test_same_seed_gives_byte_identical_fields(name: str) -> None:
    a = load_terrain(name, 7, resolution=RES)
    b = load_terrain(name, 7, resolution=RES)
    assert a.heights.tobytes() == b.heights.tobytes()
    assert a.rock_id.tobytes() == b.rock_id.tobytes()
    assert a.albedo.tobytes() == b.albedo.tobytes()
    assert [(r.x, r.y, r.diameter, r.height, r.material) for r in a.rocks] == \
        [(r.x, r.y, r.diameter, r.height, r.material) for r in b.rocks]
    assert a.rocks[0].mesh.vertices.tobytes() == b.rocks[0].mesh.vertices.tobytes()


def test_different_seeds_differ() -> None:
    a = load_terrain("vl1", 1, resolution=RES)
    b = load_terrain("vl1", 2, resolution=RES)
    assert a.heights.tobytes() != b.heights.tobytes()
    assert len(a.rocks) != len(b.rocks) or any(ra.x != rb.x for ra, rb in zip(a.rocks, b.rocks))
    # the flat terrain's soil texture differs too
    assert load_terrain("flat", 1, resolution=RES).albedo.tobytes() != \
        load_terrain("flat", 2, resolution=RES).albedo.tobytes()


@pytest.mark.slow
def test_byte_identical_in_a_fresh_process() -> None:
    """A new interpreter (fresh imports, other hash seed) reproduces the digest."""
    here = digest(load_terrain("vl1", 3, resolution=RES))
    code = ("import hashlib, numpy as np; from rocky7.world.terrain import load_terrain; "
            f"t = load_terrain('vl1', 3, resolution={RES}); h = hashlib.sha256(); "
            "[h.update(np.ascontiguousarray(a).tobytes()) for a in (t.heights, t.rock_id, t.albedo)]; "
            "print(h.hexdigest())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONHASHSEED": "123", "PATH": ""}).stdout.strip()
    assert out == here


def test_rocks_do_not_depend_on_the_resolution() -> None:
    """Rock sizes, places and shapes are drawn before anything that depends on the grid, and the soil
    relief is one surface sampled at the cell centres: at 10 cm and 10/3 cm, cell i of the first and cell
    3 i + 1 of the second share a centre ((i + 0.5) 0.1 = (3 i + 1.5) 0.1 / 3)."""
    a = load_terrain("mars_nominal", 5, resolution=0.1)
    b = load_terrain("mars_nominal", 5, resolution=0.1 / 3)
    assert [(r.x, r.y, r.diameter, r.height) for r in a.rocks] == [(r.x, r.y, r.diameter, r.height) for r in b.rocks]
    i = np.arange(a.nx)
    j = np.arange(a.ny)
    sa = a.soil.astype(float)
    sb = b.soil.astype(float)[np.ix_(3 * j + 1, 3 * i + 1)]
    # equal up to the rms normalisation, estimated from each grid's own samples (well under 1 mm here)
    assert np.abs(sa - sb).max() < 1e-3
    assert np.abs(sa).max() > 0.02
