"""What the stereo obstacle detector hands the navigation algorithm.

Paper section 4.4: "The final result of the processing is passed to the
navigation algorithm as a fuzzy classification of the region position:
left, right or center."  The centre region is the vehicle's width out to
50 cm; left and right run from it to the edge of the field of view.

Low-confidence areas are *unknown*, never clear: each region carries both
an obstacle membership and the fraction of it that could not be seen.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any


class Region(str, Enum):
    LEFT = "left"
    CENTRE = "centre"
    RIGHT = "right"


@dataclass(frozen=True)
class RegionReport:
    obstacle: float  # fuzzy membership in [0, 1] that the region holds a hazard
    unknown: float  # fraction in [0, 1] of the region's ground that had no confident measurement

    def blocked(self, obstacle_threshold: float = 0.5, unknown_threshold: float = 0.5) -> bool:
        """A region is not traversable when it holds a hazard or is mostly unseen."""
        return self.obstacle >= obstacle_threshold or self.unknown >= unknown_threshold


@dataclass(frozen=True)
class ObstacleClassification:
    left: RegionReport
    centre: RegionReport
    right: RegionReport
    reason: str | None = None  # why the view is (partly) unknown, e.g. "image saturated"
    hazards: Any = None  # the look's LocalHazards (below), for the motion check; None when the look gave none

    @classmethod
    def all_unknown(cls, reason: str) -> "ObstacleClassification":
        unk = RegionReport(obstacle=0.0, unknown=1.0)
        return cls(unk, unk, unk, reason)

    def region(self, r: Region) -> RegionReport:
        return {Region.LEFT: self.left, Region.CENTRE: self.centre, Region.RIGHT: self.right}[r]


@dataclass(frozen=True, eq=False)
class LocalHazards:
    """One look's hazard map on a grid in the frame of the looking end (x ahead from the vehicle centre
    along the cameras' direction, y to their left): cell (row j, column i) is centred at
    x = x_min + (i + 0.5) cell, y = -y_half + (j + 0.5) cell.  ``known`` the cells seen, ``hazard`` the
    cells holding an obstacle (rocky7/obstacles.py)."""

    x_min: float  # [m]
    y_half: float  # [m]
    cell: float  # [m]
    hazard: Any  # (ny, nx) bool numpy array
    known: Any  # (ny, nx) bool numpy array
