"""What the vehicle cannot cross, what an instrument can measure and what the scoop can take: one rule each.

The harness's feasibility check (:mod:`rocky7.harness.feasibility`) judges a plan on ground truth with
these rules; the rover's hazard detection, the contact model and the science handlers are meant to
follow the same ones (issue 13, "one definition of an obstacle"), so that "the plan is feasible" and
"the rover can do it" speak of the same rocks.  Each rule is one small function of a rock's size, so
that a change of rule is a change here.

Pure Python: importable from the rover, the world and the harness alike.
"""

from __future__ import annotations

from rocky7.constants import GROUND_CLEARANCE, ROCK_SIZE_BINS

# project choice: the smallest size bin of the paper's rock counts (section 6, Fig. 12: 0-7.5 cm) is
# pebbles: smaller rocks are too small to aim an instrument at and small enough for the scoop
PEBBLE_DIAMETER = ROCK_SIZE_BINS[1]  # [m] 7.5 cm


def crossable_height() -> float:
    """[m] the tallest rock top above the soil that the vehicle drives over: the ground clearance
    (Table 1, 16 cm).  A taller rock high-centres the chassis between its wheels (and above the
    1.5-wheel-diameter step climb, 19.5 cm, section 2, it stops a wheel): an obstacle."""
    return GROUND_CLEARANCE


def crossable(height: float) -> bool:
    """True when a rock standing ``height`` [m] above the soil is no obstacle to the vehicle."""
    return height <= crossable_height()


def measurable_rock(diameter: float, height: float) -> bool:
    """True when the spectrometer and the laser can be aimed at a rock ``diameter`` [m] across and
    ``height`` [m] high: larger than a pebble (``PEBBLE_DIAMETER``, project choice) and standing above
    the soil at all.  Element-wise on arrays too."""
    return (diameter >= PEBBLE_DIAMETER) & (height > 0.0)


def scoop_takes(diameter: float) -> bool:
    """True when the scoop takes a rock ``diameter`` [m] across into the sample or pushes it aside
    (a pebble, ``PEBBLE_DIAMETER``, project choice); a larger rock stops a dig."""
    return diameter < PEBBLE_DIAMETER
