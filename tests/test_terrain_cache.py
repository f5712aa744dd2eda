"""The disk cache of generated terrains (rocky7/world/terrain_cache.py): a terrain read back is the
generated one byte for byte; any change of its inputs is another entry; a damaged entry is
generated again; the folder keeps to its size limit; the cache can be turned off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rocky7.world import terrain_cache
from rocky7.world.terrain import load_terrain

SITE = (4.0, 5.0)  # a small site keeps the tests quick; the code path is the MarsYard's


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("ROCKY7_TERRAIN_CACHE", "on")
    monkeypatch.setenv("ROCKY7_CACHE_DIR", str(tmp_path))
    return tmp_path / "terrains"


def _entries(d: Path) -> list[Path]:
    return sorted(d.glob("*.npz")) if d.exists() else []


def _same(a, b) -> None:  # noqa: ANN001
    for name in ("_heights", "_soil", "_rock_id", "_albedo"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), name
    assert len(a.rocks) == len(b.rocks) > 0
    for r, s in zip(a.rocks, b.rocks):
        assert (r.id, r.x, r.y, r.diameter, r.height, r.material, r.explicit) == \
               (s.id, s.x, s.y, s.diameter, s.height, s.material, s.explicit)
        assert r.vertices.tobytes() == s.vertices.tobytes() and r.faces.tobytes() == s.faces.tobytes()
    for h, g in zip(a._hulls, b._hulls):
        assert h.planes.tobytes() == g.planes.tobytes()
    assert (a.name, a.seed, a.width, a.length, a.resolution, a.lander, a.start, a.stats) == \
           (b.name, b.seed, b.width, b.length, b.resolution, b.lander, b.start, b.stats)


def test_a_cached_terrain_is_the_generated_one(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    first = load_terrain("vl2", seed=3, site=SITE)  # generated and stored
    assert len(_entries(cache)) == 1
    again = load_terrain("vl2", seed=3, site=SITE)  # read back
    monkeypatch.setenv("ROCKY7_TERRAIN_CACHE", "off")
    fresh = load_terrain("vl2", seed=3, site=SITE)
    _same(first, fresh)
    _same(again, fresh)
    # the soil API works on what was read back (its arrays are its own, writable): dig where no rock is near
    gx, gy = np.meshgrid(np.arange(0.5, 3.6, 0.1), np.arange(0.5, 4.6, 0.1))
    gap = np.min(np.hypot(again.rock_x[None] - gx.reshape(-1, 1), again.rock_y[None] - gy.reshape(-1, 1))
                 - again.rock_diameter[None] / 2, axis=1)
    assert gap.max() > 0.3
    x, y = float(gx.reshape(-1)[gap.argmax()]), float(gy.reshape(-1)[gap.argmax()])  # clear of rocks by 30 cm

    def h(t) -> float:  # noqa: ANN001
        return float(np.asarray(t.height_at(x, y)).reshape(-1)[0])

    before = h(again)
    again.remove_soil(x, y, 0.05, 0.02)
    assert h(again) == pytest.approx(before - 0.02, abs=1e-6)
    assert h(fresh) == before  # the terrains share no arrays


def test_each_input_is_part_of_the_key(cache: Path) -> None:
    load_terrain("vl2", seed=3, site=SITE)
    load_terrain("vl2", seed=4, site=SITE)
    load_terrain("vl1", seed=3, site=SITE)
    load_terrain("vl2", seed=3, site=SITE, lander=(1.0, 1.0))
    load_terrain("vl2", seed=3, site=(4.0, 5.5))
    load_terrain("vl2", seed=3, site=SITE, resolution=0.025)
    assert len(_entries(cache)) == 6
    load_terrain("vl2", seed=4, site=SITE)
    assert len(_entries(cache)) == 6


def test_a_damaged_entry_is_generated_again(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    load_terrain("vl1", seed=2, site=SITE)
    (entry,) = _entries(cache)
    entry.write_bytes(b"not a terrain")
    t = load_terrain("vl1", seed=2, site=SITE)
    monkeypatch.setenv("ROCKY7_TERRAIN_CACHE", "off")
    _same(t, load_terrain("vl1", seed=2, site=SITE))
    assert entry.stat().st_size > 1000  # written again


def test_the_folder_keeps_to_its_limit_dropping_the_least_recently_used(cache: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    load_terrain("vl1", seed=0, site=SITE)
    (one,) = _entries(cache)
    size_mb = one.stat().st_size / 1e6
    monkeypatch.setenv("ROCKY7_TERRAIN_CACHE_MB", str(2.5 * size_mb))  # room for two entries
    import os
    import time

    os.utime(one, (time.time() - 100, time.time() - 100))
    load_terrain("vl1", seed=1, site=SITE)
    (two,) = set(_entries(cache)) - {one}
    # written before seed 0's read, by more than the file system's clock step (a few ms: a read can be
    # that quick, and equal times would leave the order to chance)
    os.utime(two, (time.time() - 50, time.time() - 50))
    load_terrain("vl1", seed=0, site=SITE)  # read: now the most recently used
    load_terrain("vl1", seed=2, site=SITE)  # the third entry: seed 1's goes
    keys = {p.stem for p in _entries(cache)}
    assert len(keys) == 2
    assert one.stem in keys


def test_the_cache_can_be_off_and_an_unwritable_folder_is_no_cache(tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ROCKY7_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("ROCKY7_TERRAIN_CACHE", "off")
    load_terrain("vl1", seed=0, site=SITE)
    assert terrain_cache.cache_dir() is None and not (tmp_path / "terrains").exists()
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    monkeypatch.setenv("ROCKY7_TERRAIN_CACHE", "on")
    monkeypatch.setenv("ROCKY7_CACHE_DIR", str(blocker))  # its "terrains" folder cannot be made
    assert len(load_terrain("vl1", seed=0, site=SITE).rocks) > 0


def test_no_home_folder_means_no_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ROCKY7_TERRAIN_CACHE", "on")
    monkeypatch.delenv("ROCKY7_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)

    def no_home() -> Path:
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    assert terrain_cache.cache_dir() is None
    assert len(load_terrain("vl1", seed=0, site=SITE).rocks) > 0


def test_the_key_covers_every_module_that_generating_a_terrain_runs() -> None:
    import subprocess
    import sys

    from rocky7.world import terrain_cache

    # in a process of its own: which of rocky7's modules a generation loads (the terrain cache off)
    code = ("import os, sys; os.environ['ROCKY7_TERRAIN_CACHE'] = 'off';"
            " from rocky7.world.terrain import load_terrain; load_terrain('vl1', 0, site=(4.0, 5.0));"
            " print('\\n'.join(sorted(m.__file__ for n, m in list(sys.modules.items())"
            " if n.startswith('rocky7') and getattr(m, '__file__', None))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    root = Path(terrain_cache.__file__).resolve().parents[1]
    used = {Path(f).resolve().relative_to(root).as_posix() for f in out.stdout.split()}
    # what shapes no terrain: the package's start-up (numba's cache folder), the kernels' decorator, errors,
    # the safe file reader (it reads the terrain file or refuses it; the settings read are in the key)
    neutral = {"__init__.py", "cache_files.py", "errors.py", "world/__init__.py", "safe_io.py"}
    hashed = set(terrain_cache.SOURCES)
    assert used - neutral <= hashed, sorted(used - neutral - hashed)
    assert "world/overlap.py" in used and "world/raster.py" in used  # (the generation did run)


def test_a_cached_terrain_is_loaded_without_its_budget_check(cache: Path, tmp_path: Path) -> None:
    """The budget check (its rock count needs scipy.special, about 0.3 s to import) is made when the terrain
    is generated, not when it is read back: a fresh process that checks and loads a cached terrain never
    imports scipy.special; a terrain over the budget is still refused whether or not the cache is on."""
    import os
    import subprocess
    import sys

    from rocky7.errors import UserError
    from rocky7.world.terrain import check_terrain

    load_terrain("vl1", seed=2, site=SITE)  # generated and stored
    code = ("import sys\nfrom rocky7.world.terrain import check_terrain, load_terrain\n"
            f"check_terrain('vl1', 2, site={SITE!r})\n"
            f"t = load_terrain('vl1', 2, site={SITE!r})\n"
            "print(len(t.rocks), 'scipy.special' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ),
                         check=True).stdout.split()
    assert int(out[0]) > 0 and out[1] == "False"
    bad = tmp_path / "dense.toml"
    bad.write_text("[rocks]\nk = 0.9\nd_min = 0.0042\n", encoding="utf-8")  # about 190,000 rocks
    for fn in (lambda: check_terrain(bad, 0), lambda: load_terrain(bad, 0)):
        with pytest.raises(UserError, match="'rocks.d_min'"):
            fn()


def _load_and_note(barrier, log: str, seed: int) -> None:  # noqa: ANN001 - a forked child's body
    """In a forked child: count this process's generations in ``log`` (one line each), wait for the other child,
    then load the terrain."""
    import os

    from rocky7.world import terrain as T

    real = T._generate

    def counted(*args, **kw):  # noqa: ANN002, ANN003
        with open(log, "a", encoding="ascii") as fh:
            fh.write(f"{os.getpid()}\n")
        return real(*args, **kw)

    T._generate = counted
    barrier.wait()
    T.load_terrain("vl2", seed=seed, site=SITE)


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_two_processes_missing_one_entry_generate_it_once(cache: Path, tmp_path: Path) -> None:
    """A batch's two workers starting runs of the same terrain and seed at once: one generates it, the other
    waits on the entry's lock and reads it back (terrain_cache.generating).  Without the lock both generate."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    log = tmp_path / "generated.txt"
    barrier = ctx.Barrier(2)
    procs = [ctx.Process(target=_load_and_note, args=(barrier, str(log), 11)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0]
    assert len(log.read_text(encoding="ascii").split()) == 1  # one generation for two loads
    assert len(_entries(cache)) == 1 and not list(cache.glob("*.lock"))  # the lock went with the entry stored
    fresh = load_terrain("vl2", seed=11, site=SITE)  # read back: the entry is the generated terrain
    with pytest.MonkeyPatch.context() as mp_:
        mp_.setenv("ROCKY7_TERRAIN_CACHE", "off")
        _same(fresh, load_terrain("vl2", seed=11, site=SITE))
