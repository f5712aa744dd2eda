"""Every vehicle motion checked against the latest hazard map before it is made (issue 13).

Onboard: the rover keeps the hazards of its recent looks (stereo, section 4.4, or
ORACLE perception: both hand over a :class:`~rocky7.world.readings.LocalHazards`
grid in the looking end's frame) as points in the site frame of its own pose
estimate.  A new look is authoritative for the cells it saw: remembered
points that fall in a cell it saw are replaced by what it saw there.  A look
contributes the hazards within ``MAX_RANGE`` ahead of the vehicle centre that
cover at least ``MIN_BLOB`` (stereo mismatches are small and far).  Points
farther than ``MEMORY_RADIUS`` from the rover are forgotten (dead reckoning
drifts; project choice).

Before a motion is made, the vehicle's envelope (61 x 49 cm, Table 1: the
wheels' outer extent), grown by ``MARGIN``, is swept along the exact motion
(``Vehicle.sample``, about one pose per centimetre of wheel travel).  A
remembered hazard point that the envelope would reach is a refusal: the motion
is not made.  Points already inside the envelope where the motion starts are
ignored (the rover cannot move away from a hazard it is touching otherwise;
a hazard it is touching is behind a stopped motion, which the navigator
handles).  ``Executive.move`` applies the check, so every motion - the
navigator's, a ``turn`` command's, recovery moves, the science handlers'
positioning moves - goes through it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from rocky7.constants import VEHICLE_LENGTH, VEHICLE_WIDTH
from rocky7.world.readings import LocalHazards
from rocky7.hardware.vehicle import Motion, Pose, Vehicle

MAX_RANGE = 1.3  # [m] ahead of the vehicle centre: hazards taken from a look (the 0.8 m the regions cover, plus
# half a metre; stereo range error grows with the square of the range, project choice)
MIN_BLOB = 0.005  # [m^2] a hazard smaller than this (three 4 cm cells) is not remembered: half the area that makes
# a region an obstacle (vision/classify.py HAZARD_AREA_FULL), so a stray mismatch does not refuse motions
MARGIN = 0.03  # [m] a rock's rim may lie this far beyond the centre of a hazard cell (4 cm stereo cells; 2 cm oracle cells)
MEMORY_RADIUS = 3.0  # [m] hazards remembered around the rover (project choice: the 2 m map plus a turn)
SAMPLE_SPACING = 0.01  # [m] wheel travel between swept poses


@dataclass(frozen=True)
class Refusal:
    """Why a motion was not made: the first hazard point the envelope would reach."""

    x: float  # [m] site frame (estimated)
    y: float
    fraction: float  # of the motion done when the envelope would reach it
    side: str  # where the hazard is relative to the vehicle at the start: "ahead", "behind", "left", "right"
    points: int  # hazard points the motion would reach

    def text(self, what: str) -> str:
        return (f"refused: the {what} would sweep the vehicle into a hazard seen {self.side} "
                f"at ({self.x:.2f}, {self.y:.2f}) after {self.fraction:.0%} of it")


@dataclass
class HazardMemory:
    """The hazards of recent looks, site frame of the estimate (module docstring)."""

    vehicle: Vehicle = field(default_factory=Vehicle)
    margin: float = MARGIN
    radius: float = MEMORY_RADIUS
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def add_look(self, pose: Pose, end: str, hz: LocalHazards | None) -> None:
        """Merge one look's hazard map, taken from estimated ``pose`` with the ``end`` cameras."""
        if hz is None:
            return
        look = pose.heading if end == "front" else pose.heading + math.pi
        c, s = math.cos(look), math.sin(look)
        ny, nx = hz.known.shape
        if len(self.points):
            dx, dy = self.points[:, 0] - pose.x, self.points[:, 1] - pose.y
            u, v = c * dx + s * dy, -s * dx + c * dy  # into the look's frame
            i = np.floor((u - hz.x_min) / hz.cell).astype(np.int64)
            j = np.floor((v + hz.y_half) / hz.cell).astype(np.int64)
            inmap = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            seen = np.zeros(len(self.points), bool)
            seen[inmap] = hz.known[j[inmap], i[inmap]]
            keep = ~seen & (np.hypot(dx, dy) <= self.radius)
            self.points = self.points[keep]
        ok = np.asarray(hz.hazard & hz.known, np.uint8)
        ok[:, int(math.ceil((MAX_RANGE - hz.x_min) / hz.cell)):] = 0
        n, lab, stats, _ = cv2.connectedComponentsWithStats(ok, connectivity=8)
        big = stats[:, cv2.CC_STAT_AREA] * hz.cell * hz.cell >= MIN_BLOB
        big[0] = False  # the background
        jj, ii = np.nonzero(big[lab])
        if len(ii):
            u = hz.x_min + (ii + 0.5) * hz.cell
            v = -hz.y_half + (jj + 0.5) * hz.cell
            new = np.column_stack([pose.x + c * u - s * v, pose.y + s * u + c * v])
            self.points = np.vstack([self.points, new])

    def check(self, pose: Pose, motion: Motion) -> Refusal | None:
        """None when the motion's swept envelope from ``pose`` meets no remembered hazard, else why not."""
        if not len(self.points):
            return None
        n = self.vehicle.samples_for(motion, SAMPLE_SPACING)
        poses = self.vehicle.sample(pose, motion, n)
        hl, hw = VEHICLE_LENGTH / 2.0 + self.margin, VEHICLE_WIDTH / 2.0 + self.margin
        reach = math.hypot(hl, hw)
        p = self.points
        d0 = np.hypot(p[:, 0] - pose.x, p[:, 1] - pose.y)
        span = float(np.max(np.hypot(poses[:, 0] - pose.x, poses[:, 1] - pose.y)))
        near = d0 <= span + reach
        if not near.any():
            return None
        p = p[near]
        dx = p[None, :, 0] - poses[:, None, 0]
        dy = p[None, :, 1] - poses[:, None, 1]
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        u, v = c * dx + s * dy, -s * dx + c * dy
        inside = (np.abs(u) <= hl) & (np.abs(v) <= hw)  # (n poses, k points)
        hit = inside.any(axis=0) & ~inside[0]
        if not hit.any():
            return None
        first = np.argmax(inside[:, hit], axis=0)  # first pose reaching each hit point
        k = int(np.argmin(first))
        q = p[hit][k]
        u0, v0 = float(u[0, hit][k]), float(v[0, hit][k])
        side = ("ahead" if u0 > 0 else "behind") if abs(u0) - hl >= abs(v0) - hw else ("left" if v0 > 0 else "right")
        return Refusal(float(q[0]), float(q[1]), float(first[k]) / (n - 1), side, int(hit.sum()))
