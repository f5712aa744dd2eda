"""Compiled kernels that later processes load without numba.

numba compiles a kernel the first time a machine needs it; every later process loads the machine
code with llvmlite alone.  Loading a function from numba's own disk cache means importing numba and
building its typing and lowering registries, 0.5-0.6 s of every ``rocky7 run`` (bench/RESULTS-run.md);
loading the object file here takes a few hundredths of a second (llvmlite's import and one link).

A kernel is a ``numba.cfunc``: a plain C signature (pointers and numbers), no Python objects, and it
allocates nothing (work space comes from the caller), so its code needs nothing of numba's runtime.
What numba's cfunc wrapper still refers to, on its error path, is defined here in LLVM IR
(``_HELPERS``): numba's two GIL helpers, as numba defines them, and the runtime's destructor call,
which is unreachable for memory without a numba owner (a trap if it ever were reached).  The
wrapper's IR, with those linked in, is compiled for the host into an object file and kept in the
kernel cache; the rest of what it calls (the Python C API, libc) is looked up in the running process.

Cache: ``<cache root>/kernels/<name>-<key>.o`` (the object behind a header with its SHA-256) (the root as for terrains: ``$ROCKY7_CACHE_DIR``, else
``$XDG_CACHE_HOME/rocky7``, else ``~/.cache/rocky7``; where that cannot be written, a folder of the
user's in the temporary folder).  The key covers the kernel's source text and
compile options, this file, the numba and llvmlite versions, Python's version and the host's CPU
name and features, so a stale object is never loaded.  Writes are atomic (parallel batch workers);
an object that does not load is compiled again; a cache that cannot be written means compiling in
every process (numba's 2-3 s), never a failed run.  The code called is the same in every process:
the first one also runs the object it has just written.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from rocky7.cache_files import cache_root, package_versions, write_atomic

FORMAT = 1  # bump when the object file's contents change meaning
SYMBOL_PREFIX = "rocky7_kernel_"

# numba's cfunc wrapper calls these on its error path (numba/_helperlib.c: numba_gil_ensure,
# numba_gil_release; numba/core/runtime/nrt.cpp: NRT_MemInfo_call_dtor)
_HELPERS = """
declare i32 @PyGILState_Ensure()
declare void @PyGILState_Release(i32)
declare void @llvm.trap()
define void @numba_gil_ensure(ptr %state) {
  %g = call i32 @PyGILState_Ensure()
  store i32 %g, ptr %state
  ret void
}
define void @numba_gil_release(ptr %state) {
  %g = load i32, ptr %state
  call void @PyGILState_Release(i32 %g)
  ret void
}
define void @NRT_MemInfo_call_dtor(ptr %mi) {
  call void @llvm.trap()
  unreachable
}
"""
_HELPER_NAMES = ("numba_gil_ensure", "numba_gil_release", "NRT_MemInfo_call_dtor")


@dataclass(frozen=True)
class KernelSpec:
    """One kernel: ``compile()`` imports numba and returns the ``numba.cfunc`` (called only when no
    cached object fits); ``source`` is every text its machine code depends on (its source code and
    compile options); ``argtypes`` the ctypes types of its arguments (it returns nothing)."""

    name: str
    compile: Callable[[], Any]
    source: str
    argtypes: tuple[Any, ...]
    target: Callable[[], tuple[str, str]]  # (CPU name, CPU features) to compile for, as numba's config
    title: str = ""  # what a note to the user calls it ("the stereo matcher's kernel")


@dataclass
class LoadedKernel:
    fn: Any  # the ctypes function
    compiled: bool  # True when this process compiled it (numba), False when loaded from the cache
    path: Path | None  # the object file, None when it could not be written
    engine: Any = None  # llvmlite's execution engine (or numba's cfunc): keeps the code alive
    seconds: float = 0.0  # [s] the compilation's wall time (0 when loaded)
    title: str = ""


_LOCK = threading.Lock()
_LOADED: dict[str, LoadedKernel] = {}


def _new_lock() -> None:  # a child forked while another thread held the lock would wait for ever
    global _LOCK
    _LOCK = threading.Lock()


os.register_at_fork(after_in_child=_new_lock)


def kernel_dirs() -> list[tuple[Path, bool]]:
    """Where kernels are kept, in order: ``<cache root>/kernels``, then a folder of this user's in the
    temporary folder (so that a home without a writable cache still compiles each kernel once per boot,
    not once per process: the kernels take seconds to compile, a run a second or two)."""
    root = cache_root()
    out = [(root / "kernels", False)] if root is not None else []
    if hasattr(os, "getuid"):  # (folder, in a shared place)
        out.append((Path(tempfile.gettempdir()) / f"rocky7-kernels-{os.getuid()}", True))
    return out


def _usable(d: Path, shared: bool, create: bool) -> bool:
    """Whether kernels may be read from (or, ``create``, written to) folder ``d``.  In a ``shared``
    place (the temporary folder) machine code must not come from anyone else: only a folder of this
    user's that nobody else can write counts (made with mode 0700)."""
    if not shared:
        return True
    try:
        if create:
            d.mkdir(mode=0o700, exist_ok=True)
        st = d.lstat()
    except OSError:
        return False
    import stat

    return stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid() and not st.st_mode & 0o022


