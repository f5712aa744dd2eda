"""The end effector's two scoops and what their relative angle makes of them (paper section 2, Fig. 10).

"The end-effector of the arm has two independently drivable scoops, which can rotate continuously.
In this way, they can be positioned as a clamshell to scoop and store soil samples, or back to back to
form a parallel jaw gripper with side tongs allowing rock and cylindrical instrument grasping.  Also,
when rotated together through 360 deg, they deploy a white target stored in the fork of the end
effector. [...] Each hub has a small hole in it.  For one relative angle between the scoops, the holes
align and open an aperture" (section 2).

Model.  Both scoops turn about the hub axis (the arm plane's normal).  Their angles from the link are
``sigma + relative/2`` (scoop A) and ``sigma - relative/2`` (scoop B): ``sigma`` is the end-effector
axis of the arm equations (eq. 8), ``relative`` decides the mode:

==========================  ================================  =========================================
relative angle              mode                              use
==========================  ================================  =========================================
0                           clamshell closed                  holds a soil sample
(0, 90 deg]                 clamshell open                    ready to scoop / dumping
180 deg - gamma, gamma in   gripper (back to back, tongs)     rocks, the 5 cm seismometer cylinder;
[0, 80 deg]                                                   jaw opening 2 r sin(gamma/2), r = 4.5 cm
-45 deg +- 2 deg            spectrometer aperture open        the hub holes align (only there)
==========================  ================================  =========================================

All the angles and sizes in this table are project choices (the paper gives none); the ranges are
disjoint, and the aperture angle -45 deg lies outside the clamshell and gripper ranges, so the aperture is closed whenever the
scoops hold or grasp anything; the +-2 deg tolerance is a ~1 mm hole on a ~15 mm hub radius.

The state is immutable; each operation returns the new state or raises :class:`ScoopFault` with the
reason (e.g. "cannot grasp while holding soil").  Rotating both scoops together through +360 deg
deploys the white calibration target, -360 deg stows it; both need empty scoops (a sample would
spill, a rock would fall).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import Enum

from rocky7.constants import SEISMOMETER_DIAMETER

CLAMSHELL_OPEN_MAX = math.radians(90.0)  # [rad] widest clamshell opening (project choice)
CLAMSHELL_SCOOP_OPENING = math.radians(75.0)  # [rad] opening used to scoop (project choice)
GRIPPER_MAX_GAMMA = math.radians(80.0)  # [rad] widest jaw angle away from back-to-back (project choice)
TONG_RADIUS = 0.045  # [m] hub axis to tong (project choice): max jaw opening 2*0.045*sin(40 deg) = 5.8 cm
APERTURE_ANGLE = math.radians(-45.0)  # [rad] relative angle where the hub holes align (project choice)
APERTURE_TOLERANCE = math.radians(2.0)  # [rad] half-width of the aligned-holes window (project choice)
ANGLE_TOLERANCE = math.radians(1.0)  # [rad] "at" a named relative angle (project choice)
SCOOP_CAPACITY = 40e-6  # [m^3] soil the closed clamshell holds, 40 cm^3 (project choice: two 4x3x1.7 cm cups)


class Holding(str, Enum):
    NOTHING = "nothing"
    SOIL = "soil"
    ROCK = "rock"
    SEISMOMETER = "seismometer"


class ScoopMode(str, Enum):
    CLAMSHELL_CLOSED = "clamshell closed"
    CLAMSHELL_OPEN = "clamshell open"
    GRIPPER = "gripper"
    APERTURE = "spectrometer aperture"
    BETWEEN = "between modes"


class ScoopFault(Exception):
    """An end-effector operation that cannot be done in the current state (a command fault)."""

    def __init__(self, operation: str, reason: str) -> None:
        super().__init__(f"{operation}: {reason}")
        self.operation = operation
        self.reason = reason


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def jaw_opening(relative: float) -> float:
    """[m] distance between the tongs for a relative angle in the gripper range (0 when back to back)."""
    gamma = abs(math.pi - abs(_wrap(relative)))
    return 2.0 * TONG_RADIUS * math.sin(gamma / 2.0)


def gripper_relative_for(width: float) -> float:
    """[rad] relative angle at which the jaws are ``width`` [m] apart."""
    return math.pi - 2.0 * math.asin(width / (2.0 * TONG_RADIUS))


MAX_JAW_OPENING = 2.0 * TONG_RADIUS * math.sin(GRIPPER_MAX_GAMMA / 2.0)  # [m] 5.8 cm


@dataclass(frozen=True)
class ScoopState:
    sigma: float = 0.0  # [rad] end-effector axis from the link (mean of the two scoop angles)
    relative: float = 0.0  # [rad] scoop A minus scoop B, wrapped to (-pi, pi]
    holding: Holding = Holding.NOTHING
    sample_volume: float = 0.0  # [m^3] soil in the clamshell
    held_width: float = 0.0  # [m] width of the grasped rock / instrument
    target_deployed: bool = False  # the white calibration target is out of the fork

    # ---- derived -----------------------------------------------------------------------------
    @property
    def scoop_angles(self) -> tuple[float, float]:
        """[rad] (scoop A, scoop B) from the link."""
        return self.sigma + self.relative / 2.0, self.sigma - self.relative / 2.0

    @property
    def aperture_open(self) -> bool:
        """The hub holes align iff the relative angle is within tolerance of the aperture angle."""
        return abs(_wrap(self.relative - APERTURE_ANGLE)) <= APERTURE_TOLERANCE

    @property
    def mode(self) -> ScoopMode:
        r = _wrap(self.relative)
        if self.aperture_open:
            return ScoopMode.APERTURE
        if abs(r) <= ANGLE_TOLERANCE:
            return ScoopMode.CLAMSHELL_CLOSED
        if 0.0 < r <= CLAMSHELL_OPEN_MAX:
            return ScoopMode.CLAMSHELL_OPEN
        if abs(math.pi - abs(r)) <= GRIPPER_MAX_GAMMA + 1e-9:
            return ScoopMode.GRIPPER
        return ScoopMode.BETWEEN

    # ---- operations (each returns the new state) ---------------------------------------------
    def _need_empty(self, op: str) -> None:
        if self.holding is not Holding.NOTHING:
            raise ScoopFault(op, f"the scoops hold {self.holding.value}")

    def point(self, sigma: float) -> ScoopState:
        """Turn both scoops together to a new end-effector angle (the relative angle is kept)."""
        if abs(sigma - self.sigma) >= 2.0 * math.pi - 1e-9:
            raise ScoopFault("point", "a full turn of both scoops moves the calibration target; "
                             "use deploy_target / stow_target")
        return replace(self, sigma=float(sigma))

    def open_clamshell(self, opening: float = CLAMSHELL_SCOOP_OPENING) -> ScoopState:
        if self.holding is Holding.SOIL:
            raise ScoopFault("open clamshell", "the clamshell holds a soil sample (dump it instead)")
        self._need_empty("open clamshell")
        if not ANGLE_TOLERANCE < opening <= CLAMSHELL_OPEN_MAX:
            raise ScoopFault("open clamshell", f"opening {math.degrees(opening):.0f} deg outside "
                             f"({math.degrees(ANGLE_TOLERANCE):.0f}, {math.degrees(CLAMSHELL_OPEN_MAX):.0f}] deg")
        return replace(self, relative=float(opening))

    def scoop(self, volume: float) -> ScoopState:
        """Close the open clamshell through the soil: it then holds ``min(volume, capacity)`` [m^3]."""
        if self.mode is not ScoopMode.CLAMSHELL_OPEN:
            raise ScoopFault("scoop", f"the scoops are {self.mode.value}, not an open clamshell")
        self._need_empty("scoop")
        if self.target_deployed:
            raise ScoopFault("scoop", "the calibration target is deployed; stow it first")
        if volume <= 0.0:
            raise ScoopFault("scoop", "no soil was taken (the scoop met rock or nothing)")
        return replace(self, relative=0.0, holding=Holding.SOIL, sample_volume=min(float(volume), SCOOP_CAPACITY))

    def dump(self) -> tuple[ScoopState, float]:
        """Open the clamshell and let the sample fall; returns (new state, volume dumped [m^3])."""
        if self.holding is not Holding.SOIL:
            raise ScoopFault("dump", f"the scoops hold {self.holding.value}, not a soil sample")
        return replace(self, relative=CLAMSHELL_SCOOP_OPENING, holding=Holding.NOTHING, sample_volume=0.0), \
            self.sample_volume

    def to_gripper(self, gamma: float = GRIPPER_MAX_GAMMA) -> ScoopState:
        """Turn the scoops back to back with the jaws open ``gamma`` [rad] from closed."""
        if self.holding is Holding.SOIL:
            raise ScoopFault("gripper", "cannot grasp while holding soil (dump the sample first)")
        self._need_empty("gripper")
        if not 0.0 <= gamma <= GRIPPER_MAX_GAMMA:
            raise ScoopFault("gripper", f"jaw angle {math.degrees(gamma):.0f} deg outside [0, "
                             f"{math.degrees(GRIPPER_MAX_GAMMA):.0f}] deg")
        return replace(self, relative=_wrap(math.pi - gamma))

    def grasp(self, width: float, what: Holding = Holding.ROCK) -> ScoopState:
        """Close the open jaws on an object ``width`` [m] across (a rock, or the 5 cm seismometer)."""
        if self.holding is Holding.SOIL:
            raise ScoopFault("grasp", "cannot grasp while holding soil (dump the sample first)")
        self._need_empty("grasp")
        if what not in (Holding.ROCK, Holding.SEISMOMETER):
            raise ScoopFault("grasp", f"cannot grasp {what.value}")
        if self.mode is not ScoopMode.GRIPPER:
            raise ScoopFault("grasp", f"the scoops are {self.mode.value}, not a gripper")
        if width <= 0.0 or width > jaw_opening(self.relative) + 1e-12:
            raise ScoopFault("grasp", f"object {width * 100:.1f} cm across does not fit the jaws "
                             f"({jaw_opening(self.relative) * 100:.1f} cm open)")
        return replace(self, relative=_wrap(gripper_relative_for(width)), holding=what, held_width=float(width))

    def release(self) -> ScoopState:
        if self.holding not in (Holding.ROCK, Holding.SEISMOMETER):
            raise ScoopFault("release", f"the jaws hold {self.holding.value}")
        return replace(self, relative=_wrap(math.pi - GRIPPER_MAX_GAMMA), holding=Holding.NOTHING, held_width=0.0)

    def deploy_target(self) -> ScoopState:
        """Rotate both scoops together through +360 deg: the white target comes out of the fork."""
        self._need_empty("deploy calibration target")
        if self.target_deployed:
            raise ScoopFault("deploy calibration target", "the target is already deployed")
        return replace(self, target_deployed=True)

    def stow_target(self) -> ScoopState:
        """Rotate both scoops together through -360 deg: the white target goes back into the fork."""
        self._need_empty("stow calibration target")
        if not self.target_deployed:
            raise ScoopFault("stow calibration target", "the target is not deployed")
        return replace(self, target_deployed=False)

    def open_aperture(self) -> ScoopState:
        """Set the relative angle where the hub holes align (the spectrometer sees out)."""
        self._need_empty("open aperture")
        return replace(self, relative=APERTURE_ANGLE)

    def close_aperture(self) -> ScoopState:
        """Back to a closed clamshell: the holes no longer align (a dark reference can be taken)."""
        self._need_empty("close aperture")
        return replace(self, relative=0.0)


SEISMOMETER_WIDTH = SEISMOMETER_DIAMETER  # [m] section 5: the tongs grasp the 5 cm cylinder
