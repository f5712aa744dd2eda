"""The final approach to a way-point beside a rock: a stance within the tolerance that the hazard map allows.

Why (issue 13; ``# CORRECTION Fig. 6`` in ``rocky7/rover/navigation.py``): Fig. 6 reaches a way-point by facing it
and driving on (steps 3 and 7).  The vehicle is 61 cm long and 49 cm wide (Table 1); facing a goal that lies
a few tens of centimetres from a rock it cannot cross, its front end (plus the motion check's 8 cm margin,
``motion_check.MARGIN``) reaches the rock before its centre is within the tolerance, every straight toward
the goal is refused or its view is blocked, and the search turns round the goal until a give-up bound
(``max_refused_moves`` or the turn bound) - though a stance side-on to the rock, or one reached at a
slant, has its centre within the tolerance and clear of the rock.  The paper's intent is that the rover
reaches its way-point (section 4.3: "navigate to a way-point ... within a tolerance"), so near the goal,
when the straight approach is refused or blocked, the rover searches a handful of short motion sequences
for such a stance and drives it.  It stays reactive (Rocky 3): a local search over candidate motions from
where the vehicle stands, judged on its own hazard map (:class:`~rocky7.rover.motion_check.HazardMemory`:
the latest looks and the contact points of stopped motions), never on ground truth, and not a path planner.

The candidates, each at most four motions from the vehicle's own repertoire (section 2): a turn in place about
the nominal axis, a first straight (forward at most ``FIRST_STRAIGHT``, to come beside the rock, or back at most
``MAX_BACKWARD``, to have room to turn), a turn to one of ``HEADINGS`` headings (every 10 deg round the circle),
and a last straight along it (forward at most ``MAX_STRAIGHT``, back at most ``MAX_BACKWARD``).  They are of two kinds:

* no first straight: the turn, then the straight to the point of the new line nearest the goal, or to its
  first point within the aim radius (shorter, and farther from whatever lies beyond the goal);
* to a stance exactly: its centre at the goal, at ``RIM_POINTS`` points on the aim circle or at half as many
  on the circle of half its radius, in each of the headings; for each first turn (the same headings) the first
  straight that puts the centre, after the second turn, on the stance's line follows in closed form, and the
  last straight runs along it to the stance (side-on to a rock, a stance on the rim away from the rock is the
  one that fits).

The aim radius is the tolerance less ``AIM_SLACK`` (the estimate's drift and the wheels' slip over a motion of a
metre), but never below half the tolerance.  A candidate is taken when its final stance's envelope (61 x 49 cm grown
by the motion check's margin) holds no remembered hazard or contact point and every one of its motions passes
:meth:`HazardMemory.check` from the pose the previous one ends in.  Among those, the quickest (``Vehicle.duration``,
backward straights ``BACKWARD_COST`` times over, plus ``MOTION_COST`` per motion) is driven.  When no candidate fits
with the standard margin (8 cm, ``motion_check.MARGIN``), the search is made again with ``NEAR_MARGIN`` (4 cm), and
the motions are then checked with it when they are made: a goal 10-15 cm from a rock has no side-on stance with the
standard margin within a 25 cm tolerance.  The navigator looks with the cameras facing each straight before it makes
it (the plan was made on earlier looks; Fig. 6 looks before each move), and each motion is checked again when it is
made (``Executive.move``): a refusal there sends the navigator on as after any refused motion, and the next attempt
plans on the new look.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rocky7.hardware.vehicle import Motion, Pose, Straight, Turn, Vehicle, wrap_angle
from rocky7.rover.motion_check import HazardMemory, envelope_depth
from rocky7.rover.navigation import ApproachPlan

HEADINGS = 36  # candidate headings round the circle (project choice: every 10 deg; a 61 cm vehicle turned 10 deg
# moves its end 3 cm sideways, under the 8 cm margin)
FIRST_STRAIGHT = 1.0  # [m] the longest first straight forward (project choice: a vehicle length and a half; the goal
# is within a vehicle length beyond the tolerance when the final approach is tried)
MAX_CANDIDATES = 2000  # the quickest candidates kept (project choice)
RIM_POINTS = 24  # candidate stance centres on the aim circle (every 15 deg), half as many on half its radius
MAX_STRAIGHT = 1.2  # [m] longest straight of a candidate (project choice: a vehicle length plus the 60 cm tolerance)
MAX_BACKWARD = 0.5  # [m] longest backward straight (project choice: two nominal translations, Table 5; the rear
# cameras look before it, but a drive forward, looking ahead, is preferred)
BACKWARD_COST = 2.0  # project choice: a backward straight's time counts this many times
AIM_SLACK = 0.02  # [m] project choice: the estimate ends where the motions were planned to end, up to the gyro's
# noise over a turn and the wheels' slip (1-2 cm over a metre)
MIN_MOTION = 0.005  # [m] and rad: shorter motions are left out of a candidate
MOTION_COST = 2.0  # [s] project choice: added per motion (a stop, perhaps a 2 s look first)
MAX_CHECKED = 80  # candidates whose motions are swept, at most, per attempt (project choice: about 0.2 s)
MAX_ATTEMPTS = 6  # attempts per way-point (project choice: a fresh look may refuse a plan; then it plans again)
POINTS_RADIUS = 2.0  # [m] hazard points farther than this from the goal play no part in a stance
NEAR_MARGIN = 0.04  # [m] project choice: the motion check's margin for a final approach when none fits with the
# standard 8 cm (motion_check.MARGIN: 3 cm for a rock's rim beyond a hazard cell's centre + 5 cm of the estimate's
# drift between a look and the motion that passes the hazard); the approach is planned on the look just made and
# each straight follows a fresh look, so the drift allowance is cut to 1 cm


@dataclass(frozen=True)
class Stance:
    """A candidate final approach: its motions, the estimated pose they end in, and their cost."""

    motions: tuple[Motion, ...]
    end: Pose
    cost: float  # [s]


def _straight_time(d: np.ndarray, v: float) -> np.ndarray:
    """[s] the cost of straights ``d`` [m] at speed ``v``: their time, ``BACKWARD_COST`` times over backward."""
    return np.abs(d) / v * np.where(d < 0, BACKWARD_COST, 1.0)


def _stance_centres(goal: tuple[float, float], aim: float) -> np.ndarray:
    """(n, 2) the candidate stances' centres: the goal, ``RIM_POINTS`` on the aim circle and half of them on the
    circle of half its radius."""
    rim = np.arange(RIM_POINTS) * (2.0 * math.pi / RIM_POINTS)
    mid = rim[::2] + math.pi / RIM_POINTS
    r = np.concatenate([[0.0], np.full(len(rim), aim), np.full(len(mid), aim / 2.0)])
    a = np.concatenate([[0.0], rim, mid])
    return np.column_stack([goal[0] + r * np.cos(a), goal[1] + r * np.sin(a)])


def _clear(ex: np.ndarray, ey: np.ndarray, eh: np.ndarray, points: np.ndarray, start: Pose, margin: float) -> np.ndarray:
    """Bool array like ``ex``: the stances (centre ex, ey, heading eh) whose envelope (the vehicle grown by
    ``margin``) holds none of ``points`` [(k, 2) site, m] - leaving out points already inside the grown envelope at
    ``start`` (the motion check lets the vehicle move away from those, motion_check.DEEPER)."""
    if len(points):
        c0, s0 = math.cos(start.heading), math.sin(start.heading)
        dx, dy = points[:, 0] - start.x, points[:, 1] - start.y
        points = points[envelope_depth(c0 * dx + s0 * dy, -s0 * dx + c0 * dy, margin) < 0.0]
    if not len(points) or not ex.size:
        return np.ones(ex.shape, bool)
    x, y, h = ex.ravel()[:, None], ey.ravel()[:, None], eh.ravel()[:, None]
    dx, dy = points[None, :, 0] - x, points[None, :, 1] - y
    c, s = np.cos(h), np.sin(h)
    hit = envelope_depth(c * dx + s * dy, -s * dx + c * dy, margin) >= 0.0
    return ~hit.any(axis=1).reshape(ex.shape)


def candidates(vehicle: Vehicle, pose: Pose, goal: tuple[float, float], aim: float,
               points: np.ndarray, margin: float) -> list[Stance]:
    """The candidate motion sequences (module docstring) from ``pose`` that end within ``aim`` [m] of ``goal`` in
    a stance clear of ``points`` (grown by ``margin``), quickest first; their motions are not checked here."""
    ax = vehicle.axis_x  # [m] the nominal rotation axis, on the vehicle's x axis (behind the centre)
    v = vehicle.max_speed
    k_turn = vehicle.duration(Turn(1.0))  # [s/rad]
    c0, s0 = math.cos(pose.heading), math.sin(pose.heading)
    h = pose.heading + (np.arange(HEADINGS) - HEADINGS // 2) * (2.0 * math.pi / HEADINGS)  # (nh,)
    ch, sh = np.cos(h), np.sin(h)
    a0x, a0y = pose.x + ax * c0, pose.y + ax * s0  # the axis point, which a turn in place leaves where it is
    turn = np.asarray(wrap_angle(h - pose.heading))  # (nh,) the turn from the present heading to each heading
    # (1) Turn to h, then straight along h to the line's point nearest the goal, or to its first point within
    # the aim radius.  After the turn the centre is q = A0 - ax dh.
    qx, qy = a0x - ax * ch, a0y - ax * sh
    dx, dy = goal[0] - qx, goal[1] - qy
    along, across = ch * dx + sh * dy, -sh * dx + ch * dy
    half = np.sqrt(np.maximum(aim * aim - across * across, 0.0))
    entry = np.where(along > half, along - half, np.where(along < -half, along + half, 0.0))
    t1 = np.concatenate([along, entry])
    k1 = np.concatenate([np.arange(HEADINGS)] * 2)
    ok = (np.abs(np.concatenate([across] * 2)) <= aim) & (t1 <= MAX_STRAIGHT) & (t1 >= -MAX_BACKWARD)
    t1, k1 = t1[ok], k1[ok]
    e1x, e1y = qx[k1] + t1 * ch[k1], qy[k1] + t1 * sh[k1]
    good = _clear(e1x, e1y, h[k1], points, pose, margin)
    t1, k1, e1x, e1y = t1[good], k1[good], e1x[good], e1y[good]
    cost1 = np.abs(turn[k1]) * k_turn + _straight_time(t1, v) + MOTION_COST * (2 - (np.abs(t1) < MIN_MOTION))
    # (2) To a stance (centre p, heading h) exactly: turn to h1, straight b, turn to h, straight t.  After the
    # first three the centre is A0 + b d1 - ax dh (each turn leaves its axis point in place); it lies on the
    # stance's line when cross(dh, A0 - p) + b cross(dh, d1) = 0, and then t = dh . (p - A0 - b d1) + ax.
    p = _stance_centres(goal, aim)  # (np, 2)
    P, H = np.meshgrid(np.arange(len(p)), np.arange(HEADINGS), indexing="ij")  # the stances (np, nh)
    px, py, hh = p[P, 0], p[P, 1], h[H]
    good = _clear(px, py, hh, points, pose, margin)
    px, py, hs = px[good], py[good], H[good]
    wx, wy = a0x - px, a0y - py  # (ns,)
    cs, ss = ch[hs][:, None], sh[hs][:, None]  # the stance's heading (ns, 1)
    c1, s1 = ch[None, :], sh[None, :]  # the first turn's heading (1, nh)
    den = cs * s1 - ss * c1  # cross(dh, d1)
    par = np.abs(den) < 0.05  # nearly parallel: the first straight would be long or undefined
    b = -(cs * wy[:, None] - ss * wx[:, None]) / np.where(par, 1.0, den)
    t = -(cs * (wx[:, None] + b * c1) + ss * (wy[:, None] + b * s1)) + ax
    ok = ~par & (b <= FIRST_STRAIGHT) & (b >= -MAX_BACKWARD) & (np.abs(b) >= MIN_MOTION) & (t <= MAX_STRAIGHT) & \
        (t >= -MAX_BACKWARD)
    i, k = np.nonzero(ok)
    b, t = b[i, k], t[i, k]
    a1, a2 = turn[k], np.asarray(wrap_angle(h[hs[i]] - h[k]))
    cost2 = (np.abs(a1) + np.abs(a2)) * k_turn + _straight_time(b, v) + _straight_time(t, v) + \
        MOTION_COST * (2 + (np.abs(a1) >= MIN_MOTION) + (np.abs(t) >= MIN_MOTION))
    # both kinds, quickest first
    cost = np.concatenate([cost1, cost2])
    order = np.argsort(cost, kind="stable")[:MAX_CANDIDATES]
    n1 = len(cost1)
    out: list[Stance] = []
    for j in order.tolist():
        if j < n1:
            seq = ((Turn(float(turn[k1[j]])), float(turn[k1[j]])), (Straight(float(t1[j])), float(t1[j])))
            end = Pose(float(e1x[j]), float(e1y[j]), float(h[k1[j]]))
        else:
            m = j - n1
            seq = ((Turn(float(a1[m])), float(a1[m])), (Straight(float(b[m])), float(b[m])),
                   (Turn(float(a2[m])), float(a2[m])), (Straight(float(t[m])), float(t[m])))
            end = Pose(float(px[i[m]]), float(py[i[m]]), float(h[hs[i[m]]]))
        ms = tuple(mo for mo, size in seq if abs(size) >= MIN_MOTION)
        if ms:
            out.append(Stance(ms, end, float(cost[j])))
    return out


def find_stance(memory: HazardMemory, pose: Pose, goal: tuple[float, float], tolerance: float,
                margin: float | None = None) -> Stance | None:
    """The quickest candidate (module docstring) from ``pose`` that ends within the aim radius of ``goal`` in a
    stance clear of the remembered hazards, every motion of it allowed by the motion check with ``margin``
    (None: the memory's); None if there is none among the first ``MAX_CHECKED`` clear stances."""
    grow = memory.margin if margin is None else margin
    aim = max(tolerance - AIM_SLACK, tolerance / 2.0)
    pts = memory.every_point()
    if len(pts):
        pts = pts[np.hypot(pts[:, 0] - goal[0], pts[:, 1] - goal[1]) <= POINTS_RADIUS]
    refused: set[tuple[Motion, ...]] = set()  # motion prefixes the check refused (a first turn is shared by many)
    allowed: set[tuple[Motion, ...]] = set()
    for st in candidates(memory.vehicle, pose, goal, aim, pts, grow)[:MAX_CHECKED]:
        p = pose
        for n, m in enumerate(st.motions):
            prefix = st.motions[:n + 1]
            if prefix in refused:
                break
            if prefix not in allowed:
                if memory.check(p, m, margin) is not None:
                    refused.add(prefix)
                    break
                allowed.add(prefix)
            p = memory.vehicle.apply(p, m)
        else:
            return st
    return None


def facing_heading(vehicle: Vehicle, pose: Pose, point: tuple[float, float]) -> float:
    """[rad] the heading at which the vehicle, turned in place from ``pose``, faces ``point``: its bearing from the
    nominal rotation axis point, which a turn in place leaves where it is (the centre, the axis point and the
    point then lie on one line).  Aimed from the centre, every turn would move the bearing again (missions/
    seismometer.r7 on mars_nominal seed 2: 0.47 m from the point four turns converged to 3.8 deg only)."""
    ax = vehicle.axis_x
    return math.atan2(point[1] - (pose.y + ax * math.sin(pose.heading)),
                      point[0] - (pose.x + ax * math.cos(pose.heading)))


TURN_STRAIGHTS = tuple(sorted((round(0.05 * k, 2) for k in range(-10, 11)), key=lambda b: (abs(b), b)))
# [m] the straights tried before a turn that the hazard check refused: none, then back or on by 5 cm steps, up to
# two nominal translations (Table 5); project choice


def turn_plan(memory: HazardMemory, pose: Pose, heading_at: Callable[[Pose], float]) -> list[Motion] | None:
    """A way to the heading ``heading_at`` gives (for the pose where the last motion ends) that the motion check
    allows from ``pose``, the quickest found; None when there is none, or nothing to make (at the heading already).
    For a ``turn`` or ``face`` command whose turn beside a rock was refused or stopped: the front corners swing on
    0.53 m about the nominal axis, and a few centimetres back or on, or the turn the other way round, often clears
    the rock.  First a straight (``TURN_STRAIGHTS``, shortest first) and the turn either way round; when none of
    those is allowed, a longer way round (:func:`longer_way_round`: a part turn, a straight and the rest)."""
    v = memory.vehicle
    best: tuple[float, list[Motion]] | None = None
    k_turn = v.duration(Turn(1.0))
    for b in TURN_STRAIGHTS:
        if best is not None and abs(b) / v.max_speed >= best[0]:
            break  # longer straights cannot be quicker
        first = [Straight(b)] if b else []
        if first and memory.check(pose, first[0]) is not None:
            continue
        p1 = v.apply(pose, first[0]) if first else pose
        e = float(wrap_angle(heading_at(p1) - p1.heading))
        for a in sorted((e, e - math.copysign(2.0 * math.pi, e)), key=abs):
            cost = abs(b) / v.max_speed + abs(a) * k_turn
            if best is not None and cost >= best[0]:
                continue
            if abs(a) < MIN_MOTION or memory.check(p1, Turn(a)) is None:
                best = (cost, first + ([Turn(a)] if abs(a) >= MIN_MOTION else []))
    if best is not None:
        return best[1] or None  # [] (at the heading already, nothing to make) is None
    return longer_way_round(memory, pose, heading_at)


TURN_PART_STEP = math.radians(15.0)  # [rad] the part turns of a longer way round (project choice: every 15 deg
# round the circle either way; a 61 cm vehicle turned 15 deg moves its end 4 cm sideways, under the 8 cm margin)
TURN_WAY_STRAIGHTS = tuple(sorted((round(0.1 * k, 1) for k in range(-5, 6)), key=lambda b: (abs(b), b)))
# [m] the straights of a longer way round: none, or back or on by 10 cm steps up to two nominal translations
TURN_MAX_CHECKED = 400  # the most motions a longer way round checks (project choice: about 0.2-0.4 s, only when
# no straight and turn is allowed)


def longer_way_round(memory: HazardMemory, pose: Pose, heading_at: Callable[[Pose], float]) -> list[Motion] | None:
    """The quickest way [straight b1, turn a1, straight b2, turn a2] to the heading ``heading_at`` gives at its end
    that the motion check allows from ``pose``: b1 from ``TURN_WAY_STRAIGHTS`` and b2 from its nonzero ones, a1 every
    ``TURN_PART_STEP`` up to half a turn either way, a2 the rest either way round;
    the cost is the motions' time plus ``MOTION_COST`` each (a stop, perhaps a look); candidates are checked
    quickest first, each motion prefix once, at most ``TURN_MAX_CHECKED`` checks.  Beside a rock that every turn
    in place and every straight along the present heading followed by the turn meet (corner and west_edge of
    bench/unseen_missions: a goto that ended among rocks), turning part way gives a straight room, and the rest
    of the turn is made where it is clear."""
    v = memory.vehicle
    k_turn = v.duration(Turn(1.0))
    parts = [k * TURN_PART_STEP * sg for k in range(1, int(round(math.pi / TURN_PART_STEP)) + 1) for sg in (1, -1)]

    def rest(p: Pose) -> tuple[float, float]:
        e = float(wrap_angle(heading_at(p) - p.heading))
        return e, e - math.copysign(2.0 * math.pi, e)

    def cost(b1: float, a1: float, b2: float = 0.0, a2: float = 0.0) -> float:
        moving = sum(abs(m) >= MIN_MOTION for m in (b1, a1, b2, a2))
        return (abs(a1) + abs(a2)) * k_turn + (abs(b1) + abs(b2)) / v.max_speed + MOTION_COST * moving

    ax = v.axis_x

    def straight(p: Pose, b: float) -> Pose:  # Vehicle.apply's pose in closed form (called thousands of times)
        return Pose(p.x + b * math.cos(p.heading), p.y + b * math.sin(p.heading), p.heading)

    def turn(p: Pose, a: float) -> Pose:  # about the nominal axis, which stays put
        h = p.heading + a
        return Pose(p.x + ax * (math.cos(p.heading) - math.cos(h)), p.y + ax * (math.sin(p.heading) - math.sin(h)),
                    h)

    cands: list[tuple[float, tuple[float, float, float, float]]] = []
    for b1 in TURN_WAY_STRAIGHTS:  # (a straight and the whole turn: turn_plan's own, all refused before this)
        p0 = straight(pose, b1)
        for a1 in parts:
            p1 = turn(p0, a1)
            for b2 in TURN_WAY_STRAIGHTS:
                if not b2:
                    continue
                p2 = straight(p1, b2)
                for a2 in rest(p2):
                    cands.append((cost(b1, a1, b2, a2), (b1, a1, b2, a2)))
    cands.sort(key=lambda c: c[0])
    verdict: dict[tuple[float, ...], bool] = {}  # motion prefixes checked: allowed or not
    checks = 0
    for _, ms in cands:
        at, ok, seq = pose, True, []
        for n, size in enumerate(ms):
            if abs(size) < MIN_MOTION:
                continue
            m: Motion = Turn(size) if n % 2 else Straight(size)
            key = ms[:n + 1]
            if key not in verdict:
                if checks >= TURN_MAX_CHECKED:
                    return None
                checks += 1
                verdict[key] = memory.check(at, m) is None
            if not verdict[key]:
                ok = False
                break
            seq.append(m)
            at = v.apply(at, m)
        if ok and seq:
            return seq
    return None


@dataclass
class FinalApproach:
    """The navigator's final-approach planner for one way-point (``Rocky3Navigator.approach``): called with
    the estimated pose, the goal and the tolerance, it answers the motions of a stance (:func:`find_stance`) with
    the motion check's standard margin, or else with ``NEAR_MARGIN``; no motions when there is none either way;
    None when it does not search.  It does not plan twice from the same pose on the same hazard map, nor more
    than ``MAX_ATTEMPTS`` times."""

    memory: HazardMemory
    attempts: int = 0
    _last: tuple[float, float, float, int, int] | None = field(default=None, repr=False)

    def __call__(self, pose: Pose, goal: tuple[float, float], tolerance: float) -> ApproachPlan | None:
        key = (round(pose.x, 3), round(pose.y, 3), round(pose.heading, 3),
               len(self.memory.points), len(self.memory.contacts))
        if self.attempts >= MAX_ATTEMPTS or key == self._last:
            return None
        self._last = key
        self.attempts += 1
        st = find_stance(self.memory, pose, goal, tolerance)
        if st is not None:
            return ApproachPlan(st.motions)
        st = find_stance(self.memory, pose, goal, tolerance, NEAR_MARGIN)
        if st is not None:
            return ApproachPlan(st.motions, NEAR_MARGIN)
        near = self.memory.nearest(goal[0], goal[1], contacts=True)
        return ApproachPlan((), nearest=near[2] if near is not None and near[2] <= POINTS_RADIUS else None)
