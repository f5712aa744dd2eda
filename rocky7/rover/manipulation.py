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
height (``rocky7.world.sim.World.designation``: the true rock nearest P within R, its position as the
lander's stereo measures it -- ground truth plus a range-dependent error along the lander camera's line of
sight, ``rocky7.world.science.designation_sigma``, fitted to bench/RESULTS-designation.md: about 1 cm at
2 m, 11 cm at 10 m).  The operators' error is also in P itself: a mission planned in the browser (``rocky7 plan``, ``rocky7.gctl``) holds the lander stereo's
estimate of the point the operator clicked, with its range-dependent error, so a wrong P finds another
rock, or none.  The rover then knows a
:class:`Designation` -- where to point -- and never the rock's material: what the spectrometer really sees
is decided by the world from the true arm pose.  No rock there is a fault of the command.
Because the designation is in the lander's (site) frame and the rover's estimate has drifted since its last fix,
the rover re-acquires the rock before pointing: one stereo look (``rocky7.rover.vision``), and in its elevation
map the blob nearest where the designation falls, within 3 sigma of its own position uncertainty
(:func:`reacquire_radius`, :func:`find_rock`); the arm
then aims at that blob, expressed in the rover's own (estimated) frame, so the localization error cancels.  A rock
too low for stereo (under ``REACQUIRE_MIN_HEIGHT``) is aimed at by the designation alone.

The laser spot (section 5: "this laser spot can then be imaged, providing a record of the exact location").
Before a reading of a rock the aim is checked: the spot is found in a laser-on minus laser-off image
(:func:`find_laser_spot`) and its range along the line of sight is where the camera's ray through it passes
the line of sight (:func:`laser_range`) -- both in the body frame, so the rover's position error does not
enter.  A spot much farther than the aim (a side look) or low on the wheels' plane (a down look) is on the
ground beside the rock (:func:`laser_on_rock`); the rover then tries the next aim point
(:func:`aim_candidates`).

Where positioning is blocked (a move refused by the executive or stopped by a rock) or has no plan from where
the rover stands, the science handlers back away once and approach again, then try other stances around the
target (:func:`stance_poses`, reached by :func:`moves_to_pose`: the vehicle rotation of section 4.5 from another
direction), each checked against the hazard map before it is made (``science_ops``); a dig is aimed at
the plane under the wheels and positioned ``DIG_PLAN_MARGIN`` deeper (:func:`ground_plane_z`,
:func:`dig_plan_margin`), and deeper still by what the scoop's guarded move found the ground at the hole to lie below
that plane, once it has touched it; a close-up target out of both camera pairs' view is brought into view by a turn and a
drive (:func:`into_view`), or where that is blocked by the smallest turn either way that brings it into the front
or the rear pair's view (:func:`view_plans`).

Aim points (project choices): ``approach down`` looks straight down at the designated rock's top (a point
target: the ground), from ``SPECTROMETER_STANDOFF`` above it; ``approach side`` looks along the mission
language's side approach (30 deg below the horizontal, ``arm.named_approach``, steeper for a low rock: see
:func:`spectrometer_aim`) at the rock's axis at 3/4 of its height, so the line of sight meets the rock's near
flank or top first.  Where it really lands is the world's business (the laser spot records it).  A dig puts
the scoop hub straight down at the commanded depth below the ground the rover stands on.

The dig site (``dig``, ``bury seismometer``).  A soil point is planned in the site frame and reached by dead
reckoning since the last fix (its error 10-30 cm at 8-10 m from the lander), so the hole can land on a rock that
the plan's point is clear of.  At the dig's stance, before the arm is set, the rover looks at the point with its
own cameras (:func:`dig_site`): a blob of the elevation map standing ``SITE_MIN_HEIGHT`` above the local ground
(with its flank down to ``SITE_FLANK_HEIGHT``) is a rock, its width the blob's equivalent diameter and its volume
the blob's height integral times ``SITE_MASS_FACTOR`` (the buried part and the cells' averaging); the scoop's own rule
(``rocky7.obstacles.scoop_action``: lifted, pushed aside, or too big) says whether it is in the way.  When one is
within the hole's disc and ``SITE_CLEARANCE``, the hole moves to the nearest seen soil clear of it, within the
position uncertainty's radius (:func:`reacquire_radius`: where the planned point may lie, as the rover knows
its own position) and ``SITE_MAX_MOVE``.  Likewise when the vehicle cannot stand to dig the planned point - every
stance about it (``stance_poses``) holds a hazard or contact point of the rover's own map within the stance
clearance, a rock the vehicle cannot cross beside the hole - the hole moves to the nearest point within the same
radius that has such a stance (:func:`room_to_dig`): the soil beside the rock rather than no sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rocky7.rover.arm import (
    ArmFault, ArmFaultReason, ArmSolution, inverse_kinematics, named_approach, spectrometer_goal,
)
from rocky7.hardware.arm import ArmGeometry, ArmJoints, PlanarPose, forward_kinematics
from rocky7.hardware.vehicle import Motion, Pose, Straight, Turn, Vehicle, wrap_angle
from rocky7.world.readings import Designation

SPECTROMETER_STANDOFF = 0.03  # [m] project choice: the 25 deg fibre cone's spot is then 1.4 cm across
MAX_POSITIONING_MOVE = 1.5  # [m] project choice: arm positioning is a few short moves (each checked against the
# hazard map), not navigation; a target farther than this needs a `goto` first (navigation's job) -> "out of reach"
SETTLE_TURN = math.radians(1.0)  # [rad] residual heading error accepted after positioning (project choice)
SETTLE_DRIVE = 0.01  # [m] residual tool misplacement accepted after positioning (project choice)
MAX_ROUNDS = 3  # positioning rounds before giving up (project choice)
BACKUP_MARGIN = 0.10  # [m] project choice: back up until eq. 1's approach point is this far ahead of the shoulder
BACKUP_MAX = 0.6  # [m] project choice: approach points farther to the side than this are reached by turning
FACE_TOLERANCE = math.radians(30.0)  # [rad] project choice: before backing up, face a goal farther off the heading
FACE_MIN_DISTANCE = 0.20  # [m] project choice: ... when it is farther than this from the shoulder horizontally;
# nearer, backing up and eqs. 1-9's rotation bring it into reach (a 10 cm hole is dug right under the shoulder:
# its bearing from it is noise, and facing it by a turn about the nominal axis, 42 cm behind, turned the rover
# round and backed it 0.9 m: seismometer.r7 vl1 seed 13)
REACQUIRE_RADIUS = 0.40  # [m] project choice: search around the designation, ~3x the localization error
# after a few metres (estimation's linear error growth)
REACQUIRE_MIN_RADIUS = 0.12  # [m] project choice: the search radius right after a fix (3 grid cells)
REACQUIRE_MIN_HEIGHT = 0.02  # [m] project choice: above the stereo elevation noise and the soil relief
REACQUIRE_SIZE_FRACTION = 0.25  # project choice: a blob covering a quarter of the designated disc's cells is
# rock-sized (a rock half hidden by its own shadow or the view's edge still shows that much); issue 15, tuned on
# marsyard_tour mars_nominal seed 1 (a one-cell speck 15 cm from the designation beat the 15-cell rock at 20 cm)
REACQUIRE_MIN_CELLS = 1  # project choice: a 5-10 cm rock covers one or two 4 cm cells (measured on 40 rocks
# of mars_nominal with a 10 cm designation error: 33 found on the rock, 3 wrong, 4 not found; 2 cells: 27/3/10)
SIDE_AIM_HEIGHT = 0.75  # project choice: a side look aims at the rock's axis at 3/4 of its height, so the
# descending line of sight meets the rock's near flank or top before the ground
SIDE_MARGIN = 0.03  # [m] project choice: how far ahead of the shoulder a side look's approach point must lie
SETTLE_APPROACH = math.radians(5.0)  # [rad] project choice: approach direction error accepted when the arm
# points at the goal from where the rover stands
DIG_PLAN_MARGIN = 0.02  # [m] project choice: a dig is positioned for a bottom this much deeper than asked (as
# far as the 10 cm digging depth allows), so the bottom stays in reach where the ground at the hole is lower than
# the plane under the wheels or the vehicle slipped while positioning (the world allows 1.5 cm of scoop lip)
DUMP_OFFSET = 0.03  # [m] project choice: the clamshell opens this high above the ground
LANDER_DELIVERY = 0.6  # [m] project choice: the returned sample is put this far from the lander's centre,
# inside its 0.75 m footprint, with the rover's front still outside it (the lander's sample container)
LANDER_DUMP_RANGE = 2.0  # [m] project choice: within this (estimated) distance of the lander `dump sample`
# delivers to the lander; elsewhere it drops the sample in front of the rover


