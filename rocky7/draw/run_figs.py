"""Pictures of one mission run: the true and the estimated trajectories over the rock map.

Drawing only (matplotlib, Agg backend); the simulator and the rover never import this.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def draw_trajectory(terrain: Any, rows: Sequence[Any], path: str | Path, *, goals: Sequence[tuple[float, float]] = (),
                    collisions: Sequence[tuple[float, float]] = (), title: str | None = None,
                    zoom: bool = True) -> None:
    """Write a PNG: rock map, true path (solid), estimated path (dashed), goals, collisions, end pose.

    ``rows`` : records with ``true_x, true_y, est_x, est_y, true_heading`` [m, rad] (trajectory.csv rows).
    ``zoom`` : frame the part of the site the run used (with a 1.5 m margin) rather than the whole site.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rocky7.draw.terrain_maps import draw_rock_map

    tx = np.array([r.true_x for r in rows], float)
    ty = np.array([r.true_y for r in rows], float)
    ex = np.array([r.est_x for r in rows], float)
    ey = np.array([r.est_y for r in rows], float)
    fig, ax = plt.subplots(figsize=(8.0, 7.0), dpi=120)
    draw_rock_map(terrain, ax=ax, title=title)
    if tx.size:
        ax.plot(tx, ty, "-", color="#b00020", lw=1.6, label="true path", zorder=7)
        ax.plot(ex, ey, "--", color="#1060c0", lw=1.2, label="estimated path", zorder=7)
        h = rows[-1].true_heading
        ax.annotate("", xy=(tx[-1] + 0.3 * np.cos(h), ty[-1] + 0.3 * np.sin(h)), xytext=(tx[-1], ty[-1]),
                    arrowprops=dict(arrowstyle="->", color="#b00020", lw=1.5), zorder=8)
    if goals:
        g = np.array(goals, float)
        ax.scatter(g[:, 0], g[:, 1], marker="x", s=60, c="#008a3a", label="goals", zorder=8)
    if collisions:
        c = np.array(collisions, float)
        ax.scatter(c[:, 0], c[:, 1], marker="*", s=90, c="#ff2000", edgecolors="k", linewidths=0.5,
                   label=f"collisions ({len(c)})", zorder=9)
    if zoom and tx.size:
        xs = np.concatenate([tx, ex] + ([np.array(goals, float)[:, 0]] if goals else []))
        ys = np.concatenate([ty, ey] + ([np.array(goals, float)[:, 1]] if goals else []))
        m = 1.5
        ax.set_xlim(max(0.0, xs.min() - m), min(terrain.width, xs.max() + m))
        ax.set_ylim(max(0.0, ys.min() - m), min(terrain.length, ys.max() + m))
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