def host_target() -> tuple[str, str]:
    """(CPU name, features) kernels are compiled for: the host's (numba's default; NUMBA_CPU_NAME and
    NUMBA_CPU_FEATURES win), but without LLVM's preference for 256-bit vectors on AVX-512 machines:
    the stereo matcher's loops are plain float32 streams, measured 12-15 % faster at 512 bits
    (bench/RESULTS-stereo.md); elsewhere the flag changes nothing."""
    import llvmlite.binding as llvm

    name = os.environ.get("NUMBA_CPU_NAME") or llvm.get_host_cpu_name()
    features = os.environ.get("NUMBA_CPU_FEATURES")
    if features is None:
        features = llvm.get_host_cpu_features().flatten()
        if not os.environ.get("NUMBA_CPU_NAME"):
            features += ",-prefer-256-bit"
    return name, features


def _llvm() -> Any:
    import llvmlite.binding as llvm

    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    return llvm


def _target_machine(llvm: Any, target: tuple[str, str]) -> Any:
    # the options of numba's own JIT target (numba/core/codegen.py: opt 3, the JIT's code model)
    cpu, features = target
    return llvm.Target.from_default_triple().create_target_machine(
        cpu=cpu, features=features, opt=3, reloc="default", codemodel="jitdefault")


@lru_cache(maxsize=1)
def _this_file() -> bytes:
    return Path(__file__).read_bytes()


def _configure_numba(target: tuple[str, str]) -> None:
    """numba compiles for ``target``'s features (host_target's choice) unless the user set
    NUMBA_CPU_NAME or NUMBA_CPU_FEATURES; the object code is then emitted for the same target."""
    from numba.core import config

    if config.CPU_NAME is None and config.CPU_FEATURES is None:
        config.CPU_FEATURES = target[1]


def kernel_key(spec: KernelSpec, target: tuple[str, str]) -> str:
    """The cache key of a kernel's object file on this host (module docstring)."""
    import llvmlite.binding as llvm

    h = hashlib.sha256()
    h.update(f"{FORMAT};{spec.name};{sys.version};{sys.platform};".encode())
    h.update(spec.source.encode())
    h.update(_this_file())
    h.update(package_versions("numba", "llvmlite").encode())
    h.update(f"{llvm.get_process_triple()};{target[0]};{target[1]}".encode())
    return h.hexdigest()[:32]


