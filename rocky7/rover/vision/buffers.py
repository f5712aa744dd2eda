"""Memory the stereo stages reuse between calls instead of fresh arrays.

Fresh memory costs page faults: in the whole matcher on a 450 x 375 pair (band-pass, match, confidence,
subpixel) the allocator handed back and faulted in again about 750 pages per call, 2-3 ms of a 15 ms
match (measured with ``resource.getrusage``'s minor faults; each stage alone faulted none).  Two kinds:

* ``scratch(tag, shape, dtype)``: a thread's own temporary, the same array at every call with that tag
  (for values that die inside the stage that asks);
* ``recycled(tag, shape, dtype)``: an array a stage returns.  A thread keeps the last few it handed
  out under ``tag`` and gives one back again only when nothing else refers to it any more
  (``sys.getrefcount``: no result, view or slice of it is alive), so a caller that keeps a result
  never sees it change; otherwise it is a fresh array.  Whoever fills it must write every element.
"""

from __future__ import annotations

import sys
import threading

import numpy as np

_LOCAL = threading.local()
KEEP = 4  # project choice: arrays kept per tag and thread (a caller may hold the last few results)


def _refs_of_a_listed_object() -> int:
    """What ``sys.getrefcount(kept[i])`` says of an object only a list refers to (2 on CPython 3.11;
    later versions may borrow the argument's reference): measured here, not assumed."""
    probe = [np.empty(0, np.uint8)]
    return sys.getrefcount(probe[0])


_IDLE_REFS = _refs_of_a_listed_object()


def _table(name: str) -> dict:
    got = getattr(_LOCAL, name, None)
    if got is None:
        got = {}
        setattr(_LOCAL, name, got)
    return got


def scratch(tag: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """This thread's temporary of ``shape`` and ``dtype`` under ``tag`` (contents undefined)."""
    table = _table("scratch")
    dt = np.dtype(dtype)
    got = table.get(tag)
    if got is None or got.shape != tuple(shape) or got.dtype != dt:
        got = table[tag] = np.empty(shape, dt)
    return got


def recycled(tag: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """An array of ``shape`` and ``dtype`` (contents undefined) that no one else refers to: one this
    thread handed out under ``tag`` before and that is no longer referred to, else a fresh one."""
    kept = _table("recycled").setdefault(tag, [])
    dt = np.dtype(dtype)
    shape = tuple(shape)
    for i in range(len(kept)):
        if kept[i].shape == shape and kept[i].dtype == dt and sys.getrefcount(kept[i]) == _IDLE_REFS:
            return kept[i]
    arr = np.empty(shape, dt)
    kept.append(arr)
    del kept[:-KEEP]
    return arr
