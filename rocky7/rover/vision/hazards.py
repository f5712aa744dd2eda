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
hazard by a further cell, over soil too, cost vl2 runs in refused motions (the rim below grows only over
raised cells).

* Rim: a rock the vehicle cannot cross stops it at the outline of its whole part above the soil (the contact
  model, ``rocky7/obstacles.py``), but the two thresholds mark only the cells where the rock stands higher than
  the rule: its upper part.  On views aimed at rocks of 16-30 cm the rim that faces the vehicle lay a median
  8 cm from the nearest hazard cell, half of it or more beyond 7 cm (bench/bench_stereo_rim.py), against the 3 cm the
  motion check allows for a rim (``motion_check.MARGIN``): a turn's corner or a side met rocks the looks had
  seen (bench/unseen_missions north_run.r7 vl2 seed 63: a 35 cm rock 16 cm high, its hazard cells 14 cm inside
  its rim).  So a hazard of at least ``RIM_SEED_AREA`` grows, ``RIM_REACH`` cells at most, over the neighbouring
  known cells that stand ``RIM_HEIGHT`` above the lowest ground within a wheel diameter (the step relief): the
  rest of the same rock.  Measured on held-out seeds: the rim's median distance 8 -> 4 cm (one cell), the rim
  beyond 7 cm 50-64 % -> 13-18 %; false hazard area 26-36 -> 54-61 cm^2 a view.  Soil, and rocks the vehicle
  crosses, away from a hazard, do not grow; a stray mismatch of a cell or two does not grow.  The growth is part
  of the hazard map, so the regions' classification (Fig. 6) and the hazard memory both see the whole rock, as
  ORACLE perception does; on the tuning runs the memory alone gained nothing (bench/RESULTS-stereo.md, "The
  rock's rim").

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
RIM_HEIGHT = 0.05  # [m] project choice (module docstring, "Rim"): above the soil's relief and the stereo height
# error (1-2 cm), below a crossable rock's 16 cm
RIM_SEED_AREA = 0.005  # [m^2] a hazard grows over its rim only when it is this large (motion_check.MIN_BLOB, the
# smallest hazard the rover remembers): a stray mismatch of a cell or two does not grow into a remembered hazard
RIM_REACH = 2  # [cells] project choice: a hazard grows at most this far over its rock's rim (8 cm of 4 cm cells;
# bench/RESULTS-stereo.md, "The rock's rim": 1 cell left a quarter of the rim beyond 7 cm, 4 cells covered
# little more and added half again the false area)
STEREO_HEIGHT_ALLOWANCE = 0.02  # [m] project choice from measurement (module docstring): the 5th percentile of the
# stereo height error; the stereo thresholds are the rule less this (14 cm)



@dataclass(frozen=True)
class HazardMap:
    step: np.ndarray  # (ny, nx) bool
    high_centre: np.ndarray  # (ny, nx) bool
    known: np.ndarray  # (ny, nx) bool: the cell has a height
    rim: np.ndarray | None = None  # (ny, nx) bool: the rest of a hazard's rock, beside it (module docstring)

    @property
    def hazard(self) -> np.ndarray:
        h = self.step | self.high_centre
        return h if self.rim is None else h | self.rim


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
               clearance: float = C.OBSTACLE_HEIGHT, rim_height: float = RIM_HEIGHT,
               rim_reach: int = RIM_REACH) -> HazardMap:
    """Threshold :func:`relief`: a step above ``step_climb`` or a height above ``clearance`` [m] (both the one
    obstacle rule by default; the pipeline lowers them by ``PipelineConfig.height_allowance``), isolated cells
    dropped; then the hazard grown ``rim_reach`` cells over its rock's rim, the cells with a step above
    ``rim_height`` [m] (module docstring; ``rim_reach`` 0: no rim)."""
    step_q, belly_q = relief(elev)
    known = np.isfinite(elev.height)
    with np.errstate(invalid="ignore"):
        step = step_q > step_climb
        high = belly_q > clearance
        raised = step_q > rim_height
    step, high = _drop_isolated(step), _drop_isolated(high)
    return HazardMap(step, high, known, rim_of(step | high, raised, rim_reach, elev.grid.cell))


def large_blobs(mask: np.ndarray, cell: float, min_area: float) -> np.ndarray:
    """The cells of ``mask`` in 8-connected blobs of at least ``min_area`` [m^2] (square cells ``cell`` [m] a
    side): the hazards the rover remembers (``motion_check.MIN_BLOB``) and the ones that grow a rim."""
    _, lab, stats, _ = cv2.connectedComponentsWithStats(np.asarray(mask, np.uint8), connectivity=8)
    big = stats[:, cv2.CC_STAT_AREA] * cell * cell >= min_area
    big[0] = False  # the background
    return big[lab]


def rim_of(hazard: np.ndarray, raised: np.ndarray, reach: int, cell: float) -> np.ndarray | None:
    """The cells of ``raised`` reached from the hazards of at least ``RIM_SEED_AREA`` within ``reach`` steps of
    8-connected neighbours through ``raised`` cells (a geodesic dilation), less ``hazard`` itself (cells ``cell``
    [m] a side); None when ``reach`` is 0."""
    if reach <= 0:
        return None
    h = large_blobs(hazard, cell, RIM_SEED_AREA).astype(np.uint8)
    r = raised.astype(np.uint8)
    g = h.copy()
    k = np.ones((3, 3), np.uint8)
    for _ in range(reach):  # a few whole-array passes, no loop over cells
        g = cv2.dilate(g, k, borderType=cv2.BORDER_CONSTANT, borderValue=0) & (r | h)
    return (g > 0) & ~hazard


def _drop_isolated(m: np.ndarray) -> np.ndarray:
    n = cv2.filter2D(m.astype(np.float32), -1, np.ones((3, 3), np.float32), borderType=cv2.BORDER_CONSTANT)
    return m & (n >= 2.0)
