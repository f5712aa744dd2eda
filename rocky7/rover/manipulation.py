"""Onboard: the Manipulation state machine's plans -- bring a target into the arm's reach (section 4.5).

Paper section 4.5: "the vehicle moves itself to bring a target into reach": from the goal point g and the
approach vector a, eqs. 1-9 give the vehicle rotation alpha and displacement x that align the arm's plane
with the goal, then the arm angles (phi, theta, sigma).  :func:`plan_reach` does this from what the rover
KNOWS: its ESTIMATED pose (``rocky7.rover.estimation``) and the target as the mission and the operators
gave it.  It never reads the terrain.

Rotation about the shoulder vs about the nominal axis.  Eqs. 1-9 rotate the vehicle about the shoulder q
("generating only rotation about point q"), which Rocky 7 cannot do: its turns in place are about the
nominal axis mid-way between the double wheel pairs (section 2; ``Vehicle.axis_x`` = -0.165 m).  The
plan keeps the paper's solution (``paper``: alpha about q, the drive x) and then realises its heading with
the turn about the nominal axis that puts the shoulder's forward line through the paper's approach point
p (eq. 1): with A the nominal axis point, p - A = r (cos b, sin b) and y_q the shoulder's lateral offset,
that heading is h = b - asin(y_q / r) (the forward line through q keeps the rover-frame y = y_q).  Then
eqs. 1-9 solved again from the turned pose give alpha = 0 and the straight drive; solved once more after
it, alpha = drive = 0 and the arm angles (``final``).  Every step is checked: the final solution's tool
point is on the goal (``inverse_kinematics`` verifies it against forward kinematics).  When the approach
point ends up behind the shoulder (the target is very close), the rover backs up first.

Closed loop.  The executive performs the motions; the rover's estimate then differs slightly from the plan
(encoder and gyro noise) and the TRUE pose differs more (slip).  :func:`settle` re-solves eqs. 1-9 from the
new estimate; small residuals (< ``SETTLE_TURN`` / ``SETTLE_DRIVE``) are accepted and the joints of that
solution are commanded; larger ones make another positioning round.  The world puts the tool where those
joints put it from the true pose (``rocky7.world.science``): the localization error shows in the result.

How the rover knows a rock.  ``target NAME = rock near P within R`` names a rock that the operators
designate at run time, as on the paper's tests ("acquisition of a set of lander images, specification by the
operator of a series of way-points with several spectrometer pointing operations interspersed", section 6):
the operators pick, in the lander's images, the rock nearest P within R, and uplink its position, size and
height as the lander's stereo measures them (``rocky7.world.science.designate_rock``: ground truth plus a
range-dependent error, since the lander's cameras are outside the rover).  The rover then knows a
:class:`Designation` -- where to point -- and never the rock's material: what the spectrometer really sees
is decided by the world from the true arm pose.  No rock there is a fault of the command.

Aim points (project choices): ``approach down`` looks straight down at the designated rock's top (a point
target: the ground), from ``SPECTROMETER_STANDOFF`` above it; ``approach side`` looks at the rock's flank
facing the rover, at half its height, along the mission language's side approach (30 deg below the
horizontal, ``arm.named_approach``).  A dig puts the scoop hub straight down at the commanded depth below the
ground the rover stands on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rocky7.rover.arm import (
    ArmFault,
    ArmFaultReason,
    ArmGeometry,
    ArmSolution,
    PlanarPose,
    inverse_kinematics,
    named_approach,
    spectrometer_goal,
)
from rocky7.rover.vehicle import Motion, Pose, Straight, Turn, Vehicle, wrap_angle

SPECTROMETER_STANDOFF = 0.03  # [m] project choice: the 25 deg fibre cone's spot is then 1.4 cm across
MAX_POSITIONING_MOVE = 1.0  # [m] project choice: arm positioning moves without hazard detection, so it is
# kept short; a target farther than this needs a `goto` first (navigation's job) -> "out of reach"
SETTLE_TURN = math.radians(1.0)  # [rad] residual heading error accepted after positioning (project choice)
SETTLE_DRIVE = 0.01  # [m] residual drive accepted after positioning (project choice)
MAX_ROUNDS = 3  # positioning rounds before giving up (project choice)
DUMP_OFFSET = 0.03  # [m] project choice: the clamshell opens this high above the ground
LANDER_DELIVERY = 0.6  # [m] project choice: the returned sample is put this far from the lander's centre,
# inside its 0.75 m footprint, with the rover's front still outside it (the lander's sample container)
LANDER_DUMP_RANGE = 2.0  # [m] project choice: within this (estimated) distance of the lander `dump sample`
# delivers to the lander; elsewhere it drops the sample in front of the rover


@dataclass(frozen=True)
class Designation:
    """A target as the rover knows it (site frame).  For a rock: the operators' designation."""

    name: str
    x: float  # [m]
    y: float  # [m]
    kind: str = "point"  # "point" (the ground) | "rock"
    diameter: float = 0.0  # [m] rock's designated size
    height: float = 0.0  # [m] rock top above the ground


