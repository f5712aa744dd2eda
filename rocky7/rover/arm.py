r"""Rocky 7's arm: the paper's inverse solution (section 4.5, Fig. 9, eqs. 1-9), onboard.

The arm's geometry, joints and forward kinematics are hardware definitions shared with the world:
:mod:`rocky7.hardware.arm` (re-exported here for the inverse solution's callers).

Geometry (read from the equations and section 2)
-----------------------------------------------
Section 2: "a 2 d.o.f. shoulder that can store it across the front of the chassis, reach down to
10 cm below the surface or move in a conical fashion in front of the vehicle".  Eqs. 1-9 say how:
the arm is ONE rigid link of length L from the shoulder q to the end effector (the scoop hub, where
the spectrometer aperture is), and the end effector's axis is turned by the scoop angle sigma.

* joint 1, phi, turns the *arm plane* about the vehicle's forward axis through q (the line
  q + k*v, v the heading).  phi = 0: the plane is vertical and its "down" side is -z; phi > 0 tilts
  it to the left (+y of the rover frame).  This is the "conical fashion": a fixed theta swept by
  phi draws a cone about the forward axis.
* joint 2, theta, turns the link inside that plane, from the forward axis (theta = 0, arm straight
  ahead, horizontal) towards the plane's down side (theta = 90 deg, link perpendicular to the
  forward axis: straight down at phi = 0, across the front of the chassis at phi = -90 deg, which
  is the stowed pose).
* the scoops turn (continuously) about the arm plane's normal at the hub; sigma is the angle of the
  end-effector axis (the approach direction a) from the link, in the same sense as theta.

Side view of the arm plane (phi = 0: the plane is vertical), vehicle facing right (+x)::

                              q               f               p
       _______________        o---------------+---------------o---> s = v, the forward axis
      |    chassis    |          \  theta     |            /      (at shoulder height)
      |_______________|             \         | d       /     a: approach line through g and p
        (O)   (O)   (O)    link L      \      |      /           (the scoop axis, eq. 8)
    --------------------------------------\---|---/------------------ ground, z = 0
                                             \|/
                                              * g  goal (at most 10 cm below the ground)

    q shoulder; p the approach line's point at shoulder height (eq. 1); s = p - q (eq. 2); f the
    foot of g on the forward axis, d = f - g (eq. 5 gives its direction, eq. 9 uses the vector);
    theta = asin(|d| / L) (eq. 7); the vehicle turns about q until v is along s (eqs. 3-4), then
    drives until |f - q| = L cos(theta) (eq. 9).  With phi != 0 the picture tilts about s.

Rover-frame position of the shoulder (project choice from Table 1, ``ArmGeometry.shoulder``):
x = 0.255 m, mid-way between the chassis front (41/2 = 20.5 cm) and the vehicle front (61/2 = 30.5 cm)
-- the 10 cm in between is where the stowed arm lies "across the front of the chassis";
y = +0.085 m, so that the stowed 33 cm arm (pointing to -y) ends exactly at the vehicle's side
(49/2 = 24.5 cm: 0.085 - 0.33 = -0.245); z = 0.23 m, inside the chassis band (16 cm clearance to
31 cm height) and chosen so that the arm pointing straight down reaches exactly the paper's 10 cm
below the surface (0.23 - 0.33 = -0.10).

The inverse solution, and the corrections made to the paper's equations
-----------------------------------------------------------------------
Every correction is marked ``# CORRECTION eq. N`` beside the code; :func:`paper_inverse` evaluates
the equations literally, as printed, so the tests can show where they fail.

* eq. 1 (q vs p): p is the point of the approach line through g at the *shoulder's* height.  It uses
  the shoulder q before the vehicle moves; that is valid because the manoeuvre (rotation about q,
  translation along the new heading) never changes q's height.  p does not depend on the sign of a.
* eq. 2: printed s = q - p, but the text says p lies "along a vector s from the shoulder" and eq. 3
  aligns the heading v with s: with s = q - p a goal straight ahead gives alpha = 180 deg.  Fixed:
  s = p - q (horizontal by construction).
* eq. 3: arccos loses the turn direction.  Fixed: signed alpha = atan2((v x s).z, v.s).  Eq. 3 is
  undefined when p = q (the approach line passes through the shoulder -- e.g. the spectrometer looking
  along the link, sigma = 0): any horizontal axis through q then holds the plane, and the solver takes
  the smallest turn (0, +-0.5 deg, ...) that satisfies the joint limits.
* eq. 4 and eq. 9 both define x.  Eq. 4, |c - q| alpha, is the arc the vehicle centre c travels while
  the vehicle turns about the shoulder q ("generating only rotation about point q"); we report it as
  ``centre_arc`` (with the *horizontal* distance |c - q|: q is 23 cm up, c on the ground) and the exact
  displacement of the centre (chord 2|c - q| sin(alpha/2)) in the new pose.  Eq. 9's x is the drive
  along the new heading that brings the goal into reach: ``drive``.
* eq. 5: s x (s x a) has length |s x a| = sin(angle(s, a)), not 1.  Fixed: divide by |s x a|.  It is
  then the unit vector from g towards its foot on the forward axis when a points *into* the goal
  (the convention here: a is the direction the tool moves along to reach g; for the spectrometer, its
  line of sight).
* eq. 6: arcsin|z x d| gives only |phi| <= 90 deg: left and right tilts look the same.  Fixed: the
  plane's down side is e = -d (or +d, whichever side g is on, so that theta >= 0) and
  phi = atan2(e.y_left, -e.z), signed, with y_left = z x s.
* eq. 7: as printed once d is a unit vector; its sign tells which side of the axis g is on
  (handled by the choice of e above).
* eq. 8: arccos(a.s) is unsigned.  Fixed: sigma = atan2(a.e, a.s) - theta, wrapped to (-pi, pi].
* eq. 9: printed x = L cos(theta) - |g + d - q| is the distance to drive *backwards*, and the norm
  loses the sign when the goal's foot lies behind q.  Fixed: drive = (g - q).s - L cos(theta), positive
  forward (d is here the full vector from g to its foot, not the unit vector of eq. 5; (g+d-q).s equals
  (g-q).s because d is perpendicular to s).

The vehicle is modelled level (the paper's planar model of section 4.5); the rover's pitch and roll
from the rocker-bogie are not part of these equations.  The paper's solution keeps the shoulder in
place while turning; a goal is "reachable" here when that manoeuvre reaches it (the forward axis
through q and p passes within L of g); a different vehicle position might reach more goals, but that
is a path-planning question for the executive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from rocky7.constants import ARM_REACH
from rocky7.hardware.arm import Z, ArmGeometry, ArmJoints, PlanarPose, forward_kinematics

class ArmFaultReason(str, Enum):
    OUT_OF_REACH = "out of reach"
    TOO_DEEP = "beyond the 10 cm digging depth"
    APPROACH_IMPOSSIBLE = "approach impossible"


class ArmFault(Exception):
    """A goal the arm cannot reach; ``reason`` says why, ``str()`` says it in words with the numbers.

    This is a command fault (the executive applies the command's ``or skip / retry / abort`` policy),
    not a user-input error.
    """

    def __init__(self, reason: ArmFaultReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class ArmSolution:
    """The inverse solution: how to move the vehicle and set the arm so the tool is at g along a."""

    alpha: float  # [rad] vehicle rotation about the shoulder q (eq. 3, signed)
    centre_arc: float  # [m] arc length the vehicle centre travels during that rotation (eq. 4, renamed)
    drive: float  # [m] then drive along the new heading, + forward (eq. 9, corrected)
    joints: ArmJoints  # (phi, theta, sigma) eqs. 6-8, corrected
    pose: PlanarPose  # the vehicle pose after the manoeuvre
    approach_point: np.ndarray = field(repr=False)  # (3,) p of eq. 1
    axis: np.ndarray = field(repr=False)  # (3,) unit s of eq. 2 (corrected sign)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def inverse_kinematics(goal: np.ndarray, approach: np.ndarray, pose: PlanarPose, *,
                       surface_z: float | None = None, arm: ArmGeometry = ArmGeometry(),
                       tol: float = 1e-6) -> ArmSolution:
    """The paper's inverse solution (eqs. 1-9, corrected as the module docstring says).

    goal : (3,) [m] site frame, where the tool (scoop hub / aperture) must be.
    approach : (3,) direction the tool moves along into the goal (need not be unit).
    pose : the vehicle now.  surface_z : [m] ground height at the goal (default: the vehicle's ground).
    Raises :class:`ArmFault` with the reason when the goal cannot be reached; a returned solution has
    been checked against :func:`forward_kinematics` (tool within ``tol`` of the goal).
    """
    g = np.asarray(goal, dtype=float)
    a_raw = np.asarray(approach, dtype=float)
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(a_raw))) or np.linalg.norm(a_raw) == 0.0:
        raise ArmFault(ArmFaultReason.APPROACH_IMPOSSIBLE, f"goal {g} / approach {a_raw} is not a finite point and direction")
    a = _unit(a_raw)
    surface = pose.z if surface_z is None else float(surface_z)
    depth = surface - g[2]
    if depth > arm.max_dig_depth + 1e-9:
        raise ArmFault(ArmFaultReason.TOO_DEEP, f"goal is {depth * 100:.1f} cm below the surface, "
                       f"the arm digs at most {arm.max_dig_depth * 100:.0f} cm")
    if abs(a[2]) < math.sin(arm.min_approach_elevation):
        raise ArmFault(ArmFaultReason.APPROACH_IMPOSSIBLE,
                       f"approach is {math.degrees(math.asin(abs(a[2]))):.1f} deg from horizontal; its line does not "
                       f"meet the shoulder's height usefully (eq. 1), need >= {math.degrees(arm.min_approach_elevation):.0f} deg")
    if depth > 0.0 and a[2] > 0.0:
        raise ArmFault(ArmFaultReason.APPROACH_IMPOSSIBLE, "a goal below the surface must be approached from above")

    q = pose.to_site(np.array(arm.shoulder))
    # eq. 1: p = g + a [(q - g).z / (a.z)]  (uses the shoulder before the move; the move keeps q's height)
    p = g + a * ((q - g) @ Z / (a @ Z))
    # CORRECTION eq. 2: s = p - q (printed q - p), "along a vector s from the shoulder"; horizontal.
    s = p - q
    s[2] = 0.0
    c = np.array([pose.x, pose.y, pose.z])
    if np.linalg.norm(s) > 1e-9:
        return _solve_on_axis(g, a, p, q, c, _unit(s), pose, arm, tol)
    # p = q: the approach line passes through the shoulder (e.g. the spectrometer looking along the link),
    # eq. 3 is undefined and any horizontal axis through q holds the plane.  Take the smallest turn that
    # satisfies the joint limits (0, +-0.5 deg, +-1 deg, ... from the current heading).
    first: ArmFault | None = None
    for k in range(721):
        turn = math.radians(0.5) * ((k + 1) // 2) * (1 if k % 2 else -1)
        h = pose.heading + turn
        try:
            return _solve_on_axis(g, a, p, q, c, np.array([math.cos(h), math.sin(h), 0.0]), pose, arm, tol)
        except ArmFault as fault:
            first = first or fault
    assert first is not None
    raise first


def _solve_on_axis(g: np.ndarray, a: np.ndarray, p: np.ndarray, q: np.ndarray, c: np.ndarray, s_hat: np.ndarray,
                   pose: PlanarPose, arm: ArmGeometry, tol: float) -> ArmSolution:
    """Eqs. 3-9 for the forward axis through q along the horizontal unit vector s_hat."""
    # CORRECTION eq. 3: signed rotation (printed arccos(v.s) is unsigned).
    v = pose.forward
    alpha = math.atan2(float(np.cross(v, s_hat)[2]), float(v @ s_hat))
    # eq. 4 (renamed centre_arc; horizontal |c - q|): arc of the centre while turning about q.
    r_cq = float(np.linalg.norm((c - q)[:2]))
    centre_arc = r_cq * abs(alpha)
    # CORRECTION eq. 5: normalise; s x (s x a) has length sin(angle(s, a)).
    sxa = np.cross(s_hat, a)
    d_hat = np.cross(s_hat, sxa) / np.linalg.norm(sxa)  # |s x a| > 0: a is not horizontal
    # eq. 7 numerator: distance of g from the forward axis through q and p, signed by d_hat's side.
    reach_e = float((p - g) @ d_hat)
    if abs(reach_e) > arm.length + 1e-12:
        raise ArmFault(ArmFaultReason.OUT_OF_REACH,
                       f"goal is {abs(reach_e) * 100:.1f} cm from the arm's forward axis, the arm is "
                       f"{arm.length * 100:.0f} cm long")
    theta = math.asin(min(1.0, abs(reach_e) / arm.length))  # eq. 7 (sign handled by the side e)
    # CORRECTION eq. 6: signed phi from the plane's down side e (g is on the e side, so theta >= 0).
    e = -d_hat if reach_e >= 0.0 else d_hat
    if abs(reach_e) < 1e-12 and e[2] > 0.0:  # g on the axis (theta = 0): the plane's side is free, take the lower
        e = -e
    y_left = np.cross(Z, s_hat)
    phi = math.atan2(float(e @ y_left), float(-(e @ Z)))
    # CORRECTION eq. 8: signed angle of a in the arm plane, minus theta.
    sigma = _wrap(math.atan2(float(a @ e), float(a @ s_hat)) - theta)
    # CORRECTION eq. 9: signed drive along the new heading, + forward.
    drive = float((g - q) @ s_hat) - arm.length * math.cos(theta)

    lo, hi = arm.phi_limits
    if not lo - 1e-12 <= phi <= hi + 1e-12:
        raise ArmFault(ArmFaultReason.APPROACH_IMPOSSIBLE,
                       f"the arm plane would need phi = {math.degrees(phi):.0f} deg, outside "
                       f"[{math.degrees(lo):.0f}, {math.degrees(hi):.0f}] deg")
    lo, hi = arm.theta_limits
    if not lo - 1e-12 <= theta <= hi + 1e-12:
        raise ArmFault(ArmFaultReason.OUT_OF_REACH, f"theta = {math.degrees(theta):.0f} deg is outside "
                       f"[{math.degrees(lo):.0f}, {math.degrees(hi):.0f}] deg")

    # The manoeuvre: rotate about q by alpha, then drive along the new heading.
    ca, sa = math.cos(alpha), math.sin(alpha)
    rel = (c - q)[:2]
    c_new = q[:2] + np.array([ca * rel[0] - sa * rel[1], sa * rel[0] + ca * rel[1]]) + drive * s_hat[:2]
    new_pose = PlanarPose(float(c_new[0]), float(c_new[1]), pose.z, _wrap(pose.heading + alpha))
    joints = ArmJoints(phi=phi, theta=theta, sigma=sigma)
    # Never return a wrong solution: check it against the forward kinematics.
    st = forward_kinematics(new_pose, joints, arm)
    err = float(np.linalg.norm(st.tool - g))
    if err > tol or float(st.approach @ a) < math.cos(1e-6):
        raise ArmFault(ArmFaultReason.APPROACH_IMPOSSIBLE,
                       f"degenerate geometry: the solution misses the goal by {err * 1000:.3f} mm")
    return ArmSolution(alpha=alpha, centre_arc=centre_arc, drive=drive, joints=joints, pose=new_pose,
                       approach_point=p, axis=s_hat)


def paper_inverse(goal: np.ndarray, approach: np.ndarray, centre: np.ndarray, heading_vec: np.ndarray,
                  shoulder: np.ndarray, length: float = ARM_REACH) -> dict[str, float | np.ndarray]:
    """Eqs. 1-9 evaluated literally, exactly as printed (for tests and the record; do not steer with it).

    Returns p, s, alpha, x_eq4, d (eq. 5, not normalised), phi, theta, sigma, x_eq9.
    NaN appears where an arcsin argument leaves [-1, 1].
    """
    g, a = np.asarray(goal, float), _unit(np.asarray(approach, float))
    c, q = np.asarray(centre, float), np.asarray(shoulder, float)
    v = _unit(np.asarray(heading_vec, float))
    p = g + a * ((q - g) @ Z / (a @ Z))  # eq. 1
    s = q - p  # eq. 2
    s_hat = _unit(s)
    alpha = math.acos(float(np.clip(v @ s_hat, -1, 1)))  # eq. 3
    x4 = float(np.linalg.norm(c - q)) * alpha  # eq. 4
    d = np.cross(s_hat, np.cross(s_hat, a))  # eq. 5 (as printed: called a unit vector, used as one)
    with np.errstate(invalid="ignore"):
        phi = float(np.arcsin(np.linalg.norm(np.cross(Z, d))))  # eq. 6
        theta = float(np.arcsin(((p - g) @ d) / length))  # eq. 7
    sigma = math.acos(float(np.clip(a @ s_hat, -1, 1))) - theta  # eq. 8
    x9 = length * math.cos(theta) - float(np.linalg.norm(g + d - q)) if math.isfinite(theta) else math.nan  # eq. 9
    return {"p": p, "s": s, "alpha": alpha, "x_eq4": x4, "d": d, "phi": phi, "theta": theta,
            "sigma": sigma, "x_eq9": x9}


def spectrometer_goal(target: np.ndarray, line_of_sight: np.ndarray, standoff: float) -> tuple[np.ndarray, np.ndarray]:
    """Where to put the aperture to look at ``target`` along ``line_of_sight`` from ``standoff`` [m] away.

    Returns (goal (3,) [m], approach (3,) unit) for :func:`inverse_kinematics`.
    """
    a = _unit(np.asarray(line_of_sight, dtype=float))
    return np.asarray(target, dtype=float) - standoff * a, a


SIDE_APPROACH_DEPRESSION = math.radians(30.0)  # [rad] "approach side": 30 deg below horizontal (project choice)


def named_approach(kind: str, rover_xy: tuple[float, float], target_xy: tuple[float, float]) -> np.ndarray:
    """The mission language's ``approach down | side`` as a unit vector (3,) in the site frame.

    ``down``: straight down.  ``side``: horizontally from the rover toward the target, tilted
    ``SIDE_APPROACH_DEPRESSION`` below the horizontal (a rock's flank seen from the rover's side).
    """
    if kind == "down":
        return np.array([0.0, 0.0, -1.0])
    if kind == "side":
        d = np.array([target_xy[0] - rover_xy[0], target_xy[1] - rover_xy[1]], dtype=float)
        if np.linalg.norm(d) < 1e-9:
            raise ArmFault(ArmFaultReason.APPROACH_IMPOSSIBLE, "a side approach needs the target away from the rover")
        d /= np.linalg.norm(d)
        c, s = math.cos(SIDE_APPROACH_DEPRESSION), math.sin(SIDE_APPROACH_DEPRESSION)
        return np.array([c * d[0], c * d[1], -s])
    raise ValueError(f"unknown approach {kind!r} (down | side)")
