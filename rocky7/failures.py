"""Failure categories (issue 13): one stable code for every way a command or a run can fail.

A code is ``area.cause``; reports and ``rocky7 compare`` group failures by it, so
it must stay stable: add codes, never rename one.  The free-text failure reason
stays beside it as an example of the cause.  The table is documented in
``dsl/REFERENCE.md`` ("Failure categories").

Pure Python: importable from the rover, the world and the harness alike.
"""

from __future__ import annotations

PLAN_INFEASIBLE = "plan.infeasible"  # the plan asked for the impossible on this terrain and seed (harness judged)
NAV_NO_PATH = "nav.no_path"  # the navigator found no way to the goal (a turn: to its heading)
NAV_COLLISION = "nav.collision"  # motions stopped by a rock the vehicle could not cross
NAV_HIGH_CENTRE = "nav.high_centre"  # the chassis high-centred or met a step it cannot climb
LOC_NO_FIX = "loc.no_fix"  # no position fix (lander out of view or range, beacon out of range)
ARM_OUT_OF_REACH = "arm.out_of_reach"  # no approach brings the target within the arm's reach
ARM_BLOCKED = "arm.blocked"  # a rock or the terrain is in the way of the approach or the arm
DIG_ROCK = "dig.rock"  # the scoop met a rock too big for it
DIG_SOIL = "dig.soil"  # the dig or the burial failed for the soil (too little soil, a hole that collapsed)
SCIENCE_NO_TARGET = "science.no_target"  # no measurable rock where the target was designated
SCIENCE_POINTING = "science.pointing"  # the instrument could not be aimed at the target
SENSOR_FAULT = "sensor.fault"  # a sensor or actuator fault (blind cameras, gyro bias jump, stalled wheel)
BUDGET_TIME = "budget.time"  # the mission's time budget (or the run's time limit) ran out
BUDGET_ENERGY = "budget.energy"  # the mission's energy budget or the battery ran out
SIM_ERROR = "sim.error"  # the simulation itself crashed or exceeded its wall-time limit (a defect)
INPUT_ERROR = "input.error"  # the run's input is bad (a mission that does not compile, a bad terrain file)

CATEGORIES: dict[str, str] = {
    PLAN_INFEASIBLE: "the plan asked for the impossible on this terrain and seed",
    NAV_NO_PATH: "the navigator found no way to the goal",
    NAV_COLLISION: "the vehicle was stopped by a rock it could not cross",
    NAV_HIGH_CENTRE: "the chassis high-centred or met a step it cannot climb",
    LOC_NO_FIX: "no position fix could be had",
    ARM_OUT_OF_REACH: "no approach brings the target within the arm's reach",
    ARM_BLOCKED: "a rock or the terrain is in the way of the approach or the arm",
    DIG_ROCK: "the scoop met a rock too big for it",
    DIG_SOIL: "the dig or the burial failed for the soil",
    SCIENCE_NO_TARGET: "no measurable rock where the target was designated",
    SCIENCE_POINTING: "the instrument could not be aimed at the target",
    SENSOR_FAULT: "a sensor or actuator fault",
    BUDGET_TIME: "the time budget ran out",
    BUDGET_ENERGY: "the energy budget or the battery ran out",
    SIM_ERROR: "the simulation itself failed (a defect of the simulator)",
    INPUT_ERROR: "the run's input (mission or terrain file) is bad",
}


def check_category(code: str) -> str:
    """``code`` if it is a known category, else a ValueError naming the known ones."""
    if code not in CATEGORIES:
        raise ValueError(f"unknown failure category {code!r}; known: {', '.join(sorted(CATEGORIES))}")
    return code
