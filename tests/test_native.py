"""The kernel cache (rocky7/native.py): numba compiles the matcher's kernel once, later processes
load its object code with llvmlite alone (numba not imported) and compute the same bits."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

# one process: match a textured pair whose true disparity is 5 px, report what was loaded and a digest
# of every output array of the matcher
_CHILD = r"""
import hashlib, json, sys
import numpy as np
from rocky7.rover.vision.match import match
from rocky7.native import loaded
rng = np.random.default_rng(7)
left = rng.random((60, 90), dtype=np.float32)
right = np.roll(left, -5, axis=1)
r = match(left, right, 16, 7)
d = r.disparity[:, 30:80]
h = hashlib.sha256()
for f in ("disparity", "best", "second", "cost_minus", "cost_plus", "disparity_right", "vertex"):
    h.update(np.ascontiguousarray(getattr(r, f)).tobytes())
got = loaded("sad")
from rocky7.world.hull import convex_hulls  # the terrain's hull kernel, through the same cache
cube = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)] + [[0.5, 0.5, 0.5]])
(hull,) = convex_hulls([cube])
print(json.dumps({"compiled": int(got.compiled), "numba": "numba" in sys.modules, "digest": h.hexdigest(),
                  "hull_compiled": loaded("hull").compiled, "hull": [len(hull.vertices), len(hull.faces)],
                  "true_disparity_share": float(np.mean(d[3:-3] == 5)),
                  "path": None if got.path is None else str(got.path)}))
"""


def _child(cache: Path, tmp: Path | None = None) -> dict:
    # the temporary folder is the fallback kernel cache: a test's own, so that no other run's kernels are found
    tmp = tmp or cache / "tmp"
    tmp.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROCKY7_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT), TMPDIR=str(tmp))
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_compiled_once_then_loaded_without_numba(tmp_path: Path) -> None:
    from rocky7.native import _unpack

    first = _child(tmp_path)
    assert first["compiled"] == 1 and first["numba"] and first["hull_compiled"]
    assert first["hull"] == [8, 12]
    assert first["true_disparity_share"] == 1.0  # a shifted copy: every interior pixel finds d = 5
    obj = Path(first["path"])
    assert obj.parent == tmp_path / "kernels" and obj.suffix == ".o" and obj.stat().st_size > 1000

    second = _child(tmp_path)
    assert second == {**first, "compiled": 0, "numba": False, "hull_compiled": False}  # same bits, no numba

    good = obj.read_bytes()
    for damaged in (b"not an object file", good[: len(good) // 2], good[:-1] + bytes([good[-1] ^ 1])):
        obj.write_bytes(damaged)  # a damaged entry (garbage, truncated, one bit off) is compiled again
        assert _child(tmp_path) == {**first, "hull_compiled": False}  # (the hull's entry is still sound)
        assert _unpack(obj.read_bytes()) is not None  # and replaced by a sound entry (numba's symbol
        # names differ from one compilation to the next, so the bytes may too; the code computes the same)


@pytest.mark.slow
def test_a_cache_that_cannot_be_written_falls_back_to_a_private_temporary_folder(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder should be")
    tmp = tmp_path / "tmp"
    got = _child(blocker, tmp)
    assert got["compiled"] == 1 and got["true_disparity_share"] == 1.0
    fallback = tmp / f"rocky7-kernels-{os.getuid()}"
    assert Path(got["path"]).parent == fallback and fallback.stat().st_mode & 0o777 == 0o700
    assert _child(blocker, tmp)["compiled"] == 0  # loaded from there by the next process
    fallback.chmod(0o777)  # a folder others may write to is never read: machine code is loaded from it
    try:
        again = _child(blocker, tmp)
        assert again["compiled"] == 1 and again["path"] is None
    finally:
        fallback.chmod(0o700)


def test_the_key_follows_source_and_target() -> None:
    from rocky7.native import KernelSpec, kernel_key

    def spec(source: str) -> KernelSpec:
        return KernelSpec(name="k", compile=lambda: None, source=source, argtypes=(), target=lambda: ("x", ""))

    a = kernel_key(spec("one"), ("skylake", "+avx2"))
    assert a == kernel_key(spec("one"), ("skylake", "+avx2"))
    assert a != kernel_key(spec("two"), ("skylake", "+avx2"))
    assert a != kernel_key(spec("one"), ("skylake", "+avx2,-prefer-256-bit"))
    assert a != kernel_key(spec("one"), ("znver3", "+avx2"))


@pytest.mark.slow
def test_numbas_own_code_when_the_object_does_not_load(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    import rocky7.native as native
    from rocky7.rover.vision import match as M

    def refuse(*_a: object) -> None:
        raise RuntimeError("unresolved symbol")

    monkeypatch.setenv("ROCKY7_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(native, "_bind", refuse)
    monkeypatch.setattr(native, "_LOADED", {})
    rng = np.random.default_rng(3)
    left = rng.random((40, 70), dtype=np.float32)
    r = M.match(left, np.roll(left, -4, axis=1), 12, 5)
    assert "could not be made loadable without numba (RuntimeError: unresolved symbol)" in capsys.readouterr().err
    got = native.loaded("sad")
    assert got is not None and got.compiled and got.path is None
    assert not list(tmp_path.glob("**/*.o"))  # nothing cached that would not load
    assert np.all(r.disparity[:, 20:60][2:-2] == 4)


def test_the_c_library_functions_code_may_call_are_known_to_llvm() -> None:
    # in a process of its own: numba, once imported, registers functions of its own under some names
    code = """
import ctypes, llvmlite.binding as llvm
import rocky7.native as native
native._process_symbols(native._llvm())
libc = ctypes.CDLL(None)
for name in ("floorf", "rintf", "sqrt", "memset", "PyGILState_Ensure"):
    lib = ctypes.pythonapi if name.startswith("Py") else libc
    assert llvm.address_of_symbol(name) == ctypes.cast(getattr(lib, name), ctypes.c_void_p).value, name
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
