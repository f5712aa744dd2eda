"""Pictures of a terrain: the rock map (like the paper's Fig. 12) and a shaded-relief height map.

Drawing only (matplotlib, Agg backend); the terrain itself never imports this.
``draw_rock_map`` can also draw into an existing axes, so trajectory plots
(issue 5) and reports (issue 7) put paths over the same map.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from rocky7 import constants as C
from rocky7.draw.pictures import save_tight

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from rocky7.world.terrain import Terrain


def size_bins(d_max: float) -> list[tuple[float, float]]:
    """[m] the paper's size bins (Fig. 12: 0-7.5, 7.5-15, 15-30, 30-60 cm) plus one bin above 60 cm
    when the terrain's rocks can be larger."""
    edges = list(C.ROCK_SIZE_BINS)
    bins = list(zip(edges[:-1], edges[1:]))
    if d_max > edges[-1] + 1e-12:
        bins.append((edges[-1], float(d_max)))
    return bins


def bin_label(lo: float, hi: float) -> str:
    if hi > C.ROCK_SIZE_BINS[-1] + 1e-12:
        return f">= {lo * 100:g} cm"
    return f"{lo * 100:g}-{hi * 100:g} cm"


@dataclass(frozen=True)
class RockMapView:
    """What a rock map shows of a terrain, and no more: small enough to hand to another process
    (rocky7.draw.pictures) where the terrain's grids and meshes (tens of MB) are not needed."""

    name: str
    seed: int
    width: float  # [m]
    length: float  # [m]
    rock_x: np.ndarray  # (n,) [m]
    rock_y: np.ndarray  # (n,) [m]
    rock_diameter: np.ndarray  # (n,) [m]
    explicit: tuple[tuple[float, float, float], ...]  # (x, y, diameter) [m] of the rocks the terrain file placed
    lander: tuple[float, float]
    lander_radius: float  # [m]
    start: tuple[float, float]

    # a recording's values (rocky7/draw/recorded.py) within what a terrain file may describe (1000 m)
    RECORDED_LIMITS: ClassVar[dict[str, tuple[float, float]]] = {"width": (0.0, 1000.0), "length": (0.0, 1000.0)}


def map_view(terrain: "Terrain | RockMapView") -> RockMapView:
    """The rock map's view of a terrain (a view is returned as it is)."""
    if isinstance(terrain, RockMapView):
        return terrain
    return RockMapView(
        name=terrain.name, seed=int(terrain.seed), width=float(terrain.width), length=float(terrain.length),
        rock_x=np.asarray(terrain.rock_x, float), rock_y=np.asarray(terrain.rock_y, float),
        rock_diameter=np.asarray(terrain.rock_diameter, float),
        explicit=tuple((float(r.x), float(r.y), float(r.diameter)) for r in terrain.rocks if r.explicit),
        lander=(float(terrain.lander[0]), float(terrain.lander[1])), lander_radius=float(terrain.lander_radius),
        start=(float(terrain.start[0]), float(terrain.start[1])))


# icon per size bin: marker, face colour, size in points (paper Fig. 12 uses one icon per bin)
_ICONS = [
    ("o", "#8c6d46", 2.0),
    ("o", "#5a3d1e", 4.5),
    ("^", "#2f2f7f", 7.0),
    ("s", "#a01818", 10.0),
    ("D", "#000000", 14.0),
]


def _on_map(terrain: "Terrain | RockMapView", x: float, y: float) -> bool:
    """Whether a label at (x, y) falls on the site (labels off it are not drawn)."""
    return 0.0 <= x <= terrain.width and 0.0 <= y <= terrain.length