def object_code(spec: KernelSpec, cf: Any = None) -> bytes:
    """The host's object code of the kernel's cfunc (compiled with numba unless given), self-contained
    but for the Python C API and libc; its entry point is ``SYMBOL_PREFIX + spec.name``."""
    llvm = _llvm()
    target = spec.target()
    cf = spec.compile() if cf is None else cf
    mod = llvm.parse_assembly(cf.inspect_llvm())
    mod.link_in(llvm.parse_assembly(_HELPERS))
    for name in _HELPER_NAMES:
        try:
            mod.get_function(name).linkage = "internal"
        except NameError:  # this kernel's wrapper does not call it
            pass
    mod.get_function(cf.native_name).name = SYMBOL_PREFIX + spec.name
    mod.verify()
    # what the code still calls must be found in any Python process: LLVM's intrinsics, libc's memory
    # functions and the C API functions of _PROCESS_SYMBOLS; anything else (numba's exception helpers,
    # say) would be a null address at run time
    unknown = sorted(f.name for f in mod.functions if f.is_declaration and not f.name.startswith("llvm.")
                     and f.name not in _PROCESS_SYMBOLS and f.name not in _LIBC_SYMBOLS)
    if unknown:
        raise RuntimeError(f"its code calls {', '.join(unknown)}, which only numba provides")
    return _target_machine(llvm, target).emit_object(mod)


def _bind(llvm: Any, data: bytes, spec: KernelSpec) -> tuple[Any, Any]:
    """(engine, ctypes function) of an object file's kernel."""
    tm = _target_machine(llvm, spec.target())
    engine = llvm.create_mcjit_compiler(llvm.parse_assembly(""), tm)
    # the Python C API and libc, from this process, for the wrapper's error path and LLVM's memset
    _process_symbols(llvm)
    engine.add_object_file(llvm.ObjectFileRef.from_data(data))
    engine.finalize_object()
    addr = engine.get_function_address(SYMBOL_PREFIX + spec.name)
    if not addr:
        raise RuntimeError(f"no symbol {SYMBOL_PREFIX + spec.name} in the object")
    return engine, ctypes.CFUNCTYPE(None, *spec.argtypes)(addr)


_LIBC_SYMBOLS = ("memset", "memcpy", "memmove")
_PROCESS_SYMBOLS_DONE = False
_PROCESS_SYMBOLS = ("PyGILState_Ensure", "PyGILState_Release", "PyUnicode_FromString", "PyErr_WriteUnraisable",
                    "Py_DecRef", "PyErr_Clear", "PyErr_SetString", "PyErr_SetNone", "PyErr_NoMemory")


# what LLVM's code generator may call for an intrinsic the CPU has no instruction for (floor and rint
# without SSE4.1, say): the C library's, found in this process
_LIBM_SYMBOLS = ("floor", "floorf", "ceil", "ceilf", "rint", "rintf", "nearbyint", "nearbyintf", "trunc", "truncf",
                 "round", "roundf", "sqrt", "sqrtf", "fabs", "fabsf", "fmin", "fminf", "fmax", "fmaxf", "fma", "fmaf")


def _process_symbols(llvm: Any) -> None:
    """Make the Python C API functions a wrapper may call, and the C library's functions the object
    code may call, known to LLVM's linker by their addresses in this process."""
    global _PROCESS_SYMBOLS_DONE
    if _PROCESS_SYMBOLS_DONE:
        return
    for name in _PROCESS_SYMBOLS:
        try:
            fn = getattr(ctypes.pythonapi, name)
        except AttributeError:  # pragma: no cover - every CPython 3 has them
            continue
        llvm.add_symbol(name, ctypes.cast(fn, ctypes.c_void_p).value)
    libs = [ctypes.CDLL(None)]  # the process's own symbols: Python links the C and maths libraries
    try:
        libs.append(ctypes.CDLL("libm.so.6"))
    except OSError:  # pragma: no cover - not glibc: the process's symbols must do
        pass
    for name in _LIBC_SYMBOLS + _LIBM_SYMBOLS:
        for lib in libs:
            try:
                llvm.add_symbol(name, ctypes.cast(getattr(lib, name), ctypes.c_void_p).value)
                break
            except AttributeError:
                continue
    _PROCESS_SYMBOLS_DONE = True


