"""Stage 7: triangulation with the calibrated model.

In the rectified left camera (pinhole f, principal point cx, cy, baseline B):
Z = f B / d, X = (u - cx) Z / f, Y = (v - cy) Z / f; then into the rover frame
through the rectification rotation and the left camera's mount, and into the
frame of the direction of travel (``travel_from_rover``: identity for the front
pair, a half turn for the rear pair).
"""

from __future__ import annotations

import numpy as np

from rocky7.rover.vision.rectify import RectifiedGeometry


def triangulate(disp: np.ndarray, geom: RectifiedGeometry, out_from_rect: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 [m] points in the frame ``out_from_rect`` (4, 4) maps to; NaN where disp is
    NaN or <= 0.  ``geom`` must be the geometry of ``disp``'s pyramid level."""
    H, W = disp.shape
    u = np.arange(W, dtype=np.float32)[None, :]
    v = np.arange(H, dtype=np.float32)[:, None]
    d = np.where(disp > 0, disp, np.nan).astype(np.float32)
    Z = np.float32(geom.f * geom.baseline) / d
    X = (u - np.float32(geom.cx)) * Z / np.float32(geom.f)
    Y = (v - np.float32(geom.cy)) * Z / np.float32(geom.f)
    R = out_from_rect[:3, :3].astype(np.float32)
    t = out_from_rect[:3, 3].astype(np.float32)
    P = np.stack([X, Y, Z], axis=-1) @ R.T + t
    return P.astype(np.float32)
