"""A run's figures recorded rather than drawn: what each picture needs, in two small files of the run folder,
drawn later (by ``rocky7 report``, by ``rocky7 figures RUN_DIR``) with the same drawing functions.

A batch run's matplotlib pictures (the trajectory over the rock map, the arm pose, the dug hole, each
spectrum against its match) were about 45 % of its wall time, and few of them are ever looked at.  In a
batch the run hands them to :class:`RecordedPictures` (the ``Pictures`` protocol of rocky7.draw.pictures):
each ``draw(fn, *args, **kwargs)`` becomes one entry of ``figures.json``, its arrays in ``figures.npz``::

    figures.json   {"schema": "rocky7.figures/1",
                    "figures": [{"fn": "rocky7.draw.run_figs:draw_trajectory", "args": [...], "kwargs": {...}}]}
    figures.npz    the arrays the entries name ({"__array__": "a3"}), read with allow_pickle=False

Values are JSON (numbers, text, lists), ``{"__tuple__": [...]}``, ``{"__dict__": {...}}``, ``{"__path__":
"hole-4.png"}`` (a path inside the run folder, relative), ``{"__array__": KEY}`` and ``{"__dataclass__":
"module:Class", "fields": {...}}``.  What the run cannot record that way (an object of another kind) is
drawn at once, as before, so no picture is lost.

Reading back is safe on a folder of unknown origin: nothing is unpickled; a drawing function must be a
module-level function of ``rocky7.draw``, a dataclass a dataclass of ``rocky7``; a path must stay inside
the folder drawn into.  A recording that breaks any of these is refused with one :class:`UserError`
naming the file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import io
import json
import math
import zipfile
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path, PurePath, PurePosixPath
from typing import Any

import numpy as np

from rocky7.errors import UserError

SCHEMA = "rocky7.figures/1"
FIGURES_JSON = "figures.json"
FIGURES_NPZ = "figures.npz"
MAX_RECORDING_BYTES = 64 * 1024 * 1024  # figures.json or figures.npz larger than this is refused
_FN_PREFIX = "rocky7.draw."
_CLASS_PREFIX = "rocky7."


class Unrecordable(TypeError):
    """A value the recording cannot hold (the picture is then drawn at once)."""


# ------------------------------------------------------------------------------------------ recording


class _Encoder:
    def __init__(self, folder: Path, arrays: dict[str, np.ndarray]) -> None:
        self.folder = folder.resolve()
        self.arrays = arrays

    def __call__(self, v: Any) -> Any:
        if v is None or isinstance(v, (bool, str)):
            return v
        if isinstance(v, (int, float)) and not isinstance(v, np.generic):
            return v
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, np.ndarray):
            if v.dtype.hasobject:
                raise Unrecordable("an array of objects")
            key = f"a{len(self.arrays)}"
            self.arrays[key] = v
            return {"__array__": key}
        if isinstance(v, PurePath):
            p = Path(v)
            p = (p if p.is_absolute() else Path.cwd() / p).resolve()
            if self.folder != p and self.folder not in p.parents:
                raise Unrecordable(f"a path outside the run folder: {v}")
            return {"__path__": p.relative_to(self.folder).as_posix()}
        if isinstance(v, tuple):
            return {"__tuple__": [self(x) for x in v]}
        if isinstance(v, list):
            return [self(x) for x in v]
        if isinstance(v, dict):
            if not all(isinstance(k, str) for k in v):
                raise Unrecordable("a dict with keys that are not text")
            return {"__dict__": {k: self(x) for k, x in v.items()}}
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            cls = type(v)
            name = f"{cls.__module__}:{cls.__qualname__}"
            if not cls.__module__.startswith(_CLASS_PREFIX) or _resolve(name) is not cls:
                raise Unrecordable(f"a dataclass from outside rocky7: {name}")
            return {"__dataclass__": name, "fields": {f.name: self(getattr(v, f.name)) for f in dataclasses.fields(v)}}
        raise Unrecordable(f"a {type(v).__name__}")


def _resolve(name: str) -> Any:
    mod, _, qual = name.partition(":")
    obj: Any = importlib.import_module(mod)
    for part in qual.split("."):
        obj = getattr(obj, part)
    return obj


_NOT_DRAWING = ("rocky7.draw.recorded", "rocky7.draw.pictures")


def _drawing_function(mod: str, qual: str, fn: Any) -> bool:
    """Whether ``fn`` (found as mod:qual) may be recorded and called back: a plain function defined at the
    top of a rocky7.draw module, named draw_*, with an output ``path`` parameter (nothing reached through
    a module's imports, such as numpy's writers)."""
    import inspect

    if not (inspect.isfunction(fn) and mod.startswith(_FN_PREFIX) and mod not in _NOT_DRAWING
            and fn.__module__ == mod and fn.__qualname__ == qual and "." not in qual and qual.startswith("draw_")):
        return False
    return "path" in inspect.signature(fn).parameters


def _fn_name(fn: Callable[..., Any]) -> str:
    mod, qual = getattr(fn, "__module__", "") or "", getattr(fn, "__qualname__", "") or ""
    if not _drawing_function(mod, qual, fn):
        raise Unrecordable(f"not a drawing function of rocky7.draw: {mod}:{qual}")
    return f"{mod}:{qual}"


class RecordedPictures:
    """Record each picture of a run into ``folder`` (module docstring) instead of drawing it; ``close``
    writes ``figures.json`` and ``figures.npz`` (nothing when no picture was asked for)."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self._entries: list[dict[str, Any]] = []
        self._arrays: dict[str, np.ndarray] = {}
        for name in (FIGURES_JSON, FIGURES_NPZ):  # what an earlier run into this folder recorded
            (self.folder / name).unlink(missing_ok=True)

    def draw(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> None:
        arrays: dict[str, np.ndarray] = dict(self._arrays)
        enc = _Encoder(self.folder, arrays)
        try:
            import inspect

            try:
                out = inspect.signature(fn).bind(*args, **kwargs).arguments.get("path")
            except TypeError:
                raise Unrecordable("arguments that do not fit the function") from None
            if not isinstance(out, PurePath):  # read back, a picture's path must be a path in its folder
                raise Unrecordable("a picture path given as text")
            entry = {"fn": _fn_name(fn), "args": [enc(a) for a in args], "kwargs": {k: enc(v) for k, v in kwargs.items()}}
        except Unrecordable:
            fn(*args, **kwargs)  # drawn now, as it would have been
            return
        self._arrays = arrays
        self._entries.append(entry)

    def close(self) -> None:
        if not self._entries:
            return
        buf = io.BytesIO()
        np.savez(buf, **self._arrays)
        (self.folder / FIGURES_NPZ).write_bytes(buf.getvalue())
        doc = {"schema": SCHEMA, "figures": self._entries}
        (self.folder / FIGURES_JSON).write_text(json.dumps(doc, separators=(",", ":")) + "\n", encoding="utf-8")


# ------------------------------------------------------------------------------------------ reading back


def has_recording(folder: str | Path) -> bool:
    return (Path(folder) / FIGURES_JSON).is_file()


def recording_digest(folder: str | Path) -> str:
    """A digest of a folder's recording (both files): the same recording, the same pictures."""
    h = hashlib.sha256()
    for name in (FIGURES_JSON, FIGURES_NPZ):
        p = Path(folder) / name
        h.update(name.encode() + b"\0")
        if p.is_file():
            h.update(_read_capped(p))
    return h.hexdigest()[:32]


def _read_capped(p: Path) -> bytes:
    from rocky7.safe_io import UnsafeFile, read_bytes_capped

    try:
        return read_bytes_capped(p, MAX_RECORDING_BYTES, "figure recording")
    except UnsafeFile as err:
        raise UserError(f"{p}: {err.message}", hint=err.hint) from None


class _Decoder:
    def __init__(self, source: Path, dest: Path, arrays: dict[str, np.ndarray]) -> None:
        self.source, self.dest, self.arrays = source, dest.resolve(), arrays

    def bad(self, what: str) -> UserError:
        return UserError(f"{self.source}: {what}", hint="draw the run again, or delete figures.json")

    def __call__(self, v: Any, depth: int = 0) -> Any:
        if depth > 50:
            raise self.bad("values nested too deep")
        if v is None or isinstance(v, (bool, int, float, str)):
            return v
        if isinstance(v, list):
            return [self(x, depth + 1) for x in v]
        if not isinstance(v, dict) or len(v) not in (1, 2):
            raise self.bad(f"an unknown value {str(v)[:80]!r}")
        if "__array__" in v:
            key = v["__array__"]
            if not isinstance(key, str) or key not in self.arrays:
                raise self.bad(f"names an array {str(key)[:40]!r} that figures.npz does not hold")
            return self.arrays[key]
        if "__tuple__" in v and isinstance(v["__tuple__"], list):
            return tuple(self(x, depth + 1) for x in v["__tuple__"])
        if "__dict__" in v and isinstance(v["__dict__"], dict):
            return {str(k): self(x, depth + 1) for k, x in v["__dict__"].items()}
        if "__path__" in v and isinstance(v["__path__"], str):
            rel = PurePosixPath(v["__path__"])
            if rel.is_absolute() or ".." in rel.parts or not rel.parts or "\\" in v["__path__"]:
                raise self.bad(f"a picture path that leaves its folder: {v['__path__'][:100]!r}")
            return self.dest / Path(*rel.parts)
        if "__dataclass__" in v and isinstance(v.get("fields"), dict):
            name = v["__dataclass__"]
            cls = self._class(name)
            fields = {f.name for f in dataclasses.fields(cls)}
            given = v["fields"]
            if set(given) != fields:
                raise self.bad(f"the fields of {name} are not those of the code: {sorted(set(given) ^ fields)}")
            obj = object.__new__(cls)  # the recorded state as it was (no __init__ / __post_init__ run again)
            kinds = {f.name: f.type for f in dataclasses.fields(cls)}
            limits = getattr(cls, "RECORDED_LIMITS", {})
            for k, x in given.items():
                value = self(x, depth + 1)
                why = _kind_problem(value, kinds[k], limits.get(k))
                if why:  # else the drawing function meets it, deep in matplotlib (or a 1e9 m site: all memory)
                    raise self.bad(f"{name}.{k}: {why}")
                object.__setattr__(obj, k, value)
            return obj
        raise self.bad(f"an unknown value {str(v)[:80]!r}")

    def _class(self, name: Any) -> type:
        if not isinstance(name, str) or not name.startswith(_CLASS_PREFIX) or ":" not in name:
            raise self.bad(f"a class from outside rocky7: {str(name)[:100]!r}")
        try:
            cls = _resolve(name)
        except (ImportError, AttributeError):
            raise self.bad(f"a class the code does not have: {name}") from None
        if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
            raise self.bad(f"{name} is not a dataclass")
        return cls


_NUMBERS = ("float", "int")


def _kind_problem(value: Any, annotation: Any, limits: tuple[float, float] | None) -> str | None:
    """Why a recorded field's value does not fit its numeric annotation (``float``, ``int``, ``X | None``): a
    number (NaN too: a quantity not measured), within the class's ``RECORDED_LIMITS`` where it has them; None
    when it fits or the field is of another kind."""
    text = str(annotation).replace(" ", "")
    optional = text.endswith("|None")
    base = text[: -len("|None")] if optional else text
    if base not in _NUMBERS or (value is None and optional):
        return None
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return f"{str(value)[:40]!r} is not a number"
    if limits is not None and not limits[0] < value <= limits[1]:  # NaN is outside too
        return f"{value:g} is outside ({limits[0]:g}, {limits[1]:g}]"
    return None


def _entries(folder: Path, dest: Path) -> Iterator[tuple[Callable[..., Any], tuple, dict]]:
    src = folder / FIGURES_JSON
    try:
        doc = json.loads(_read_capped(src).decode("utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise UserError(f"{src}: not a figure recording (not JSON)", hint="draw the run again") from None
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA or not isinstance(doc.get("figures"), list):
        raise UserError(f"{src}: not a figure recording of schema {SCHEMA}", hint="draw the run again")
    npz = folder / FIGURES_NPZ
    arrays: dict[str, np.ndarray] = {}
    if npz.exists():
        try:
            with np.load(io.BytesIO(_read_capped(npz)), allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError, KeyError) as err:
            # a cut-short or damaged archive: zipfile's own errors (BadZipFile; NotImplementedError for a
            # compression method a flipped byte names) are none of ValueError and OSError
            raise UserError(f"{npz}: cannot be read ({err})", hint="draw the run again") from None
    dec = _Decoder(src, dest, arrays)
    for n, e in enumerate(doc["figures"]):
        if not (isinstance(e, dict) and isinstance(e.get("fn"), str) and isinstance(e.get("args"), list)
                and isinstance(e.get("kwargs"), dict)):
            raise dec.bad(f"figure {n + 1} is not an entry (fn, args, kwargs)")
        name = e["fn"]
        mod, _, qual = name.partition(":")
        if not mod.startswith(_FN_PREFIX) or not qual or "." in qual:
            raise dec.bad(f"figure {n + 1}: {name[:100]!r} is not a drawing function of rocky7.draw")
        try:
            fn = _resolve(name)
        except (ImportError, AttributeError):
            raise dec.bad(f"figure {n + 1}: the code has no drawing function {name}") from None
        if not _drawing_function(mod, qual, fn):
            raise dec.bad(f"figure {n + 1}: {name[:100]!r} is not a drawing function of rocky7.draw")
        args, kwargs = tuple(dec(a) for a in e["args"]), {str(k): dec(v) for k, v in e["kwargs"].items()}
        import inspect

        try:
            out = inspect.signature(fn).bind(*args, **kwargs).arguments.get("path")
        except TypeError as err:
            raise dec.bad(f"figure {n + 1}: the arguments do not fit {name} ({err})") from None
        if not isinstance(out, Path):  # a picture goes into the folder drawn into, nowhere else
            raise dec.bad(f"figure {n + 1}: its picture's path is not a path inside its folder")
        yield fn, args, kwargs


def draw_recorded(folder: str | Path, dest: str | Path | None = None, *,
                  substitute: dict[Callable[..., Any], Callable[..., Any]] | None = None) -> list[Path]:
    """Draw the pictures recorded in run folder ``folder`` into ``dest`` (default: the run folder itself,
    where the run would have written them); return the paths written, in the order recorded.
    ``substitute``: a drawing function to call instead of the one recorded (the report's trajectory, which
    reuses the rock map of a terrain and seed across runs)."""
    folder = Path(folder)
    out = Path(dest) if dest is not None else folder
    written: list[Path] = []
    for fn, args, kwargs in _entries(folder, out):
        fn = (substitute or {}).get(fn, fn)
        before = _paths_in(args, kwargs)
        for p in before:
            p.parent.mkdir(parents=True, exist_ok=True)
        try:
            fn(*args, **kwargs)
        except (ValueError, TypeError, IndexError, KeyError, AttributeError, ArithmeticError) as err:
            # values of the right kinds that still do not fit together (arrays of different lengths, a tuple
            # too short): the recording is damaged, and is named, as every other fault of it is
            raise UserError(f"{folder / FIGURES_JSON}: {fn.__name__} cannot draw the recorded values "
                            f"({type(err).__name__}: {str(err)[:200]})", hint="draw the run again") from None
        written.extend(p for p in before if p.suffix.lower() == ".png" and p.is_file())
    return written


def _paths_in(args: tuple, kwargs: dict) -> list[Path]:
    return [v for v in (*args, *kwargs.values()) if isinstance(v, Path)]


__all__ = ["RecordedPictures", "Unrecordable", "draw_recorded", "has_recording", "recording_digest",
           "FIGURES_JSON", "FIGURES_NPZ", "SCHEMA"]


# ------------------------------------------------------------------------------------------ for a report

DONE_MARK = ".drawn"  # written last into a cache folder whose pictures are all drawn


def draw_into_cache(folder: str | Path, dest: str | Path) -> str | None:
    """Draw a run folder's recording into the cache folder ``dest`` (its pictures reuse the rock map of a
    terrain and seed across the runs this process draws); None, or the reason nothing could be drawn."""
    import shutil

    from rocky7.draw import run_figs

    dest = Path(dest)
    if (dest / DONE_MARK).is_file():
        return None
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir(parents=True)
        draw_recorded(folder, tmp, substitute={run_figs.draw_trajectory: run_figs.draw_trajectory_shared})
        (tmp / DONE_MARK).write_text("", encoding="utf-8")
        shutil.rmtree(dest, ignore_errors=True)
        tmp.rename(dest)
    except UserError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        return " ".join(str(err).split())
    except Exception as err:  # noqa: BLE001 - a picture that cannot be drawn is a note on its page, not a failed report
        shutil.rmtree(tmp, ignore_errors=True)
        return f"{type(err).__name__}: {err}"
    return None


def _draw_group(pairs: list[tuple[str, str]]) -> list[str | None]:
    return [draw_into_cache(f, d) for f, d in pairs]


def in_processes(n: int, jobs: int) -> bool:
    """Whether :func:`draw_many` draws ``n`` recordings on other processes (else in this one, which then
    must not draw anything else at the same time: matplotlib's settings are global)."""
    return jobs > 1 and n >= 4


def draw_many(pairs: list[tuple[Path, Path]], jobs: int = 1, groups: list[Any] | None = None) -> list[str | None]:
    """``draw_into_cache`` for each (run folder, cache folder), on ``jobs`` processes when there are
    enough to share.  ``groups``: a key per pair (a report gives the terrain and seed); the pairs of one key
    are drawn one after the other by one process, so that their rock map is drawn once, and the groups
    are handed out as processes come free, the largest first (without keys, one group a pair)."""
    todo = [(str(f), str(d)) for f, d in pairs]
    if not in_processes(len(todo), jobs):
        return _draw_group(todo)
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    keys = groups if groups is not None else list(range(len(todo)))
    members: dict[Any, list[int]] = {}
    for n, key in enumerate(keys):
        members.setdefault(key, []).append(n)
    order = sorted(members.values(), key=len, reverse=True)
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(["rocky7.draw.pictures"])
    out: list[str | None] = [None] * len(todo)
    with ProcessPoolExecutor(max_workers=min(jobs, len(order)), mp_context=ctx, initializer=_init_drawer) as pool:
        for idx, part in zip(order, pool.map(_draw_group, [[todo[n] for n in idx] for idx in order])):
            for n, why in zip(idx, part):
                out[n] = why
    return out


def _init_drawer() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from rocky7.draw.pictures import warm_up

    warm_up()
