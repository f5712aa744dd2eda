"""What the vehicle cannot cross, what an instrument can measure and what the scoop can take: one rule each.

The harness's feasibility check (:mod:`rocky7.harness.feasibility`) judges a plan on ground truth with
these rules; the rover's hazard detection, the contact model and the science handlers follow the same
ones (issue 13), so that "the plan is feasible" and "the rover can do it" speak of the same rocks.
Each rule is one small function of a rock's size, so that a change of rule is a change here.

One definition of an obstacle: which rocks Rocky 7 cannot cross.

The rule
--------
A rock is an **obstacle** when its top stands higher above the soil than
``constants.OBSTACLE_HEIGHT`` = min(ground clearance, step climb) = min(16 cm,
1.5 x 13 cm) = **16 cm** (Table 1's 16 cm ground clearance; section 2's step
climb of about 1.5 wheel diameters).  Such a rock high-centres the chassis
belly when it passes between the wheels, and above 19.5 cm it stops a wheel
outright; a reactive rover (Rocky 3, Fig. 6) does not choose where its wheels
go, so it can rely only on the lower limit.  Lower rocks are crossed: the
wheels climb them and the belly clears them.

Where it is used (each reads ``OBSTACLE_HEIGHT``, none has a threshold of its own):

- the contact model (``rocky7/world/contact.py``): every obstacle is a static
  shape, the outline of the rock's part above the soil (:func:`obstacles_from_rocks`);
- ORACLE perception (``rocky7/world/oracle.py``): a region holds a hazard exactly
  when it overlaps one of those same outlines, so ``--perception oracle`` is
  perfect perception of the hazards the vehicle can collide with, and a
  collision under oracle perception is a navigation defect;
- the stereo hazard analysis (``rocky7/rover/vision/hazards.py``): a step or a
  height above the wheels' ground larger than ``OBSTACLE_HEIGHT`` is a hazard;
- the navigation benchmark (``bench/bench_nav.py``) and its corridor search;
- the harness's plan feasibility check (``crossable``).

Pure NumPy and OpenCV (for the convex hull): importable from the world, the rover's
tests and the benchmarks without pymunk.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from rocky7.constants import MARS_GRAVITY, OBSTACLE_HEIGHT

# What the spectrometer and the laser can be aimed at (``rock near P``; the harness's judge of a reading)
MEASURABLE_MIN_DIAMETER = 0.10  # [m] project choice: the spectrometer's 1.4 cm spot (3 cm standoff) lands
# within about one 4 cm cell of the stereo elevation map that re-acquires the rock, on either side; at least
# half the spot is on the rock only when the rock is wider than twice that error plus the spot: 2 x 4 + 1.4 cm
MEASURABLE_MIN_HEIGHT = 0.03  # [m] project choice: above the 2 cm the rover's stereo re-acquisition needs
# (manipulation.REACQUIRE_MIN_HEIGHT) with a margin for the soil relief

# What the scoop does with a rock in a hole
HOLE_RADIUS = 0.035  # [m] project choice: the clamshell (two 4 x 3 cm cups) sweeps a 7 cm hole; fits the 5 cm seismometer
SCOOP_MOUTH = 0.04  # [m] project choice: the open clamshell's mouth, the 4 cm width of its two 4 x 3 cm cups
# (scoops.SCOOP_CAPACITY): a rock no wider than this is lifted with the soil of its pass
ARM_PUSH_FORCE = 2.0  # [N] project choice (the paper gives no arm force): a sideways push of the scoop that the
# 33 cm arm's non-backdrivable joints (section 2) hold well below their stall torque
SOIL_FRICTION = 0.6  # project choice: rock dragged over loose soil (with the soil heaped ahead of it)
ROCK_DENSITY = 2800.0  # [kg/m^3] project choice: basaltic rock (2.7-3.0 g/cm^3)
PUSH_MAX_MASS = ARM_PUSH_FORCE / (SOIL_FRICTION * MARS_GRAVITY)  # [kg] 0.90 kg: the heaviest rock pushed aside


def crossable_height() -> float:
    """[m] the tallest rock top above the soil that the vehicle drives over: ``OBSTACLE_HEIGHT`` (the rule
    above, 16 cm)."""
    return OBSTACLE_HEIGHT


def crossable(height: float) -> bool:
    """True when a rock standing ``height`` [m] above the soil is no obstacle to the vehicle."""
    return height <= crossable_height()


def is_obstacle(height: float | np.ndarray) -> bool | np.ndarray:
    """True where a rock ``height`` [m] above the soil is an obstacle (taller than ``OBSTACLE_HEIGHT``)."""
    return np.asarray(height) > OBSTACLE_HEIGHT if isinstance(height, np.ndarray) else float(height) > OBSTACLE_HEIGHT


def measurable_rock(diameter: float, height: float) -> bool:
    """True when the spectrometer and the laser can be aimed at a rock ``diameter`` [m] across and
    ``height`` [m] high: at least ``MEASURABLE_MIN_DIAMETER`` across and ``MEASURABLE_MIN_HEIGHT`` high
    (project choices, reasons above).  Element-wise on arrays too."""
    return (diameter >= MEASURABLE_MIN_DIAMETER) & (height >= MEASURABLE_MIN_HEIGHT)


def scoop_action(diameter: float, volume: float) -> str | None:
    """What the scoop does with a rock ``diameter`` [m] across of ``volume`` [m^3] in the hole: "lift" (no
    wider than ``SCOOP_MOUTH``: it goes with the pass's soil), "push" (heavier, up to ``PUSH_MAX_MASS`` at
    ``ROCK_DENSITY``: the arm's push against sliding friction on Mars pushes it out of the hole), or None
    (too big: the dig stops, ``dig.rock``)."""
    if float(diameter) <= SCOOP_MOUTH:
        return "lift"
    if ROCK_DENSITY * float(volume) <= PUSH_MAX_MASS:
        return "push"
    return None


def scoop_takes(diameter: float, volume: float) -> bool:
    """True when the scoop lifts or pushes aside a rock ``diameter`` [m] across of ``volume`` [m^3]
    (:func:`scoop_action`); a larger rock stops a dig."""
    return scoop_action(diameter, volume) is not None


@dataclass(frozen=True)
class Obstacle:
    """A rock the vehicle cannot cross: its outline (k, 2) [m] (convex, counter-clockwise, site frame)."""

    outline: np.ndarray
    height: float  # [m] top above the soil
    rock_id: int


def outline_from_vertices(vertices: np.ndarray) -> np.ndarray:
    """(k, 2) convex hull [m], counter-clockwise, of (n, 3) or (n, 2) vertices projected to xy.

    OpenCV finds the hull (its indices, so the vertices keep their float64 coordinates); scipy's
    Qhull would do as well, but importing scipy.spatial costs a run 0.3 s."""
    pts = np.asarray(vertices, float)[:, :2]
    idx = cv2.convexHull(pts.astype(np.float32), clockwise=False, returnPoints=False).reshape(-1)
    out = pts[idx]
    x, y = out[:, 0], out[:, 1]
    if np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) < 0:  # counter-clockwise with y up, whatever the sign convention
        out = out[::-1]
    return out


def above_ground_outline(vertices: np.ndarray, faces: np.ndarray, height: float) -> np.ndarray:
    """(k, 2) outline [m] of the part of a convex rock above the soil, from its hull's
    ``vertices`` (n, 3) [m] and triangle ``faces`` (f, 3).

    The soil level is the rock's top less its ``height`` above the soil.  The outline is the
    convex hull of the vertices above it and of the points where the hull's edges cross it (the
    section at the soil), projected to xy - exact for the convex rocks of the terrain.
    """
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    soil = float(v[:, 2].max()) - float(height)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    e = np.unique(e, axis=0)  # each edge once
    za, zb = v[e[:, 0], 2], v[e[:, 1], 2]
    cross = (za - soil) * (zb - soil) < 0
    t = (soil - za[cross]) / (zb[cross] - za[cross])
    cut = v[e[cross, 0]] + t[:, None] * (v[e[cross, 1]] - v[e[cross, 0]])
    pts = np.vstack([v[v[:, 2] >= soil], cut])
    if len(pts) < 3:
        pts = v
    return outline_from_vertices(pts)


def obstacles_from_rocks(rocks: Iterable, min_height: float = OBSTACLE_HEIGHT) -> list[Obstacle]:
    """The obstacles among the terrain's rocks (``Terrain.rocks``: ``.vertices``, ``.faces``, ``.height``,
    ``.id``): those taller than ``min_height`` (the rule above); each outline is that of the rock's part
    above the soil."""
    return [Obstacle(above_ground_outline(r.vertices, r.faces, float(r.height)), float(r.height), int(r.id))
            for r in rocks if r.height > min_height]


def inside_obstacles(obstacles: Sequence[Obstacle], x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Boolean array (the shape of ``x``): the point lies inside (or on) an obstacle's outline.

    Vectorised over the points; each convex counter-clockwise outline is tested only on the points
    inside its bounding box (the left-of-every-edge test)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    px, py = x.ravel(), y.ravel()
    hit = np.zeros(px.shape, bool)
    if not len(obstacles) or not px.size:
        return hit.reshape(x.shape)
    x0, x1, y0, y1 = px.min(), px.max(), py.min(), py.max()
    for ob in obstacles:
        o = ob.outline
        if o[:, 0].max() < x0 or o[:, 0].min() > x1 or o[:, 1].max() < y0 or o[:, 1].min() > y1:
            continue
        box = (px >= o[:, 0].min()) & (px <= o[:, 0].max()) & (py >= o[:, 1].min()) & (py <= o[:, 1].max())
        idx = np.flatnonzero(box & ~hit)
        if not idx.size:
            continue
        a = o
        b = np.roll(o, -1, axis=0)
        cross = ((b[:, 0] - a[:, 0])[None, :] * (py[idx, None] - a[None, :, 1])
                 - (b[:, 1] - a[:, 1])[None, :] * (px[idx, None] - a[None, :, 0]))
        hit[idx[np.all(cross >= -1e-12, axis=1)]] = True
    return hit.reshape(x.shape)
