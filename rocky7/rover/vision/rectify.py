"""Stage 1: rectification from the calibrated model (undistort + rectify maps).

``cv2.fisheye.stereoRectify`` gives the rotations that make the two image planes
coplanar with rows parallel to the baseline; the rectified pinhole's focal length is
a project choice: ``RECTIFIED_HFOV = 100 deg`` horizontally.  A pinhole cannot show
the full 120 deg (the edges would be stretched without limit); 100 deg keeps 86 % of
the fisheye's resolution at the image centre and loses only the outer 10 deg on each
side, beyond the side regions' reach.  Pixels of the rectified image that fall
outside the fisheye image are flagged invalid (``valid`` mask).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

RECTIFIED_HFOV = math.radians(100.0)  # [rad] project choice, see module docstring


@dataclass(frozen=True)
class RectifiedGeometry:
    """Pinhole geometry of the rectified LEFT image at full resolution."""

    width: int
    height: int
    f: float  # [px]
    cx: float  # [px]
    cy: float  # [px]
    baseline: float  # [m]
    rect_from_left: np.ndarray = field(repr=False)  # (3, 3) rotation: original left camera -> rectified
    rover_from_left: np.ndarray = field(repr=False)  # (4, 4) mount of the left camera

    def scaled(self, level: int) -> "RectifiedGeometry":
        """Geometry of pyramid ``level`` (pyrDown halves; pixel centres move as x' = x / 2)."""
        s = 0.5**level
        return RectifiedGeometry(int(math.ceil(self.width * s)), int(math.ceil(self.height * s)), self.f * s,
                                 (self.cx + 0.5) * s - 0.5, (self.cy + 0.5) * s - 0.5, self.baseline,
                                 self.rect_from_left, self.rover_from_left)

    @property
    def rover_from_rect(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.rover_from_left[:3, :3] @ self.rect_from_left.T
        T[:3, 3] = self.rover_from_left[:3, 3]
        return T


class Rectifier:
    """Rectification maps of one calibrated pair (``rocky7.rover.calibration.PairCalibration``)."""

    def __init__(self, pair, hfov: float = RECTIFIED_HFOV) -> None:
        w, h = pair.image_size
        K1, D1 = pair.left.K, pair.left.D.reshape(4, 1)
        K2, D2 = pair.right.K, pair.right.D.reshape(4, 1)
        R1, R2, _, _, _ = cv2.fisheye.stereoRectify(K1, D1, K2, D2, (w, h), pair.R, pair.T.reshape(3, 1),
                                                    flags=cv2.CALIB_ZERO_DISPARITY)
        f = (w / 2.0) / math.tan(hfov / 2.0)
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        P = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1]], dtype=float)
        self.maps_left = cv2.fisheye.initUndistortRectifyMap(K1, D1, R1, P, (w, h), cv2.CV_16SC2)
        self.maps_right = cv2.fisheye.initUndistortRectifyMap(K2, D2, R2, P, (w, h), cv2.CV_16SC2)
        ones = np.full((h, w), 255, np.uint8)
        vl = cv2.remap(ones, *self.maps_left, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        vr = cv2.remap(ones, *self.maps_right, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        self.valid_left = vl > 0
        self.valid_right = vr > 0
        self.geometry = RectifiedGeometry(w, h, f, cx, cy, float(np.linalg.norm(pair.T)), np.asarray(R1),
                                          np.asarray(pair.rover_from_left))

    def rectify(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectified (H, W) uint8 pair; outside the fisheye image the pixels are 0 (see ``valid_*``)."""
        lr = cv2.remap(left, *self.maps_left, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        rr = cv2.remap(right, *self.maps_right, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return lr, rr