class PositioningTooFar(ArmFault):
    """Out of reach because the positioning would move the vehicle more than ``MAX_POSITIONING_MOVE``: a
    `goto` is needed first (no other approach from here helps)."""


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
    pose = estimate
    motions: list[Motion] = []
    # Eq. 1's approach point p depends only on the shoulder's height.  When it lies behind the shoulder or
    # just ahead of it (the rover stands too close, e.g. for a shallow side approach to a low rock), eqs. 1-9
    # turn the vehicle around or find no solution; Rocky 7 backs up first, straight, until p is ahead.
    def ahead_of_shoulder(pz: Pose) -> tuple[float, float]:
        q = _planar(pz, ground_z).to_site(np.array(arm.shoulder))
        p_xy = (g + a * ((q[2] - g[2]) / a[2]))[:2]
        f = np.array([math.cos(pz.heading), math.sin(pz.heading)])
        rel = p_xy - q[:2]
        return float(rel @ f), float(abs(rel[0] * f[1] - rel[1] * f[0]))

    if abs(a[2]) > 1e-9:
        ahead, side = ahead_of_shoulder(pose)
        if ahead < BACKUP_MARGIN and side < BACKUP_MAX:
            # too close: face the goal (a turn about the nominal axis that puts the shoulder's forward line
            # through it) if it is off to the side, then back up straight
            q = _planar(pose, ground_z).to_site(np.array(arm.shoulder))
            bearing = math.atan2(g[1] - q[1], g[0] - q[0])
            # a goal near the shoulder has no bearing worth facing: backing up straight is enough
            if float(np.hypot(g[0] - q[0], g[1] - q[1])) > FACE_MIN_DISTANCE \
                    and abs(wrap_angle(bearing - pose.heading)) > FACE_TOLERANCE:
                try:
                    h = nominal_axis_heading(g[:2], pose, bearing, vehicle, arm)
                except ArmFault:  # the goal is at the turning axis (right behind the shoulder): pull away first
                    m0: Motion = Straight(2 * BACKUP_MARGIN)
                    motions.append(m0)
                    pose = vehicle.apply(pose, m0)
                    h = nominal_axis_heading(g[:2], pose, bearing, vehicle, arm)
                m0 = Turn(float(wrap_angle(h - pose.heading)))
                motions.append(m0)
                pose = vehicle.apply(pose, m0)
                ahead, side = ahead_of_shoulder(pose)
            if ahead < BACKUP_MARGIN:
                m0 = Straight(ahead - BACKUP_MARGIN)
                motions.append(m0)
                pose = vehicle.apply(pose, m0)
    def solve(pz: Pose) -> ArmSolution:
        try:
            return inverse_kinematics(g, a, _planar(pz, ground_z), surface_z=sz, arm=arm)
        except ArmFault as err:
            if err.reason is not ArmFaultReason.APPROACH_IMPOSSIBLE:
                raise
            raise _no_approach(g, estimate, arm) from None  # the joint limit is the solver's: say it as the planner

    paper = solve(pose)
    sol = paper
    for _ in range(6):
        sol = solve(pose)
        if abs(sol.alpha) < 1e-7 and abs(sol.drive) < 1e-7:
            break
        q = _planar(pose, ground_z).to_site(np.array(arm.shoulder))
        f = np.array([math.cos(pose.heading), math.sin(pose.heading)])
        ahead = float((sol.approach_point[:2] - q[:2]) @ f)
        if abs(sol.alpha) >= 1e-7:
            if abs(sol.alpha) > math.pi / 2 and -1.0 < ahead <= 0.0:
                m: Motion = Straight(ahead - 0.05)  # the approach point is just behind the shoulder: back up
            else:
                try:
                    h = nominal_axis_heading(sol.approach_point, pose, pose.heading + sol.alpha, vehicle, arm)
                    m = Turn(float(wrap_angle(h - pose.heading)))
                except ArmFault:
                    m = Straight(-BACKUP_MARGIN)  # p on the turning axis: step back, then turn
        else:
            m = Straight(sol.drive)
        motions.append(m)
        pose = vehicle.apply(pose, m)
    else:
        raise _no_approach(g, estimate, arm)
    plan = ReachPlan(goal=g, approach=a, paper=paper, motions=tuple(motions), end_pose=pose, final=sol)
    moved = math.hypot(pose.x - estimate.x, pose.y - estimate.y)
    if moved > max_move:
        raise PositioningTooFar(ArmFaultReason.OUT_OF_REACH,
                       f"the target is {moved:.2f} m of positioning away (the Manipulation state machine moves "
                       f"at most {max_move:.2f} m for the arm; goto it first)")
    return plan


