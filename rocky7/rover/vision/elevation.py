"""Stage 8: elevation map in the frame of the direction of travel (Fig. 8c).

A regular grid: x (ahead) from ``x_min`` to ``x_max``, y (left) from -``y_half`` to
+``y_half``, ``cell`` metres square (project choice 4 cm: a third of a wheel
diameter, several pixels per cell at the processing level out to ~1.5 m).  Each
cell holds the mean height [m] (z up, 0 = the ground plane under the wheels) of
the points that fall in it, NaN where none did: unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Grid:
    x_min: float = 0.0  # [m]
    x_max: float = 2.0  # [m]
    y_half: float = 1.5  # [m]
    cell: float = 0.04  # [m]

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx): rows along y (row 0 at y = -y_half), columns along x."""
        return (int(round(2 * self.y_half / self.cell)), int(round((self.x_max - self.x_min) / self.cell)))

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres (ny, nx) x and y [m]."""
        ny, nx = self.shape
        x = self.x_min + (np.arange(nx) + 0.5) * self.cell
        y = -self.y_half + (np.arange(ny) + 0.5) * self.cell
        return np.meshgrid(x, y)


@dataclass(frozen=True)
class ElevationMap:
    grid: Grid
    height: np.ndarray  # (ny, nx) float32 [m], NaN unknown
    count: np.ndarray  # (ny, nx) int32 points per cell


def elevation_map(points: np.ndarray, grid: Grid, min_points: int = 1) -> ElevationMap:
    """Bin ``points`` (..., 3) [m] (NaN rows ignored) into ``grid``: mean z per cell."""
    p = points.reshape(-1, 3)
    ok = np.isfinite(p).all(axis=1)
    p = p[ok]
    ny, nx = grid.shape
    i = np.floor((p[:, 0] - grid.x_min) / grid.cell).astype(np.int64)
    j = np.floor((p[:, 1] + grid.y_half) / grid.cell).astype(np.int64)
    inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    idx = j[inside] * nx + i[inside]
    cnt = np.bincount(idx, minlength=nx * ny)
    s = np.bincount(idx, weights=p[inside, 2], minlength=nx * ny)
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.where(cnt >= min_points, s / np.maximum(cnt, 1), np.nan)
    return ElevationMap(grid, h.reshape(ny, nx).astype(np.float32), cnt.reshape(ny, nx).astype(np.int32))
