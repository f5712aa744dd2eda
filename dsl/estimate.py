"""Static estimate of a mission's time and energy, for the `budget` warning.

A deliberately simple lower bound, computed from the command queue alone:
straight-line driving between goals at the maximum speed (Table 1: 30 cm/s),
turns at a nominal rate, and a nominal duration for every other operation;
energy is that time at the vehicle's full 48 W (Table 1).  The real run will
take longer (obstacle avoidance, localization, slip), so a mission whose
*estimate* already exceeds its budget will certainly exceed it: that is
when the compiler warns.  The durations are project estimates, listed in
``dsl/REFERENCE.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rocky7 import commands as cq

MAX_SPEED = 0.30  # [m/s] Table 1
TURN_RATE = 0.5  # [rad/s] project estimate: turning about the nominal axis at Table 5's 0.5 rad steps
POWER = 48.0  # [W] Table 1, total power requirement
OP_DURATION = {  # [s] project estimates of each operation's nominal duration
    "localize": 10.0,
    "image": 5.0,  # closeup / stereo; a panorama is 12 images
    "calibrate_spectrometer": 30.0,
    "spectrometer": 60.0,
    "laser": 10.0,
    "dig": 120.0,
    "dump": 30.0,
    "bury_seismometer": 600.0,
    "panel": 10.0,
}
PANORAMA_IMAGES = 12


@dataclass(frozen=True)
class Estimate:
    time: float  # [s]
    energy: float  # [Wh]
    distance: float  # [m]


def estimate(queue: cq.CommandQueue) -> Estimate:
    s = queue.settings
    x, y = s.start
    heading = s.start_heading
    t = 0.0
    dist = 0.0
    for c in queue.commands:
        p = c.params
        if isinstance(p, cq.Goto):
            dx, dy = p.target.x - x, p.target.y - y
            d = math.hypot(dx, dy)
            if d > 1e-9:
                want = math.atan2(dy, dx)
                t += abs(math.remainder(want - heading, 2 * math.pi)) / TURN_RATE
                heading = want
            t += d / MAX_SPEED
            dist += d
            x, y = p.target.x, p.target.y
        elif isinstance(p, cq.Turn):
            want = p.heading if p.heading is not None else math.atan2(p.face.y - y, p.face.x - x)  # type: ignore[union-attr]
            t += abs(math.remainder(want - heading, 2 * math.pi)) / TURN_RATE
            heading = want
        elif isinstance(p, cq.Wait):
            t += p.duration
        elif isinstance(p, cq.Image):
            t += OP_DURATION["image"] * (PANORAMA_IMAGES if p.kind == "panorama" else 1)
        else:
            t += OP_DURATION[c.op]
    return Estimate(t, t * POWER / 3600.0, dist)
