"""Stage 10: the fuzzy left / centre / right classification the navigation algorithm takes.

Regions, in the frame of the direction of travel (x ahead from the vehicle centre, y left):

* "out to 50 cm" is measured from the vehicle's leading face, x = VEHICLE_LENGTH / 2
  (0.305 m, Table 1): every region spans x in [0.305, 0.805] m, the ground the
  vehicle enters in the next 50 cm (constants.OBSTACLE_CENTRE_RANGE);
* centre: |y| <= VEHICLE_WIDTH / 2 (0.245 m): the vehicle's width;
* left / right: from the centre region's edge (y = +-0.245 m) to the edge of the
  rectified field of view (100 deg), i.e. the cells whose ground point projects
  into the valid rectified image; at most ``Grid.y_half`` (1.5 m) to the side.

For each region: ``unknown`` = fraction of its cells without a confident height
(for the centre, cells outside the field of view count as unknown too: they were
not seen); ``obstacle`` = hazard area in the region / HAZARD_AREA_FULL, clipped to
[0, 1] (project choice 0.01 m^2, about one wheel's footprint: a hazard that size
blocks a wheel, a single stray cell hardly counts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rocky7 import constants as C
from rocky7.world.readings import ObstacleClassification, RegionReport
from rocky7.rover.vision.elevation import Grid
from rocky7.rover.vision.hazards import HazardMap

HAZARD_AREA_FULL = 0.01  # [m^2] project choice, see module docstring
FRONT = C.VEHICLE_LENGTH / 2.0  # [m] leading face of the vehicle, Table 1
REGION_DEPTH = C.OBSTACLE_CENTRE_RANGE  # [m] 50 cm, section 4.3/4.4


@dataclass(frozen=True)
class Regions:
    centre: np.ndarray  # (ny, nx) bool cells of the region
    left: np.ndarray
    right: np.ndarray
    in_view: np.ndarray  # (ny, nx) bool cells inside the field of view


def region_masks(grid: Grid, in_view: np.ndarray) -> Regions:
    x, y = grid.centres()
    band = (x >= FRONT) & (x <= FRONT + REGION_DEPTH)
    half_w = C.VEHICLE_WIDTH / 2.0
    centre = band & (np.abs(y) <= half_w)
    left = band & (y > half_w) & in_view
    right = band & (y < -half_w) & in_view
    return Regions(centre, left, right, in_view)


def field_of_view(grid: Grid, geom, rect_from_out: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(ny, nx) bool: the cell's ground point (z = 0) projects into the valid rectified image ``valid``
    (of geometry ``geom``); ``rect_from_out`` (4, 4) maps the grid's frame into the rectified camera."""
    x, y = grid.centres()
    P = np.stack([x, y, np.zeros_like(x)], axis=-1) @ rect_from_out[:3, :3].T + rect_from_out[:3, 3]
    Z = P[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = geom.f * P[..., 0] / Z + geom.cx
        v = geom.f * P[..., 1] / Z + geom.cy
    H, W = valid.shape
    ok = (Z > 0.01) & (u >= 0) & (u <= W - 1) & (v >= 0) & (v <= H - 1)
    ui = np.clip(np.rint(np.nan_to_num(u)), 0, W - 1).astype(np.intp)
    vi = np.clip(np.rint(np.nan_to_num(v)), 0, H - 1).astype(np.intp)
    return ok & valid[vi, ui]


def region_report(mask: np.ndarray, hz: HazardMap, cell: float) -> RegionReport:
    n = int(mask.sum())
    if n == 0:
        return RegionReport(obstacle=0.0, unknown=1.0)
    known = int((mask & hz.known).sum())
    hazard_area = float((mask & hz.hazard).sum()) * cell * cell
    return RegionReport(obstacle=float(min(1.0, hazard_area / HAZARD_AREA_FULL)), unknown=1.0 - known / n)


def classify_within(hz: HazardMap, regions: Regions, grid: Grid, depth: float | None) -> ObstacleClassification:
    """:func:`classify` with the regions cut at ``depth`` [m] beyond the vehicle's end (None: Fig. 6's 50 cm;
    rocky7/rover/navigation.py, ``judge_up_to_goal``); a region the cut leaves empty is not in the way: clear."""
    if depth is None or depth >= REGION_DEPTH:
        return classify(hz, regions, grid.cell)
    near = grid.centres()[0] <= FRONT + depth
    cut = [m & near for m in (regions.left, regions.centre, regions.right)]
    return ObstacleClassification(*(region_report(m, hz, grid.cell) if m.any() else RegionReport(0.0, 0.0)
                                    for m in cut))


def classify(hz: HazardMap, regions: Regions, cell: float, reason: str | None = None) -> ObstacleClassification:
    return ObstacleClassification(region_report(regions.left, hz, cell), region_report(regions.centre, hz, cell),
                                  region_report(regions.right, hz, cell), reason)