@dataclass(frozen=True)
class ReachPlan:
    """How to bring a goal into reach: motions for the vehicle, then the arm angles."""

    goal: np.ndarray  # (3,) [m] site frame (z relative to the ground the rover stands on)
    approach: np.ndarray  # (3,) unit
    paper: ArmSolution  # eqs. 1-9 from the start pose (alpha about the shoulder)
    motions: tuple[Motion, ...]  # what Rocky 7 does instead (turns about its nominal axis, straight drives)
    end_pose: Pose  # the planned pose after the motions
    final: ArmSolution  # eqs. 1-9 from end_pose: alpha = drive = 0, the joints to command

    @property
    def move_length(self) -> float:
        """[m] total straight distance of the plan."""
        return float(sum(abs(m.distance) for m in self.motions if isinstance(m, Straight)))


def _planar(pose: Pose, ground_z: float = 0.0) -> PlanarPose:
    return PlanarPose(pose.x, pose.y, ground_z, pose.heading)


def nominal_axis_heading(p_xy: np.ndarray, pose: Pose, want: float, vehicle: Vehicle, arm: ArmGeometry) -> float:
    """[rad] heading after a turn about the nominal axis that puts the shoulder's forward line through p.

    ``want`` picks the nearer of the two solutions (the paper's heading, pose.heading + alpha).
    """
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    ax = np.array([pose.x + c * vehicle.axis_x, pose.y + s * vehicle.axis_x])  # A, fixed during the turn
    d = np.asarray(p_xy, float)[:2] - ax
    r = float(np.hypot(d[0], d[1]))
    y_q = arm.shoulder[1]
    if r <= abs(y_q) + 1e-9:
        raise ArmFault(ArmFaultReason.APPROACH_IMPOSSIBLE, "the approach point is at the vehicle's rotation axis")
    b = math.atan2(d[1], d[0])
    k = math.asin(y_q / r)
    cands = (b - k, b - math.pi + k)
    return float(min(cands, key=lambda h: abs(wrap_angle(h - want))))


def plan_reach(goal: np.ndarray, approach: np.ndarray, estimate: Pose, *, ground_z: float = 0.0,
               surface_z: float | None = None, vehicle: Vehicle = Vehicle(), arm: ArmGeometry = ArmGeometry(),
               max_move: float = MAX_POSITIONING_MOVE) -> ReachPlan:
    """Plan the vehicle motions and arm angles that put the tool at ``goal`` along ``approach``.

    ``estimate`` is the rover's estimated pose; ``ground_z`` the height of the ground it stands on in the
    goal's z reference (0: goals are given relative to that ground); ``surface_z`` the ground height at the
    goal (default ``ground_z``).  Raises :class:`ArmFault` (out of reach, too deep, approach impossible),
    including when the positioning would move the vehicle more than ``max_move``.
    """
    g = np.asarray(goal, float)
    a = np.asarray(approach, float)
    a = a / np.linalg.norm(a)
    sz = ground_z if surface_z is None else surface_z
    paper = inverse_kinematics(g, a, _planar(estimate, ground_z), surface_z=sz, arm=arm)
    pose = estimate
    motions: list[Motion] = []
    sol = paper
    for _ in range(6):
        sol = inverse_kinematics(g, a, _planar(pose, ground_z), surface_z=sz, arm=arm)
        if abs(sol.alpha) < 1e-7 and abs(sol.drive) < 1e-7:
            break
        q = _planar(pose, ground_z).to_site(np.array(arm.shoulder))
        f = np.array([math.cos(pose.heading), math.sin(pose.heading)])
        ahead = float((sol.approach_point[:2] - q[:2]) @ f)
        if abs(sol.alpha) >= 1e-7:
            if abs(sol.alpha) > math.pi / 2 and -1.0 < ahead <= 0.0:
                m: Motion = Straight(ahead - 0.05)  # the approach point is just behind the shoulder: back up
            else:
                h = nominal_axis_heading(sol.approach_point, pose, pose.heading + sol.alpha, vehicle, arm)
                m = Turn(float(wrap_angle(h - pose.heading)))
        else:
            m = Straight(sol.drive)
        motions.append(m)
        pose = vehicle.apply(pose, m)
    else:
        raise ArmFault(ArmFaultReason.APPROACH_IMPOSSIBLE, "positioning for the arm did not converge")
    plan = ReachPlan(goal=g, approach=a, paper=paper, motions=tuple(motions), end_pose=pose, final=sol)
    moved = math.hypot(pose.x - estimate.x, pose.y - estimate.y)
    if moved > max_move:
        raise ArmFault(ArmFaultReason.OUT_OF_REACH,
                       f"the target is {moved:.2f} m of positioning away (the Manipulation state machine moves "
                       f"at most {max_move:.2f} m for the arm; goto it first)")
    return plan


