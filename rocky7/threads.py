"""Thread pools for work that releases the GIL (numba ``nogil`` kernels, large OpenCV and NumPy calls): the
stereo matcher's row stripes and its texture test (rocky7/rover/vision), a stereo pair's second camera
(rocky7/world/camera.py).  Neutral ground: the world and the rover both import it.

One pool a name, made on first use and made again, larger, when more threads are asked for; a forked child
(a batch's worker) has none of its parent's threads, so it starts with no pools and makes its own."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

_POOLS: dict[str, tuple[int, ThreadPoolExecutor]] = {}  # name -> (threads, pool)


def pool(name: str, threads: int = 1) -> ThreadPoolExecutor:
    """The pool ``name`` with at least ``threads`` threads."""
    have = _POOLS.get(name)
    if have is not None and have[0] >= threads:
        return have[1]
    new = ThreadPoolExecutor(max_workers=threads, thread_name_prefix=f"rocky7-{name}")
    _POOLS[name] = (threads, new)
    if have is not None:
        have[1].shutdown(wait=False)  # its running jobs finish; new ones go to the larger pool
    return new


os.register_at_fork(after_in_child=_POOLS.clear)
