"""Stage 9: hazards in the elevation map (Fig. 8d).

Both thresholds are the one definition of an obstacle (``rocky7/obstacles.py``):
``constants.OBSTACLE_HEIGHT`` = min(16 cm clearance, Table 1; 1.5 wheel diameters
= 19.5 cm step climb, section 2) = 16 cm, the height of a rock the vehicle cannot
cross, which is also what ORACLE perception reports and what the contact model stops.

* Step: within a window one wheel diameter across (``constants.WHEEL_DIAMETER``,
  rounded up to an odd number of cells), the known heights differ by more than
  ``OBSTACLE_HEIGHT``.
* High-centering: driving along x (the direction of travel) with the cell midway
  between the wheels, the wheels stand WHEEL_TRACK / 2 to either side; the belly is
  ``OBSTACLE_HEIGHT`` (the 16 cm clearance) above the mean of the two wheels'
  ground (the lowest known height within one cell of each wheel position).  The cell
  is a hazard when it stands above the belly.  WHEEL_TRACK = VEHICLE_WIDTH - half a
  wheel diameter (0.425 m): project choice, the wheels' centre lines inside the 49 cm
  envelope, taking a wheel's width as about half its diameter.

The one rule is the truth's; the rover's pipeline applies it less the stereo height error.  ``hazard_map`` takes
lowered thresholds, and ``PipelineConfig.height_allowance`` (``STEREO_HEIGHT_ALLOWANCE``) lowers both by an
allowance for the stereo height error (issue 13, "One definition of an obstacle": ORACLE and the contact model
keep the exact rule, stereo may add only its measured error).  Measured (bench/RESULTS-stereo.md, tuning seeds):
the stereo relief is unbiased against the truth through the same grid, its 5th percentile 0.8 cm low at
0.3-0.55 m and 2.4 cm low beyond 1 m; an allowance of 2 cm makes a rock 16.4 cm high a hazard in most views
(0 of 15 without).  Until session 13 the default was no allowance: on VL2's rock fields 2 cm and 1 cm both
blocked corridors with rocks of 14-16 cm that the vehicle crosses (bench/RESULTS-nav.md, session 6: no better
success on the tuning seeds, more nav.no_path).  Since session 12's pipeline (the median height per cell, the
support test, uniqueness 1.2) halved the false hazard cells, the default is **2 cm**: on the product batch's
tuning runs (seeds 10-29, stereo) 53 % of the rocks the vehicle met stood 16-18 cm, within the stereo error of
the rule, and with 2 cm the runs that succeeded rose 228 -> 235 of 277 feasible, the touches fell 437 -> 325
(1 cm: 234, 388; bench/RESULTS-nav.md "Session 13").  The rover still copes with a rock it missed by
remembering where a motion stopped against it (``rocky7/rover/motion_check.py``, contact points).  Positions
need no allowance: a true hazard cell of a rock the pipeline sees lies within one 4 cm cell of a stereo hazard
cell in 90 % of cases (median 0), inside the motion check's 8 cm margin (``motion_check.MARGIN``); growing every
hazard by a further cell cost vl2 runs in refused motions.

Unknown cells are neither hazard nor clear; they are counted separately by the
classification.  Isolated single hazard cells (one bad match) are removed by a
3 x 3 opening-like rule: a hazard cell needs at least one hazard neighbour.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rocky7 import constants as C
from rocky7.rover.vision.elevation import ElevationMap


WHEEL_TRACK = C.VEHICLE_WIDTH - C.WHEEL_DIAMETER / 2  # [m] project choice, see module docstring
STEREO_HEIGHT_ALLOWANCE = 0.02  # [m] project choice from measurement (module docstring): the 5th percentile of the
# stereo height error; the stereo thresholds are the rule less this (14 cm)



@dataclass(frozen=True)
class HazardMap:
    step: np.ndarray  # (ny, nx) bool
    high_centre: np.ndarray  # (ny, nx) bool
    known: np.ndarray  # (ny, nx) bool: the cell has a height

    @property
    def hazard(self) -> np.ndarray:
        return self.step | self.high_centre


def _odd_cells(length: float, cell: float) -> int:
    n = int(np.ceil(length / cell))
    return n + 1 if n % 2 == 0 else n


def relief(elev: ElevationMap) -> tuple[np.ndarray, np.ndarray]:
    """The two heights the thresholds apply to, per cell [m] (NaN where not defined): the step (the cell's
    height over the lowest known height within one wheel diameter) and the height above the belly's base
    (the cell over the mean ground of the two wheels beside it, module docstring)."""
    h = elev.height
    known = np.isfinite(h)
    cell = elev.grid.cell
    lo = np.where(known, h, np.inf).astype(np.float32)
    k_step = np.ones((_odd_cells(C.WHEEL_DIAMETER, cell),) * 2, np.uint8)
    local_min = cv2.erode(lo, k_step, borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)
    with np.errstate(invalid="ignore"):
        step = np.where(known, h - local_min, np.nan)  # local_min <= h wherever h is known
    ground = cv2.erode(lo, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)
    k = int(round(WHEEL_TRACK / 2 / cell))
    ny = h.shape[0]
    g_left = np.full_like(ground, np.inf)  # ground under the left wheel (y + T/2: rows + k)
    g_right = np.full_like(ground, np.inf)
    if 0 < k < ny:
        g_left[:-k] = ground[k:]
        g_right[k:] = ground[:-k]
    fl, fr = np.isfinite(g_left), np.isfinite(g_right)
    both = np.where(fl & fr, 0.5 * (np.where(fl, g_left, 0) + np.where(fr, g_right, 0)),
                    np.where(fl, g_left, np.where(fr, g_right, np.nan)))
    with np.errstate(invalid="ignore"):
        belly = np.where(known & np.isfinite(both), h - both, np.nan)
    return step.astype(np.float32), belly.astype(np.float32)


def hazard_map(elev: ElevationMap, *, step_climb: float = C.OBSTACLE_HEIGHT,
               clearance: float = C.OBSTACLE_HEIGHT) -> HazardMap:
    """Threshold :func:`relief`: a step above ``step_climb`` or a height above ``clearance`` [m] (both the one
    obstacle rule by default; the pipeline lowers them by ``PipelineConfig.height_allowance``), isolated cells
    dropped."""
    step_q, belly_q = relief(elev)
    with np.errstate(invalid="ignore"):
        step = step_q > step_climb
        high = belly_q > clearance
    step, high = _drop_isolated(step), _drop_isolated(high)
    return HazardMap(step, high, np.isfinite(elev.height))


def _drop_isolated(m: np.ndarray) -> np.ndarray:
    n = cv2.filter2D(m.astype(np.float32), -1, np.ones((3, 3), np.float32), borderType=cv2.BORDER_CONSTANT)
    return m & (n >= 2.0)
