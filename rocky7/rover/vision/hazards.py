"""Stage 9: hazards in the elevation map (Fig. 8d).

* Step: within a window one wheel diameter across (``constants.WHEEL_DIAMETER``,
  rounded up to an odd number of cells), the known heights differ by more than a
  wheel can climb, ``constants.STEP_CLIMB`` (1.5 wheel diameters, section 2).
* High-centering: a cell stands more than ``constants.GROUND_CLEARANCE`` (16 cm,
  Table 1) above the lowest known ground within half a vehicle width
  (``constants.VEHICLE_WIDTH`` / 2) around it: with the wheels on that ground on
  either side, the terrain between them would touch the belly.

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


def hazard_map(elev: ElevationMap, *, step_climb: float = C.STEP_CLIMB,
               clearance: float = C.GROUND_CLEARANCE) -> HazardMap:
    h = elev.height
    known = np.isfinite(h)
    cell = elev.grid.cell
    hi = np.where(known, h, -np.inf).astype(np.float32)
    lo = np.where(known, h, np.inf).astype(np.float32)
    k_step = np.ones((_odd_cells(C.WHEEL_DIAMETER, cell),) * 2, np.uint8)
    k_belly = np.ones((_odd_cells(C.VEHICLE_WIDTH / 2, cell),) * 2, np.uint8)
    local_max = cv2.dilate(hi, k_step, borderType=cv2.BORDER_CONSTANT, borderValue=-np.inf)
    local_min = cv2.erode(lo, k_step, borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)
    # a cell is a step if it is the high side of a jump bigger than step_climb
    step = known & (h - local_min > step_climb) & (local_max - local_min > step_climb)
    ground = cv2.erode(lo, k_belly, borderType=cv2.BORDER_CONSTANT, borderValue=np.inf)
    high = known & (h - ground > clearance)
    step, high = _drop_isolated(step), _drop_isolated(high)
    return HazardMap(step, high, known)


def _drop_isolated(m: np.ndarray) -> np.ndarray:
    n = cv2.filter2D(m.astype(np.float32), -1, np.ones((3, 3), np.float32), borderType=cv2.BORDER_CONSTANT)
    return m & (n >= 2.0)