def _no_approach(goal: np.ndarray, estimate: Pose, arm: ArmGeometry) -> ArmFault:
    """The fault for a goal that no turn and drive of section 4.5 (eqs. 1-9) brings the arm to from ``estimate``,
    in the planner's terms - where the target is from the rover - not the solver's (issue 13: "positioning for the
    arm did not converge" and joint angles were shown to the user)."""
    q = _planar(estimate).to_site(np.array(arm.shoulder))
    dx, dy = float(goal[0] - q[0]), float(goal[1] - q[1])
    bearing = math.degrees(float(wrap_angle(math.atan2(dy, dx) - estimate.heading)))
    side = "ahead" if abs(bearing) < 1.0 else f"{abs(bearing):.0f} deg to the {'left' if bearing > 0 else 'right'}"
    return ArmFault(ArmFaultReason.APPROACH_IMPOSSIBLE,
                    f"no turn and drive from here brings the arm to it along its approach (the target is "
                    f"{math.hypot(dx, dy):.2f} m from the shoulder, {side} of the heading)")


@dataclass(frozen=True)
class Settled:
    """After positioning: either the arm joints to command, or another positioning round."""

    solution: ArmSolution | None  # eqs. 1-9 from the current estimate (None when they have no solution here)
    done: bool  # the goal is in reach from here: command ``joints``
    joints: ArmJoints | None = None
    miss: float = math.inf  # [m] how far the tool will be from the goal (as the rover knows its pose)
    approach_error: float = 0.0  # [rad] angle between the achieved and the asked approach


def point_from_here(goal: np.ndarray, approach: np.ndarray, estimate: Pose, *, ground_z: float = 0.0,
                    arm: ArmGeometry = ArmGeometry()) -> tuple[ArmJoints, float, float] | None:
    """Joints that point the link from the shoulder straight at the goal without moving the vehicle.

    Returns (joints, miss [m] = |tool - g| by forward kinematics, approach error [rad]) or None when phi would
    leave its limits; theta is clamped to its limits.  The arm's one link leaves the tool on a sphere of
    radius L about q, so this is exact only at |g - q| = L; the approach is the asked one projected into the
    arm's plane (its out-of-plane part is the error).
    """
    pose = _planar(estimate, ground_z)
    q = pose.to_site(np.array(arm.shoulder))
    g = np.asarray(goal, float)
    d = g - q
    n = float(np.linalg.norm(d))
    if n < 1e-9:
        return None
    u = d / n
    f, lft = pose.forward, pose.left
    ux, uy, uz = float(u @ f), float(u @ lft), float(u[2])
    theta = math.acos(max(-1.0, min(1.0, ux)))
    if theta < 1e-6:
        phi = 0.0
    else:
        phi = math.atan2(uy, -uz)
    lo, hi = arm.phi_limits
    tlo, thi = arm.theta_limits
    if not lo <= phi <= hi:
        return None
    theta = min(max(theta, tlo), thi)  # a goal just behind the vertical (a 10 cm hole) is pointed at from the limit
    e = math.sin(phi) * lft - math.cos(phi) * np.array([0.0, 0.0, 1.0])
    a = np.asarray(approach, float)
    a = a / np.linalg.norm(a)
    ang = math.atan2(float(a @ e), float(a @ f))
    sigma = (ang - theta + math.pi) % (2.0 * math.pi) - math.pi
    joints = ArmJoints(phi=phi, theta=theta, sigma=sigma)
    st = forward_kinematics(pose, joints, arm)
    miss = float(np.linalg.norm(st.tool - g))
    err = math.acos(max(-1.0, min(1.0, float(st.approach @ a))))
    return joints, miss, err


def settle(goal: np.ndarray, approach: np.ndarray, estimate: Pose, *, ground_z: float = 0.0,
           surface_z: float | None = None, arm: ArmGeometry = ArmGeometry()) -> Settled:
    """Re-solve eqs. 1-9 from the new estimate; ``done`` when the residual turn and drive are small."""
    sz = ground_z if surface_z is None else surface_z
    g = np.asarray(goal, float)
    a = np.asarray(approach, float)
    pose = _planar(estimate, ground_z)
    try:
        sol: ArmSolution | None = inverse_kinematics(g, a, pose, surface_z=sz, arm=arm)
    except ArmFault:
        sol = None
    if sol is not None and abs(sol.alpha) <= SETTLE_TURN and abs(sol.drive) <= SETTLE_DRIVE:
        # commanding these joints without the residual manoeuvre misplaces the tool by about the residual
        # rotation about the shoulder times the goal's horizontal distance from it, plus the residual drive
        q = pose.to_site(np.array(arm.shoulder))
        miss = abs(sol.alpha) * float(np.hypot(*(g - q)[:2])) + abs(sol.drive)
        return Settled(sol, True, sol.joints, miss, 0.0)
    # Near-degenerate geometry (the approach line passing close to the shoulder: a 10 cm hole right under it,
    # a side look along the link) makes alpha ill-conditioned although the goal is in reach: point from here.
    direct = point_from_here(g, a, estimate, ground_z=ground_z, arm=arm)
    if direct is not None:
        joints, miss, err = direct
        if miss <= SETTLE_DRIVE and err <= SETTLE_APPROACH:
            return Settled(sol, True, joints, miss, err)
    return Settled(sol, False)


# ---- goals for each operation --------------------------------------------------------------------------------


def spectrometer_aim(target: Designation, approach_kind: str, estimate: Pose, ground_z: float = 0.0,
                     arm: ArmGeometry = ArmGeometry()) -> tuple[np.ndarray, np.ndarray]:
    """(goal (3,), approach (3,)) for the aperture to look at ``target`` (see the module docstring).

    The side approach is taken horizontally from the arm's shoulder (where the rover thinks it is) toward
    the target: the approach line then passes over the shoulder, so eqs. 1-9 align the arm's plane with
    little rotation (from the vehicle's centre, a rover not facing the target would need a plane that the
    33 cm arm cannot reach across).
    """
    q = _planar(estimate, ground_z).to_site(np.array(arm.shoulder))
    rover_xy = (float(q[0]), float(q[1]))
    a = named_approach(approach_kind, rover_xy, (target.x, target.y))
    if approach_kind == "side":
        # Steepen the side look for a low target: eqs. 1-9 need eq. 1's approach point p (where the line of
        # sight reaches the shoulder's height) ahead of the shoulder once the arm reaches the goal; at 30 deg
        # a line to a rock a few cm high reaches the shoulder's 23 cm behind it.  With the arm's plane along
        # the line, the link then drops (q_z - g_z) over L cos(theta); the line must drop faster.
        d_h = np.array([a[0], a[1]]) / max(float(np.hypot(a[0], a[1])), 1e-12)
        dep = math.asin(-a[2])
        for _ in range(3):
            a_try = np.array([math.cos(dep) * d_h[0], math.cos(dep) * d_h[1], -math.sin(dep)])
            gz = _side_aim_z(target, ground_z) - aim_standoff(target, "side", a_try) * a_try[2]
            drop = q[2] - gz
            if not 0.0 < drop < arm.length:
                break
            run = arm.length * math.cos(math.asin(drop / arm.length)) - SIDE_MARGIN
            if run <= 0:
                break
            dep = max(dep, math.atan2(drop, run))
        a = np.array([math.cos(dep) * d_h[0], math.cos(dep) * d_h[1], -math.sin(dep)])
    if target.kind == "rock":
        if approach_kind == "down":
            aim = np.array([target.x, target.y, ground_z + target.ground + target.height])
        else:
            aim = np.array([target.x, target.y, _side_aim_z(target, ground_z)])
    else:
        aim = np.array([target.x, target.y, ground_z])
    return spectrometer_goal(aim, a, aim_standoff(target, approach_kind, a))


