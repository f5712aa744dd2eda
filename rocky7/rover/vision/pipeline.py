"""The whole onboard stereo pipeline (paper section 4.4, Fig. 8): images in, classification out.

``StereoPipeline(end)`` loads the CALIBRATED model (``rocky7/data/camera_model.json``
unless given another) and runs the stages of this package on one image pair.

Bad input never crashes and never reads as clear: an image of the wrong shape or
type, a black image, a saturated image, or a view where too few pixels pass the
confidence tests (sky, featureless ground, a camera outside the site looking at
nothing) give ``ObstacleClassification.all_unknown(reason)``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from rocky7.world.readings import ObstacleClassification
from rocky7.rover.vision.bandpass import bandpass
from rocky7.rover.vision.classify import Regions, classify_within, field_of_view, region_masks
from rocky7.rover.vision.confidence import confident
from rocky7.rover.vision.elevation import (SUPPORT_NEEDED, SUPPORT_REACH, SUPPORT_TOLERANCE, ElevationMap, Grid,
                                          drop_unsupported, elevation_map)
from rocky7 import constants as C
from rocky7.rover.vision.hazards import RIM_HEIGHT, RIM_REACH, STEREO_HEIGHT_ALLOWANCE, HazardMap, hazard_map
from rocky7.rover.vision.match import match
from rocky7.rover.vision.pyramid import pyramid, reduce_mask
from rocky7.rover.vision.rectify import RectifiedGeometry, Rectifier
from rocky7.rover.vision.subpixel import subpixel
from rocky7.rover.vision.triangulate import triangulate


def _percentile_below(img: np.ndarray, hist: np.ndarray, q: float, limit: float) -> bool:
    """``np.percentile(img, q) < limit`` for a uint8 image, from its histogram ``hist`` (256 counts).

    The percentile lies between the sorted values next to its index q / 100 (n - 1); the histogram gives
    those values without sorting.  Only when the two bracketing values (one more on each side, for the
    index's rounding) straddle the limit is np.percentile itself asked: the same answer, bit for bit."""
    n = img.size
    j = int(q / 100.0 * (n - 1))
    cum = np.cumsum(hist)
    lo_v, hi_v = np.searchsorted(cum, [max(j - 1, 0), min(j + 2, n - 1)], side="right")
    if hi_v < limit:
        return True
    if lo_v >= limit:
        return False
    return float(np.percentile(img, q)) < limit


@dataclass(frozen=True)
class PipelineConfig:
    """Project choices of the pipeline (tuned on the synthetic views, checked on Middlebury)."""

    level: int = 1  # pyramid level processed: 320 x 240 -> 160 x 120
    max_disp: int = 24  # [px] at the processing level: ranges down to f B / 24 = 0.14 m
    window: int = 7  # [px] correlation window
    sigma_lo: float = 0.6  # [px] band-pass inner Gaussian
    sigma_hi: float = 3.0  # [px] band-pass outer Gaussian
    min_var: float = 2.0  # [DN^2] texture test on the band-passed image
    uniqueness: float = 1.2  # best * ratio < second best (1.1 until issue 13's look at false hazards: 1.2 halves
    # the stereo hazard cells far from any obstacle on the recorded tuning looks, with the median and the support
    # test below, and finds as many obstacles; bench/RESULTS-stereo.md)
    lr_tol: int = 1  # [px] left-right consistency
    grid: Grid = field(default_factory=Grid)
    min_confident: float = 0.02  # fraction of valid pixels; below it the view is unknown
    dark_dn: float = 12.0  # [DN] an image whose 99th percentile is below this is black
    saturated_fraction: float = 0.3  # fraction of pixels at 255 that makes an image saturated
    support_tolerance: float = SUPPORT_TOLERANCE  # [m] elevation.drop_unsupported: a neighbour this close confirms
    support_needed: int = SUPPORT_NEEDED  # confirming neighbours a cell needs (0: the test is off)
    support_reach: int = SUPPORT_REACH  # [cells] the neighbourhood: (2 reach + 1)^2 cells about the cell
    height_allowance: float = STEREO_HEIGHT_ALLOWANCE  # [m] lowers the obstacle rule's thresholds (vision/hazards.py)
    rim_height: float = RIM_HEIGHT  # [m] and rim_reach [cells]: a hazard grown over its rock's rim (vision/hazards.py)
    rim_reach: int = RIM_REACH
    horizon_cut: float | None = -4.0  # [deg] project choice: pixels whose ray (levelled by the accelerometers) rises above
    # this are not triangulated (None: all are).  Such a ray meets level ground only beyond 0.30 m / tan 4 deg =
    # 4.3 m, twice the map's 2 m, and passes 21 cm above the ground at the hazard memory's 1.3 m: it sees the far
    # terrain, the horizon or the sky, whose long horizontal edges (no texture along the epipolar line) the matcher
    # mismatches into points near the vehicle at the cameras' 30 cm height (streaks of cells 20-30 cm up on level
    # ground, issue 13).  A rock it would see nearer stands taller than that and its lower face is seen by the
    # rays below.  bench/bench_stereo_false.py, tuning seeds 10-11: far false cells 93 -> 80, 104 -> 103, 98 -> 84,
    # obstacles found the same; -6 deg: 56, 81, 76, but one obstacle lost on two terrains


@dataclass(frozen=True)
class StereoResult:
    classification: ObstacleClassification
    rect_left: np.ndarray | None = None  # (h, w) uint8 rectified left image at the processing level
    rect_right: np.ndarray | None = None
    disparity: np.ndarray | None = None  # (h, w) float32 [px] at the processing level, NaN unconfident
    disparity_int: np.ndarray | None = None  # (h, w) int16 winner-take-all, -1 none
    elevation: ElevationMap | None = None
    hazards: HazardMap | None = None
    regions: Regions | None = None
    timings: dict[str, float] = field(default_factory=dict)  # [s] per stage

    @property
    def ok(self) -> bool:
        return self.disparity is not None


class StereoPipeline:
    """One end's pipeline: ``StereoPipeline("front").process(left, right)``."""

    def __init__(self, end: Literal["front", "rear"] = "front", model: str | Path | dict | None = None,
                 config: PipelineConfig | None = None) -> None:
        from rocky7.rover.calibration import load_model

        if end not in ("front", "rear"):
            raise ValueError(f"end must be 'front' or 'rear', not {end!r}")
        pairs = model if isinstance(model, dict) else load_model(model)
        self.end = end
        self.config = config or PipelineConfig()
        if end not in pairs:
            from rocky7.errors import UserError

            raise UserError(f"{model if model is not None and not isinstance(model, dict) else 'the camera model'}: "
                            f"holds no {end} stereo pair (it has: {', '.join(map(str, pairs)) or 'none'})",
                            hint="give a model file written by `rocky7 calibrate`")
        self.pair = pairs[end]
        self.rectifier = Rectifier(self.pair)
        lv = self.config.level
        self.geometry: RectifiedGeometry = self.rectifier.geometry.scaled(lv)
        self.valid_left = reduce_mask(self.rectifier.valid_left, lv)
        self.valid_right = reduce_mask(self.rectifier.valid_right, lv)
        # travel frame: x ahead in the direction this end looks
        self.travel_from_rover = np.eye(4)
        if end == "rear":
            self.travel_from_rover = np.diag([-1.0, -1.0, 1.0, 1.0])
        self.travel_from_rect = self.travel_from_rover @ self.geometry.rover_from_rect
        rect_from_travel = np.linalg.inv(self.travel_from_rect)
        g = self.geometry
        u, v = np.meshgrid(np.arange(g.width, dtype=float), np.arange(g.height, dtype=float))
        rays = np.stack([(u - g.cx) / g.f, (v - g.cy) / g.f, np.ones_like(u)], axis=-1)
        rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
        self.rays = (rays @ self.travel_from_rect[:3, :3].T).astype(np.float32)  # (h, w, 3) pixels' unit rays, travel
        fov = field_of_view(self.config.grid, self.geometry, rect_from_travel, self.valid_left)
        self.regions = region_masks(self.config.grid, fov)

    @property
    def image_size(self) -> tuple[int, int]:
        return self.pair.image_size

    def _check(self, img: np.ndarray, name: str) -> str | None:
        w, h = self.image_size
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.shape != (h, w):
            shape = getattr(img, "shape", None)
            return f"{name} image is not a {h} x {w} uint8 array (got {getattr(img, 'dtype', type(img))} {shape})"
        hist = cv2.calcHist([img], [0], None, [256], [0, 256]).ravel()  # exact counts: n < 2^24
        if _percentile_below(img, hist, 99.0, self.config.dark_dn):
            return f"{name} image is black (too dark to match)"
        at_255 = float(hist[255]) / img.size  # np.mean(img == 255): an exact count over n
        if at_255 > self.config.saturated_fraction:
            return f"{name} image is saturated ({at_255:.0%} of pixels at 255)"
        return None

    def process(self, left: np.ndarray, right: np.ndarray, level_from_rover: np.ndarray | None = None,
                depth: float | None = None) -> StereoResult:
        """Run every stage on one pair of raw (distorted) 8-bit images.

        ``level_from_rover`` (3, 3): the rover's attitude from the accelerometers (rotation from
        the rover frame to a gravity-levelled frame with the same heading); None = level.
        ``depth`` [m]: the regions are judged only this far beyond the vehicle's end (None: 50 cm).
        """
        for img, name in ((left, "left"), (right, "right")):
            reason = self._check(img, name)
            if reason:
                return StereoResult(ObstacleClassification.all_unknown(reason))
        if level_from_rover is not None:
            lv = np.asarray(level_from_rover, dtype=float)
            if lv.shape != (3, 3) or not np.all(np.isfinite(lv)):
                return StereoResult(ObstacleClassification.all_unknown("attitude is not a finite 3 x 3 rotation"))
            axis = lv @ self.geometry.rover_from_rect[:3, :3][:, 2]
            if axis[2] > np.sin(np.radians(-5.0)):
                elev = float(np.degrees(np.arcsin(np.clip(axis[2], -1, 1))))
                return StereoResult(ObstacleClassification.all_unknown(
                    f"camera faces the sky (optical axis {elev:+.0f} deg from the horizon; the ground is out of view)"))
        cfg = self.config
        t = {}
        t0 = time.perf_counter()
        rl, rr = self.rectifier.rectify(left, right)
        t["rectify"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        pl = pyramid(rl, cfg.level)[-1]
        pr = pyramid(rr, cfg.level)[-1]
        t["pyramid"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        bl = bandpass(pl, cfg.sigma_lo, cfg.sigma_hi)
        br = bandpass(pr, cfg.sigma_lo, cfg.sigma_hi)
        t["bandpass"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        m = match(bl, br, cfg.max_disp, cfg.window, self.valid_left, self.valid_right)
        t["match"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        conf = confident(m, bl, window=cfg.window, min_var=cfg.min_var, ratio=cfg.uniqueness,
                         lr_tol=cfg.lr_tol)
        t["confidence"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        disp = subpixel(m, conf)
        t["subpixel"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        T = self.travel_from_rect
        L = np.eye(4)
        if level_from_rover is not None:
            L[:3, :3] = self.travel_from_rover[:3, :3] @ np.asarray(level_from_rover) @ self.travel_from_rover[:3, :3].T
            T = L @ T
        if cfg.horizon_cut is not None:  # the rays above the cut see beyond the map (PipelineConfig.horizon_cut)
            up = self.rays @ L[2, :3].astype(np.float32)
            disp[up > np.float32(np.sin(np.radians(cfg.horizon_cut)))] = np.nan
        pts = triangulate(disp, self.geometry, T)
        t["triangulate"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        elev = elevation_map(pts, cfg.grid)
        if cfg.support_needed:
            elev = drop_unsupported(elev, cfg.support_tolerance, cfg.support_needed, cfg.support_reach)
        t["elevation"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        rule = C.OBSTACLE_HEIGHT - cfg.height_allowance  # the one rule (less an allowance: vision/hazards.py)
        hz = hazard_map(elev, step_climb=rule, clearance=rule, rim_height=cfg.rim_height, rim_reach=cfg.rim_reach)
        n_valid = max(int(self.valid_left.sum()), 1)
        frac = float(conf.sum()) / n_valid
        if frac < cfg.min_confident:
            cls = ObstacleClassification.all_unknown(
                f"too few confident stereo matches ({frac:.1%} of pixels): no ground texture in view (sky?)")
        else:
            cls = classify_within(hz, self.regions, cfg.grid, depth)
        t["classify"] = time.perf_counter() - t0
        return StereoResult(cls, pl, pr, disp, m.disparity, elev, hz, self.regions, t)
