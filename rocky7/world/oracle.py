"""ORACLE perception: the obstacle classification computed from the terrain's ground truth.

Labelled so everywhere it is used: it exists only to separate perception
failures from navigation failures (issue 5, ``--perception oracle``).  It
gives the navigator the same thing the stereo pipeline does (section 4.4):
a fuzzy left / centre / right classification, with the same regions:

- the centre region is the vehicle's width (49 cm, Table 1) out to 50 cm
  beyond the end of the vehicle that the cameras look from (section 4.3,
  Fig. 6; section 4.4);
- left and right run from either side of it to the edge of the 120 deg
  field of view (Table 3), over the same 50 cm depth (project reading of
  "from either side of the central region to the edge of the field of
  view"), the cameras at the vehicle's end on its centre line.

Hazard: the one definition of an obstacle (``rocky7/obstacles.py``): a rock
standing more than ``OBSTACLE_HEIGHT`` (16 cm: Table 1's clearance, below the
step climb of 1.5 wheel diameters) above the soil.  Given the world's
``obstacles`` (the very outlines the contact model makes static shapes of), a
region's membership is 1 when one of its sample points lies inside an
obstacle's outline and 0 otherwise: perfect perception of the hazards the
vehicle can collide with.  Without ``obstacles`` (an analytic height function
in a test) the same threshold is applied to the height above the local ground
plane (a least-squares plane through the sampled region, refitted without the
points more than 5 cm above it), the membership ramping from 0 at 0.75x to 1
at 1.25x the threshold.  The oracle sees everything: a region is "unknown" only
for the part of it that lies outside the site.

Besides the classification, each look hands over its hazard map
(:class:`~rocky7.world.readings.LocalHazards`) on the stereo pipeline's
grid (2 m ahead of the vehicle centre, 1.5 m to either side; 2 cm cells),
limited to the 120 deg field of view from the vehicle's end: the executive
checks every motion against it (``rocky7/rover/motion_check.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rocky7.constants import CAMERA_FOV, OBSTACLE_CENTRE_RANGE, OBSTACLE_HEIGHT, VEHICLE_LENGTH, VEHICLE_WIDTH
from rocky7.obstacles import Obstacle, inside_obstacles
from rocky7.world.readings import LocalHazards, ObstacleClassification, RegionReport

HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]

LABEL = "oracle"


@dataclass(frozen=True)
class OraclePerception:
    """Ground-truth hazard classification (ORACLE, not the rover's stereo)."""

    height_at: HeightFn
    bounds: tuple[float, float, float, float] | None = None  # (xmin, ymin, xmax, ymax) [m] of the site
    obstacles: Sequence[Obstacle] | None = None  # the world's obstacles (rocky7/obstacles.py); None: heights
    threshold: float = OBSTACLE_HEIGHT  # [m] rocky7/obstacles.py (used on heights when obstacles is None)
    depth: float = OBSTACLE_CENTRE_RANGE  # [m] section 4.3
    half_width: float = VEHICLE_WIDTH / 2.0  # [m]
    fov: float = CAMERA_FOV  # [rad] Table 3
    spacing: float = 0.02  # [m] sample spacing
    label: str = LABEL
    map_x_max: float = 2.0  # [m] the hazard map's extent: the stereo pipeline's grid (vision/elevation.py)
    map_y_half: float = 1.5  # [m]
    map_cell: float = 0.02  # [m] (finer than the stereo grid's 4 cm: ground truth is exact)

    def _grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample points in the camera frame: u forward from the vehicle end, v left; and region index
        (0 left, 1 centre, 2 right, -1 outside the field of view)."""
        u = np.arange(self.spacing / 2, self.depth + 1e-9, self.spacing)
        vmax = self.depth * math.tan(self.fov / 2.0)
        v = np.arange(-vmax, vmax + 1e-9, self.spacing)
        uu, vv = np.meshgrid(u, v, indexing="ij")
        region = np.where(np.abs(vv) <= self.half_width, 1, np.where(vv > 0, 0, 2))
        # the sides end at the field of view's edge (cameras at the vehicle end, on its centre line)
        region = np.where((region == 1) | (np.abs(vv) <= uu * math.tan(self.fov / 2.0)), region, -1)
        return uu.ravel(), vv.ravel(), region.ravel()

    def classify(self, x: float, y: float, heading: float, cameras: str = "front",
                 depth: float | None = None) -> ObstacleClassification:
        """Classify the regions ahead of the ``cameras`` end ("front" or "rear") of a rover at true pose
        (x, y, heading).  For the rear pair, "left" is the rear cameras' left (the rover's right).
        ``depth`` [m]: the regions are judged only this far beyond the vehicle's end (None: all 50 cm)."""
        if cameras not in ("front", "rear"):
            raise ValueError(f"cameras must be 'front' or 'rear', not {cameras!r}")
        uu, vv, region = self._grid()
        keep = (region >= 0) & (uu <= depth if depth is not None else True)
        uu, vv, region = uu[keep], vv[keep], region[keep]
        look = heading if cameras == "front" else heading + math.pi
        end = VEHICLE_LENGTH / 2.0
        c, s = math.cos(look), math.sin(look)
        px = x + c * (end + uu) - s * vv
        py = y + s * (end + uu) + c * vv
        inside = np.ones(px.shape, bool)
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            inside = (px >= x0) & (px <= x1) & (py >= y0) & (py <= y1)
        if self.obstacles is not None:
            hit = inside_obstacles(self.obstacles, px, py) & inside
            member_of = lambda m: 1.0 if bool(hit[m].any()) else 0.0  # noqa: E731
        else:
            excess = self._excess(px, py, x, y, inside)
            member_of = lambda m: float(np.clip(  # noqa: E731
                ((float(excess[m].max()) if m.any() else 0.0) - 0.75 * self.threshold) / (0.5 * self.threshold),
                0.0, 1.0))
        reports = []
        for r in (0, 1, 2):
            m = region == r
            n = int(m.sum())
            if n == 0 and depth is not None:  # the depth cut left nothing of the region: not in the way
                reports.append(RegionReport(obstacle=0.0, unknown=0.0))
                continue
            seen = m & inside
            unknown = 1.0 - (float(seen.sum()) / n if n else 0.0)
            reports.append(RegionReport(obstacle=member_of(seen), unknown=unknown))
        reason = None
        if any(rep.unknown > 0 for rep in reports):
            reason = "oracle: part of the view lies outside the site"
        return ObstacleClassification(reports[0], reports[1], reports[2], reason,
                                      hazards=self.hazard_map(x, y, heading, cameras))

    def _excess(self, px: np.ndarray, py: np.ndarray, x: float, y: float, inside: np.ndarray) -> np.ndarray:
        """[m] height of each sample above the local ground plane (0 outside the site)."""
        z = np.asarray(self.height_at(px, py), float)
        excess = np.full(z.shape, 0.0)
        if inside.sum() >= 3:
            a = np.column_stack([px[inside] - x, py[inside] - y, np.ones(int(inside.sum()))])
            zi = z[inside]
            use = np.ones(zi.shape, bool)
            for _ in range(2):
                coef, *_ = np.linalg.lstsq(a[use], zi[use], rcond=None)
                resid = zi - a @ coef
                new = resid <= 0.05
                if new.sum() < 3 or np.array_equal(new, use):
                    break
                use = new
            excess[inside] = zi - a @ coef
        return excess

    def hazard_map(self, x: float, y: float, heading: float, cameras: str = "front") -> LocalHazards | None:
        """The look's hazard map (module docstring) in the travel frame of ``cameras``; None without
        ``obstacles``.  Cells are known inside the field of view (from the vehicle's end, on its centre
        line) and the site."""
        if self.obstacles is None:
            return None
        c0 = self.map_cell
        nx, ny = int(round(self.map_x_max / c0)), int(round(2 * self.map_y_half / c0))
        gx, gy = np.meshgrid((np.arange(nx) + 0.5) * c0, -self.map_y_half + (np.arange(ny) + 0.5) * c0)
        end = VEHICLE_LENGTH / 2.0
        known = (gx > end) & (np.abs(gy) <= (gx - end) * math.tan(self.fov / 2.0))
        look = heading if cameras == "front" else heading + math.pi
        c, s = math.cos(look), math.sin(look)
        px, py = x + c * gx - s * gy, y + s * gx + c * gy
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            known &= (px >= x0) & (px <= x1) & (py >= y0) & (py <= y1)
        hazard = known & inside_obstacles(self.obstacles, px, py)
        return LocalHazards(0.0, self.map_y_half, c0, hazard, known)