def aim_standoff(target: Designation, approach_kind: str, approach: np.ndarray) -> float:
    """[m] from the aim point back to the aperture along the line of sight.  A side look at a rock aims at its
    axis: the aperture stays ``SPECTROMETER_STANDOFF`` outside the rock's designated radius, measured along the
    descending line (radius / cos(depression)), so the arm does not reach into the rock; elsewhere the
    standoff alone."""
    if target.kind != "rock" or approach_kind != "side":
        return SPECTROMETER_STANDOFF
    a = np.asarray(approach, float)
    c = max(float(np.hypot(a[0], a[1])) / float(np.linalg.norm(a)), 0.2)
    return SPECTROMETER_STANDOFF + 0.5 * target.diameter / c


@dataclass(frozen=True)
class Reacquired:
    """A rock found again in the rover's own stereo elevation map (rover / travel frame)."""

    x: float  # [m] ahead, in the frame of the elevation map
    y: float  # [m] left
    height: float  # [m] the blob's top above the local ground
    ground: float  # [m] the local ground around it, above the ground plane under the wheels
    cells: int


def reacquire_radius(sigma_xy: float) -> float:
    """[m] where to look for the designated rock: 3 sigma of the estimate's position uncertainty plus 8 cm,
    within [``REACQUIRE_MIN_RADIUS``, ``REACQUIRE_RADIUS``] -- a blob farther away than the rover can be wrong
    about its own position is another rock or stereo noise (a gate on the measurement; the laser check of the
    aim catches a wrong blob).  The 8 cm (project
    choice, tried against 4 and 12 cm on spectro_survey runs) covers the lander fix's error at 5-10 m, which
    its reported sigma understates, and the rock's own extent."""
    return float(min(max(3.0 * sigma_xy + 0.08, REACQUIRE_MIN_RADIUS), REACQUIRE_RADIUS))


def find_rock(elevation, near_xy: tuple[float, float], expected_height: float,
              search_radius: float = REACQUIRE_RADIUS, expected_diameter: float | None = None) -> Reacquired | None:
    """Find the designated rock in a stereo elevation map (``rocky7.rover.vision.elevation.ElevationMap``).

    ``near_xy`` is where the designation puts the rock in the map's frame (from the estimated pose).  The local
    ground is the median of the known cells within ``search_radius`` (rocks cover few of them).  Cells higher
    than max(``REACQUIRE_MIN_HEIGHT``, half the designated height) above it are grouped into 8-connected
    blobs; a blob of at least ``REACQUIRE_MIN_CELLS`` cells whose top is at most 1.5 times the designated
    height (+ 3 cm) is a candidate -- a towering blob is stereo noise or another rock -- and
    the candidate nearest the designation wins.  With the designated diameter, a candidate covering at least
    ``REACQUIRE_SIZE_FRACTION`` of the cells a disc of that diameter covers is preferred to a smaller one
    nearer: the designation is off by the lander stereo's error (up to a few tens of cm at 10 m), so a
    one-cell speck of stereo noise near it is likelier than the rock only when nothing of the rock's size is
    seen.  Its height-weighted centroid is the rock.  None when no candidate is found (a rock too low or
    small for stereo, or unseen).
    """
    from scipy import ndimage

    if elevation is None:
        return None
    gx, gy = elevation.grid.centres()
    h = np.asarray(elevation.height, dtype=float)
    near = np.hypot(gx - near_xy[0], gy - near_xy[1]) <= search_radius
    known = near & np.isfinite(h)
    if known.sum() < 5:
        return None
    ground = float(np.median(h[known]))
    rel = np.where(known, h - ground, -1.0)
    thr = max(REACQUIRE_MIN_HEIGHT, 0.5 * expected_height)
    mask = rel > thr
    if not mask.any():
        return None
    lab, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    min_size = 0 if expected_diameter is None else REACQUIRE_SIZE_FRACTION * math.pi * (
        0.5 * float(expected_diameter)) ** 2 / float(elevation.grid.cell) ** 2
    best: tuple[tuple[bool, float], Reacquired] | None = None
    for k in range(1, n + 1):
        sel = lab == k
        cells = int(sel.sum())
        top = float(rel[sel].max())
        if cells < REACQUIRE_MIN_CELLS or top > 1.5 * expected_height + 0.03:
            continue
        w = rel[sel]
        cx, cy = float(np.sum(gx[sel] * w) / w.sum()), float(np.sum(gy[sel] * w) / w.sum())
        key = (cells < min_size, math.hypot(cx - near_xy[0], cy - near_xy[1]))  # rock-sized first, then nearest
        if best is None or key < best[0]:
            best = (key, Reacquired(cx, cy, top, ground, cells))
    return best[1] if best else None


@dataclass(frozen=True)
class DigSite:
    """What the rover's stereo look saw at a planned hole (:func:`dig_site`), frame of the elevation map."""

    x: float  # [m] where to dig: the planned point, or the nearest clear soil when a rock is in the way
    y: float
    moved: float  # [m] from the planned point (0: dig as planned)
    rock: tuple[float, float, float] | None  # the rock in the way: diameter [m], height [m], mass [kg]; None clear
    clear: bool  # False: a rock in the way and no clear soil within the radius (dig as planned)


SITE_MIN_HEIGHT = 0.02  # [m] project choice: a cell this far above the local ground is rock (REACQUIRE_MIN_HEIGHT:
# above the stereo elevation noise and the soil relief)
SITE_CLEARANCE = 0.06  # [m] project choice: a rock cell's centre this far beyond the hole's rim is out of the way
# (a 4 cm cell's half width and a rock's flank under SITE_MIN_HEIGHT, 2 cm, plus 2 cm of drift over the move)
SITE_MAX_MOVE = 0.15  # [m] project choice: the farthest a hole moves off a rock (a sample from beside the planned
# point, not another site; the tuning runs' holes met rocks 9-12 cm from clear soil, the lander fix's error 8-10 m
# out); within that, the position uncertainty's radius (reacquire_radius) bounds it
SITE_FLANK_HEIGHT = 0.015  # [m] project choice: a rock's blob is its cells this far above the local ground that
# join cells SITE_MIN_HEIGHT up (4 cm cells average a small rock's top and flank down: with the 2 cm threshold
# alone a rock 11-17 cm across and 4-9 cm high showed as 1-5 cells, no 2 x 2 block; bench/bench_dig_site.py)
SITE_MASS_FACTOR = 2.0  # project choice: the look's mass of a rock is its blob's volume times this - the look sees
# the exposed part through those cells, the scoop meets the whole rock, buried part included (true / seen mass of
# the rocks the scoop cannot take: median 1.2-1.4, 90th percentile 1.9-2.2 in bench_dig_site.py's views); chosen
# on its seeds 100-119 (rocks too big caught 61-68 % -> 88-90 %, with 1.5 and 2.5 as near; a rock the scoop takes
# then judged in the way 6-10 %: its hole moves up to SITE_MAX_MOVE), reported on seeds 200-219
SITE_MIN_KNOWN = 0.6  # project choice: the hole's disc and clearance must be this much seen to be dug in (a rock
# hides the ground behind it from the cameras)


