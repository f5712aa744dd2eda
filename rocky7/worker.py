"""One worker process for the parts of a ``rocky7 run`` that can go on beside the simulation.

The machine has two cores and a run's simulation uses one.  ``rocky7 run`` starts one worker at
once and gives it, in this order: the terrain's generation (about 1 s with scipy's import, while
the run loads the rover's software: the stereo matcher's compiled kernel, the simulator, the
mission), then the run folder's figures as they come (rocky7.draw.pictures).  What the worker
does is what the run would otherwise do itself, with the same functions: results are the same
byte for byte.  A worker that cannot be started (inside a daemonic batch worker, say) or that dies
means the run does the work itself.

The worker is started with ``spawn`` (a fresh interpreter), which is safe whatever threads OpenCV
or NumPy have started in the run.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future
from typing import Any


def _warm_up() -> None:
    """The worker's first job: import what the terrain's generation needs."""
    import numpy  # noqa: F401
    import scipy.spatial  # noqa: F401
    import scipy.special  # noqa: F401

    import rocky7.world.terrain  # noqa: F401


class WorkerProcess:
    """One spawned worker process running jobs in the order they are submitted."""

    def __init__(self) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        self._pool.submit(_warm_up)  # starts the process now

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future | None:
        """``fn(*args, **kwargs)`` in the worker (a module-level function, picklable arguments), or
        None when the worker is gone (the caller then does the work itself)."""
        from concurrent.futures.process import BrokenProcessPool

        try:
            return self._pool.submit(fn, *args, **kwargs)
        except (BrokenProcessPool, RuntimeError):
            return None

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def start_worker() -> WorkerProcess | None:
    """A worker, or None where no child process can be started (e.g. inside a daemonic process)."""
    try:
        return WorkerProcess()
    except (OSError, RuntimeError, AssertionError):
        return None


def result_or_none(fut: Future | None) -> tuple[bool, Any]:
    """(True, value) from a finished job; (False, None) when the worker died before finishing it.
    An exception the job raised is raised here."""
    from concurrent.futures.process import BrokenProcessPool

    if fut is None:
        return False, None
    try:
        return True, fut.result()
    except BrokenProcessPool:
        return False, None


__all__ = ["WorkerProcess", "start_worker", "result_or_none"]