@dataclass(frozen=True)
class Settled:
    """After positioning: either the arm joints to command, or another positioning round."""

    solution: ArmSolution  # eqs. 1-9 from the current estimate
    done: bool  # residual alpha and drive small enough: command solution.joints


def settle(goal: np.ndarray, approach: np.ndarray, estimate: Pose, *, ground_z: float = 0.0,
           surface_z: float | None = None, arm: ArmGeometry = ArmGeometry()) -> Settled:
    """Re-solve eqs. 1-9 from the new estimate; ``done`` when the residual turn and drive are small."""
    sz = ground_z if surface_z is None else surface_z
    sol = inverse_kinematics(np.asarray(goal, float), np.asarray(approach, float), _planar(estimate, ground_z),
                             surface_z=sz, arm=arm)
    return Settled(sol, abs(sol.alpha) <= SETTLE_TURN and abs(sol.drive) <= SETTLE_DRIVE)


# ---- goals for each operation --------------------------------------------------------------------------------


def spectrometer_aim(target: Designation, approach_kind: str, rover_xy: tuple[float, float],
                     ground_z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(goal (3,), approach (3,)) for the aperture to look at ``target`` (see the module docstring)."""
    a = named_approach(approach_kind, rover_xy, (target.x, target.y))
    if target.kind == "rock":
        if approach_kind == "down":
            aim = np.array([target.x, target.y, ground_z + target.height])
        else:
            d = np.array([target.x - rover_xy[0], target.y - rover_xy[1]])
            d /= max(float(np.linalg.norm(d)), 1e-9)
            r = 0.5 * target.diameter
            aim = np.array([target.x - 0.6 * r * d[0], target.y - 0.6 * r * d[1], ground_z + 0.5 * target.height])
    else:
        aim = np.array([target.x, target.y, ground_z])
    return spectrometer_goal(aim, a, SPECTROMETER_STANDOFF)


def dig_goal(x: float, y: float, depth: float, ground_z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(goal, approach): the scoop hub straight down at ``depth`` below the ground."""
    return np.array([x, y, ground_z - depth]), np.array([0.0, 0.0, -1.0])


def dump_goal(estimate: Pose, lander: tuple[float, float] | None, ground_z: float = 0.0
              ) -> tuple[np.ndarray, np.ndarray, bool]:
    """(goal, approach, to_lander): where to open the clamshell.

    Near the lander (within ``LANDER_DUMP_RANGE`` of the estimate) the sample is delivered to the lander:
    ``LANDER_DELIVERY`` from its centre, on the rover's side.  Elsewhere it drops in front of the rover.
    """
    a = np.array([0.0, 0.0, -1.0])
    if lander is not None:
        d = np.array([estimate.x - lander[0], estimate.y - lander[1]])
        dist = float(np.linalg.norm(d))
        if dist <= LANDER_DUMP_RANGE and dist > 1e-6:
            p = np.asarray(lander, float) + LANDER_DELIVERY * d / dist
            return np.array([p[0], p[1], ground_z + DUMP_OFFSET]), a, True
    c, s = math.cos(estimate.heading), math.sin(estimate.heading)
    ahead = 0.55  # [m] project choice: ahead of the vehicle centre, in reach with no move
    return np.array([estimate.x + ahead * c, estimate.y + ahead * s, ground_z + DUMP_OFFSET]), a, False
