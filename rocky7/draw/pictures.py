"""Where a run's matplotlib pictures are drawn: in this process, or in a background process.

A run folder's figures (the dug hole, the arm pose, each spectrum against its match, the trajectory)
take about 0.1-0.2 s each to draw and save, plus matplotlib's import (about 0.3 s): for a
four-minute mission as much wall time as the simulation itself.  None of them feeds back into the
run, so ``rocky7 run`` hands them to its worker process (rocky7.worker) that draws while the
simulation goes on (``BackgroundPictures``; the machine has two cores), and waits for them at the
end of the run.  A batch, whose workers already keep the cores busy, and the library default draw
them where they are asked for (``InlinePictures``).

Both give the same files byte for byte (the same functions draw them).  A picture whose drawing
fails raises its error when the run closes its pictures (``close``), as an inline drawing would
have raised it at once; if the background process itself dies, the pictures it had not drawn are
drawn here, so none is lost.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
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


def warm_up() -> None:
    """Sent to the worker before the first picture: matplotlib's import overlaps the run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401

    import rocky7.draw.run_figs  # noqa: F401
    import rocky7.draw.science  # noqa: F401
    import rocky7.draw.science_run  # noqa: F401
    import rocky7.draw.terrain_maps  # noqa: F401
    # the modules of the types the jobs carry (a dig's record, the trajectory's), which unpickling a job
    # would import: 0.1 s, otherwise paid at the end of a run, when the main process waits for the pictures
    import rocky7.harness.judge  # noqa: F401
    import rocky7.world.science  # noqa: F401


def save_tight(fig: Any, path: Any, **kwargs: Any) -> None:
    """``fig.savefig(path, bbox_inches="tight", **kwargs)`` with one layout pass instead of two.

    matplotlib's "tight" save draws the whole figure once (rendering switched off) to find its tight
    bounding box, then draws it again into the file; the first pass is most of a picture's cost (text
    layout, ticks, titles).  Here the box comes from ``Figure.get_tightbbox`` on the figure's own Agg
    renderer, which lays out just what it measures, padded by ``savefig.pad_inches`` as matplotlib pads
    it, and the save draws once: the same pixels (tests/test_save_tight.py; every picture of a 60-run report
    byte for byte, bench/RESULTS-batch.md).  A figure with a layout engine
    (which needs the full first pass), another dpi than the figure's or another format than PNG is
    saved the usual way."""
    import matplotlib as mpl

    dpi = kwargs.get("dpi", mpl.rcParams["savefig.dpi"])
    get_renderer = getattr(fig.canvas, "get_renderer", None)
    png = str(kwargs.get("format") or Path(path).suffix.lstrip(".")).lower() == "png"
    if (fig.get_layout_engine() is not None or get_renderer is None or not png
            or (dpi != "figure" and dpi != fig.dpi)):
        fig.savefig(path, bbox_inches="tight", **kwargs)
        return
    bbox = fig.get_tightbbox(get_renderer())
    pad = mpl.rcParams["savefig.pad_inches"]
    fig.savefig(path, bbox_inches=bbox.padded(pad, pad), **kwargs)


class BackgroundPictures:
    """Draw pictures in a worker process (rocky7.worker), in the order asked for.

    ``worker``: a ``rocky7.worker.WorkerProcess`` shared with other work of the run (its owner
    closes it); without one, the pictures get a worker of their own, closed with them."""

    def __init__(self, worker: Any = None) -> None:
        from rocky7.worker import WorkerProcess

        self._own = worker is None
        self._worker = WorkerProcess() if worker is None else worker
        self._jobs: list[tuple[Any, Callable[..., Any], tuple, dict]] = []
        self._worker.submit(warm_up)

    def draw(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> None:
        self._jobs.append((self._worker.submit(fn, *args, **kwargs), fn, args, kwargs))

    def close(self) -> None:
        from rocky7.worker import result_or_none

        first: BaseException | None = None
        try:
            for fut, fn, args, kwargs in self._jobs:
                try:
                    done, _ = result_or_none(fut)
                    if not done:
                        fn(*args, **kwargs)  # the worker is gone: the picture is drawn here instead
                except Exception as e:  # noqa: BLE001 - re-raised below, after the other pictures
                    first = first or e
        finally:
            self._jobs.clear()
            if self._own:
                self._worker.close()
        if first is not None:
            raise first


def make_pictures(where: str, worker: Any = None) -> Pictures:
    """``"inline"`` or ``"background"`` (in ``worker``, a rocky7.worker.WorkerProcess, or in one of
    their own); a background process that cannot be started means inline."""
    if where == "inline":
        return InlinePictures()
    if where != "background":
        raise ValueError(f"pictures must be drawn 'inline' or in the 'background', not {where!r}")
    try:
        return BackgroundPictures(worker)
    except (OSError, RuntimeError, AssertionError):  # e.g. inside a daemonic batch worker: no children
        return InlinePictures()


__all__ = ["Pictures", "InlinePictures", "BackgroundPictures", "make_pictures", "save_tight", "warm_up"]
