"""Where a run's matplotlib pictures are drawn: in this process, or in one background process.

A run folder's figures (the dug hole, the arm pose, each spectrum against its match, the trajectory)
take about 0.1-0.2 s each to draw and save, plus matplotlib's import (about 0.3 s): for a
four-minute mission as much wall time as the simulation itself.  None of them feeds back into the
run, so ``rocky7 run`` hands them to a second process that draws while the simulation goes on
(``BackgroundPictures``; the machine has two cores), and waits for it at the end of the run.  A
batch, whose workers already keep the cores busy, and the library default draw them where they are
asked for (``InlinePictures``).

Both give the same files byte for byte (the same functions draw them).  A picture whose drawing
fails raises its error when the run closes its pictures (``close``), as an inline drawing would
have raised it at once; if the background process itself dies, the pictures it had not drawn are
drawn here, so none is lost.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol


class Pictures(Protocol):
    def draw(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> None:
        """Draw ``fn(*args, **kwargs)`` (a module-level drawing function; its arguments picklable)."""

    def close(self) -> None:
        """Wait until every picture asked for is written; raise the first drawing error."""


class InlinePictures:
    """Draw each picture at once, in this process."""

    def draw(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> None:
        fn(*args, **kwargs)

    def close(self) -> None:
        pass


def _warm_up() -> None:
    """Run first in the background process: matplotlib's import overlaps the start of the run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401

    import rocky7.draw.run_figs  # noqa: F401
    import rocky7.draw.science  # noqa: F401
    import rocky7.draw.science_run  # noqa: F401
    import rocky7.draw.terrain_maps  # noqa: F401


class BackgroundPictures:
    """Draw pictures in one worker process (started with ``spawn``: safe whatever threads OpenCV
    or NumPy have started here), in the order asked for."""

    def __init__(self) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self._jobs: list[tuple[Any, Callable[..., Any], tuple, dict]] = []
        self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        self._warm = self._pool.submit(_warm_up)

    def draw(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> None:
        from concurrent.futures.process import BrokenProcessPool

        try:
            fut = self._pool.submit(fn, *args, **kwargs)
        except (BrokenProcessPool, RuntimeError):  # the worker died earlier: draw here
            fut = None
        self._jobs.append((fut, fn, args, kwargs))

    def close(self) -> None:
        from concurrent.futures.process import BrokenProcessPool

        first: BaseException | None = None
        try:
            for fut, fn, args, kwargs in self._jobs:
                try:
                    if fut is None:
                        raise BrokenProcessPool("not submitted")
                    fut.result()
                except BrokenProcessPool:
                    fn(*args, **kwargs)  # the worker is gone: the picture is drawn here instead
                except Exception as e:  # noqa: BLE001 - re-raised below, after the other pictures
                    first = first or e
        finally:
            self._jobs.clear()
            self._pool.shutdown(wait=True, cancel_futures=True)
        if first is not None:
            raise first


def make_pictures(where: str) -> Pictures:
    """``"inline"`` or ``"background"``; a background process that cannot be started means inline."""
    if where == "inline":
        return InlinePictures()
    if where != "background":
        raise ValueError(f"pictures must be drawn 'inline' or in the 'background', not {where!r}")
    try:
        return BackgroundPictures()
    except (OSError, RuntimeError, AssertionError):  # e.g. inside a daemonic batch worker: no children
        return InlinePictures()


__all__ = ["Pictures", "InlinePictures", "BackgroundPictures", "make_pictures"]
