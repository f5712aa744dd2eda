"""Stage 8: elevation map in the frame of the direction of travel (Fig. 8c).

A regular grid: x (ahead) from ``x_min`` to ``x_max``, y (left) from -``y_half`` to
+``y_half``, ``cell`` metres square (project choice 4 cm: a third of a wheel
diameter, several pixels per cell at the processing level out to ~1.5 m).  Each
cell holds the median height [m] (z up, 0 = the ground plane under the wheels) of
the points that fall in it, NaN where none did: unknown.  The median, not the mean:
one mismatched pixel among a cell's points does not move the cell (issue 13: on the
tuning views a mean put about 1 % of the known cells more than 10 cm off the truth,
and each such cell is a step hazard, or makes its neighbours one).

:func:`drop_unsupported` then removes the cells that no neighbour confirms (the
pipeline's last test of confidence before the hazards, Fig. 8c's "low-confidence
regions"): a wrong disparity gives a cell, or a streak of two, far above or below
the ground around it, while a rock tall enough to matter covers several cells whose
heights agree with their neighbours'.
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
    """Bin ``points`` (..., 3) [m] (NaN rows ignored) into ``grid``: the median z per cell (the mean of
    the two middle values for an even count)."""
    p = points.reshape(-1, 3)
    ok = np.isfinite(p).all(axis=1)
    p = p[ok]
    ny, nx = grid.shape
    i = np.floor((p[:, 0] - grid.x_min) / grid.cell).astype(np.int64)
    j = np.floor((p[:, 1] + grid.y_half) / grid.cell).astype(np.int64)
    inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    idx = j[inside] * nx + i[inside]
    z = p[inside, 2].astype(np.float64)
    cnt = np.bincount(idx, minlength=nx * ny)
    h = np.full(nx * ny, np.nan)
    if len(z):
        # one sort by (cell, z): each cell's points are then a run in z order, its median in the middle.  The
        # key is the cell index plus z scaled into [0, 0.5]: in float64 the default grid's 3,750 cells take 12 of
        # the 53 bits, which leaves z finer steps than a float32 has; one argsort is a fifth of a lexsort's time
        lo, span = float(z.min()), float(z.max() - z.min())
        order = np.argsort(idx + (z - lo) * (0.5 / span if span > 0 else 0.0))
        zs = z[order]
        start = np.cumsum(cnt) - cnt
        has = cnt >= max(min_points, 1)
        lo, hi = (start + (cnt - 1) // 2)[has], (start + cnt // 2)[has]
        h[has] = 0.5 * (zs[lo] + zs[hi])
    return ElevationMap(grid, h.reshape(ny, nx).astype(np.float32), cnt.reshape(ny, nx).astype(np.int32))


SUPPORT_TOLERANCE = 0.08  # [m] project choice: a neighbour within this height confirms a cell (two 4 cm cells
# of a rock's flank at 45 deg differ by 4 cm; a 16 cm rock 20 cm across rises 8 cm a cell at most)
SUPPORT_NEEDED = 2  # project choice: a cell needs this many confirming neighbours (a streak of two mismatched
# cells confirms each other once; a rock's cells, even a corner's, have two or more)
SUPPORT_REACH = 2  # [cells] project choice: the neighbours are those within two cells (a 5 x 5 block, 20 cm): a
# rock seen in a single row of cells at the edge of the view has its confirming neighbours along that row


def drop_unsupported(elev: ElevationMap, tolerance: float = SUPPORT_TOLERANCE,
                     needed: int = SUPPORT_NEEDED, reach: int = SUPPORT_REACH) -> ElevationMap:
    """``elev`` with the cells unknown (NaN) that fewer than ``needed`` of their neighbours - the cells within
    ``reach`` cells of it, (2 reach + 1)^2 - 1 of them - confirm (a known neighbour within ``tolerance`` [m] of the
    cell's height), among the cells with at least ``needed``
    known neighbours (a cell at the edge of what was seen, with fewer, is kept: nothing contradicts it).
    Chosen on recorded looks of the product batch's tuning seeds (issue 13; bench/RESULTS-stereo.md, "False
    hazards where the rover keeps them"): with the median per cell and the pipeline's uniqueness ratio 1.2 the
    hazard cells more than 10 cm from any obstacle are halved on held-out views, the obstacles found nearly
    all kept."""
    h = elev.height
    ny, nx = h.shape
    known = np.isfinite(h)
    r = int(reach)
    pad = np.pad(h, r, constant_values=np.nan)
    agree = np.zeros((ny, nx), np.int32)
    neighbours = np.zeros((ny, nx), np.int32)
    with np.errstate(invalid="ignore"):
        for dj in range(-r, r + 1):
            for di in range(-r, r + 1):
                if dj or di:
                    nb = pad[r + dj:r + dj + ny, r + di:r + di + nx]
                    neighbours += np.isfinite(nb)
                    agree += np.abs(nb - h) <= tolerance
    drop = known & (agree < needed) & (neighbours >= needed)
    if not drop.any():
        return elev
    return ElevationMap(elev.grid, np.where(drop, np.float32(np.nan), h).astype(np.float32), elev.count)
