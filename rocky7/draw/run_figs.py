"""Pictures of one mission run: the true and the estimated trajectories over the rock map.

Drawing only (matplotlib, Agg backend); the simulator and the rover never import this.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rocky7.draw.pictures import save_tight


def draw_trajectory(terrain: Any, rows: Sequence[Any], path: str | Path, *, goals: Sequence[tuple[float, float]] = (),
                    collisions: Sequence[tuple[float, float]] = (), title: str | None = None,
                    zoom: bool = True) -> None:
    """Write a PNG: rock map, true path (solid), estimated path (dashed), goals, collisions, end pose.

    ``rows`` : records with ``true_x, true_y, est_x, est_y, true_heading`` [m, rad] (trajectory.csv rows).
    ``zoom`` : frame the part of the site the run used (with a 1.5 m margin) rather than the whole site.
    """
    import matplotlib.pyplot as plt

    fig, ax = _map_figure(terrain)
    _paths(ax, terrain, rows, goals=goals, collisions=collisions, title=title, zoom=zoom)
    save_tight(fig, path)
    plt.close(fig)


# The rock map of a terrain and seed, drawn once per process for every trajectory over it (the report
# draws many runs of one terrain and seed): the figure is kept, each run's paths added, saved, removed.
_MAPS: dict[str, tuple[Any, Any, str]] = {}
MAX_SHARED_MAPS = 8


def draw_trajectory_shared(terrain: Any, rows: Sequence[Any], path: str | Path, *,
                           goals: Sequence[tuple[float, float]] = (), collisions: Sequence[tuple[float, float]] = (),
                           title: str | None = None, zoom: bool = True) -> None:
    """``draw_trajectory`` over a rock map kept from the last picture of the same terrain and seed (the
    same picture, within the anti-aliasing of a re-used canvas: tests/test_figures.py)."""
    from rocky7.draw.terrain_maps import map_view

    view = map_view(terrain)
    key = _view_key(view)
    if key not in _MAPS and len(_MAPS) >= MAX_SHARED_MAPS:
        import matplotlib.pyplot as plt

        plt.close(_MAPS.pop(next(iter(_MAPS)))[0])
    prepare_map(view)
    fig, ax, default_title = _MAPS[key]
    added = _paths(ax, view, rows, goals=goals, collisions=collisions, title=title or default_title, zoom=zoom)
    try:
        save_tight(fig, path)
    finally:
        for a in added:
            a.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()


def prepare_map(terrain: Any) -> None:
    """Draw the rock map that ``draw_trajectory_shared`` will draw the run's paths over, ahead of time
    (``rocky7 run``'s worker process does it while the run goes on)."""
    from rocky7.draw.terrain_maps import map_view

    view = map_view(terrain)
    key = _view_key(view)
    if key not in _MAPS:
        fig, ax = _map_figure(view)
        _MAPS[key] = (fig, ax, ax.get_title())


def _view_key(view: Any) -> str:
    import hashlib

    h = hashlib.sha256(repr((view.name, view.seed, view.width, view.length, view.explicit, view.lander,
                             view.lander_radius, view.start)).encode())
    for a in (view.rock_x, view.rock_y, view.rock_diameter):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


def _map_figure(terrain: Any) -> tuple[Any, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rocky7.draw.terrain_maps import draw_rock_map

    fig, ax = plt.subplots(figsize=(8.0, 7.0), dpi=120)
    draw_rock_map(terrain, ax=ax)
    return fig, ax


def _paths(ax: Any, terrain: Any, rows: Sequence[Any], *, goals: Sequence[tuple[float, float]],
           collisions: Sequence[tuple[float, float]], title: str | None, zoom: bool) -> list[Any]:
    """The run's part of a trajectory picture drawn over its rock map; the artists added."""
    added: list[Any] = []
    if title is not None:
        ax.set_title(title, fontsize=10)
    tx = np.array([r.true_x for r in rows], float)
    ty = np.array([r.true_y for r in rows], float)
    ex = np.array([r.est_x for r in rows], float)
    ey = np.array([r.est_y for r in rows], float)
    if tx.size:
        added += ax.plot(tx, ty, "-", color="#b00020", lw=1.6, label="true path", zorder=7)
        added += ax.plot(ex, ey, "--", color="#1060c0", lw=1.2, label="estimated path", zorder=7)
        h = rows[-1].true_heading
        added.append(ax.annotate("", xy=(tx[-1] + 0.3 * np.cos(h), ty[-1] + 0.3 * np.sin(h)), xytext=(tx[-1], ty[-1]),
                                 arrowprops=dict(arrowstyle="->", color="#b00020", lw=1.5), zorder=8))
    if goals:
        g = np.array(goals, float)
        added.append(ax.scatter(g[:, 0], g[:, 1], marker="x", s=60, c="#008a3a", label="goals", zorder=8))
    if collisions:
        c = np.array(collisions, float)
        added.append(ax.scatter(c[:, 0], c[:, 1], marker="*", s=90, c="#ff2000", edgecolors="k", linewidths=0.5,
                                label=f"collisions ({len(c)})", zorder=9))
    if zoom and tx.size:
        xs = np.concatenate([tx, ex] + ([np.array(goals, float)[:, 0]] if goals else []))
        ys = np.concatenate([ty, ey] + ([np.array(goals, float)[:, 1]] if goals else []))
        m = 1.5
        ax.set_xlim(max(0.0, xs.min() - m), min(terrain.width, xs.max() + m))
        ax.set_ylim(max(0.0, ys.min() - m), min(terrain.length, ys.max() + m))
    else:
        ax.set_xlim(0, terrain.width)
        ax.set_ylim(0, terrain.length)
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return added
