"""Every vehicle motion checked against the latest hazard map before it is made (issue 13).

Onboard: the rover keeps the hazards of its recent looks (stereo, section 4.4, or
ORACLE perception: both hand over a :class:`~rocky7.world.readings.LocalHazards`
grid in the looking end's frame) as points in the site frame of its own pose
estimate.  A new look is authoritative for the cells it saw within ``MAX_RANGE``:
remembered points that fall in such a cell are replaced by what it saw there
(farther cells neither add nor erase: a hazard seen near stays remembered when
a later look sees it only from afar).  A look
contributes the hazards within ``MAX_RANGE`` ahead of the vehicle centre that
cover at least ``MIN_BLOB`` (stereo mismatches are small and far).  Points
farther than ``MEMORY_RADIUS`` from the rover are forgotten (dead reckoning
drifts; project choice).

Before a motion is made, the vehicle's envelope (61 x 49 cm, Table 1: the
wheels' outer extent), grown by ``MARGIN``, is swept along the exact motion
(``Vehicle.sample``, about one pose per centimetre of wheel travel).  A
remembered hazard point that the envelope would reach is a refusal: the motion
is not made.  A point already inside the grown envelope where the motion starts
refuses it only when the motion takes it ``DEEPER`` inside (the margin covers the
estimate's drift: the rover must be able to move away from a hazard it stands
beside, and a hazard it is touching is behind a stopped motion, which the
navigator handles).  ``Executive.move`` applies the check, so every motion - the
navigator's, a ``turn`` command's, recovery moves, the science handlers'
positioning moves - goes through it.

The vehicle's own track is a sensor reading as well: ground its outline covered along a motion it made
(inset by ``DRIVEN_INSET`` for the estimate's drift) holds nothing it cannot cross - it stood there.  The
memory keeps those *driven* cells (``add_drive``, called by ``Executive.move`` for every motion made, the part
made of a stopped one); hazard points on them are forgotten and a later look adds none there (issue 13: on
vl2 seed 303 with stereo, the rear cameras' look after a stop reported a hazard where the vehicle's centre had
stood 10 s before, and with it the back-off and both turns were refused until 12 refusals).  Contact points
are never erased by the track (the wheels stopped against something there).

A hazard map is only as good as the ground it covers: the memory also keeps the
cells its looks *saw* (known, hazard or not) on a ``SEEN_CELL`` grid.  A motion
whose swept envelope enters more than ``UNSEEN_LIMIT`` of ground no look has seen
(outside the envelope where it starts) is preceded by a look with the cameras
facing the motion (``look_end``), unless the rover has already looked with those
cameras from where it stands: so a ``dig`` or a ``turn`` at the start of a
mission, or an arm-positioning drive after a turn, does not drive blind into a
rock (issue 13: `dig` two rock-widths past a 30 cm rock hit it).  The navigator
looks before each of its moves anyway (Fig. 6, step 1), so it is not slowed.

A motion the world stopped short (the motor controllers know the wheels stopped: a collision, a step,
high-centring) is a sensor reading too: something the looks missed stands where the vehicle's outline was
going.  ``add_stop`` remembers *contact* points there - the part of the vehicle's outline (61 x 49 cm) that
the stopped motion, continued by ``STOP_REACH``, would carry outside the outline where it stopped (the
leading face of a straight or an arc; for a turn in place, the leading parts of the front half: about the
nominal axis 16.5 cm behind the centre the front corners swing on 0.53 m, the rear ones on 0.28 m, so it is
nearly always a front corner that meets a rock, and the rear is left free to back away - unless the motor
controllers say otherwise: each wheel has its own (an LM629 per wheel, Table 3), and the one whose wheel met the
rock stalls first (``DriveReport.stalled``); a turn stopped by a middle or rear wheel leaves its points on that
wheel's stretch of the outline instead, its box grown by ``PART_GROW`` - on the product batch's tuning seeds 10-29,
+1 run and none lost), every ``STOP_SPACING``, narrowed to the part of it nearest the hazard cells the looks saw
there, when there are any (``faint``: every hazard cell within ``MAX_RANGE``, however small; ``TOUCH_NEAR``,
``TOUCH_BAND``).  For a straight or an arc the stalled wheel is not used (cut to that wheel's stretch, the points
let the next motion meet the same rock: bench/RESULTS-nav.md, session 10), but a rock stereo missed as an obstacle
is most often seen in part - unless every stalled wheel is on the half of the vehicle behind its travel (a backward
drive stopped by a front wheel: the vehicle slid against a rock beside it; its rear face met nothing, and the points
left there lay a median 0.49 m from the rock on the product batch's tuning runs, issue 13): then the points go on
those wheels' stretch of the outline, ``STOP_REACH`` outside it, and hold for the translations that lead with them.  Contact points
are checked like hazard points against the motions that could meet the same thing the same way - a straight's or
an arc's against translations in its direction (without a hazard cell near it the whole face is remembered, though
the rock may touch only part of it: refusing turns on that would box the vehicle in among rocks), a turn's against turns the same way
and translations - but no later look erases them (the looks missed that obstacle once: the
stereo hazard map is not trusted over the wheels); they are forgotten beyond ``MEMORY_RADIUS`` like the rest.
So after backing off, the navigator's next move towards the same place is refused and it turns its search
way (Fig. 6 step 5 for a refused move) instead of stopping against the same rock again.  And a stopped motion is
not made again from the place it stopped at (``stops``, ``stopped_from``: within ``SAME_PLACE``, the same kind and
sense of motion), whatever the contact points say: it would meet the same rock at once.

The memory is a map of the ground about the vehicle, in the frame of its pose estimate: what it holds was placed
with the estimate of its time, which dead reckoning carries along with the vehicle.  A global fix (a lander or
beacon fix, ``Executive.localize``) makes the estimate jump by the drift since the last one - a median 6 cm,
a 90th percentile 21 cm, a 99th 38 cm on the product batch's tuning runs (seeds 10-29, 2,692 fixes) - while
the ground it had seen stayed where it was relative to the vehicle.  So ``reframe`` moves every remembered point,
cell and pose with the estimate's jump: a hazard seen just before the fix keeps its place beside the vehicle,
instead of moving by the jump against ``MARGIN``'s 5 cm for the drift.  (A point seen long before the fix, when
the estimate had drifted less, is moved too far: the memory keeps points within ``MEMORY_RADIUS`` of the
vehicle, most of them seen in the last few metres.)

The memory also keeps the vehicle's *track*: the motions made, as made (``add_drive``), reduced - turns in a row
merged into one, a straight or an arc continued or reversed by the next merged into it - up to ``TRACK_LENGTH`` of
translation.  It is the way the vehicle came, which the navigator retraces when every motion from a stance is
refused (``navigation.NavigationParameters.retrace_when_boxed``), each motion of it checked with ``TRACK_MARGIN``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rocky7.constants import VEHICLE_LENGTH, VEHICLE_WIDTH, WHEEL_DIAMETER
from rocky7.hardware.vehicle import (
    WHEEL_NAMES, WHEEL_WIDTH, Arc, Motion, Pose, Straight, Turn, Vehicle, to_rover, to_site, wrap_angle,
)
from rocky7.rover.vision.hazards import large_blobs
from rocky7.world.readings import LocalHazards

MAX_RANGE = 1.3  # [m] ahead of the vehicle centre: hazards taken from a look (the 0.8 m the regions cover, plus
# half a metre; stereo range error grows with the square of the range, project choice)
MIN_BLOB = 0.005  # [m^2] a hazard smaller than this (three 4 cm cells) is not remembered: half the area that makes
# a region an obstacle (vision/classify.py HAZARD_AREA_FULL), so a stray mismatch does not refuse motions
MARGIN = 0.08  # [m] project choice: 3 cm for a rock's rim beyond the centre of a hazard cell (4 cm stereo cells;
# 2 cm oracle cells) plus 5 cm for the estimate's drift between the look that saw a hazard and the motion that
# passes it (dead reckoning on rough ground: 6-10 cm seen on vl2 between a look and a collision at 3 cm, bench
# vl2 seeds 5 and 105, oracle perception)
MEMORY_RADIUS = 3.0  # [m] hazards remembered around the rover (project choice: the 2 m map plus a turn)
DEEPER = 0.01  # [m] a point already inside the envelope where a motion starts refuses it only when the motion takes
# it this much deeper (the sampled poses' spacing: a turn in place moves a point beside the axis a little)
SAMPLE_SPACING = 0.01  # [m] wheel travel between swept poses
SEEN_CELL = 0.05  # [m] cells of the seen-ground memory (project choice: about the stereo map's 4 cm)
UNSEEN_LIMIT = 0.02  # [m^2] unseen ground a motion may sweep without a look first (eight 5 cm cells; project
# choice: a rock the vehicle cannot cross covers more than that at 16 cm across)
SAME_PLACE = 0.01  # [m] and SAME_PLACE rad: a look from within this of the pose counts as "from here"
MAX_STOPS = 8  # stopped motions remembered where they stopped (``HazardMemory.stops``; project choice: only one
# made from the same place matters, and the vehicle leaves it with any motion made)
STOP_REACH = 0.03  # [m] project choice: a stopped motion's contact lies this far beyond the outline where it stopped
# (the contact model stops a motion at the touch; 3 cm, under MARGIN, so that backing away is never refused)
STOP_SPACING = 0.02  # [m] contact points along the outline (half a stereo cell: no gap a rock slips through)
DRIVEN_INSET = 0.05  # [m] project choice: ground counts as driven over where it lay this far inside the vehicle's
# outline (61 x 49 cm) along a motion it made - the estimate's drift between a look and the motion (MARGIN's 5 cm)
TOUCH_NEAR = 0.30  # [m] project choice: a stop's contact points are narrowed to the part of the face nearest the
# looks' hazard cells only when some face point lies this near one (a rock the vehicle cannot cross is 16 cm and
# more across, and stereo places it a few cm off - 6-10 cm of the estimate's drift between the look and the stop)
TRACK_MARGIN = 0.04  # [m] project choice: the check's margin for a motion that undoes one of the track's (the
# vehicle's outline swept that ground: 3 cm for a rock's rim beyond a hazard cell's centre + 1 cm of drift since)
TRACK_LENGTH = 3.0  # [m] of translation kept in the track (MEMORY_RADIUS: the hazards remembered along it)
PART_GROW = 0.04  # [m] project choice: a stalled wheel's contact points reach this far along the outline beyond the
# wheel's box (a rock's rim pressed against the wheel's corner, plus half a stereo cell)
TOUCH_BAND = 0.06  # [m] project choice: the face points kept are those within this of the nearest one's distance
# to a hazard cell (a 4 cm stereo cell and a rock's rim 2 cm beyond its centre)


@dataclass(frozen=True)
class Refusal:
    """Why a motion was not made: the first hazard point the envelope would reach."""

    x: float  # [m] site frame (estimated)
    y: float
    fraction: float  # of the motion done when the envelope would reach it
    side: str  # where the hazard is relative to the vehicle at the start: "ahead", "behind", "left", "right"
    points: int  # hazard points the motion would reach
    stopped_here: bool = False  # the same motion was stopped from this place (``HazardMemory.stops``); x, y: the stop

    def text(self, what: str) -> str:
        if self.stopped_here:
            return (f"refused: the {what} was stopped by a rock from this very place (at ({self.x:.2f}, "
                    f"{self.y:.2f})); the same motion would meet it again")
        return (f"refused: the {what} would sweep the vehicle into a hazard seen {self.side} "
                f"at ({self.x:.2f}, {self.y:.2f}) after {self.fraction:.0%} of it")


@dataclass
class HazardMemory:
    """The hazards of recent looks, site frame of the estimate (module docstring)."""

    vehicle: Vehicle = field(default_factory=Vehicle)
    margin: float = MARGIN
    radius: float = MEMORY_RADIUS
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    seen: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # sorted keys of seen SEEN_CELLs
    looked_from: dict[str, Pose] = field(default_factory=dict)  # the latest look's pose per camera pair
    contacts: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # where stopped motions met something
    contact_kind: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))  # per contact: _kind of its motion
    driven: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # sorted keys of SEEN_CELLs driven over
    faint: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # every hazard cell of the looks within
    # MAX_RANGE, of any size (refusing no motion: evidence of where a stop's contact was, ``add_stop``)
    track: list[Motion] = field(default_factory=list)  # the motions made, as made, reduced (``add_drive``): the
    # way the vehicle came, oldest first, up to TRACK_LENGTH of translation
    stops: list[tuple[Pose, Motion]] = field(default_factory=list)  # the latest MAX_STOPS stopped motions: the
    # estimated pose each stopped at, and the motion (``add_stop``; ``check`` refuses it again from there)

    def add_drive(self, pose: Pose, motion: Motion) -> None:
        """Remember the ground the vehicle's outline (inset by ``DRIVEN_INSET``) covered along ``motion``, made
        from estimated ``pose`` (the part made, for a stopped one), and forget the hazard points on it (module
        docstring)."""
        n = max(2, int(math.ceil(self.vehicle.samples_for(motion, SAMPLE_SPACING) * SAMPLE_SPACING / SEEN_CELL)) + 1)
        poses = self.vehicle.sample(pose, motion, n)
        hl, hw = VEHICLE_LENGTH / 2.0 - DRIVEN_INSET, VEHICLE_WIDTH / 2.0 - DRIVEN_INSET
        reach = math.hypot(hl, hw)
        x0, x1 = float(np.min(poses[:, 0])) - reach, float(np.max(poses[:, 0])) + reach
        y0, y1 = float(np.min(poses[:, 1])) - reach, float(np.max(poses[:, 1])) + reach
        ci = np.arange(math.floor(x0 / SEEN_CELL), math.floor(x1 / SEEN_CELL) + 1)
        cj = np.arange(math.floor(y0 / SEEN_CELL), math.floor(y1 / SEEN_CELL) + 1)
        gi, gj = np.meshgrid(ci, cj)
        cx, cy = (gi.ravel() + 0.5) * SEEN_CELL, (gj.ravel() + 0.5) * SEEN_CELL  # candidate cells' centres
        dx, dy = cx[None, :] - poses[:, 0:1], cy[None, :] - poses[:, 1:2]
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        under = ((np.abs(c * dx + s * dy) <= hl) & (np.abs(-s * dx + c * dy) <= hw)).any(axis=0)
        self.driven = _merged(self.driven, _keys(cx[under], cy[under]), pose, self.radius)
        if len(self.points):
            self.points = self.points[~self._on_driven(self.points)]
        if len(self.faint):
            self.faint = self.faint[~self._on_driven(self.faint)]
        self.track = _reduced(self.track, motion)

    def reframe(self, old: Pose, new: Pose) -> None:
        """Carry the memory along with a jump of the estimate from ``old`` to ``new`` (a global fix, module
        docstring): every remembered point, cell and pose keeps its place relative to the vehicle."""
        if old == new:
            return

        def moved(p: np.ndarray) -> np.ndarray:  # (k, 2) site points, the same in the vehicle's frame
            return to_site(new, to_rover(old, p))

        for name in ("points", "faint", "contacts"):
            if len(getattr(self, name)):
                setattr(self, name, moved(getattr(self, name)))
        for name in ("seen", "driven"):
            if len(getattr(self, name)):
                q = moved(np.column_stack(_centres(getattr(self, name))))
                setattr(self, name, _keys(q[:, 0], q[:, 1]))
        dh = float(wrap_angle(new.heading - old.heading))

        def pose_moved(was: Pose) -> Pose:
            q = moved(np.array([[was.x, was.y]]))[0]
            return Pose(float(q[0]), float(q[1]), float(wrap_angle(was.heading + dh)))

        for end, was in self.looked_from.items():
            self.looked_from[end] = pose_moved(was)
        self.stops = [(pose_moved(at), m) for at, m in self.stops]

    def _on_driven(self, pts: np.ndarray) -> np.ndarray:
        """Per point: True when it lies on ground the vehicle has driven over."""
        return _member(_point_keys(pts[:, 0], pts[:, 1]), self.driven)

    def add_stop(self, pose: Pose, motion: Motion, stalled: tuple[str, ...] = ()) -> None:
        """Remember contact points for ``motion``, which the world stopped with the vehicle at estimated
        ``pose``; ``stalled``: the parts whose motor controllers stopped first (``DriveReport.stalled``: wheel
        names, "chassis"; empty when not known), module docstring."""
        if isinstance(motion, Turn):
            if motion.angle == 0.0:
                return
            on: Motion = Turn(math.copysign(STOP_REACH / self.vehicle.turning_envelope, motion.angle))
        elif motion.distance == 0.0:
            return
        elif isinstance(motion, Straight):
            on = Straight(math.copysign(STOP_REACH, motion.distance))
        else:
            on = Arc(motion.radius, math.copysign(STOP_REACH, motion.distance))
        hl, hw = VEHICLE_LENGTH / 2.0, VEHICLE_WIDTH / 2.0
        nu, nv = int(math.ceil(2 * hl / STOP_SPACING)) + 1, int(math.ceil(2 * hw / STOP_SPACING)) + 1
        su, sv = np.linspace(-hl, hl, nu), np.linspace(-hw, hw, nv)
        sv = sv[1:-1]  # the corners once, on the sides
        ou = np.concatenate([su, su, np.full(nv - 2, hl), np.full(nv - 2, -hl)])  # the outline, body frame
        ov = np.concatenate([np.full(nu, hw), np.full(nu, -hw), sv, sv])
        end = self.vehicle.sample(pose, on, 2)[-1]
        c, s = math.cos(end[2]), math.sin(end[2])
        x, y = end[0] + c * ou - s * ov, end[1] + s * ou + c * ov
        c0, s0 = math.cos(pose.heading), math.sin(pose.heading)
        dx, dy = x - pose.x, y - pose.y
        u, v = c0 * dx + s0 * dy, -s0 * dx + c0 * dy
        out = (np.abs(u) > hl + 1e-3) | (np.abs(v) > hw + 1e-3)  # carried outside the outline where it stopped
        behind = [n for n in stalled if n in WHEEL_NAMES and self.vehicle.wheel_positions[WHEEL_NAMES.index(n), 0] < 0]
        at = _wheel_stretch(ou, ov, behind, self.vehicle) if isinstance(motion, Turn) and behind else None
        trailing = self._trailing(motion, stalled)
        kind = _kind(motion)
        if trailing:
            # CORRECTION Fig. 6 (the stopped-motion memory): a translation stopped by a wheel at its trailing end
            # met the rock with that wheel, not with its leading face (module docstring; issue 13: "12 motions
            # refused without progress", sample_return.r7 vl1 seed 14 with stereo, the rear-face points of a
            # backward drive stopped by the front wheel 0.65 m from any rock refused every way back)
            out = _wheel_stretch(ou, ov, trailing, self.vehicle)
            pu = ou + np.where(np.abs(ou) >= hl - 1e-9, np.sign(ou) * STOP_REACH, 0.0)  # STOP_REACH outside
            pv = ov + np.where(np.abs(ov) >= hw - 1e-9, np.sign(ov) * STOP_REACH, 0.0)
            x, y = pose.x + c0 * pu - s0 * pv, pose.y + s0 * pu + c0 * pv
            kind = -kind  # the translation that leads with that wheel pushes into the rock
        elif at is not None and (out & at).any():
            out &= at  # a turn stopped by a wheel behind the centre: that wheel's stretch (module docstring)
        else:
            if isinstance(motion, Turn):
                out &= u > 0.0  # the front half only (module docstring)
            out = self._touched(x, y, pose, out, np.abs(u) > hl + 1e-3)
        self.contacts = np.vstack([self.contacts, np.column_stack([x[out], y[out]])])
        self.contact_kind = np.concatenate([self.contact_kind, np.full(int(out.sum()), kind, np.int8)])
        self.stops = [*self.stops[-(MAX_STOPS - 1):], (pose, motion)]

    def stopped_from(self, pose: Pose, motion: Motion) -> Pose | None:
        """Where the same motion (``same_way``) was stopped, when that was at ``pose`` (within ``SAME_PLACE``),
        else None.

        CORRECTION Fig. 6 (the stopped-motion memory, a project addition): a motion stopped by a rock and asked
        again from where it stopped meets the same rock at once - the contact points do not always refuse it: a
        rock beside the vehicle, met by an arc's side, lies alongside, and a straight along the side takes the
        points no deeper into the envelope (``DEEPER``), while the round rock's bulge meets the side again
        (bench/unseen_missions survey_three.r7 vl2 seed 59, stereo: a 56 cm rock 31 cm high alongside, the
        back-off stopped three times in a row within 0.3 cm; over that batch, seeds 56-59, 12 of 108 collisions
        were such a repeat).  So the same motion from the same place is refused, and the navigator turns its
        search as after any refusal."""
        for at, stopped in reversed(self.stops):
            if same_way(motion, stopped) and math.hypot(at.x - pose.x, at.y - pose.y) <= SAME_PLACE \
                    and abs(float(wrap_angle(at.heading - pose.heading))) <= SAME_PLACE:
                return at
        return None

    def _trailing(self, motion: Motion, stalled: tuple[str, ...]) -> list[str]:
        """The stalled wheels of a stopped straight or arc when every one of them is on the half of the vehicle
        behind its travel (a backward drive stopped by a front wheel: it slid against a rock beside it), else []."""
        if isinstance(motion, Turn):
            return []
        wheels = [n for n in stalled if n in WHEEL_NAMES]
        if not wheels or len(wheels) != len(stalled):
            return []
        ahead = np.sign(motion.distance) * self.vehicle.wheel_positions[[WHEEL_NAMES.index(n) for n in wheels], 0]
        return wheels if bool((ahead < 0).all()) else []

    def _touched(self, x: np.ndarray, y: np.ndarray, pose: Pose, out: np.ndarray, face: np.ndarray) -> np.ndarray:
        """``out`` (the outline points x, y of a stop at ``pose`` that the stopped motion carried outside the
        outline) narrowed to where the rock it met may be (module docstring).

        CORRECTION Fig. 6 (the stopped-motion memory, a project addition): the wheels say only that the vehicle
        met something, not which part of its face did, and the whole face remembered refused every way past
        the rock (issue 13: "12 motions refused without progress" en route, stereo; marsyard_tour.r7 vl1 seed
        10, the arc stopped by a rock at its front left corner, the points at its front right refused the way
        round on the right).  A rock stereo missed as an obstacle is most often seen in part - a hazard blob
        too small or too far to be remembered, or a remembered one placed a few cm off - so the face points
        nearest the looks' hazard cells (``faint``: every hazard cell within ``MAX_RANGE`` of any size, and
        the remembered points) are kept: those within ``TOUCH_BAND`` of the nearest one's distance, when that is
        within ``TOUCH_NEAR``.  Only the points ahead of or behind the outline (``face``: the leading face and the
        sides' last centimetres) are narrowed; the sides' points a turn or an arc carried outward are all kept
        (an arc's side meets rocks alongside, which its face's hazard cells say nothing of).  With no hazard
        cell that near, the whole face is kept, as before."""
        if not out.any():
            return out
        ev = self.faint if not len(self.points) else np.vstack([self.faint, self.points])
        reach = math.hypot(VEHICLE_LENGTH / 2.0, VEHICLE_WIDTH / 2.0) + STOP_REACH + TOUCH_NEAR
        ev = ev[np.hypot(ev[:, 0] - pose.x, ev[:, 1] - pose.y) <= reach] if len(ev) else ev
        if not len(ev):
            return out
        d = np.min(np.hypot(x[out, None] - ev[None, :, 0], y[out, None] - ev[None, :, 1]), axis=1)
        if float(d.min()) > TOUCH_NEAR:
            return out
        keep = out.copy()
        keep[out] = (d <= float(d.min()) + TOUCH_BAND) | ~face[out]
        return keep

    def _all_points(self, motion: Motion) -> np.ndarray:
        """The hazard points and the contact points that apply to ``motion`` (module docstring)."""
        if not len(self.contacts):
            return self.points
        k = _kind(motion)
        use = self.contact_kind == k
        if k in (1, -1):
            use |= np.abs(self.contact_kind) == 2  # a turn's contacts are a corner's: they hold for translations too
        return np.vstack([self.points, self.contacts[use]])

    def add_look(self, pose: Pose, end: str, hz: LocalHazards | None) -> None:
        """Merge one look's hazard map, taken from estimated ``pose`` with the ``end`` cameras."""
        if hz is None:
            return
        look = pose.heading if end == "front" else pose.heading + math.pi
        c, s = math.cos(look), math.sin(look)
        ny, nx = hz.known.shape
        imax = int(math.ceil((MAX_RANGE - hz.x_min) / hz.cell))  # the columns within MAX_RANGE
        self.looked_from[end] = pose

        def site(jj: np.ndarray, ii: np.ndarray) -> np.ndarray:  # (n, 2) site points [m] of the map's cells (jj, ii)
            u = hz.x_min + (ii + 0.5) * hz.cell
            v = -hz.y_half + (jj + 0.5) * hz.cell
            return np.column_stack([pose.x + c * u - s * v, pose.y + s * u + c * v])

        kj, ki = np.nonzero(hz.known)
        if len(ki):
            p = site(kj, ki)
            self.seen = _merged(self.seen, _keys(p[:, 0], p[:, 1]), pose, self.radius)

        def unseen(pts: np.ndarray) -> np.ndarray:  # per point: not in a cell this look saw within MAX_RANGE, near
            dx, dy = pts[:, 0] - pose.x, pts[:, 1] - pose.y
            u, v = c * dx + s * dy, -s * dx + c * dy  # into the look's frame
            i = np.floor((u - hz.x_min) / hz.cell).astype(np.int64)
            j = np.floor((v + hz.y_half) / hz.cell).astype(np.int64)
            inmap = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            seen = np.zeros(len(pts), bool)
            seen[inmap] = hz.known[j[inmap], i[inmap]] & (i[inmap] < imax)  # the cells a look adds from
            return ~seen & (np.hypot(dx, dy) <= self.radius)

        if len(self.points):
            self.points = self.points[unseen(self.points)]
        if len(self.faint):
            self.faint = self.faint[unseen(self.faint)]
        ok = np.asarray(hz.hazard & hz.known, np.uint8)
        ok[:, imax:] = 0  # the hazard cells within MAX_RANGE
        fj, fi = np.nonzero(ok)
        if len(fi):  # every one, any size: where a stop's contact may be (``add_stop``)
            faint = site(fj, fi)
            self.faint = np.vstack([self.faint, faint[~self._on_driven(faint)]])
        if len(self.contacts):
            near = np.hypot(self.contacts[:, 0] - pose.x, self.contacts[:, 1] - pose.y) <= self.radius
            self.contacts, self.contact_kind = self.contacts[near], self.contact_kind[near]
        jj, ii = np.nonzero(large_blobs(ok, hz.cell, MIN_BLOB))
        if len(ii):
            new = site(jj, ii)
            self.points = np.vstack([self.points, new[~self._on_driven(new)]])

    def unseen_area(self, pose: Pose, motion: Motion) -> float:
        """[m^2] ground that the motion's swept envelope from ``pose`` enters and no remembered look has seen
        (the envelope where the motion starts excluded)."""
        n = max(2, int(math.ceil(self.vehicle.samples_for(motion, SAMPLE_SPACING) * SAMPLE_SPACING / SEEN_CELL)) + 1)
        poses = self.vehicle.sample(pose, motion, n)
        hl, hw = VEHICLE_LENGTH / 2.0 + self.margin, VEHICLE_WIDTH / 2.0 + self.margin
        gu, gv = np.meshgrid(np.arange(-hl, hl + 1e-9, SEEN_CELL / 2), np.arange(-hw, hw + 1e-9, SEEN_CELL / 2))
        gu, gv = gu.ravel(), gv.ravel()
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        keys = _keys(poses[:, 0:1] + c * gu - s * gv, poses[:, 1:2] + s * gu + c * gv)  # sorted, unique
        start = _keys(pose.x + math.cos(pose.heading) * gu - math.sin(pose.heading) * gv,
                      pose.y + math.sin(pose.heading) * gu + math.cos(pose.heading) * gv)
        new = keys[~_member(keys, start)]
        unseen = new[~_member(new, self.seen)]
        return float(len(unseen)) * SEEN_CELL * SEEN_CELL

    def look_first(self, pose: Pose, motion: Motion) -> str | None:
        """The camera pair to look with before ``motion`` (module docstring), or None: the ground it sweeps is
        seen, or the rover has looked with that pair from here already."""
        end = look_end(motion)
        was = self.looked_from.get(end)
        if was is not None and math.hypot(was.x - pose.x, was.y - pose.y) <= SAME_PLACE \
                and abs(float(wrap_angle(was.heading - pose.heading))) <= SAME_PLACE:
            return None
        return end if self.unseen_area(pose, motion) > UNSEEN_LIMIT else None

    def every_point(self) -> np.ndarray:
        """(k, 2) [m] the remembered hazard points and the contact points of every motion: what a stance must
        keep clear of (``clear_at``, the final approach's and a dig's stances)."""
        return self.points if not len(self.contacts) else np.vstack([self.points, self.contacts])

    def nearest(self, x: float, y: float, contacts: bool = False) -> tuple[float, float, float] | None:
        """The remembered hazard point (with ``contacts``: or contact point) nearest (x, y): its (x, y) and distance
        [m]; None when there is none."""
        p = self.every_point() if contacts else self.points
        if not len(p):
            return None
        d = np.hypot(p[:, 0] - x, p[:, 1] - y)
        k = int(np.argmin(d))
        return float(p[k, 0]), float(p[k, 1]), float(d[k])

    def clear_at(self, pose: Pose, margin: float | None = None) -> bool:
        """True when no remembered hazard point or contact point (of any motion) lies inside the vehicle's
        envelope at ``pose``, grown by ``margin`` (None: the memory's ``margin``): somewhere it could stand."""
        p = self.every_point()
        if not len(p):
            return True
        grow = self.margin if margin is None else margin
        c, s = math.cos(pose.heading), math.sin(pose.heading)
        dx, dy = p[:, 0] - pose.x, p[:, 1] - pose.y
        return not bool((envelope_depth(c * dx + s * dy, -s * dx + c * dy, grow) >= 0.0).any())

    def check(self, pose: Pose, motion: Motion, margin: float | None = None) -> Refusal | None:
        """None when the motion's swept envelope from ``pose`` (grown by ``margin``, None: the memory's ``margin``)
        meets no remembered hazard, and the same motion was not stopped from here (``stopped_from``), else why not."""
        at = self.stopped_from(pose, motion) if self.stops else None
        if at is not None:
            side = ("left" if motion.angle > 0 else "right") if isinstance(motion, Turn) else \
                ("ahead" if motion.distance > 0 else "behind")
            return Refusal(at.x, at.y, 0.0, side, 0, stopped_here=True)
        p = self._all_points(motion)
        if not len(p):
            return None
        n = self.vehicle.samples_for(motion, SAMPLE_SPACING)
        poses = self.vehicle.sample(pose, motion, n)
        grow = self.margin if margin is None else margin
        hl, hw = VEHICLE_LENGTH / 2.0 + grow, VEHICLE_WIDTH / 2.0 + grow
        reach = math.hypot(hl, hw)
        d0 = np.hypot(p[:, 0] - pose.x, p[:, 1] - pose.y)
        span = float(np.max(np.hypot(poses[:, 0] - pose.x, poses[:, 1] - pose.y)))
        near = d0 <= span + reach
        if not near.any():
            return None
        p = p[near]
        dx = p[None, :, 0] - poses[:, None, 0]
        dy = p[None, :, 1] - poses[:, None, 1]
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        u, v = c * dx + s * dy, -s * dx + c * dy
        depth = envelope_depth(u, v, grow)  # (n poses, k points) [m] inside the envelope when >= 0
        # a point the envelope reaches, deeper than where the motion starts (a point already inside the grown
        # envelope - the margin covers the estimate's drift - may be moved away from, not into)
        deeper = (depth >= 0.0) & (depth >= depth[:1] + DEEPER - 1e-9)
        hit = deeper.any(axis=0)
        if not hit.any():
            return None
        inside = deeper
        first = np.argmax(inside[:, hit], axis=0)  # first pose reaching each hit point
        k = int(np.argmin(first))
        q = p[hit][k]
        u0, v0 = float(u[0, hit][k]), float(v[0, hit][k])
        side = ("ahead" if u0 > 0 else "behind") if abs(u0) - hl >= abs(v0) - hw else ("left" if v0 > 0 else "right")
        return Refusal(float(q[0]), float(q[1]), float(first[k]) / (n - 1), side, int(hit.sum()))


def envelope_depth(u: np.ndarray, v: np.ndarray, grow: float) -> np.ndarray:
    """[m] how deep points (u, v) [m] of the vehicle's frame lie inside its envelope (61 x 49 cm, Table 1) grown by
    ``grow`` on every side: >= 0 inside, < 0 outside (the one test of the motion check, ``clear_at`` and the final
    approach's stances)."""
    return np.minimum(VEHICLE_LENGTH / 2.0 + grow - np.abs(u), VEHICLE_WIDTH / 2.0 + grow - np.abs(v))


def _reduced(track: list[Motion], made: Motion) -> list[Motion]:
    """``track`` with the motion ``made`` added, reduced: turns in a row merged into one net turn, a straight or
    an arc that continues or reverses the one before (the same kind and radius) merged into it (a back-off
    after a stop undoes part of the motion stopped); a motion that comes to nothing dropped; cut to the last
    ``TRACK_LENGTH`` of translation."""
    out = list(track)
    if isinstance(made, Turn):
        if made.angle == 0.0:
            return out
        if out and isinstance(out[-1], Turn):
            net = float(wrap_angle(out[-1].angle + made.angle))
            out[-1:] = [Turn(net)] if abs(net) > 1e-6 else []
        else:
            out.append(made)
        return out
    if made.distance == 0.0:
        return out
    last = out[-1] if out else None
    same = (isinstance(made, Straight) and isinstance(last, Straight)) or (
        isinstance(made, Arc) and isinstance(last, Arc) and abs(last.radius - made.radius) < 1e-9)
    if same:
        assert last is not None
        d = last.distance + made.distance
        out[-1:] = [] if abs(d) < 1e-6 else [Straight(d) if isinstance(made, Straight) else Arc(made.radius, d)]
    else:
        out.append(made)
    total = 0.0
    for k in range(len(out) - 1, -1, -1):
        m = out[k]
        if not isinstance(m, Turn):
            total += abs(m.distance)
            if total >= TRACK_LENGTH:
                return out[k:]
    return out


def _wheel_stretch(ou: np.ndarray, ov: np.ndarray, wheels: list[str], vehicle: Vehicle) -> np.ndarray:
    """Per outline point (body frame ``ou``, ``ov`` [m]): on the stretch of the outline at one of ``wheels``
    (names of ``WHEEL_NAMES``): where the wheel's box (13 x 8 cm) meets the outline, grown by ``PART_GROW``."""
    w = vehicle.wheel_positions[[WHEEL_NAMES.index(n) for n in wheels]]
    du = np.abs(ou[:, None] - w[None, :, 0]) - WHEEL_DIAMETER / 2.0  # (points, wheels) [m] beyond each box along x
    dv = np.abs(ov[:, None] - w[None, :, 1]) - WHEEL_WIDTH / 2.0
    return (np.maximum(du, dv) <= PART_GROW).any(axis=1)


def _kind(motion: Motion) -> int:
    """+1 / -1 a forward / backward straight or arc, +2 / -2 a left / right turn in place."""
    if isinstance(motion, Turn):
        return 2 if motion.angle > 0 else -2
    return 1 if motion.distance > 0 else -1


def same_way(a: Motion, b: Motion) -> bool:
    """True when motions ``a`` and ``b`` move the vehicle the same way: the same kind (straight, arc, turn), the
    same sense (forward or back, left or right) and, for arcs, the same side of the turn's centre."""
    if type(a) is not type(b):
        return False
    if isinstance(a, Turn):
        return (a.angle > 0) == (b.angle > 0) and a.angle != 0.0 and b.angle != 0.0
    if (a.distance > 0) != (b.distance > 0) or a.distance == 0.0 or b.distance == 0.0:
        return False
    return not isinstance(a, Arc) or (a.radius > 0) == (b.radius > 0)


def look_end(motion: Motion) -> str:
    """The cameras that face a motion: the rear pair for a backward drive, else the front pair."""
    return "rear" if isinstance(motion, (Straight, Arc)) and motion.distance < 0 else "front"


_J0 = 1 << 31  # the j index is stored offset, so cells off the site's low edges decode too


def _keys(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """int64 keys of the SEEN_CELLs holding site points (x, y): the cells' indices packed in one integer."""
    i = np.floor(np.asarray(x) / SEEN_CELL).astype(np.int64).ravel()
    j = np.floor(np.asarray(y) / SEEN_CELL).astype(np.int64).ravel()
    return _sorted_unique((i << 32) + (j + _J0))


def _point_keys(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per point, the int64 key of the SEEN_CELL holding it (as ``_keys``, neither sorted nor unique)."""
    i = np.floor(np.asarray(x) / SEEN_CELL).astype(np.int64).ravel()
    j = np.floor(np.asarray(y) / SEEN_CELL).astype(np.int64).ravel()
    return (i << 32) + (j + _J0)


def _merged(old: np.ndarray, keys: np.ndarray, pose: Pose, radius: float) -> np.ndarray:
    """The cell keys ``old`` within ``radius`` [m] of the pose, with ``keys`` added (sorted, unique)."""
    if len(old):
        cx, cy = _centres(old)
        old = old[np.hypot(cx - pose.x, cy - pose.y) <= radius]
    return _sorted_unique(np.concatenate((old, keys)))


def _sorted_unique(a: np.ndarray) -> np.ndarray:
    """``np.unique(a)`` of a 1-D array (sorted, each value once) by a sort and one comparison: NumPy 2.4's
    ``np.unique`` and ``np.union1d`` take ten times as long on the thousand-odd cell keys of a drive."""
    s = np.sort(a)
    return s[np.concatenate(([True], s[1:] != s[:-1]))] if s.size > 1 else s


def _member(keys: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """``np.isin(keys, cells)`` for ``cells`` sorted (``_keys``, ``_merged``), by binary search: 30 times quicker
    than ``np.isin`` on a look's points against a drive's cells."""
    if not len(cells):
        return np.zeros(len(keys), bool)
    return cells[np.minimum(np.searchsorted(cells, keys), len(cells) - 1)] == keys


def _centres(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i = keys >> 32
    j = (keys & 0xFFFFFFFF) - _J0
    return (i + 0.5) * SEEN_CELL, (j + 0.5) * SEEN_CELL
