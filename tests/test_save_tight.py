"""rocky7.draw.pictures.save_tight: a "tight" PNG save with one layout pass gives the pixels of matplotlib's own
``savefig(bbox_inches="tight")`` (which lays the figure out twice), on figures whose tight box depends on what
is drawn: a legend placed "best" inside the axes, one outside them, a long title, a colour bar, tick labels of
two lengths, text beyond the axes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from rocky7.draw.pictures import save_tight


def _figure(kind: str) -> Figure:
    fig = Figure(figsize=(5.0, 3.5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    x = np.linspace(0.0, 7.0, 50)
    if kind == "legend-best":
        ax.plot(x, np.sin(x), label="sine")
        ax.plot(x, np.cos(x) * 3.0, label="three cosines")
        ax.legend(loc="best", fontsize=8)
        ax.set_title("a legend placed where the curves leave room")
    elif kind == "legend-outside":
        ax.plot(x, x ** 2, label="square")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        ax.set_ylabel("metres squared, a long axis label")
    elif kind == "image-colorbar":
        im = ax.imshow(np.arange(600.0).reshape(20, 30), origin="lower")
        fig.colorbar(im, ax=ax, label="height [mm]")
        ax.set_title("a colour bar: another axes in the box")
    else:  # text beyond the axes, large tick labels
        ax.plot(x, 1.0e5 * x)
        ax.text(1.15, 0.5, "a note right of the axes", transform=ax.transAxes)
        ax.set_xlabel("range [m]")
    return fig


@pytest.mark.parametrize("kind", ["legend-best", "legend-outside", "image-colorbar", "text-outside"])
def test_the_pixels_of_matplotlibs_tight_save(tmp_path: Path, kind: str) -> None:
    ref, ours = tmp_path / "ref.png", tmp_path / "ours.png"
    _figure(kind).savefig(ref, bbox_inches="tight")
    save_tight(_figure(kind), ours)
    a = np.asarray(Image.open(ref))
    b = np.asarray(Image.open(ours))
    assert a.shape == b.shape
    # the box is not the untrimmed figure's (5 x 3.5 in at 110 dpi): the trimming did happen
    assert a.shape[:2] != (385, 550)
    assert np.array_equal(a, b)


def test_other_formats_and_dpis_go_through_matplotlibs_own_tight_save(tmp_path: Path) -> None:
    fig = _figure("legend-best")
    save_tight(fig, tmp_path / "a.svg")
    save_tight(fig, tmp_path / "b.png", dpi=55)
    fig.savefig(tmp_path / "c.png", dpi=55, bbox_inches="tight")
    assert (tmp_path / "a.svg").read_text(encoding="utf-8").lstrip().startswith("<?xml")
    assert np.array_equal(np.asarray(Image.open(tmp_path / "b.png")), np.asarray(Image.open(tmp_path / "c.png")))
