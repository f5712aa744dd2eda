"""What the planner's page shows of the site: the lander's panorama, the top view the operators
reconstruct from it, and (only when asked, labelled "truth") the ground truth.

One :class:`PlannerSite` per server: the terrain of the mission (its ``terrain``, ``seed``, ``lander`` and
``start`` settings, or the command line's), the panorama rendered once with one seeded Generator
(``rocky7.world.lander_camera``), every frame's stereo reconstructed into an elevation map
(``rocky7.gctl.designate.reconstruct``).  The terrain itself is used only to render the images and, for
the truth toggle, to draw its heights: designation and the top view see the images and the calibrated
model alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from rocky7.gctl.designate import Designation, LanderStereo, Reconstruction, Refusal, reconstruct

TOP_CELL = 0.1  # [m] project choice: the top view's cell, about the stereo's height error at 6 m
TOP_SCALE = 3  # [screen px per cell] the top view's PNG
UNKNOWN_DN = 48  # grey of cells no stereo point fell in


@dataclass(frozen=True)
class SiteInfo:
    terrain: str
    seed: int
    width: float  # [m]
    length: float
    lander: tuple[float, float]
    start: tuple[float, float]


def _png(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover - OpenCV always encodes a uint8 image
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def height_picture(height: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(ny * s, nx * s, 3) uint8 BGR, north up: heights coloured from ``lo`` to ``hi`` [m] (viridis) and
    hill-shaded; NaN cells grey."""
    h = np.asarray(height, np.float64)
    known = np.isfinite(h)
    hf = np.where(known, h, np.nanmedian(h) if known.any() else 0.0)
    gy, gx = np.gradient(hf, TOP_CELL)
    shade = np.clip(0.75 + 0.25 * (-gx - gy) / np.sqrt(1 + gx * gx + gy * gy) * 2.0, 0.45, 1.0)
    t = np.clip((hf - lo) / max(hi - lo, 1e-6), 0, 1)
    col = cv2.applyColorMap((t * 255).astype(np.uint8), cv2.COLORMAP_VIRIDIS).astype(np.float64)
    col *= shade[..., None]
    col[~known] = UNKNOWN_DN
    img = np.clip(col, 0, 255).astype(np.uint8)[::-1]  # row 0 is y = 0: flip so north is up
    return cv2.resize(img, (img.shape[1] * TOP_SCALE, img.shape[0] * TOP_SCALE), interpolation=cv2.INTER_NEAREST)


class PlannerSite:
    """The panorama, the operators' top view and the designation service for one terrain."""

    def __init__(self, terrain: Any, info: SiteInfo, *, seed: int, stereo: LanderStereo | None = None,
                 sun_time: float | None = None, pointings: list[tuple[float, float]] | None = None) -> None:
        """``pointings``: (azimuth, elevation) [rad] of the frames to take (default the whole panorama,
        ``rocky7.world.lander_camera.panorama_pointings``; tests take a few)."""
        from rocky7.world.lander_camera import LANDER_HFOV, LANDER_WIDTH, capture_panorama

        self.terrain = terrain
        self.info = info
        self.stereo = stereo if stereo is not None else LanderStereo()
        # one Generator for the panorama's sensor noise, seeded by the terrain's seed (a seed reproduces it)
        self.frames = capture_panorama(terrain, rng=np.random.default_rng(seed), sun_time=sun_time,
                                       pointings=pointings)
        self.ifov = LANDER_HFOV / LANDER_WIDTH
        self.recon: Reconstruction = reconstruct(self.stereo, self.frames, terrain.width, terrain.length, TOP_CELL)
        known = self.recon.height[np.isfinite(self.recon.height)]
        self.h_lo, self.h_hi = (float(np.percentile(known, 2)), float(np.percentile(known, 98))) if known.size \
            else (-0.1, 0.1)
        self.h_hi = max(self.h_hi, self.h_lo + 0.2)
        self._pngs: dict[str, bytes] = {}

    # ------------------------------------------------------------------ pictures

    def frame_png(self, i: int) -> bytes:
        key = f"frame{i}"
        if key not in self._pngs:
            self._pngs[key] = _png(self.frames[i].left)
        return self._pngs[key]

    def top_png(self) -> bytes:
        if "top" not in self._pngs:
            self._pngs["top"] = _png(height_picture(self.recon.height, self.h_lo, self.h_hi))
        return self._pngs["top"]

    def truth_png(self) -> bytes:
        """The ground truth's heights on the same grid and colours (evaluation only: the "truth" toggle)."""
        if "truth" not in self._pngs:
            t = self.terrain
            ny, nx = int(round(t.length / TOP_CELL)), int(round(t.width / TOP_CELL))
            h = cv2.resize(np.asarray(t.heights, np.float32), (nx, ny), interpolation=cv2.INTER_AREA)
            self._pngs["truth"] = _png(height_picture(h, self.h_lo, self.h_hi))
        return self._pngs["truth"]

    # ------------------------------------------------------------------ geometry

    def frames_json(self) -> list[dict[str, Any]]:
        return [{"index": f.index, "azimuth_deg": math.degrees(f.azimuth), "elevation_deg": math.degrees(f.elevation),
                 "width": int(f.left.shape[1]), "height": int(f.left.shape[0])} for f in self.frames]

    def designate(self, frame: int, u: float, v: float) -> Designation | Refusal:
        f = self.frames[frame]
        return self.stereo.designate(f.left, f.right, f.site_from_head, u, v, frame=frame)

    def project(self, x: float, y: float) -> list[dict[str, Any]]:
        """Where the ground point at (x, y) shows in the frames' left images, by the calibrated model:
        [{frame, u, v}] for every frame it falls in.  Its height is the operators' top view's (the
        reconstruction's), 0 where unknown."""
        r, c = int(y / TOP_CELL), int(x / TOP_CELL)
        h = self.recon.height
        z = float(h[r, c]) if 0 <= r < h.shape[0] and 0 <= c < h.shape[1] and np.isfinite(h[r, c]) else 0.0
        K, D = self.stereo.pair.left.K, self.stereo.pair.left.D.reshape(4, 1)
        w, hgt = self.stereo.size
        out = []
        for f in self.frames:
            T = np.linalg.inv(f.site_from_head @ self.stereo.head_from_left)
            p = T[:3, :3] @ np.array([x, y, z]) + T[:3, 3]
            if p[2] <= 0.1:
                continue
            uv = cv2.fisheye.projectPoints(p.reshape(1, 1, 3), np.zeros(3), np.zeros(3), K, D)[0].reshape(2)
            if 0 <= uv[0] <= w - 1 and 0 <= uv[1] <= hgt - 1:
                out.append({"frame": f.index, "u": round(float(uv[0]), 2), "v": round(float(uv[1]), 2)})
        return out