def _ground_plane(gx: np.ndarray, gy: np.ndarray, h: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """[m] the local ground under every cell: the plane fitted to the heights of ``cells`` (least squares), fitted
    again without the cells more than ``SITE_FLANK_HEIGHT`` above the first (rocks and their flanks); their median
    where fewer than 10 cells are left.  A slope across the map (the soil's own, or what the levelling by the
    estimated tilt leaves: 4-5 cm across the 60 cm a look at a hole takes in, seen from a vehicle tilted 6 deg)
    would otherwise stand above a flat median as rock."""
    keep = cells.copy()
    for _ in range(2):
        if int(keep.sum()) < 10:
            return np.full(h.shape, float(np.median(h[cells])))
        a = np.column_stack([np.ones(int(keep.sum())), gx[keep], gy[keep]])
        coef = np.linalg.lstsq(a, h[keep].astype(float), rcond=None)[0]
        plane = coef[0] + coef[1] * gx + coef[2] * gy
        keep = cells & (h - plane <= SITE_FLANK_HEIGHT)
    return plane


def dig_site(elevation, near_xy: tuple[float, float], search_radius: float,
             mass_factor: float = SITE_MASS_FACTOR) -> DigSite | None:
    """Check a planned hole at ``near_xy`` (the elevation map's frame) in a stereo elevation map (module
    docstring, "The dig site").  None when the look did not see the hole's disc (less than ``SITE_MIN_KNOWN`` of
    it known): the dig goes ahead as planned.

    The local ground is the plane fitted to the known cells within ``search_radius`` + 15 cm
    (:func:`_ground_plane`).  Cells
    ``SITE_FLANK_HEIGHT`` above it form 8-connected blobs; a blob with a cell ``SITE_MIN_HEIGHT`` up that the
    scoop cannot take (``scoop_action`` of its equivalent diameter and its height integral's volume times
    ``mass_factor`` is None) whose cells come within ``HOLE_RADIUS`` + ``SITE_CLEARANCE`` of the point is in the
    way; the hole then moves to the nearest cell centre within ``search_radius`` whose disc is that far from
    every such blob's cells and ``SITE_MIN_KNOWN`` seen.  A hole less than ``SITE_MIN_KNOWN`` seen is judged only
    when such a rock is seen in it (a rock standing in the hole hides the ground behind it)."""
    import cv2

    from rocky7.obstacles import HOLE_RADIUS, ROCK_DENSITY, scoop_action

    if elevation is None:
        return None
    cell = float(elevation.grid.cell)
    gx, gy = elevation.grid.centres()
    h = np.asarray(elevation.height, dtype=float)
    known = np.isfinite(h)
    d0 = np.hypot(gx - near_xy[0], gy - near_xy[1])
    keep = HOLE_RADIUS + SITE_CLEARANCE
    win = 2 * int(math.ceil(keep / cell)) + 1  # the disc and its clearance as a square window of cells
    seen = cv2.blur(known.astype(np.float32), (win, win), borderType=cv2.BORDER_CONSTANT)
    local = known & (d0 <= search_radius + 0.15)
    if not (d0 <= keep).any() or not local.any():
        return None
    hole_seen = float(seen.flat[int(np.argmin(d0))]) >= SITE_MIN_KNOWN
    rel = np.where(known, h - _ground_plane(gx, gy, h, local), 0.0)
    n, lab, stats, _ = cv2.connectedComponentsWithStats((rel > SITE_FLANK_HEIGHT).astype(np.uint8), connectivity=8)
    peak = np.zeros(n, bool)  # a blob is the flank about cells SITE_MIN_HEIGHT up; a flank without one is soil
    peak[np.unique(lab[rel > SITE_MIN_HEIGHT])] = True
    peak[0] = False
    lab = np.where(peak[lab], lab, 0)
    high = (lab > 0).astype(np.uint8)
    vol = np.bincount(lab.ravel(), weights=np.clip(rel, 0.0, None).ravel() * cell * cell, minlength=n)
    top = np.zeros(n)
    np.maximum.at(top, lab.ravel(), rel.ravel())
    # a rock the scoop cannot take (10 cm and more across) covers a block of 2 x 2 cells; a streak one cell wide is
    # the matcher's (thin diagonal lines of cells 20-30 cm up on level ground, bench/RESULTS-stereo.md)
    solid = np.zeros(n, bool)
    solid[np.unique(lab[cv2.morphologyEx(high, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8)) > 0])] = True
    diameter = 2.0 * np.sqrt(stats[:, cv2.CC_STAT_AREA] * cell * cell / math.pi)  # each blob's equivalent disc
    big = np.zeros(n, bool)
    for k in np.flatnonzero(solid[1:]) + 1:
        big[k] = scoop_action(float(diameter[k]), float(vol[k]) * mass_factor) is None
    rock = big[lab] & (rel > SITE_MIN_HEIGHT)  # where it stands: its cells SITE_MIN_HEIGHT up (SITE_CLEARANCE
    # holds its flank below that); the flank weighs in its mass
    if not (rock & (d0 <= keep)).any():
        if not hole_seen:  # a rock standing in the hole hides part of it; without one, an unseen hole is not judged
            return None
        return DigSite(float(near_xy[0]), float(near_xy[1]), 0.0, None, True)
    k = int(np.bincount(lab[rock & (d0 <= keep)]).argmax())  # the rock in the way (most cells near the point)
    what = (float(diameter[k]), float(top[k]), float(vol[k]) * mass_factor * ROCK_DENSITY)
    far = cv2.distanceTransform((~rock).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * cell
    ok = known & (far >= keep) & (seen >= SITE_MIN_KNOWN) & (d0 <= search_radius)
    if not ok.any():
        return DigSite(float(near_xy[0]), float(near_xy[1]), 0.0, what, False)
    j = int(np.argmin(np.where(ok, d0, np.inf)))
    return DigSite(float(gx.flat[j]), float(gy.flat[j]), float(d0.flat[j]), what, True)


ROOM_STEP = 0.03  # [m] project choice: the rings of candidate holes about the planned point (under the arm's 4 cm
# placement error in the hole's width: no two candidates dig different soil)
ROOM_DIRECTIONS = 16  # project choice: candidate holes on each ring (every 22.5 deg: 6 cm apart on the 15 cm ring)


def room_to_dig(goal_xy: tuple[float, float], estimate: Pose, memory, *, dig_ahead: float, clearance: float,
                max_move: float, arm: ArmGeometry = ArmGeometry()) -> tuple[float, float, float] | None:
    """Where a dig's hole goes when the vehicle cannot stand to dig the planned one (module docstring, "The dig
    site"): ``(x, y, moved)`` of the nearest candidate within ``max_move`` [m] of ``goal_xy`` - on rings every
    ``ROOM_STEP``, ``ROOM_DIRECTIONS`` on each - that has a stance (``stance_poses``, the shoulder ``dig_ahead``
    behind it) whose envelope grown by ``clearance`` holds no hazard or contact point of ``memory`` (a
    :class:`~rocky7.rover.motion_check.HazardMemory`: what the rover's own looks and wheels found), with no such
    point within ``HOLE_RADIUS`` + ``clearance`` of the hole itself.  None when the planned hole has such a stance
    (what stands in the way is then not the rock beside the hole) or no candidate has one."""
    from rocky7.obstacles import HOLE_RADIUS

    def has_stance(x: float, y: float) -> bool:
        return any(memory.clear_at(p, clearance) for p in stance_poses((x, y), estimate, dig=True,
                                                                       dig_ahead=dig_ahead, arm=arm))

    gx, gy = float(goal_xy[0]), float(goal_xy[1])
    if has_stance(gx, gy):
        return None
    pts = memory.every_point()  # not empty: the planned hole has no clear stance
    a = np.arange(ROOM_DIRECTIONS) * (2.0 * math.pi / ROOM_DIRECTIONS)
    for r in np.arange(1, int(round(max_move / ROOM_STEP)) + 1) * ROOM_STEP:
        cx, cy = gx + r * np.cos(a), gy + r * np.sin(a)
        d = np.hypot(cx[:, None] - pts[None, :, 0], cy[:, None] - pts[None, :, 1]).min(axis=1)
        order = np.argsort(-d, kind="stable")  # the candidates farthest from what was seen first
        for k in order[d[order] > HOLE_RADIUS + clearance].tolist():
            if has_stance(float(cx[k]), float(cy[k])):
                return float(cx[k]), float(cy[k]), float(r)
    return None


def tilt_compensated(goal: np.ndarray, approach: np.ndarray, estimate: Pose, pitch: float, roll: float,
                     ground_z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Goal and approach for the level arm model such that the TILTED vehicle puts the tool on the real goal.

    The arm equations model a level vehicle; the rover knows its pitch and roll from the accelerometers.  With
    R the body-to-site rotation (heading, pitch, roll) and Rz its heading part, the tool of the tilted vehicle
    is at c + R p for the rover-frame point p that the level model puts at c + Rz p; so the level model must be
    asked for c + Rz R^T (g - c), along Rz R^T a (c: the vehicle's origin on its ground).
    """
    from rocky7.hardware.vehicle import body_to_site

    R = body_to_site(estimate.heading, pitch, roll)
    Rz = body_to_site(estimate.heading, 0.0, 0.0)
    M = Rz @ R.T
    c = np.array([estimate.x, estimate.y, ground_z])
    return c + M @ (np.asarray(goal, float) - c), M @ np.asarray(approach, float)


def _side_aim_z(target: Designation, ground_z: float) -> float:
    return ground_z + target.ground + (SIDE_AIM_HEIGHT * target.height if target.kind == "rock" else 0.0)


def dig_goal(x: float, y: float, depth: float, ground_z: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(goal, approach): the scoop hub straight down at ``depth`` below the ground."""
    return np.array([x, y, ground_z - depth]), np.array([0.0, 0.0, -1.0])


def ground_plane_z(estimate: Pose, pitch: float, roll: float, x: float, y: float) -> float:
    """[m] height at (x, y) of the plane the wheels stand on, above the ground under the vehicle centre.

    What the rover knows of the ground at a hole it has not touched yet: its own tilt (accelerometers)
    continued; the scoop then finds the real surface by touch.
    """
    from rocky7.hardware.vehicle import body_to_site

    n = body_to_site(estimate.heading, pitch, roll) @ np.array([0.0, 0.0, 1.0])
    return float(-(n[0] * (x - estimate.x) + n[1] * (y - estimate.y)) / n[2])


def dig_plan_margin(depth: float, arm: ArmGeometry = ArmGeometry(), low: float = 0.0) -> float:
    """[m] how much deeper than the hole's bottom the dig is positioned for: ``DIG_PLAN_MARGIN``, plus ``low``
    [m] where a guarded move found the ground at the hole that much below the plane under the wheels, less where
    the arm's 10 cm digging depth leaves less (section 2)."""
    return max(0.0, min(DIG_PLAN_MARGIN + max(low, 0.0), arm.max_dig_depth - depth))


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


# ---- the laser spot (section 5): where the aim really lands --------------------------------------------------

LASER_MIN_DN = 40.0  # [DN] project choice: the 680 nm spot must brighten the laser-on image by this much over
# the laser-off image (after a 1 px Gaussian smoothing); the camera's noise differs by a few DN between frames
LASER_MAX_GAP = 0.02  # [m] project choice: the camera's ray to the spot and the line of sight must pass this close
# (farther apart: a reflection or a bright pixel, not the spot on the line)
LASER_TRIES = 5  # project choice: aim points tried before the reading is given up (an arm move and an image each)


def find_laser_spot(on: np.ndarray, off: np.ndarray) -> tuple[float, float] | None:
    """(u, v) [px] of the laser spot: the peak of (laser on - laser off), its centroid over the pixels above
    half the peak in a 7 x 7 window; None when the peak is under ``LASER_MIN_DN`` (no spot in view)."""
    import cv2

    d = cv2.GaussianBlur(on.astype(np.float32) - off.astype(np.float32), (0, 0), 1.0)
    v, u = np.unravel_index(int(np.argmax(d)), d.shape)
    peak = float(d[v, u])
    if peak < LASER_MIN_DN:
        return None
    v0, v1, u0, u1 = max(v - 3, 0), min(v + 4, d.shape[0]), max(u - 3, 0), min(u + 4, d.shape[1])
    w = np.clip(d[v0:v1, u0:u1] - 0.5 * peak, 0.0, None)
    yy, xx = np.mgrid[v0:v1, u0:u1]
    return float((w * xx).sum() / w.sum()), float((w * yy).sum() / w.sum())


def laser_range(uv: tuple[float, float], K: np.ndarray, D: np.ndarray, rover_from_camera: np.ndarray,
                joints: ArmJoints, arm: ArmGeometry = ArmGeometry()) -> tuple[float, float, np.ndarray] | None:
    """(range [m] along the line of sight from the aperture to the spot, gap [m] between the two rays, the spot
    (3,) [m] in the body frame, whose z is its height above the plane the wheels stand on).

    Both rays are in the rover's body frame, so the rover's position error does not enter: the camera's ray
    through the spot's pixel (the calibrated fisheye model ``K``, ``D`` and the camera's mount) and the
    spectrometer's line of sight (forward kinematics of the commanded ``joints``).  The spot is where the
    line of sight passes closest to the camera's ray.  None when the rays are near parallel, the spot would
    lie behind the aperture or the camera, or the rays pass farther apart than ``LASER_MAX_GAP``.
    """
    import cv2

    n = cv2.fisheye.undistortPoints(np.array([[uv]], dtype=np.float64), np.asarray(K, float),
                                    np.asarray(D, float).reshape(4, 1)).reshape(2)
    r_c = np.array([n[0], n[1], 1.0])
    r = np.asarray(rover_from_camera, float)[:3, :3] @ (r_c / np.linalg.norm(r_c))
    c = np.asarray(rover_from_camera, float)[:3, 3]
    st = forward_kinematics(PlanarPose(0.0, 0.0, 0.0, 0.0), joints, arm)
    o, a = st.tool, st.approach
    b = float(r @ a)
    den = 1.0 - b * b
    if den < 1e-6:
        return None
    w0 = c - o
    s = (b * float(a @ w0) - float(r @ w0)) / den  # along the camera ray
    t = (float(a @ w0) - b * float(r @ w0)) / den  # along the line of sight
    gap = float(np.linalg.norm((c + s * r) - (o + t * a)))
    if s <= 0.0 or t < -0.01 or gap > LASER_MAX_GAP:
        return None
    t = max(t, 0.0)
    return t, gap, o + t * a


LASER_DOWN_HEIGHT = 0.5  # project choice: a down look's spot is on the rock when it lies at least this fraction of
# the designated height (and 1.5 cm) above the plane the wheels stand on


def laser_on_rock(rng: float, spot_body: np.ndarray, target: Designation, designated_height: float,
                  approach_kind: str, approach: np.ndarray) -> tuple[bool, str]:
    """Is the laser spot on the rock?  A side look: its range along the line of sight
    (:func:`laser_on_target_range`).  A down look: its height above the wheels' plane (body z), at least
    ``LASER_DOWN_HEIGHT`` of the operators' designated height -- the aperture's own height is only as good as
    the stereo's estimate of the rock's top, the spot's height is measured."""
    if approach_kind == "down":
        need = max(LASER_DOWN_HEIGHT * designated_height, 0.015)
        z = float(spot_body[2])
        return z >= need, f"spot {z * 100:.1f} cm above the wheels' plane (on the rock from {need * 100:.1f} cm)"
    limit = laser_on_target_range(target, approach_kind, approach)
    return rng <= limit, f"spot {rng * 100:.1f} cm along the line of sight (on the rock within {limit * 100:.1f} cm)"


def laser_on_target_range(target: Designation, approach_kind: str, approach: np.ndarray) -> float:
    """[m] the farthest the laser spot may lie along the line of sight for the aim to be on the rock.

    On the rock the spot is at most ``aim_standoff`` away (a down look meets the top there; a side look meets the
    near flank at or before the aim point on the rock's axis).  A line that misses the rock meets the ground instead:
    a down look the rock's height farther, a side look the aim point's height over the line's sine farther.
    The limit is half-way (project choice).
    """
    if target.kind != "rock":
        return math.inf
    if approach_kind == "down":
        miss = target.height
    else:
        miss = SIDE_AIM_HEIGHT * target.height / max(abs(float(np.asarray(approach, float)[2])), 0.2)
    return aim_standoff(target, approach_kind, approach) + 0.5 * miss


def aim_candidates(designated: Designation, reacquired: Designation | None, rover_xy: tuple[float, float]
                   ) -> list[Designation]:
    """Aim points to try, best first, until the laser shows one on the rock (``LASER_TRIES`` at most): the
    rock as re-acquired by stereo (if it was), the operators' designation (its size and height: a wrong blob's
    are wrong too), then points a quarter of the rock's diameter to either side of the designation, across the
    line from the rover (project choice: a side look that misses passes beside the rock; the residual error of
    the rover's fix is about that)."""
    out = [reacquired] if reacquired is not None else []
    out.append(designated)
    d = np.array([designated.x - rover_xy[0], designated.y - rover_xy[1]])
    n = float(np.linalg.norm(d))
    u = d / n if n > 1e-6 else np.array([1.0, 0.0])
    step = 0.25 * designated.diameter
    for side in (1.0, -1.0, 0.0):
        off = side * step * np.array([-u[1], u[0]]) if side else -step * u
        out.append(Designation(designated.name, designated.x + float(off[0]), designated.y + float(off[1]), "rock",
                               designated.diameter, designated.height, designated.ground))
    return out[:LASER_TRIES]


# ---- close-up images: the target into a camera's view ----------------------------------------------------------

VIEW_MARGIN_PX = 12.0  # [px] project choice: a target this far inside the image's edge is in view
CLOSEUP_RANGE = 0.55  # [m] project choice: where a target out of view is put, ahead of the vehicle centre (the
# front cameras see the ground from 0.32 m ahead; 0.55 m is the middle of the lower half of the image)


def camera_sees(point_rover: np.ndarray, K: np.ndarray, D: np.ndarray, rover_from_camera: np.ndarray,
                size: tuple[int, int]) -> tuple[float, float] | None:
    """Pixel (u, v) of a rover-frame point in a calibrated fisheye camera, None when it is out of view."""
    import cv2

    inv = np.linalg.inv(np.asarray(rover_from_camera, float))
    p = inv[:3, :3] @ np.asarray(point_rover, float) + inv[:3, 3]
    if p[2] <= 0.05 * float(np.linalg.norm(p)):
        return None
    uv, _ = cv2.fisheye.projectPoints(p.reshape(1, 1, 3), np.zeros(3), np.zeros(3), np.asarray(K, float),
                                      np.asarray(D, float).reshape(4, 1))
    u, v = (float(c) for c in uv.ravel())
    w, h = size
    if not (VIEW_MARGIN_PX <= u <= w - VIEW_MARGIN_PX and VIEW_MARGIN_PX <= v <= h - VIEW_MARGIN_PX):
        return None
    return u, v


def into_view(target_xy: tuple[float, float], estimate: Pose, pairs: dict, vehicle: Vehicle = Vehicle()
              ) -> list[Motion]:
    """Motions that bring a ground point into the view of the front or rear cameras (none when one sees it):
    a turn about the nominal axis to face it, then a straight drive that puts it ``CLOSEUP_RANGE`` ahead."""
    c, s = math.cos(estimate.heading), math.sin(estimate.heading)
    dx, dy = target_xy[0] - estimate.x, target_xy[1] - estimate.y
    p = np.array([c * dx + s * dy, -s * dx + c * dy, 0.0])
    for pair in pairs.values():
        if camera_sees(p, pair.left.K, pair.left.D, pair.rover_from_left, pair.image_size) is not None:
            return []
    ax = vehicle.axis_x
    turn = math.atan2(p[1], p[0] - ax)
    dist = math.hypot(p[0] - ax, p[1]) + ax  # ahead of the centre once the axis faces it
    out: list[Motion] = []
    if abs(turn) > 1e-3:
        out.append(Turn(float(turn)))
    if abs(dist - CLOSEUP_RANGE) > 0.02:
        out.append(Straight(float(dist - CLOSEUP_RANGE)))
    return out


# ---- other approaches: stances around the target, other turns into view ----------------------------------------

APPROACH_DIRECTIONS = (45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 180.0)  # [deg] project choice: where the rover
# stands for another approach, about the target from the side it stands on now (section 4.5 gives the vehicle the
# freedom to rotate about the target: eqs. 1-9 work from any heading; these are eight directions, 45 deg apart)
POINTING_STANDOFF = 0.55  # [m] project choice: a pointing stance puts the vehicle centre this far from the target,
# facing it (the shoulder 0.30 m from it: eqs. 1-9 then need only a short drive; CLOSEUP_RANGE for the cameras)
VIEW_TURN_STEP = math.radians(5.0)  # [rad] project choice: the turns tried to bring a target into view
VIEW_BACKOFF = 0.25  # [m] project choice: a back-off before the turn (one nominal translation, Table 5)


def _forward(h: float) -> np.ndarray:
    return np.array([math.cos(h), math.sin(h)])


def moves_to_pose(start: Pose, goal: Pose, vehicle: Vehicle = Vehicle()) -> list[Motion]:
    """A turn about the nominal axis, a straight drive and a turn that take the vehicle from ``start`` to
    ``goal`` exactly (slip-free).

    A turn leaves the nominal axis point A = centre + axis_x * forward where it is and a straight moves it along
    the heading, so the drive must take A to the goal's axis point A2 along one line: heading atan2(A2 - A), or
    that reversed (driving backwards), whichever needs less turning."""
    ax = vehicle.axis_x
    a0 = np.array([start.x, start.y]) + ax * _forward(start.heading)
    a2 = np.array([goal.x, goal.y]) + ax * _forward(goal.heading)
    d = a2 - a0
    s = float(np.hypot(d[0], d[1]))
    out: list[Motion] = []
    if s < 1e-3:
        t = float(wrap_angle(goal.heading - start.heading))
        return [Turn(t)] if abs(t) > 1e-3 else []
    h1 = math.atan2(d[1], d[0])
    options = []
    for h, dist in ((h1, s), (h1 + math.pi, -s)):
        t1, t2 = float(wrap_angle(h - start.heading)), float(wrap_angle(goal.heading - h))
        options.append((abs(t1) + abs(t2), t1, dist, t2))
    _, t1, dist, t2 = min(options)
    if abs(t1) > 1e-3:
        out.append(Turn(t1))
    out.append(Straight(dist))
    if abs(t2) > 1e-3:
        out.append(Turn(t2))
    return out


def dig_reach_ahead(depth_below_ground: float, arm: ArmGeometry = ArmGeometry()) -> float:
    """[m] how far ahead of the shoulder (horizontally) the scoop hub reaches a point ``depth_below_ground``
    below the ground the wheels stand on: the link's horizontal run sqrt(L^2 - (q_z + depth)^2), 0 where the
    drop is the whole link (a 10 cm hole: straight down)."""
    drop = arm.shoulder[2] + max(float(depth_below_ground), 0.0)
    return math.sqrt(max(arm.length ** 2 - drop ** 2, 0.0))


def stance_poses(target_xy: tuple[float, float], estimate: Pose, *, dig: bool, dig_ahead: float = 0.0,
                 arm: ArmGeometry = ArmGeometry()) -> list[Pose]:
    """Poses to approach the target from, in the order ``APPROACH_DIRECTIONS``: facing the target from each
    direction about it, relative to the direction the rover stands in now.  A dig's stance puts the target
    ``dig_ahead`` ahead of the shoulder, on its forward line (:func:`dig_reach_ahead`: where the scoop reaches
    the hole's bottom with the vehicle standing, eq. 9's drive nil); a pointing stance puts the vehicle
    centre ``POINTING_STANDOFF`` from it (eqs. 1-9 then place the arm from there)."""
    tx, ty = float(target_xy[0]), float(target_xy[1])
    b0 = math.atan2(estimate.y - ty, estimate.x - tx)
    out = []
    for deg in APPROACH_DIRECTIONS:
        beta = b0 + math.radians(deg)
        h = float(wrap_angle(beta + math.pi))
        f = _forward(h)
        left = np.array([-f[1], f[0]])
        if dig:
            c = np.array([tx, ty]) - (arm.shoulder[0] + dig_ahead) * f - arm.shoulder[1] * left
        else:
            c = np.array([tx, ty]) + POINTING_STANDOFF * np.array([math.cos(beta), math.sin(beta)])
        out.append(Pose(float(c[0]), float(c[1]), h))
    return out


def _seen_by_any(target_xy: tuple[float, float], pose: Pose, pairs: dict) -> bool:
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    dx, dy = target_xy[0] - pose.x, target_xy[1] - pose.y
    p = np.array([c * dx + s * dy, -s * dx + c * dy, 0.0])
    return any(camera_sees(p, pair.left.K, pair.left.D, pair.rover_from_left, pair.image_size) is not None
               for pair in pairs.values())


def view_plans(target_xy: tuple[float, float], estimate: Pose, pairs: dict, vehicle: Vehicle = Vehicle()
               ) -> list[list[Motion]]:
    """Ways to bring a ground point into the view of the front or the rear camera pair (the paper's four
    cameras, Table 1 and section 4.4: there is no other camera), best first; [] when one pair sees it already.

    The smallest turn left and the smallest turn right about the nominal axis after which a pair sees it (the
    rear pair counts: a turn the other way round may bring the target into the rear cameras' view sooner), the
    same after backing ``VIEW_BACKOFF``; first of all :func:`into_view`'s turn to face it and drive (the target
    then in the middle of the lower half of the image), the others where that one is blocked.  Each plan is
    checked against the hazards by the caller before it is made."""
    if _seen_by_any(target_xy, estimate, pairs):
        return []
    plans: list[list[Motion]] = []
    n = int(round(math.pi / VIEW_TURN_STEP))
    for pre in ([], [Straight(-VIEW_BACKOFF)]):
        start = estimate
        for m in pre:
            start = vehicle.apply(start, m)
        for sign in (1.0, -1.0):
            for k in range(0 if pre else 1, n + 1):
                t = Turn(sign * k * VIEW_TURN_STEP)
                if _seen_by_any(target_xy, vehicle.apply(start, t), pairs):
                    plans.append(pre + ([t] if k else []))
                    break
    plans.sort(key=lambda p: (sum(abs(m.distance) for m in p if isinstance(m, Straight)),
                              sum(abs(m.angle) for m in p if isinstance(m, Turn))))
    face = into_view(target_xy, estimate, pairs, vehicle)
    uniq: list[list[Motion]] = []
    for p in [face] + plans:
        if p and p not in uniq:
            uniq.append(p)
    return uniq
