"""Designation by interactive stereo correlation of a pair of lander images (paper section 4.2, Fig. 5).

The operator points at a pixel (u, v) of a LEFT lander image; this module finds the 3-D point it sees
from the lander pair's calibrated model alone (``rocky7/data/lander_camera_model.json``), never from
the terrain:

1. the click is rectified exactly: ``cv2.fisheye.undistortPoints`` gives its rectified position, and
   the rectified pinhole's principal point is shifted by the fraction of a pixel that puts the click
   on a whole pixel (both eyes shifted alike, so the rows stay epipolar and the disparity unchanged);
2. both images are rectified with those maps, band-passed (``rocky7.rover.vision.bandpass``), and a
   strip of rows around the click is correlated along the epipolar line with the project's matcher
   (``rocky7.rover.vision.match``: SAD over ``WINDOW`` x ``WINDOW``, disparities 0 .. ``MAX_DISP`` - 1);
3. the rover pipeline's three confidence tests (``rocky7.rover.vision.confidence``: texture,
   left-right consistency, uniqueness) decide whether the match is kept; the parabola through the
   costs at d - 1, d, d + 1 gives the sub-pixel disparity (``rocky7.rover.vision.subpixel``);
4. triangulation (Z = f B / d) in the rectified frame, then through the left eye's mount on the head
   and the head's known pointing into site coordinates.

Expected error.  The disparity's uncertainty ``SIGMA_DISPARITY`` [px] (project choice: the sub-pixel
estimate's scatter, measured in bench/bench_designation.py; bench/RESULTS-designation.md) moves the point
along its ray by r * sigma_d / d, the calibration's scale ``SIGMA_SCALE`` by r * sigma_s; a pixel's own
uncertainty ``SIGMA_PIXEL`` and the pair's pointing ``SIGMA_POINTING`` move it across by
r * sqrt((sigma_px / f)^2 + sigma_p^2).  ``Designation.error_m`` is twice the combined standard deviation,
2 sqrt(s_along^2 + 2 s_across^2) (about 95 % for a near-Gaussian error; measured: 86-98 % per range).

Refusals name the reason: a click outside the image, a point whose window leaves the rectified image,
too little texture (the sky, a featureless patch), no match inside the search range (closer than
``f B / (MAX_DISP - 1)``), a match that fails the left-right check, an ambiguous match, or a disparity
too small to range (the horizon).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from rocky7.errors import UserError
from rocky7.rover.vision.bandpass import bandpass
from rocky7.rover.vision.confidence import left_right_check, texture_mask, uniqueness_mask
from rocky7.rover.vision.match import match
from rocky7.rover.vision.subpixel import subpixel

# [px] project choice: of 7..15, 11 to 15 range alike (bench/RESULTS-designation.md); 11 fattens rocks least
WINDOW = 11
MAX_DISP = 128  # [px] the matcher's maximum: ranges down to f B / 127 = 1.2 m (the panorama starts at 1.7 m)
SIGMA_LO, SIGMA_HI = 0.6, 3.0  # [px] band-pass, as the rover pipeline's
MIN_VAR = 2.0  # [DN^2] texture test on the band-passed image, as the rover pipeline's
UNIQUENESS = 1.1  # best * ratio < second best, as the rover pipeline's
LR_TOL = 1  # [px]
MIN_DISPARITY = 1.0  # [px] project choice: below it (ranges beyond ~150 m) a point is not ranged
SIGMA_DISPARITY = 0.3  # [px] project choice, see module docstring (measured: bench/RESULTS.md)
SIGMA_PIXEL = 0.5  # [px] where the operator's pixel really is
SIGMA_SCALE = 0.003  # [-] project choice: the calibrated pair's scale (focal length x baseline), measured 0.3 % off
SIGMA_POINTING = 0.0015  # [rad] project choice: the pair's common pointing, which the target cannot calibrate
#                          (the true left eye's centre is 1.5 px, 1.5 mrad, off: rocky7.world.lander_camera)
HALF = WINDOW // 2


@dataclass(frozen=True)
class Designation:
    """A designated point in site coordinates [m] with its expected error."""

    frame: int
    u: float  # [px] the click in the left image
    v: float
    x: float  # [m] site
    y: float
    z: float
    range_m: float  # [m] from the left eye
    disparity_px: float
    error_m: float  # [m] expected error (2 sigma), see module docstring
    sigma_range_m: float  # [m] 1 sigma along the line of sight (disparity and calibrated scale)
    confidence: float  # 1 - best / second-best cost (0: ambiguous, 1: unique)

    def to_dict(self) -> dict[str, Any]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.__dict__.items()} | {"ok": True}


@dataclass(frozen=True)
class Refusal:
    frame: int
    u: float
    v: float
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {"ok": False, "frame": self.frame, "u": self.u, "v": self.v, "reason": self.reason}


def load_lander_model(path: str | Path | None = None) -> Any:
    """The lander pair's ``PairCalibration`` from its model file (``rocky7 calibrate --lander``)."""
    from rocky7.rover.calibration import load_model
    from rocky7.world.lander_camera import LANDER_MODEL_PATH

    model = load_model(path if path is not None else LANDER_MODEL_PATH)
    if "lander" not in model:
        raise UserError(f"{path or LANDER_MODEL_PATH}: no 'lander' pair in the camera model",
                        hint="run `rocky7 calibrate --lander`")
    return model["lander"]


