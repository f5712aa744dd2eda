"""The stereo bench: off-line camera calibration sessions and the stereo step judged on ground truth.

These tie the world (true cameras, true lenses and mounts, rendered images, true depth) to the onboard
vision (``rocky7.rover.calibration``, ``rocky7.rover.vision``), so they live with the judge, not in either:

- :func:`calibrate_rover_pairs`, :func:`calibrate_lander`: the calibration a person does before flight --
  the true cameras image a target, the onboard calibration solves for the camera model (``rocky7
  calibrate``);
- :func:`perception_step`: render a pair at a pose and run the rover's pipeline on the images (``rocky7
  stereo``, the stereo tests);
- :func:`ground_truth_view`: what a perfect stereo system would report for a capture, through the
  pipeline's own elevation, hazard and classification stages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from rocky7.rover.calibration import PairCalibration, TargetSetup, calibrate_pair
from rocky7.rover.vision.classify import classify
from rocky7.rover.vision.elevation import elevation_map
from rocky7.rover.vision.hazards import hazard_map
from rocky7.rover.vision.pipeline import StereoResult
from rocky7.world.camera import (
    DEFAULT_SUN_TIME, TRUE_PAIRS, StereoCapture, StereoPairTruth, capture_stereo, depth_to_points, in_site,
)
from rocky7.world.lander_camera import LANDER_HFOV, LANDER_WIDTH, TRUE_LANDER_PAIR
from rocky7.world.readings import ObstacleClassification


def calibrate_rover_pairs(*, views: int = 40, seed: int = 0, log=None) -> dict[str, PairCalibration]:
    """The front and rear pairs' off-line calibration: the true cameras (``TRUE_PAIRS``) image the target
    the rover's way (``rocky7.rover.calibration.ROVER_TARGET``), the onboard calibration solves for the model."""
    rng = np.random.default_rng(seed)
    out = {}
    for end in ("front", "rear"):
        if log:
            log(f"{end} pair:")
        out[end] = calibrate_pair(TRUE_PAIRS[end], views=views, rng=rng, log=log)
    return out


def calibrate_lander(*, views: int = 40, seed: int = 0, log=None) -> PairCalibration:
    """The lander pair's off-line calibration, as the rover's (``rocky7.rover.calibration``): a target
    whose squares grow with its distance (1.2 cm per metre: 2.4 to 18 cm) shown 2-15 m away, within
    4 deg of the axis (the lens sees 7.2 deg either side), tilted up to 57 deg; focal lengths only, no
    distortion and the principal point at the centre (``TargetSetup.narrow``: a 14 deg lens shows
    neither)."""
    f0 = (LANDER_WIDTH / 2.0) / math.tan(LANDER_HFOV / 2.0)
    setup = TargetSetup(square=0.06, distance=(2.0, 15.0), cone=math.radians(4.0), near_axis=math.radians(1.5),
                        focal_guess=f0, narrow=True, square_per_metre=0.012,
                        tilt=1.0)
    if log:
        log("lander pair:")
    return calibrate_pair(TRUE_LANDER_PAIR, views=views, rng=np.random.default_rng(seed), log=log, setup=setup)


@dataclass(frozen=True)
class GroundTruthView:
    """What a perfect stereo system would report for a capture, evaluated with the pipeline's own
    elevation, hazard and classification stages (so the comparison is like for like)."""

    disparity: np.ndarray  # (h, w) float32 [px] true disparity at the pipeline's processing level
    elevation: Any  # ElevationMap from the true depth
    hazards: Any  # HazardMap
    classification: Any  # ObstacleClassification


def ground_truth_view(capture: StereoCapture, pipeline: Any, pairs: dict[str, StereoPairTruth] | None = None
                      ) -> GroundTruthView:
    """Truth for ``capture`` as seen by ``pipeline`` (a ``StereoPipeline``): the true 3-D points of the
    left camera (true lens, true mount) binned into the same grid; the true disparity of every
    rectified pixel (the point it sees, expressed in the rectified frame) at the processing level."""
    pair = (pairs or TRUE_PAIRS)[capture.end]
    P = depth_to_points(pair.left, capture.depth_left)  # true left camera frame
    Pt = P @ (pipeline.travel_from_rover[:3, :3] @ pair.rover_from_left[:3, :3]).T \
        + (pipeline.travel_from_rover[:3, :3] @ pair.rover_from_left[:3, 3] + pipeline.travel_from_rover[:3, 3])
    # keep the point density comparable with the pipeline's: subsample to the processing level
    s = 2 ** pipeline.config.level
    elev = elevation_map(Pt[::s, ::s], pipeline.config.grid)
    hz = hazard_map(elev)
    cls = classify(hz, pipeline.regions, pipeline.config.grid.cell)
    # true disparity per rectified pixel: the true point the rectified pixel looks at
    m1, m2 = pipeline.rectifier.maps_left
    mx, my = cv2.convertMaps(m1, m2, cv2.CV_32FC1)
    Pr = cv2.remap(P, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=(np.nan,) * 3)
    with np.errstate(invalid="ignore"):
        Zr = Pr @ pipeline.rectifier.geometry.rect_from_left[2].astype(np.float32)
        d_full = pipeline.rectifier.geometry.f * pipeline.rectifier.geometry.baseline / Zr
    d = (d_full[::s, ::s] / s).astype(np.float32)
    d[~np.isfinite(d) | (d <= 0)] = np.nan
    return GroundTruthView(d, elev, hz, cls)


def perception_step(terrain: Any, world_from_rover: np.ndarray, pipeline: Any, *, rng: np.random.Generator | None,
                    sun_time: float = DEFAULT_SUN_TIME, level_from_rover: np.ndarray | None = None
                    ) -> tuple[StereoCapture | None, Any]:
    """One simulated stereo step: render the ``pipeline.end`` pair and run the onboard ``pipeline``
    (a ``StereoPipeline``) on the images.  A rover pose outside the site is not a view of the
    world at all: the result is all unknown with that reason (and no capture)."""
    x, y = float(world_from_rover[0, 3]), float(world_from_rover[1, 3])
    if not (np.all(np.isfinite(world_from_rover)) and in_site(terrain, x, y)):
        reason = f"rover pose ({x:.2f}, {y:.2f}) m is outside the site ({terrain.width:g} x {terrain.length:g} m)"
        return None, StereoResult(ObstacleClassification.all_unknown(reason))
    capture = capture_stereo(terrain, world_from_rover, end=pipeline.end, rng=rng, sun_time=sun_time)
    return capture, pipeline.process(capture.left, capture.right, level_from_rover=level_from_rover)