def draw_rock_map(terrain: "Terrain | RockMapView", path: str | Path | None = None, *, ax: Axes | None = None,
                  title: str | None = None) -> Axes:
    """Rocks by size bin on a 1 m grid, lander and rover start marked; writes PNG when ``path`` is given.
    ``terrain``: a Terrain or its ``map_view``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    terrain = map_view(terrain)
    own = ax is None
    if own:
        aspect = terrain.length / terrain.width
        fig, ax = plt.subplots(figsize=(7.2, min(7.2 * aspect * 0.82 + 0.6, 14)), dpi=130)
    W, L = terrain.width, terrain.length
    ax.set_xlim(0, W)
    ax.set_ylim(0, L)
    ax.set_aspect("equal")
    ax.set_xticks(np.arange(0, W + 1e-9, 1.0), minor=True)
    ax.set_yticks(np.arange(0, L + 1e-9, 1.0), minor=True)
    ax.set_xticks(np.arange(0, W + 1e-9, 5.0))
    ax.set_yticks(np.arange(0, L + 1e-9, 5.0))
    ax.grid(which="minor", color="#c8c8c8", linewidth=0.5)
    ax.grid(which="major", color="#a0a0a0", linewidth=0.8)
    ax.set_axisbelow(True)
    ax.set_facecolor("#fbf7ef")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    d = terrain.rock_diameter
    bins = size_bins(max(float(d.max()) if d.size else 0.0, C.ROCK_SIZE_BINS[-1]))
    handles = []
    for (lo, hi), (marker, colour, size) in zip(bins, _ICONS):
        sel = (d >= lo) & (d < hi) if hi < bins[-1][1] else (d >= lo)
        h = ax.scatter(terrain.rock_x[sel], terrain.rock_y[sel], s=size ** 2 / 2.0, marker=marker, c=colour,
                       edgecolors="none", label=f"{bin_label(lo, hi)} ({int(sel.sum())})", zorder=3)
        handles.append(h)
    ex = terrain.explicit
    if ex:
        for x, y, diameter in ex:
            ax.add_patch(Circle((x, y), diameter / 2, fill=False, ec="#d07000", lw=1.2, zorder=4))
        handles.append(ax.scatter([], [], s=60, marker="o", facecolors="none", edgecolors="#d07000",
                                  label=f"explicit rocks ({len(ex)})"))
    # a lander or start off the site (a small test site with the default positions) is clipped to the
    # axes, so the tight bounding box of the saved picture stays the map's
    lx, ly = terrain.lander
    ax.add_patch(Circle((lx, ly), terrain.lander_radius, fc="#9ec9ff", ec="#1f4e9a", lw=1.5, alpha=0.9, zorder=5))
    if _on_map(terrain, lx, ly):
        ax.text(lx, ly, "lander", ha="center", va="center", fontsize=7, color="#0b2a5c", zorder=6, clip_on=True)
    sx, sy = terrain.start
    vl, vw = C.VEHICLE_LENGTH, C.VEHICLE_WIDTH
    ax.add_patch(Rectangle((sx - vw / 2, sy - vl / 2), vw, vl, fc="#ffd27f", ec="#8a5a00", lw=1.2, zorder=5))
    if _on_map(terrain, sx, sy):
        ax.text(sx + vw / 2 + 0.15, sy, "start", ha="left", va="center", fontsize=7, color="#5a3a00", zorder=6,
                clip_on=True)
    handles.append(ax.scatter([], [], s=80, marker="o", c="#9ec9ff", edgecolors="#1f4e9a", label="lander"))
    handles.append(ax.scatter([], [], s=60, marker="s", c="#ffd27f", edgecolors="#8a5a00", label="rover start"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False,
              title="rock diameter (count)", title_fontsize=8, markerscale=1.0)
    ax.set_title(title or f"{terrain.name}, seed {terrain.seed}: {terrain.rock_x.size} rocks, 1 m grid",
                 fontsize=10)
    if own and path is not None:
        fig = ax.figure
        save_tight(fig, path)
        plt.close(fig)
    return ax


def draw_relief(terrain: Terrain, path: str | Path, *, max_pixels: int = 2_000_000) -> None:
    """Shaded-relief height map (sun from the north-west, 45 deg up) coloured by height, with a colour bar.

    Grids larger than ``max_pixels`` are drawn from a strided subsample (the
    picture has fewer pixels than that anyway).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import cm
    from matplotlib.colors import LightSource, Normalize

    h = np.asarray(terrain.heights, dtype=float)
    step = int(np.ceil(np.sqrt(h.size / max_pixels))) if h.size > max_pixels else 1
    h = h[::step, ::step]
    res = terrain.resolution * step
    # colour spans the soil and the low rocks; the tallest rocks saturate (colour bar "extend=max")
    lo, hi = float(h.min()), float(np.percentile(h, 99.9))
    if hi - lo < 1e-6:
        lo, hi = lo - 0.01, hi + 0.01
    norm = Normalize(vmin=lo * 100, vmax=hi * 100)
    cmap = plt.get_cmap("copper")
    ls = LightSource(azdeg=315, altdeg=45)
    aspect = terrain.length / terrain.width
    fig, ax = plt.subplots(figsize=(6.4, min(6.4 * aspect * 0.85 + 0.6, 14)), dpi=130)
    # shade() treats row 0 as the top of the image; origin="lower" puts y = 0 (south) at the bottom,
    # so shade a flipped copy to keep the light from the north-west in the picture.
    rgb = ls.shade(h[::-1] * 100, cmap=cmap, norm=norm, vert_exag=1.0, dx=res * 100, dy=res * 100,
                   blend_mode="soft")[::-1]
    ax.imshow(rgb, origin="lower", extent=(0, terrain.width, 0, terrain.length), interpolation="bilinear")
    lx, ly = terrain.lander
    ax.add_patch(plt.Circle((lx, ly), terrain.lander_radius, fill=False, ec="#9ec9ff", lw=1.2, ls="--"))
    if _on_map(terrain, lx, ly):
        ax.text(lx, ly, "lander", ha="center", va="center", fontsize=6, color="#9ec9ff", clip_on=True)
    if _on_map(terrain, *terrain.start):
        ax.plot(*terrain.start, marker="+", color="#9ec9ff", ms=8)
    ax.set_xlim(0, terrain.width)  # the site, whatever lies off it
    ax.set_ylim(0, terrain.length)
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_title(f"{terrain.name}, seed {terrain.seed}: shaded relief ({terrain.resolution * 100:g} cm grid)",
                 fontsize=10)
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    cb = fig.colorbar(sm, ax=ax, fraction=0.05, pad=0.03, extend="max" if float(h.max()) > hi else "neither")
    cb.set_label("height [cm]")
    save_tight(fig, path)
    plt.close(fig)