_MAGIC = b"rocky7-kernel\n"


def _pack(data: bytes) -> bytes:
    """An object file as stored: a header and the SHA-256 of the object, so that a damaged or truncated
    entry is recognised before LLVM reads it (LLVM does not survive a malformed object)."""
    return _MAGIC + hashlib.sha256(data).digest() + data


def _unpack(blob: bytes) -> bytes | None:
    """The object of a stored entry, None when the entry is damaged."""
    n = len(_MAGIC)
    if len(blob) <= n + 32 or not blob.startswith(_MAGIC):
        return None
    digest, data = blob[n : n + 32], blob[n + 32 :]
    return data if hashlib.sha256(data).digest() == digest else None


def _write(path: Path, data: bytes) -> bool:
    try:
        write_atomic(path, lambda fh: fh.write(data))
        return True
    except OSError:
        return False


def load(spec: KernelSpec) -> LoadedKernel:
    """The kernel, once per process: from the cache when its object fits this host, else compiled
    with numba (and the object cached)."""
    with _LOCK:
        got = _LOADED.get(spec.name)
        if got is not None:
            return got
        llvm = _llvm()
        name = f"{spec.name}-{kernel_key(spec, spec.target())}.o"
        places = [(d / name, shared) for d, shared in kernel_dirs()]
        got = None
        for path, shared in places:
            if not path.is_file() or not _usable(path.parent, shared, create=False):
                continue
            try:
                data = _unpack(path.read_bytes())
                if data is None:
                    raise ValueError("damaged entry")
                engine, fn = _bind(llvm, data, spec)
                got = LoadedKernel(fn, compiled=False, path=path, engine=engine)
                break
            except Exception:  # noqa: BLE001 - a damaged entry or one that does not link: compile again
                try:
                    path.unlink(missing_ok=True)
                except OSError:
                    pass
        if got is None:
            t0 = time.perf_counter()
            _configure_numba(spec.target())
            cf = spec.compile()
            try:
                data = object_code(spec, cf)
                engine, fn = _bind(llvm, data, spec)
            except Exception as err:  # noqa: BLE001 - numba's own code then; only the cache is lost
                print(f"rocky7: the compiled {spec.name} kernel could not be made loadable without numba "
                      f"({type(err).__name__}: {err}); every process will compile it", file=sys.stderr)
                got = LoadedKernel(ctypes.CFUNCTYPE(None, *spec.argtypes)(cf.address), compiled=True, path=None,
                                   engine=cf)
            else:
                packed = _pack(data)
                written = next((path for path, shared in places
                                if _usable(path.parent, shared, create=True) and _write(path, packed)), None)
                got = LoadedKernel(fn, compiled=True, path=written, engine=engine)
        if got.compiled:
            got.seconds = time.perf_counter() - t0
        got.title = spec.title or f"the {spec.name} kernel"
        _LOADED[spec.name] = got
        return got


def kernel(name: str, spec: Callable[[], KernelSpec]) -> Any:
    """The ctypes function of kernel ``name``: this process's once loaded, else ``load(spec())``
    (the fast path is a dictionary lookup: a small stereo match calls it every time)."""
    got = _LOADED.get(name)
    return got.fn if got is not None else load(spec()).fn


def loaded(name: str) -> LoadedKernel | None:
    """The kernel ``name`` if this process has loaded it, else None."""
    return _LOADED.get(name)


def compiled_here() -> list[LoadedKernel]:
    """The kernels this process compiled (numba) rather than loaded from the kernel cache."""
    return [k for k in _LOADED.values() if k.compiled]