class LanderStereo:
    """The lander pair as the operators know it: the calibrated model and its rectification."""

    def __init__(self, pair: Any | None = None) -> None:
        from rocky7.world.lander_camera import LANDER_HFOV

        self.pair = pair if pair is not None else load_lander_model()
        w, h = self.pair.image_size
        self.size = (w, h)
        K1, D1 = self.pair.left.K, self.pair.left.D.reshape(4, 1)
        K2, D2 = self.pair.right.K, self.pair.right.D.reshape(4, 1)
        self.R1, self.R2, _, _, _ = cv2.fisheye.stereoRectify(K1, D1, K2, D2, (w, h), self.pair.R,
                                                              self.pair.T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY)
        self.f = (w / 2.0) / math.tan(LANDER_HFOV / 2.0)  # rectified pinhole: the lens's own field of view
        self.cx, self.cy = (w - 1) / 2.0, (h - 1) / 2.0
        self.baseline = float(np.linalg.norm(self.pair.T))
        self.head_from_left = np.asarray(self.pair.rover_from_left)  # the model file's mount: head frame

    def _maps(self, cx: float, cy: float) -> tuple[tuple, tuple]:
        P = np.array([[self.f, 0, cx], [0, self.f, cy], [0, 0, 1]], dtype=float)
        ml = cv2.fisheye.initUndistortRectifyMap(self.pair.left.K, self.pair.left.D.reshape(4, 1), self.R1, P,
                                                 self.size, cv2.CV_32FC1)
        mr = cv2.fisheye.initUndistortRectifyMap(self.pair.right.K, self.pair.right.D.reshape(4, 1), self.R2, P,
                                                 self.size, cv2.CV_32FC1)
        return ml, mr

    def rectified_point(self, u: float, v: float) -> tuple[float, float]:
        """Where raw left pixel (u, v) falls in the rectified left image (principal point cx, cy)."""
        P = np.array([[self.f, 0, self.cx], [0, self.f, self.cy], [0, 0, 1]], dtype=float)
        pt = cv2.fisheye.undistortPoints(np.array([[[u, v]]], np.float64), self.pair.left.K,
                                         self.pair.left.D.reshape(4, 1), R=self.R1, P=P)
        return float(pt[0, 0, 0]), float(pt[0, 0, 1])

    def site_from_rect(self, site_from_head: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        site_from_left = np.asarray(site_from_head) @ self.head_from_left
        T[:3, :3] = site_from_left[:3, :3] @ self.R1.T
        T[:3, 3] = site_from_left[:3, 3]
        return T

    def designate(self, left: np.ndarray, right: np.ndarray, site_from_head: np.ndarray, u: float, v: float,
                  frame: int = 0) -> Designation | Refusal:
        """The 3-D point seen at raw left pixel (``u``, ``v``), or the reason there is none."""
        w, h = self.size

        def refuse(reason: str) -> Refusal:
            return Refusal(frame, float(u), float(v), reason)

        if not (math.isfinite(u) and math.isfinite(v)) or not (-0.5 <= u <= w - 0.5 and -0.5 <= v <= h - 0.5):
            return refuse(f"pixel ({u:g}, {v:g}) is outside the {w} x {h} image")
        ur, vr = self.rectified_point(u, v)
        iu, iv = int(round(ur)), int(round(vr))
        if not (HALF <= iu < w - HALF and HALF <= iv < h - HALF):
            return refuse("the point is at the image's edge: its correlation window leaves the image "
                          "(designate it in the neighbouring frame)")
        cx, cy = self.cx + (iu - ur), self.cy + (iv - vr)  # the click on a whole rectified pixel
        (mlx, mly), (mrx, mry) = self._maps(cx, cy)
        r0, r1 = iv - HALF - 3, iv + HALF + 4  # the strip of rows the window and the band-pass need
        r0c, r1c = max(r0, 0), min(r1, h)
        sl = slice(r0c, r1c)
        rl = cv2.remap(left, mlx[sl], mly[sl], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        rr = cv2.remap(right, mrx[sl], mry[sl], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        ones = np.full(left.shape, 255, np.uint8)
        vl = cv2.remap(ones, mlx[sl], mly[sl], cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
        vr_ = cv2.remap(ones, mrx[sl], mry[sl], cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
        bl, br = bandpass(rl, SIGMA_LO, SIGMA_HI), bandpass(rr, SIGMA_LO, SIGMA_HI)
        row = iv - r0c
        if not bool(texture_mask(bl, WINDOW, MIN_VAR)[row, iu]):
            return refuse("too little texture to correlate there (featureless ground or sky): designate a "
                          "textured point nearby")
        m = match(bl, br, MAX_DISP, WINDOW, vl, vr_)
        d_int = int(m.disparity[row, iu])
        if d_int < 0:
            return refuse(f"no match along the epipolar line: the point is closer than "
                          f"{self.f * self.baseline / (MAX_DISP - 1):.1f} m or its match leaves the right image")
        if d_int >= MAX_DISP - 1:
            return refuse(f"the best match is at the end of the search range ({MAX_DISP - 1} px): the point is too "
                          "close to range")
        if not bool(left_right_check(m.disparity, m.disparity_right, LR_TOL)[row, iu]):
            return refuse("no consistent match: the right image's match points elsewhere (occlusion, a repeated "
                          "pattern, or the point is outside the right image)")
        if not bool(uniqueness_mask(m.best, m.second, m.disparity, UNIQUENESS)[row, iu]):
            return refuse("ambiguous match: another disparity correlates almost as well")
        d = float(subpixel(m, np.ones_like(m.disparity, bool))[row, iu])
        if not d >= MIN_DISPARITY:
            return refuse(f"disparity {d:.2f} px is too small to range (the horizon)")
        Z = self.f * self.baseline / d
        Pr = np.array([(iu - cx) * Z / self.f, (iv - cy) * Z / self.f, Z, 1.0])
        P = self.site_from_rect(site_from_head) @ Pr
        r = float(np.linalg.norm(Pr[:3]))
        s_range = r * math.hypot(SIGMA_DISPARITY / d, SIGMA_SCALE)
        s_lat = r * math.hypot(SIGMA_PIXEL / self.f, SIGMA_POINTING)
        second = float(m.second[row, iu])
        conf = 1.0 if second >= 1e29 else max(0.0, 1.0 - float(m.best[row, iu]) / max(second, 1e-9))
        return Designation(frame, float(u), float(v), float(P[0]), float(P[1]), float(P[2]), r, d,
                           2.0 * math.sqrt(s_range**2 + 2 * s_lat**2), s_range, conf)


@dataclass(frozen=True)
class Reconstruction:
    """The operators' top view: an elevation map of the site from every panorama frame's stereo."""

    height: np.ndarray  # (ny, nx) float32 [m], row 0 at y = 0, NaN unknown
    cell: float  # [m]
    points: int  # triangulated points used


MAX_TOP_SIGMA = 0.5  # [m] project choice: points ranged worse than this (beyond ~16 m) stay off the top view


def reconstruct(stereo: LanderStereo, frames: list[Any], width: float, length: float, cell: float = 0.1
                ) -> Reconstruction:
    """Match every frame whole (the designation's stages on the full images), triangulate the confident
    pixels whose range is known to ``MAX_TOP_SIGMA`` into site coordinates, drop the gross mismatches
    (heights no yard has) and take the median height of each cell (robust to the rest)."""
    from rocky7.rover.vision.confidence import confident
    from rocky7.rover.vision.rectify import RectifiedGeometry
    from rocky7.rover.vision.triangulate import triangulate

    (mlx, mly), (mrx, mry) = stereo._maps(stereo.cx, stereo.cy)
    ones = np.full((stereo.size[1], stereo.size[0]), 255, np.uint8)
    vl = cv2.remap(ones, mlx, mly, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
    vr = cv2.remap(ones, mrx, mry, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0) > 0
    geom = RectifiedGeometry(stereo.size[0], stereo.size[1], stereo.f, stereo.cx, stereo.cy, stereo.baseline,
                             stereo.R1, stereo.head_from_left)
    # sigma_r = r sigma_d / d and r ~ f B / d: a disparity below sqrt(f B sigma_d / MAX_TOP_SIGMA) ranges worse
    d_min = max(MIN_DISPARITY, math.sqrt(stereo.f * stereo.baseline * SIGMA_DISPARITY / MAX_TOP_SIGMA))
    pts = []
    for fr in frames:
        rl = cv2.remap(fr.left, mlx, mly, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        rr = cv2.remap(fr.right, mrx, mry, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        bl, br = bandpass(rl, SIGMA_LO, SIGMA_HI), bandpass(rr, SIGMA_LO, SIGMA_HI)
        m = match(bl, br, MAX_DISP, WINDOW, vl, vr)
        conf = confident(m, bl, window=WINDOW, min_var=MIN_VAR, ratio=UNIQUENESS, lr_tol=LR_TOL)
        conf &= m.disparity < MAX_DISP - 1
        disp = subpixel(m, conf)
        disp[~(disp >= d_min)] = np.nan
        pts.append(triangulate(disp, geom, stereo.site_from_rect(fr.site_from_head)).reshape(-1, 3))
    P = np.concatenate(pts) if pts else np.zeros((0, 3), np.float32)
    P = P[np.isfinite(P).all(axis=1)]
    if frames:  # gross mismatches: nothing in the yard lies a metre below the lander's ground or 1.5 m above it
        from rocky7.world.lander_camera import LANDER_MAST_HEIGHT

        z0 = float(frames[0].site_from_head[2, 3]) - LANDER_MAST_HEIGHT
        P = P[(P[:, 2] > z0 - 1.0) & (P[:, 2] < z0 + 1.5)]
    nx, ny = int(round(width / cell)), int(round(length / cell))
    i = np.floor(P[:, 0] / cell).astype(np.int64)
    j = np.floor(P[:, 1] / cell).astype(np.int64)
    inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    idx, z = j[inside] * nx + i[inside], P[inside, 2]
    # the median of each cell: sort by (cell, height), take the middle of each cell's run
    order = np.lexsort((z, idx))
    idx, z = idx[order], z[order]
    cnt = np.bincount(idx, minlength=nx * ny)
    start = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    height = np.full(nx * ny, np.nan, np.float32)
    has = cnt > 0
    height[has] = z[start[has] + cnt[has] // 2]
    return Reconstruction(height.reshape(ny, nx), cell, int(inside.sum()))
