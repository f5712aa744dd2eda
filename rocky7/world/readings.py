"""The readings the world hands the rover: the only world module onboard code may import.

The line of DESIGN.md (the rover sees the world only through its sensors) is kept by imports: no module of
``rocky7/world`` imports ``rocky7/rover``, and ``rocky7/rover`` imports from the world only this module
(``tests/test_import_graph.py``).  What is here is data, not behaviour: a position fix, a beacon reading, a
sensor that could not measure, and the hazard classification (the stereo pipeline's result, which the
ORACLE perception -- ground truth, labelled so -- also produces).  The physics and hardware both sides share
are in :mod:`rocky7.hardware`.

The obstacle classification (paper section 4.4): "The final result of the processing is passed to the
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


# --- position fixes and sensors that could not measure -----------------------------------------

@dataclass(frozen=True)
class Fix:
    """A global position fix of the rover centre [m] with its 1-sigma error [m] per axis."""

    x: float
    y: float
    sigma: float
    source: str  # "lander" or "beacon"


@dataclass(frozen=True)
class BeaconReading:
    range: float  # [m]
    bearing: float  # [rad] direction of the beacon in the rover frame, from +x CCW


@dataclass(frozen=True)
class Unavailable:
    """A sensor could not measure; ``reason`` says why (e.g. "rover hidden by terrain")."""

    reason: str


# --- the operators' designations -------------------------------------------------------------

@dataclass(frozen=True)
class Designation:
    """A target as the rover knows it (site frame).  For a rock: the operators' designation."""

    name: str
    x: float  # [m]
    y: float  # [m]
    kind: str = "point"  # "point" (the ground) | "rock"
    diameter: float = 0.0  # [m] rock's designated size
    height: float = 0.0  # [m] rock top above the ground
    ground: float = 0.0  # [m] the ground at the target above the ground under the rover's wheels (0: unknown)


# --- what the science actuators return (rocky7.world.science.ScienceActuators) --------------------------------
# The rover commands joint angles, a dig depth, a release; the world acts at the TRUE pose and returns only what
# the rover could measure or see: how deep the scoop went and in how many passes, how much the clamshell holds,
# whether the seismometer still shows after back-filling -- never where the hole really is, nor what the
# spectrometer's spot really lies on (that is the judge's, rocky7/harness/judge.py).

class ScienceFaultReason(str, Enum):
    DIG_INTO_ROCK = "the scoop met rock"
    DIG_OUT_OF_REACH = "the arm cannot reach the hole's bottom"
    DIG_TOO_DEEP = "beyond the 10 cm digging depth"
    NO_SAMPLE = "no sample held"
    SCOOPS_BUSY = "the scoops are not free"
    NO_SEISMOMETER = "no seismometer aboard"
    NOTHING_IN_VIEW = "the spectrometer sees no surface"
    NO_SOIL = "no soil to put it on"


class ScienceFault(Exception):
    """A science operation that could not be done; ``reason`` says which, ``str()`` says it with numbers.

    A command fault (the executive applies the command's policy), never a user-input error.
    """

    def __init__(self, reason: ScienceFaultReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail
        self.passes = 1  # clamshell passes made before a dig stopped (the time it took)
        self.drop: float | None = None  # [m] DIG_OUT_OF_REACH: how far below the shoulder the scoop's guarded move
        # touched the surface (the arm's encoders at the touch: what the rover learns of the ground at the hole)
        self.dig_failed = False  # a burial whose hole's dig stopped


@dataclass(frozen=True)
class DigResult:
    """A dig as the rover measures it: the depth the scoop reached [m], its passes, the sample held [m^3]."""

    depth: float
    passes: int
    sample: float


@dataclass(frozen=True)
class DumpResult:
    """A dump: the volume that left the clamshell [m^3]."""

    volume: float


@dataclass(frozen=True)
class BurialResult:
    """A burial as the rover sees it: the hole's passes, and whether the cameras still see the seismometer
    after back-filling (``covered`` False, with ``note`` saying how much soil is over it)."""

    passes: int
    covered: bool
    note: str = ""
