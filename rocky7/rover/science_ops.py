"""Command handlers of the science ops, registered into the executive's registry (issue 6).

``calibrate_spectrometer``, ``spectrometer``, ``laser``, ``dig``, ``dump``, ``bury_seismometer`` and
``image`` (closeup, panorama, stereo).  Each is a :class:`~rocky7.rover.executive.CommandBehaviour`; its
work is written as a generator of control decisions (:meth:`_ScienceOp.steps`): every ``yield`` follows
one bounded step that advanced the simulated clock (a motion, an arm move, a dig pass, a scan), so one
``update()`` is one decision, as the executive's protocol asks.  A :class:`Fault` raised inside the steps
becomes the command's fault (its ``or skip / retry / abort`` policy then applies).

The split between rover and world (DESIGN.md):

* the rover decides with what it knows -- its estimated pose (``ctx.estimate``), the mission's targets,
  the operators' rock designation, its own scoop and calibration state -- through
  :mod:`rocky7.rover.manipulation` (eqs. 1-9, positioning by turns about the nominal axis and drives,
  executed with ``ctx.move``);
* the world's science hardware (``ctx.world.instruments``, :class:`rocky7.world.science.ScienceActuators`,
  part of the :class:`~rocky7.world.sim.World`) takes the commands -- joint angles, a dig depth, a release --
  and does what physically happens with them at the TRUE pose, which it reads itself: the soil removed, the
  spot the spectrometer really sees, the images.  What comes back is what the rover could measure or see (a
  calibration, a spectrum, images, :class:`~rocky7.world.readings.DigResult`, ...); the rover keeps its own
  belief of its scoops and of the seismometer aboard (:class:`Onboard`), updated from those results.

Spectrometer calibration policy (LANGUAGE.md: "calibrate if needed").  A reading needs a dark and white
reference younger than 30 min of local time (``SpectrometerConfig.max_calibration_age``).  Without one
the handler calibrates first, on the white target, which needs empty scoops (the target is stored in the
fork and is deployed by turning both scoops through 360 deg: a held sample would spill).  When that is
impossible -- the clamshell holds a sample -- the reading faults: "spectrometer not calibrated".  That is
the issue's "a spectrometer reading without calibration" fault; ``calibrate spectrometer`` before a dig
avoids it (and is also how a mission calibrates explicitly).

Pointing at a designated rock (``spectrometer``, ``laser``): a lander fix first (``FIX_BEFORE_POINTING``:
the designation is in the lander's frame), then one stereo look to re-acquire the rock
(``manipulation.find_rock``), then positioning and the arm, with the goal corrected for the tilt the
accelerometers measure (``manipulation.tilt_compensated``), then the laser spot checks the aim and the next
aim point is tried while it is off the rock (``_Pointing.point``, ``laser_check``).  Each reading is judged by
the harness (``rocky7/harness/judge.py``), not here: against the designated rock's true material, a spot on
the soil beside the rock being a failed identification.

Products (only when the run has a folder, ``ctx.run_dir``): ``arm-<id>.png`` (arm pose), ``laser-<id>.png``
(the imaged 680 nm spot), ``closeup-<id>.png``, ``panorama-<id>.png``, ``stereo-<id>-left.png`` / ``-right.png``.  Drawing
is done by :mod:`rocky7.draw` (imported only when a product is written); the onboard decisions never
depend on it.

Timing (project choices, the paper gives none): arm move ``ARM_MOVE_TIME``, one dig pass
``DIG_PASS_TIME``, a spectrum ``SPECTRUM_TIME``, the calibration sequence ``CALIBRATION_TIME``, an image
``IMAGE_TIME``, a grasp or a release ``GRASP_TIME``.  The motors are on during arm work.

Faults.  Every fault carries its :mod:`rocky7.failures` category (``Fault(message, category)``), is told in
the planner's terms (which rock stopped the positioning, "too low for a side approach -- try `approach
down`", how big the rock in the hole was) and is recorded as a ``fault`` event with the category.

Images.  ``image closeup [at T]``: the left camera of the pair that sees T (front first), at full
resolution (section 5); a T that neither pair sees is first brought into view (``manipulation.view_plans``: a turn to
face it and a drive, else the smallest turn either way, front or rear pair, each plan checked against the hazards).  ``image panorama``: the left cameras of both pairs (front and rear: 2 x 120 deg
of the horizon) without turning the rover -- a turn would change the mission's path.  ``image stereo``:
both images of the front pair at full resolution.

The judge's products (``rocky7/harness/judge.py``): ``spectra.csv`` (one row per reading: true material vs
best match, score, confidence, spot), ``spectrum-<id>.png`` (spectrum against its best match and the true
material), ``hole-<id>.png`` (the dug hole in the terrain).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rocky7.commands import RockTarget
from rocky7.failures import (
    ARM_BLOCKED,
    ARM_OUT_OF_REACH,
    DIG_ROCK,
    DIG_SOIL,
    PLAN_INFEASIBLE,
    SCIENCE_NO_TARGET,
    SCIENCE_POINTING,
    SENSOR_FAULT,
)
from rocky7.rover.arm import ArmFault, ArmFaultReason
from rocky7.hardware.arm import ArmGeometry, ArmJoints, PlanarPose
from rocky7.rover.executive import CommandBehaviour, Status, register_handler
from rocky7.rover.manipulation import (
    MAX_ROUNDS, aim_candidates, find_laser_spot, laser_on_rock, laser_range, dig_goal, dig_plan_margin,
    APPROACH_DIRECTIONS, SITE_MAX_MOVE, dig_reach_ahead, dig_site, dump_goal, room_to_dig, ground_plane_z, moves_to_pose, PositioningTooFar, plan_reach, reacquire_radius, settle,
    spectrometer_aim, stance_poses, tilt_compensated, view_plans,
)
from rocky7.hardware.scoops import Holding, ScoopFault
from rocky7.world.readings import Designation, ScienceFault, ScienceFaultReason
from rocky7.hardware.vehicle import Straight, Turn, describe
from rocky7.science.spectrometer import Calibration, SpectrometerFault

ARM_MOVE_TIME = 10.0  # [s] one arm move (unstow, point, stow) (project choice)
DIG_PASS_TIME = 15.0  # [s] one clamshell pass: open, lower, close, lift, dump on the spoil pile (project choice)
SPECTRUM_TIME = 5.0  # [s] one integration of the S1000, with the laser shot (project choice)
CALIBRATION_TIME = 30.0  # [s] dark, 360 deg scoop turn, white, turn back (project choice)
IMAGE_TIME = 2.0  # [s] grab and store one full-resolution frame (project choice)
FIX_BEFORE_POINTING = True  # project choice: a rock designated in the lander's frame is pointed at after a
# lander fix (section 4.3 step 1), so the rover's drift since its last fix does not move the spot off the rock
STEREO_LOOK_TIME = 2.0  # [s] one stereo look (the executive's STEREO_FRAME_TIME, 1997 CPU) (project choice)
APPROACH_RETREATS = (Straight(-0.25),)  # project choice: where positioning is blocked or has no plan, back away
# this far (one nominal translation, Table 5) and approach again once, before trying other stances
STANCE_BACKOFF = 0.25  # [m] project choice: a stance whose first turn would sweep a hazard is tried again after
# backing this far (one nominal translation, Table 5: the way the rover came is clear)
VIEW_TRIES = 3  # project choice: plans to bring a close-up target into view made before giving up
MAX_STANCES = 3  # project choice: other stances around the target made before the approach is given up (each
# one a turn, a drive and a turn, under a metre: ~1 min of driving)
MAX_STANCE_DRIVES = 2  # project choice: of those, a dig's (or a burial's) stances reached by a navigation episode
# (Fig. 6) when the hazard map refuses the straight way to every one (each about 1-2 min of driving and looking).
# Not for pointing: a spectrometer's or a laser's stance stands next to the rock it measures, and reached that way
# on the tuning seeds its positioning touched the rocks about it (spectro_survey.r7: 4 -> 24 touches on vl2 seed 14)
STANCE_CLEARANCE = 0.04  # [m] project choice: a stance reached by navigation must have no remembered hazard
# within this of the vehicle's envelope (motion_check.TRACK_MARGIN: the outline's own width of drift)
STANCE_LEAD = 0.80  # [m] project choice: a navigation episode to a stance ends this far behind it, on its line
# (a turn in place beside the target sweeps the front corners 0.53 m about the nominal axis)
STANCE_TOLERANCE = 0.15  # [m] project choice: how near the stance the navigation episode must bring the vehicle
# centre (eqs. 1-9's rotation and drive then place the arm from wherever it stands)
MAX_SITE_LOOKS = 2  # project choice: looks at a dig's hole before the arm is set (before positioning when it is in
# view, and at the stance: a rock seen only in part the first time, from farther, moves it once more)
SITE_VIEW = (0.33, 1.3)  # [m] project choice: a hole this far ahead of the vehicle centre (and within 45 deg of
# its heading) is in the front cameras' view (the map's nearest known cells lie 34 cm ahead, just past the 30.5 cm
# front: a 10 cm hole, right under the shoulder 25.5 cm ahead, is seen only from before the positioning)
GRASP_TIME = 10.0  # [s] close or open the tongs on the seismometer (project choice)
CALIBRATION_POSE = ArmJoints(phi=0.0, theta=math.radians(45.0), sigma=math.radians(45.0))  # scoop axis straight
# down in front of the vehicle: the white target faces the sky (project choice)



class Fault(Exception):
    """A fault of the running science command: its message (in the planner's terms) and its
    :mod:`rocky7.failures` category become the command's fault."""

    def __init__(self, message: str, category: str) -> None:
        from rocky7.failures import check_category

        super().__init__(message)
        self.category = check_category(category)


class _NotHere(Exception):
    """The operation found its target out of the arm's reach from this stance (``final``: the fault to tell
    when no other stance helps)."""

    def __init__(self, reason: str, final: str, drop: float | None = None) -> None:
        super().__init__(reason)
        self.final = final
        self.drop = drop  # [m] a dig's guarded move: the surface it touched, below the shoulder (None: not known)


class _SiteMoved(Exception):
    """The dig site's look saw a rock in the hole's way: the hole moves to ``goal`` (site frame)."""

    def __init__(self, goal: np.ndarray) -> None:
        super().__init__("the hole moved")
        self.goal = goal


class _Blocked(Exception):
    """A positioning move that the executive refused or the world stopped (``reason`` says why, ``motion`` which)."""

    def __init__(self, reason: str, motion: Any = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.motion = motion


# ----------------------------------------------------------------------------- per-run state


@dataclass
class Onboard:
    """What the rover itself keeps between commands: its spectrometer calibration, its scoops as it commanded them
    and what the actuators reported (``holding``), whether its seismometer is still aboard (and where it put it)."""

    calibration: Calibration | None = None
    calibration_time: float | None = None  # [s] local solar time of the white reference
    matcher: Any = None
    pipelines: dict = field(default_factory=dict)  # the rover's stereo pipelines for re-acquisition
    holding: Holding = Holding.NOTHING
    seismometer_aboard: bool = True
    seismometer_at: tuple[float, float] | None = None  # [m] where the rover buried it (its commanded point)


def onboard(ctx: Any) -> Onboard:
    """The rover's science state of this run (created on first use, in the handler context's memory)."""
    ob = ctx.memory.get("science")
    if ob is None:
        ob = ctx.memory["science"] = Onboard()
    return ob


# ----------------------------------------------------------------------------- the handlers' common outline


class _ScienceOp(CommandBehaviour):
    """start -> the steps generator; update -> one step; finish -> stow the arm and record the end."""

    uses_arm = True
    dig_low = 0.0  # [m] a dig's ground found below the plane under the wheels by a guarded move (``reach``)
    _planned_drop: float | None = None  # [m] the surface below the shoulder the last dig positioning planned for

    def start(self) -> Status | None:
        self.hw = self.ctx.world.instruments  # the science actuators (commands in, observations out)
        self.onboard = onboard(self.ctx)
        self._gen = self.steps()
        self._arm_out = False
        return None

    def update(self) -> Status:
        try:
            next(self._gen)
        except StopIteration:
            return Status.SUCCESS
        except Fault as f:
            self.ctx.emit("manipulation" if self.uses_arm else "vision", "fault", str(f), category=f.category)
            return self.fail(str(f), f.category)
        return Status.RUNNING

    def finish(self, status: Status) -> None:
        m = self.ctx.manipulation
        if status is not Status.SUCCESS and self.uses_arm and m.state != "fault":
            m.go("fault", self.fault or status.value)
        if self._arm_out:
            self.ctx.world.idle(ARM_MOVE_TIME, "arm", motors_on=True)
            self._arm_out = False
        if self.uses_arm:
            held = self.onboard.holding is not Holding.NOTHING
            nxt = "holding" if held else "stowed"
            if m.state != nxt:
                m.go(nxt, f"{self.command.op} {status.value}: arm stowed")

    def steps(self) -> Generator[None, None, None]:  # pragma: no cover - every handler defines it
        raise NotImplementedError
        yield

    # ---- shared steps -----------------------------------------------------------------------------------
    def designation(self, target: Any) -> Designation:
        d = self.ctx.designation(target)
        if d is None:
            from rocky7.obstacles import MEASURABLE_MIN_DIAMETER, MEASURABLE_MIN_HEIGHT

            raise Fault(f"no rock the spectrometer can measure ({MEASURABLE_MIN_DIAMETER * 100:.0f} cm across and "
                        f"{MEASURABLE_MIN_HEIGHT * 100:.0f} cm high) within {target.within:g} m of "
                        f"({target.near_x:g}, {target.near_y:g}) m for {target.name!r}", SCIENCE_NO_TARGET)
        if isinstance(target, RockTarget):
            self.ctx.emit("manipulation", "designation",
                          f"operators designate rock {target.name!r} at ({d.x:.2f}, {d.y:.2f}) m, "
                          f"{d.diameter * 100:.0f} cm across, {d.height * 100:.0f} cm high",
                          x=d.x, y=d.y, diameter=d.diameter, height=d.height)
        return d

    def reach(self, goal: np.ndarray, approach: np.ndarray, what: str, tilt_z: bool = True,
              dig_depth: float | None = None, des: Designation | None = None,
              approach_kind: str | None = None, act: Callable[[ArmJoints], Any] | None = None
              ) -> Generator[None, None, ArmJoints]:
        """Bring ``goal`` into reach from wherever the rover stands, then set the arm (the one approach routine
        of every arm operation: section 4.5's vehicle rotation and eq. 9's drive, ``manipulation.plan_reach``).

        The goal is corrected for the vehicle's estimated tilt (``tilt_compensated``).  A dig (``dig_depth``
        given: ``goal`` is then the hole's centre on the ground) is aimed at the plane the wheels stand on
        (``ground_plane_z``), positioned ``dig_plan_margin`` deeper than its bottom so that slip and relief
        do not leave the bottom out of reach.  ``tilt_z=False`` keeps the goal's height (dumping: the
        clamshell opens in the air, only where matters).  ``act(joints)``, when given, is the operation itself,
        done once the arm is set; it raises :class:`_NotHere` when the arm finds the target out of its reach
        from this stance after all (the scoop's guarded move found the ground lower than the wheels' plane),
        and its result is kept in ``self.acted``.  A dig's guarded move that found the ground lower says how much
        lower (the arm's touch, ``ScienceFault.drop``): every approach after it is planned that much deeper
        (``dig_low``), within the arm's 10 cm digging depth below the wheels' plane.

        Every positioning move goes through ``ctx.move``.  When one is refused or stopped (a hazard in the
        way), no plan exists from here, or ``act`` finds the target out of reach, the rover tries another
        approach: backing away ``APPROACH_RETREATS`` and approaching again, then standing on another side of
        the target (``manipulation.stance_poses``: section 4.5's vehicle rotation from another direction), each
        stance's moves checked against the hazard map before they are made (``ctx.check``), at most
        ``MAX_STANCES`` of them made, each followed by a lander fix (the stance's turns and drive add to the
        dead-reckoning error, and the arm works where the rover believes it stands); then the fault says why in
        the planner's terms.  When the hazard map refuses the straight way to every stance left (hazards between
        the rover and the target's other sides), up to ``MAX_STANCE_DRIVES`` of a dig's are reached by a navigation
        episode instead (:meth:`_drive_to`; a stance the vehicle can stand at: ``clear_at`` with
        ``STANCE_CLEARANCE``), and the arm's positioning there is checked with that margin too (the hazards about
        the target are those the stance was chosen clear of; issue 13: missions/seismometer.r7 on vl2 seed 19 with
        ORACLE perception, hazards between the rover and every other side of the quiet spot).

        A dig looks at the hole before positioning when it is in the cameras' view from there, and at its stance,
        once the vehicle is placed and before the arm is set (:meth:`_dig_site`, up to ``MAX_SITE_LOOKS``): a rock
        the scoop cannot take in its way moves the hole to the nearest clear soil the look saw
        (``manipulation.dig_site``), and the same approach is made to it from where the rover stands (issue 13: the scoop met a 22 cm rock on missions/marsyard_tour.r7 vl1 seed 28,
        stereo, the hole 29 cm from the planned point by the lander fix's error 8 m out, the planned point clear).
        """
        last: _Blocked | ArmFault | _NotHere | None = None
        retreat_fail: tuple[str, str] | None = None  # (why the approach from here failed, why backing away did)
        tried: list[str] = []
        stances = None
        refused_stances: list = []  # stances whose straight way the hazard map refused: reached by navigation
        made = drives = 0
        attempt = 0
        roomed = False  # the hole was moved to where the vehicle can stand to dig it (:meth:`_room`)
        drove = False  # the last stance was reached by navigation: its positioning keeps STANCE_CLEARANCE
        again = False  # the dig site's look moved the hole: the same approach to it, from where the rover stands
        self.site_looks = 0
        self.dig_low, self._planned_drop = 0.0, None
        while True:
            if again:
                again = False
            elif attempt:
                why = ("positioning blocked" if isinstance(last, _Blocked) else "out of reach"
                       if isinstance(last, _NotHere) else "no approach")
                drive_to = None
                if attempt <= len(APPROACH_RETREATS):
                    moves = [APPROACH_RETREATS[attempt - 1]]
                    desc = f"backing {abs(moves[0].distance):.2f} m to approach again"
                else:
                    if stances is None:
                        est = self.ctx.estimate.pose
                        ahead = 0.0 if dig_depth is None else dig_reach_ahead(
                            dig_depth + dig_plan_margin(dig_depth, low=self.dig_low))
                        stances = stance_poses((float(goal[0]), float(goal[1])), est, dig=dig_depth is not None,
                                               dig_ahead=ahead)
                    moves = None
                    while moves is None and stances and made < MAX_STANCES:
                        pose = stances.pop(0)
                        est = self.ctx.estimate.pose
                        for pre in ([], [Straight(-STANCE_BACKOFF)]):  # the first turn may need room
                            start = self.ctx.vehicle.apply(est, pre[0]) if pre else est
                            plan = pre + moves_to_pose(start, pose, self.ctx.vehicle)
                            refusal = self.ctx.check(plan)
                            if refusal is None:
                                moves = plan
                                break
                            tried.append(refusal)
                        if moves is None:
                            refused_stances.append(pose)
                    if moves is None and dig_depth is not None and made < MAX_STANCES and drives < MAX_STANCE_DRIVES:
                        # no straight way to any stance: drive to one where the vehicle can stand by a navigation
                        # episode (Fig. 6: looks, turns and arcs round what is in the way, every motion checked)
                        free = self.ctx.hazard_memory.clear_at
                        drive_to = next((p for p in refused_stances if free(p, STANCE_CLEARANCE)), None)
                        if drive_to is not None:
                            refused_stances.remove(drive_to)
                    if moves is None and drive_to is None:
                        room = None if dig_depth is None or roomed else self._room(goal, dig_depth, what)
                        if room is None:
                            break
                        # no stance about the hole: the same approach to the nearest one that has one
                        goal, roomed, again = room, True, True
                        stances, refused_stances, made, drives = None, [], 0, 0
                        continue
                    made += 1
                    if drive_to is not None:
                        drives += 1
                        desc = (f"another stance, facing the target from {_compass(drive_to.heading + math.pi)}, "
                                f"its straight way refused: navigation to ({drive_to.x:.2f}, {drive_to.y:.2f}) m")
                    else:
                        desc = ("another stance, facing the target from " + _compass(pose.heading + math.pi) + ": "
                                + ", ".join(describe(mm) for mm in moves))
                self.ctx.emit("manipulation", "re-approach", f"{what}: {why} from here ({last}); {desc}")
                drove = drive_to is not None
                try:
                    if drive_to is not None:
                        yield from self._drive_to(drive_to)
                    else:
                        yield from self._position(moves)
                except _Blocked as b:
                    if attempt <= len(APPROACH_RETREATS):
                        retreat_fail = (str(last), b.reason)
                    last = b
                    tried.append(b.reason)
                    attempt += 1
                    continue
                if attempt > len(APPROACH_RETREATS):
                    # a stance is a turn, a drive and a turn: the dead-reckoned position drifts with each, and
                    # the arm works where the rover believes it stands; a fix from the lander resets it
                    why_not = self.ctx.localize()
                    if why_not is not None:
                        self.ctx.emit("manipulation", "no-fix", f"{what}: no fix at the new stance ({why_not})")
                    yield
                if attempt <= len(APPROACH_RETREATS) and self.ctx.vision.state == "idle":
                    # backed away, the target is in the cameras' view again: a fresh look at the ground around
                    # it replaces the hazard map's older cells there (seen from farther, or not at all)
                    self._look_at(goal)
                    yield
            attempt += 1
            try:
                j = yield from self._reach_once(goal, approach, what, tilt_z, dig_depth,
                                                STANCE_CLEARANCE if drove else None)
            except _SiteMoved as sm:
                goal, again = sm.goal, True
                attempt -= 1
                continue
            except _Blocked as b:
                last = b
                tried.append(b.reason)
                continue
            except ArmFault as err:
                if isinstance(err, PositioningTooFar) or err.reason is ArmFaultReason.TOO_DEEP:
                    raise Fault(_reach_fault(err, what, dig_depth), ARM_OUT_OF_REACH) from None
                last = err
                continue
            if act is None:
                return j
            try:
                self.acted = act(j)
                return j
            except _NotHere as nh:
                last = nh
                self.ctx.emit("manipulation", "not-in-reach", f"{what}: {nh}")
                if nh.drop is not None and self._planned_drop is not None:
                    # CORRECTION (the dig's positioning, a project addition): the guarded move touched the ground
                    # lower than the plane under the wheels that the plan aimed at (a dip, or the hole of an
                    # earlier dig there), and every other stance planned on that plane met the same ground: each
                    # approach after it is planned that much deeper (bench/unseen_missions/two_digs.r7 on vl2 seed
                    # 53, stereo: three stances 2-6 cm out of reach, "arm.out_of_reach")
                    self.dig_low = max(self.dig_low, nh.drop - self._planned_drop)
                continue
        if isinstance(last, _NotHere):
            raise Fault(f"{last.final}; no other stance of the {made + 1} tried brings it into reach",
                        ARM_OUT_OF_REACH)
        if isinstance(last, _Blocked):
            near = self.ctx.nearest_hazard(float(goal[0]), float(goal[1]))
            where = ("" if near is None else f"; the nearest hazard seen is {near[2] * 100:.0f} cm from the target, "
                     f"at ({near[0]:.2f}, {near[1]:.2f})")
            stopped = (f"the approach is blocked ({retreat_fail[0]}) and backing away too ({retreat_fail[1]})"
                       if retreat_fail is not None else f"positioning stopped ({last.reason})")
            raise Fault(f"{what}: no approach for the arm: {stopped}; other stances around "
                        f"the target: {made} made, {len(APPROACH_DIRECTIONS) - made} refused by the hazard map or not "
                        f"tried{where}", ARM_BLOCKED)
        low = des is not None and des.kind == "rock" and approach_kind == "side"
        if low:
            raise Fault(f"{what}: the rock ({des.height * 100:.0f} cm high) is too low for a side approach from "
                        "where the rover can stand; try `approach down`", ARM_OUT_OF_REACH)
        raise Fault(f"{what}: no position of the vehicle brings the arm to the target along its approach",
                    ARM_OUT_OF_REACH)

    def _elevation(self, end: str, doing: str, stage: str):
        """One stereo look of the ``end`` pair for an arm operation (not the hazard map's): the elevation map
        (``rocky7.rover.vision.elevation.ElevationMap``, the ``end`` pair's travel frame), or None when the
        cameras saw nothing.  Leaves the vision machine processing; the caller sets it idle."""
        from rocky7.hardware.vehicle import body_to_site

        ctx, ob = self.ctx, self.onboard
        ctx.vision.go("capturing", f"{doing} with the {end} cameras")
        cap = ctx.world.stereo_capture(end)
        ctx.world.idle(STEREO_LOOK_TIME, f"stereo {stage}")
        ctx.vision.go("processing", f"stereo pipeline ({stage})")
        if cap is None:
            return None
        if end not in ob.pipelines:
            from rocky7.rover.vision.pipeline import StereoPipeline

            ob.pipelines[end] = StereoPipeline(end)  # type: ignore[arg-type]
        ctx.metrics.stereo_frames += 1
        level = body_to_site(0.0, ctx.estimate.pitch, ctx.estimate.roll)
        return ob.pipelines[end].process(cap.left, cap.right, level_from_rover=level).elevation

    def _site_radius(self) -> float:
        """[m] how far a dig's hole may move: the position uncertainty's radius, at most ``SITE_MAX_MOVE``."""
        return min(reacquire_radius(float(self.ctx.estimate.sigma_xy)), SITE_MAX_MOVE)

    def _dig_site(self, goal: np.ndarray, what: str) -> Generator[None, None, None]:
        """One look at a dig's hole (``manipulation.dig_site``) when the front cameras see it from here
        (``SITE_VIEW``) and fewer than ``MAX_SITE_LOOKS`` were taken; raises :class:`_SiteMoved` with the moved
        hole's goal when a rock the scoop cannot take is in its way and clear soil is near."""
        ctx = self.ctx
        est = ctx.estimate.pose
        c, s_ = math.cos(est.heading), math.sin(est.heading)
        dx, dy = float(goal[0]) - est.x, float(goal[1]) - est.y
        xr, yr = c * dx + s_ * dy, -s_ * dx + c * dy  # rover frame (estimated)
        if self.site_looks >= MAX_SITE_LOOKS or not (SITE_VIEW[0] <= xr <= SITE_VIEW[1] and abs(yr) <= xr):
            return
        self.site_looks += 1
        radius = self._site_radius()
        site = dig_site(self._elevation("front", f"look at the hole of {what}", "dig site"), (xr, yr), radius)
        ctx.vision.go("idle", "dig site seen")
        yield
        if site is None or site.rock is None:
            ctx.emit("manipulation", "dig-site", f"{what}: " + ("the hole's ground not seen" if site is None
                     else "no rock the scoop cannot take seen in the hole's way"))
            return
        d, hgt, mass = site.rock
        rock = f"a rock about {d * 100:.0f} cm across and {hgt * 100:.0f} cm high (about {mass:.1f} kg)"
        if not site.clear:
            ctx.emit("manipulation", "dig-site", f"{what}: {rock} seen in the hole's way and no clear soil within "
                     f"{radius * 100:.0f} cm: digging as planned", diameter=d, height=hgt, mass=mass)
            return
        nx, ny = est.x + c * site.x - s_ * site.y, est.y + s_ * site.x + c * site.y
        ctx.emit("manipulation", "dig-site", f"{what}: {rock} seen in the hole's way: the hole moves "
                 f"{site.moved * 100:.0f} cm to ({nx:.2f}, {ny:.2f}) m, the nearest clear soil within the "
                 f"{radius * 100:.0f} cm a hole moves", x=nx, y=ny, moved=site.moved,
                 diameter=d, height=hgt, mass=mass)
        raise _SiteMoved(np.array([nx, ny, float(goal[2])]))

    def _room(self, goal: np.ndarray, dig_depth: float, what: str) -> np.ndarray | None:
        """The moved hole's goal when no stance about ``goal`` is clear on the hazard map and one about a point
        near it is (``manipulation.room_to_dig``, within the dig site's radius), else None."""
        ctx = self.ctx
        est = ctx.estimate.pose
        radius = self._site_radius()
        room = room_to_dig((float(goal[0]), float(goal[1])), est, ctx.hazard_memory,
                           dig_ahead=dig_reach_ahead(dig_depth + dig_plan_margin(dig_depth, low=self.dig_low)),
                           clearance=STANCE_CLEARANCE, max_move=radius)
        if room is None:
            return None
        x, y, moved = room
        ctx.emit("manipulation", "dig-site", f"{what}: no stance about the hole that the hazard map allows: the hole "
                 f"moves {moved * 100:.0f} cm to ({x:.2f}, {y:.2f}) m, the nearest point within the {radius * 100:.0f} "
                 "cm a hole moves where the vehicle can stand to dig", x=x, y=y, moved=moved)
        return np.array([x, y, float(goal[2])])

    def _look_at(self, target: np.ndarray) -> None:
        """One stereo look with the camera pair facing ``target`` (its hazards go into the hazard map)."""
        est = self.ctx.estimate.pose
        ahead = math.cos(est.heading) * (target[0] - est.x) + math.sin(est.heading) * (target[1] - est.y)
        self.ctx.perceive("front" if ahead >= 0.0 else "rear")
        if self.ctx.sensor_fault:
            raise Fault(f"{self.command.op}: {self.ctx.sensor_fault}", SENSOR_FAULT)

    def _drive_to(self, pose) -> Generator[None, None, None]:
        """Reach the stance ``pose`` by a navigation episode (``motion_handlers.Episode``: the goto's Fig. 6
        loop) to its lead point, ``STANCE_LEAD`` behind it along its heading (the turn onto the stance's line
        is made there, clear of what stands about the target), then the turn, drive and turn onto it
        (``moves_to_pose``) when the hazard map allows them.  Failing to arrive raises :class:`_Blocked` with
        the navigator's reason; from the lead point, the arm's own positioning (eqs. 1-9) does the rest."""
        from rocky7.rover.motion_handlers import Episode
        from rocky7.rover.navigation import Arrived

        f = (math.cos(pose.heading), math.sin(pose.heading))
        lead = (pose.x - STANCE_LEAD * f[0], pose.y - STANCE_LEAD * f[1])
        ep = Episode(self.ctx, lead, STANCE_TOLERANCE)
        r = None
        try:
            while (r := ep.step()) is None:
                yield
        finally:
            ep.close(isinstance(r, Arrived), "stance drive" if r is None else getattr(r, "reason", "arrived"),
                     f"{self.command.op}: stance drive over")
        if not isinstance(r, Arrived):
            if r.category == SENSOR_FAULT:
                raise Fault(f"{self.command.op}: {r.reason}", SENSOR_FAULT)
            raise _Blocked(f"no way to the stance: {r.reason}", None)
        # onto the stance, checked with the margin it was chosen with (STANCE_CLEARANCE: the hazards about the
        # target are those it was chosen clear of)
        try:
            yield from self._position(moves_to_pose(self.ctx.estimate.pose, pose, self.ctx.vehicle), STANCE_CLEARANCE)
        except _Blocked as b:
            self.ctx.emit("manipulation", "stance", f"{self.command.op}: onto the stance: {b.reason}; the arm's "
                          "positioning from here")

    def _position(self, motions, margin: float | None = None) -> Generator[None, None, None]:
        """Make positioning moves through ``ctx.move`` (checked with ``margin``, None: the hazard check's own);
        a refused or stopped one raises :class:`_Blocked`."""
        ctx = self.ctx
        for mot in motions:
            out = ctx.move(mot, margin=margin)
            if out.fault:
                raise Fault(f"{self.command.op}: {out.fault}", SENSOR_FAULT)
            if not out.completed:
                raise _Blocked(out.reason or "the move was refused", mot)
            yield

    def _reach_once(self, goal: np.ndarray, approach: np.ndarray, what: str, tilt_z: bool,
                    dig_depth: float | None, margin: float | None = None) -> Generator[None, None, ArmJoints]:
        ctx = self.ctx
        m = ctx.manipulation
        st = None
        if dig_depth is not None and self.site_looks == 0:
            yield from self._dig_site(goal, what)  # before positioning, when the hole is in view from here
        for rnd in range(MAX_ROUNDS + 1):
            est = ctx.estimate.pose
            pitch, roll = ctx.estimate.pitch, ctx.estimate.roll
            if dig_depth is not None:
                # the hole's bottom on the plane under the wheels, planned a little deeper (dig_plan_margin)
                zg = ground_plane_z(est, pitch, roll, float(goal[0]), float(goal[1]))
                extra = dig_plan_margin(dig_depth, low=self.dig_low)
                g_site = np.array([goal[0], goal[1], zg - dig_depth - extra])
                g_l = tilt_compensated(g_site, approach, est, pitch, roll)[0]
                a_l = np.asarray(approach, float)  # the scoop goes down; its exact angle does not matter
                surf = tilt_compensated(np.array([goal[0], goal[1], zg]), approach, est, pitch, roll)[0][2] - extra
                self._planned_drop = ArmGeometry().shoulder[2] - (surf + extra)  # the surface below the shoulder
            elif tilt_z:
                # the level arm model, asked for the goal as the tilted vehicle (accelerometers) must reach it
                g_l, a_l = tilt_compensated(goal, approach, est, pitch, roll)
                surf = tilt_compensated(np.array([goal[0], goal[1], 0.0]), approach, est, pitch, roll)[0][2]
            else:
                g_l, _ = tilt_compensated(goal, approach, est, pitch, roll)
                g_l, a_l, surf = np.array([g_l[0], g_l[1], goal[2]]), np.asarray(approach, float), 0.0
            st = settle(g_l, a_l, est, surface_z=surf)
            if st.done:
                break
            if rnd == MAX_ROUNDS:
                raise Fault(f"{what}: the vehicle could not be placed for the arm: after {MAX_ROUNDS} positioning "
                            "rounds the target is still off the arm's reach (wheel slip)", ARM_OUT_OF_REACH)
            plan = plan_reach(g_l, a_l, est, surface_z=surf, vehicle=ctx.vehicle)
            if rnd == 0:
                ctx.emit("manipulation", "reach-plan",
                         f"eqs. 1-9: alpha {math.degrees(plan.paper.alpha):+.1f} deg about the shoulder, "
                         f"drive {plan.paper.drive:+.3f} m; as Rocky 7 moves: "
                         + (", ".join(describe(mm) for mm in plan.motions) or "no move"),
                         alpha=plan.paper.alpha, drive=plan.paper.drive,
                         phi=plan.final.joints.phi, theta=plan.final.joints.theta, sigma=plan.final.joints.sigma)
            if m.state != "moving":
                m.go("moving", f"positioning the vehicle for the arm ({what})")
            yield from self._position(plan.motions, margin)
        assert st is not None and st.joints is not None
        if dig_depth is not None:
            yield from self._dig_site(goal, what)  # from the stance (a 10 cm hole is under the front: not seen)
        self.planned_pose = PlanarPose(est.x, est.y, 0.0, est.heading)
        self.goal, self.approach_vec = goal, approach
        ctx.world.idle(ARM_MOVE_TIME, "arm", motors_on=True)
        self._arm_out = True
        j = st.joints
        ctx.emit("manipulation", "arm", f"arm set: phi {math.degrees(j.phi):+.1f}, theta {math.degrees(j.theta):+.1f}, "
                 f"sigma {math.degrees(j.sigma):+.1f} deg (expected miss {st.miss * 1000:.1f} mm, approach off "
                 f"{math.degrees(st.approach_error):.1f} deg)", phi=j.phi, theta=j.theta, sigma=j.sigma, miss=st.miss)
        yield
        return j

    def _cameras(self) -> dict:
        """The rover's calibrated camera model (rocky7/data/camera_model.json), read once per run."""
        from rocky7.rover.calibration import load_model

        ob = self.onboard
        if "model" not in ob.pipelines:
            ob.pipelines["model"] = load_model()
        return ob.pipelines["model"]

    def product(self, name: str) -> Path | None:
        d = self.ctx.run_dir
        if d is None:
            return None
        p = Path(d) / name
        self.ctx.products.append(p)
        return p

    def draw_arm(self, joints: ArmJoints, title: str) -> None:
        p = self.product(f"arm-{self.command.id}.png")
        if p is None:
            return
        from rocky7.draw.science import draw_arm_pose

        self.ctx.pictures.draw(draw_arm_pose, self.planned_pose, joints, p, goal=self.goal, approach=self.approach_vec,
                               title=title)


def _reach_fault(err: ArmFault, what: str, dig_depth: float | None) -> str:
    """An arm fault of the positioning, in the planner's terms."""
    if err.reason is ArmFaultReason.TOO_DEEP:
        return f"{what}: {err.detail}"
    if err.reason is ArmFaultReason.OUT_OF_REACH:
        return f"{what}: out of reach: {err.detail}"
    return f"{what}: no approach for the arm"


def _guarded(ctx: Any, dig: Callable[[], Any], what: str) -> Any:
    """Run a dig whose scoop is lowered by a guarded move first: when the move finds the surface too low for
    the hole's bottom to be in the arm's reach from this stance (no soil moved yet), that is :class:`_NotHere`
    (another stance may do); every other science fault goes to the caller."""
    try:
        return dig()
    except ScienceFault as err:
        if err.reason is not ScienceFaultReason.DIG_OUT_OF_REACH:
            raise
        ctx.world.idle(ARM_MOVE_TIME, "guarded move of the scoop", motors_on=True)
        raise _NotHere(f"the scoop's guarded move found the ground lower than planned ({err.detail})",
                       f"{what}: {err}", err.drop) from None


def _science_category(err: Any) -> str:
    """The failure category of a science actuator's :class:`~rocky7.world.readings.ScienceFault`."""
    R = ScienceFaultReason
    return {R.DIG_INTO_ROCK: DIG_ROCK, R.DIG_OUT_OF_REACH: ARM_OUT_OF_REACH, R.DIG_TOO_DEEP: PLAN_INFEASIBLE,
            R.NO_SAMPLE: PLAN_INFEASIBLE, R.SCOOPS_BUSY: PLAN_INFEASIBLE, R.NO_SEISMOMETER: PLAN_INFEASIBLE,
            R.NOTHING_IN_VIEW: SCIENCE_POINTING, R.NO_SOIL: DIG_SOIL}[err.reason]


def _move_kind(m: Any) -> tuple[str, bool]:
    """(kind, positive) of a motion: a turn left or right, a straight forward or back."""
    return ("turn", m.angle > 0) if isinstance(m, Turn) else (type(m).__name__, getattr(m, "distance", 0.0) > 0)


def _compass(direction: float) -> str:
    """A site-frame direction [rad] as a compass point (+x east, +y north)."""
    names = ("east", "north-east", "north", "north-west", "west", "south-west", "south", "south-east")
    return names[int(round((direction % (2 * math.pi)) / (math.pi / 4))) % 8]


# ----------------------------------------------------------------------------- spectrometer


def _calibration_valid(onboard: Onboard, hw: Any, lst: float) -> bool:
    return (onboard.calibration is not None and onboard.calibration_time is not None
            and lst - onboard.calibration_time <= hw.max_calibration_age)


def _calibrate(op: _ScienceOp, reason: str) -> Generator[None, None, None]:
    ctx, hw = op.ctx, op.hw
    ctx.manipulation.go("calibrating", reason)
    lst = ctx.world.local_solar_time
    try:
        cal = hw.calibrate(CALIBRATION_POSE, lst, ctx.rng)
    except ScoopFault as err:
        raise Fault(f"spectrometer not calibrated: the white target cannot be deployed ({err.reason}); "
                    "calibrate spectrometer before digging", PLAN_INFEASIBLE) from None
    except SpectrometerFault as err:
        raise Fault(f"spectrometer not calibrated: {err}", SENSOR_FAULT) from None
    ctx.world.idle(CALIBRATION_TIME, "calibrate spectrometer", motors_on=True)
    op.onboard.calibration, op.onboard.calibration_time = cal, lst
    ctx.emit("manipulation", "calibrated", f"dark and white references taken ({reason})",
             illumination=cal.illumination, local_solar_time=lst)
    yield


@register_handler("calibrate_spectrometer")
class CalibrateSpectrometer(_ScienceOp):
    """``calibrate spectrometer``: dark reference, white target out (scoops through 360 deg), white reference."""

    def steps(self) -> Generator[None, None, None]:
        self.ctx.manipulation.go("moving", "arm to the calibration pose")
        self.ctx.world.idle(ARM_MOVE_TIME, "arm", motors_on=True)
        self._arm_out = True
        yield
        yield from _calibrate(self, "calibrate spectrometer command")


class _Pointing(_ScienceOp):
    """Shared by ``spectrometer`` and ``laser``: designate, aim, bring into reach, find the true view."""

    approach_kind = "side"
    verify_aim = True  # a reading of the ground beside the rock is a fault; the laser command records it instead
    aim_missed = False

    def point(self) -> Generator[None, None, Any]:
        """Designate, re-acquire, aim, bring into reach; for a rock, check the aim with the laser spot and
        try the next aim point (``manipulation.aim_candidates``) while the spot is not on the rock."""
        target = self.params.target
        designated = self.des = self.designation(target)
        self.designated_height = designated.height
        reacquired = None
        if self.des.kind == "rock":
            if FIX_BEFORE_POINTING:
                # the designation is in the lander's frame: take a fix from the lander to point in it
                why = self.ctx.localize()
                if why is not None:
                    self.ctx.emit("manipulation", "no-fix", f"no fix before pointing ({why}): dead reckoning")
                yield
            found = yield from self.reacquire(self.des)
            reacquired = None if found is self.des else found
        kind = getattr(self.params, "approach", self.approach_kind) or self.approach_kind
        self.kind = kind
        est0 = self.ctx.estimate.pose
        cands = (aim_candidates(designated, reacquired, (est0.x, est0.y)) if designated.kind == "rock"
                 else [designated])
        what = f"{self.command.op} {designated.name}"
        unreached: Fault | None = None
        checked = 0
        for k, cand in enumerate(cands):
            est = self.ctx.estimate.pose
            try:
                goal, a = spectrometer_aim(cand, kind, est)
            except ArmFault as err:
                raise Fault(f"{what}: no {kind} approach: {err.detail}", ARM_OUT_OF_REACH) from None
            try:
                joints = yield from self.reach(goal, a, what, des=cand, approach_kind=kind)
            except Fault as f:
                if f.category not in (ARM_OUT_OF_REACH, ARM_BLOCKED) or k == len(cands) - 1 and not checked:
                    raise
                unreached = unreached or f
                self.ctx.emit("manipulation", "laser-check", f"{what}: aim {k + 1} of {len(cands)} not reached ({f})",
                              on_target=False, aim=[cand.x, cand.y])
                continue
            checked += 1
            try:
                self.hw.point(joints)
            except ScienceFault as err:
                if cand.kind != "rock" or k == len(cands) - 1:
                    raise Fault(f"{what}: {err}", SCIENCE_POINTING) from None
                # the laser lights no surface the camera could see: this aim is a miss, try the next
                self.ctx.world.idle(2 * IMAGE_TIME, "laser on / off images")
                self.ctx.emit("manipulation", "laser-check", f"{what}: aim {k + 1} of {len(cands)}: no laser spot "
                              "seen", on_target=False, aim=[cand.x, cand.y])
                yield
                continue
            if cand.kind != "rock":
                break
            last_checked = (cand, joints)
            on, detail = self.laser_check(joints, cand, kind, a)
            self.ctx.emit("manipulation", "laser-check", f"{what}: aim {k + 1} of {len(cands)}: {detail}",
                          on_target=on, aim=[cand.x, cand.y])
            yield
            if on:
                break
        else:
            if not checked and unreached is not None:
                raise unreached
            if not self.verify_aim:  # `laser` images the spot wherever it is: the record says where
                self.des, self.joints = last_checked
                self.aim_missed = True
                self.hw.point(self.joints)  # back to the last aim the laser checked
                return
            raise Fault(f"{what}: the laser spot did not land on the rock from any of {len(cands)} aim points "
                        "(the reading would be of the ground beside it)", SCIENCE_POINTING)
        self.des = cand
        self.joints = joints

    def laser_check(self, joints: ArmJoints, cand: Designation, kind: str, approach: np.ndarray) -> tuple[bool, str]:
        """Shine the laser and image it (section 5), with a laser-off frame beside it; find the spot in the
        image and its range along the line of sight (``manipulation.laser_range``, body frame); on the rock
        when that range is within ``laser_on_target_range``."""
        ctx = self.ctx
        lst = ctx.world.local_solar_time
        ctx.vision.go("capturing", "laser spot check")
        shot, off = self.hw.laser_images(ctx.rng, lst)  # laser on, then off: the same camera
        end = shot.camera.split()[0]
        ctx.world.idle(2 * IMAGE_TIME, "laser on / off images")
        ctx.vision.go("idle", "laser images stored")
        self._last_shot = (joints, shot)
        cal = self._cameras()[end]
        uv = find_laser_spot(shot.image, off.image) if off.camera == shot.camera else None
        if uv is None:
            return False, f"no laser spot seen by the {shot.camera} camera"
        got = laser_range(uv, cal.left.K, cal.left.D, cal.rover_from_left, joints)
        if got is None:
            return False, f"the spot at pixel ({uv[0]:.0f}, {uv[1]:.0f}) is not on the line of sight"
        rng_, gap, spot_b = got
        on, why = laser_on_rock(rng_, spot_b, cand, self.designated_height, kind, approach)
        return on, f"{why}; rays {gap * 1000:.0f} mm apart"

    def reacquire(self, des: Designation) -> Generator[None, None, Designation]:
        """One stereo look at the designated rock; aim at what the rover's own cameras see there."""
        from rocky7.rover.manipulation import find_rock

        ctx = self.ctx
        est = ctx.estimate.pose
        c, s_ = math.cos(est.heading), math.sin(est.heading)
        dx, dy = des.x - est.x, des.y - est.y
        xr, yr = c * dx + s_ * dy, -s_ * dx + c * dy  # rover frame (estimated)
        end = "front" if xr >= 0 else "rear"
        sign = 1.0 if end == "front" else -1.0  # the rear pair's travel frame is a half turn
        elevation = self._elevation(end, f"re-acquire {des.name}", "science re-acquisition")
        found = None
        if elevation is not None:
            radius = reacquire_radius(float(ctx.estimate.sigma_xy))
            found = find_rock(elevation, (sign * xr, sign * yr), des.height, search_radius=radius,
                              expected_diameter=des.diameter)
        ctx.vision.go("idle", "re-acquisition done")
        if found is None:
            ctx.emit("vision", "reacquire", f"{des.name} not found in the stereo elevation map: aiming at the designation")
            yield
            return des
        fx, fy = sign * found.x, sign * found.y  # back to the rover frame
        nx, ny = est.x + c * fx - s_ * fy, est.y + s_ * fx + c * fy
        ctx.emit("vision", "reacquire", f"{des.name} found by stereo {math.hypot(nx - des.x, ny - des.y) * 100:.0f} cm "
                 f"from the designation ({found.cells} cells, {found.height * 100:.0f} cm high, ground "
                 f"{found.ground * 100:+.0f} cm)", x=nx, y=ny, height=found.height, ground=found.ground,
                 offset=math.hypot(nx - des.x, ny - des.y))
        yield
        return Designation(des.name, nx, ny, "rock", des.diameter, found.height, found.ground)

    def laser_shot(self, label: str) -> dict[str, Any]:
        """Image the 680 nm spot (section 5); the record of where the reading was taken."""
        ctx = self.ctx
        last = getattr(self, "_last_shot", None)
        if last is not None and last[0] is self.joints:
            shot = last[1]  # the image of the aim's check is the record
        else:
            ctx.vision.go("capturing", "laser spot image")
            shot = self.hw.laser_image(ctx.rng, ctx.world.local_solar_time)
            ctx.world.idle(IMAGE_TIME, "laser image")
            ctx.vision.go("idle", "laser image stored")
        info = {"pixel": shot.target_pixel, "visible": shot.laser_visible, "camera": shot.camera}
        p = self.product(f"laser-{self.command.id}.png")
        if p is not None:
            from rocky7.draw.science_run import save_laser_image

            save_laser_image(shot.image, shot.target_pixel, p, visible=shot.laser_visible, label=label)
        return info


@register_handler("laser")
class Laser(_Pointing):
    """``laser T``: point the spectrometer path at T, shine the 680 nm laser, image the spot."""

    verify_aim = False

    def steps(self) -> Generator[None, None, None]:
        yield from self.point()
        self.ctx.manipulation.go("imaging", "laser on")
        info = self.laser_shot(f"laser on {self.des.name}")
        self.ctx.emit("vision", "laser-spot", ("" if info["visible"] else " (not visible in the image)")
                      + (" - not on the rock from any aim point" if self.aim_missed else ""),
                      pixel=info["pixel"], visible=info["visible"], camera=info["camera"])
        yield


@register_handler("spectrometer")
class SpectrometerReading(_Pointing):
    """``spectrometer T [approach down|side]``: reach, point, calibrate if needed, measure, match, record."""

    def steps(self) -> Generator[None, None, None]:
        ctx, hw, ob = self.ctx, self.hw, self.onboard
        lst = ctx.world.local_solar_time
        if not _calibration_valid(ob, hw, lst) and ob.holding is not Holding.NOTHING:
            raise Fault("spectrometer not calibrated: the white target cannot be deployed while the scoops hold "
                        f"{ob.holding.value}; calibrate spectrometer before digging", PLAN_INFEASIBLE)
        yield from self.point()
        lst = ctx.world.local_solar_time
        if not _calibration_valid(ob, hw, lst):
            why = "no calibration yet" if ob.calibration is None else "calibration older than 30 min"
            yield from _calibrate(self, f"calibrate if needed: {why}")
        ctx.manipulation.go("measuring", f"spectrum of {self.des.name}")
        info = self.laser_shot(f"spectrometer on {self.des.name}")
        lst = ctx.world.local_solar_time
        try:
            reading = hw.spectrum(ob.calibration, lst, ctx.rng)
        except SpectrometerFault as err:
            raise Fault(f"spectrometer: {err}", SENSOR_FAULT) from None
        ctx.world.idle(SPECTRUM_TIME, "spectrum", motors_on=False)
        if ob.matcher is None:
            from rocky7.science.matching import Matcher

            ob.matcher = Matcher(hw.library)
        match = ob.matcher.match(reading.reflectance)
        ctx.metrics.spectrometer_readings += 1
        # what the rover found; the judge (rocky7/harness/judge.py) adds what the spot really was on
        ctx.emit("manipulation", "spectrum",
                 f"{self.des.name}: best match {match.name} (score {math.degrees(match.score):.2f} deg, confidence "
                 f"{match.confidence:.2f})", best=match.name, score=match.score, confidence=match.confidence,
                 laser_pixel=info["pixel"], target=self.des.name, approach=self.kind, local_solar_time=lst)
        self.draw_arm(self.joints, f"spectrometer on {self.des.name} (approach {self.kind})")
        yield


# ----------------------------------------------------------------------------- dig, dump, burial


@register_handler("dig")
class Dig(_ScienceOp):
    """``dig T depth D``: reach the spot, dig in clamshell passes; the clamshell then holds the sample."""

    def steps(self) -> Generator[None, None, None]:
        ctx, hw, ob = self.ctx, self.hw, self.onboard
        if ob.holding is not Holding.NOTHING:
            raise Fault(f"dig: the scoops already hold {ob.holding.value}; dump it first", PLAN_INFEASIBLE)
        des = self.designation(self.params.target)
        depth = float(self.params.depth)
        goal, a = dig_goal(des.x, des.y, 0.0)

        def act(j: ArmJoints) -> Any:
            ctx.manipulation.go("digging", f"dig {depth * 100:.1f} cm")
            return _guarded(ctx, lambda: hw.dig(j, depth), "dig")

        try:
            joints = yield from self.reach(goal, a, f"dig {des.name}", dig_depth=depth, act=act)
        except ScienceFault as err:
            ctx.world.idle(DIG_PASS_TIME * err.passes, "dig", motors_on=True)
            ctx.metrics.digs_failed += 1
            raise Fault(f"dig: {err}", _science_category(err)) from None
        rec = self.acted
        ctx.world.idle(DIG_PASS_TIME * rec.passes, "dig", motors_on=True)
        ob.holding = Holding.SOIL
        ctx.metrics.digs_ok += 1
        ctx.metrics.extra["sample_m3"] = rec.sample
        ctx.emit("manipulation", "dug", f"{rec.depth * 100:.1f} cm in {rec.passes} passes; the clamshell holds "
                 f"{rec.sample * 1e6:.0f} cm^3", depth=rec.depth, sample=rec.sample, passes=rec.passes)
        ctx.manipulation.go("holding", "sample in the clamshell")
        self.draw_arm(joints, f"dig {des.name} {depth * 100:.0f} cm")
        yield


@register_handler("dump")
class Dump(_ScienceOp):
    """``dump sample``: near the lander, deliver it to the lander; elsewhere drop it in front of the rover."""

    def steps(self) -> Generator[None, None, None]:
        ctx, hw, ob = self.ctx, self.hw, self.onboard
        if ob.holding is not Holding.SOIL:
            raise Fault(f"dump: no sample held (the scoops hold {ob.holding.value})", PLAN_INFEASIBLE)
        goal, a, to_lander = dump_goal(ctx.estimate.pose, tuple(ctx.settings.lander))
        joints = yield from self.reach(goal, a, "dump at the lander" if to_lander else "dump", tilt_z=False)
        ctx.manipulation.go("dumping", "opening the clamshell" + (" over the lander" if to_lander else ""))
        try:
            rec = hw.dump(joints)
        except ScienceFault as err:
            raise Fault(f"dump: {err}", _science_category(err)) from None
        ob.holding = Holding.NOTHING
        ctx.world.idle(ARM_MOVE_TIME / 2, "dump", motors_on=True)
        # where it fell and whether it reached the lander: the judge's (rocky7/harness/judge.py)
        ctx.emit("manipulation", "dumped", f"{rec.volume * 1e6:.0f} cm^3", volume=rec.volume)
        yield


@register_handler("bury_seismometer")
class BurySeismometer(_ScienceOp):
    """``bury seismometer at P depth D``: dig the hole, grasp the 5 cm cylinder, place it, back-fill."""

    def steps(self) -> Generator[None, None, None]:
        ctx, hw, ob = self.ctx, self.hw, self.onboard
        if not ob.seismometer_aboard:
            b = ob.seismometer_at
            where = f" (it is buried at ({b[0]:.2f}, {b[1]:.2f}) m)" if b is not None else ""
            raise Fault(f"bury seismometer: no seismometer aboard, the rover carries one{where}", PLAN_INFEASIBLE)
        if ob.holding is not Holding.NOTHING:
            raise Fault(f"bury seismometer: the scoops hold {ob.holding.value}; dump it first", PLAN_INFEASIBLE)
        p = self.params.at
        depth = float(self.params.depth)
        goal, a = dig_goal(float(p.x), float(p.y), 0.0)

        def act(j: ArmJoints) -> Any:
            ctx.manipulation.go("digging", f"hole {depth * 100:.0f} cm for the seismometer")
            return _guarded(ctx, lambda: hw.bury_seismometer(j, depth), "bury seismometer")

        try:
            joints = yield from self.reach(goal, a, "bury seismometer", dig_depth=depth, act=act)
        except ScienceFault as err:
            ctx.metrics.digs_failed += int(err.dig_failed)
            raise Fault(f"bury seismometer: {err}", _science_category(err)) from None
        rec = self.acted
        ob.seismometer_aboard, ob.seismometer_at = False, (float(self.goal[0]), float(self.goal[1]))  # the hole dug
        ctx.world.idle(DIG_PASS_TIME * rec.passes, "dig hole", motors_on=True)
        yield
        ctx.manipulation.go("grasping", "tongs on the 5 cm seismometer")
        ctx.world.idle(GRASP_TIME + ARM_MOVE_TIME, "grasp seismometer", motors_on=True)
        yield
        ctx.manipulation.go("placing", "seismometer into the hole")
        ctx.world.idle(GRASP_TIME + ARM_MOVE_TIME, "place seismometer", motors_on=True)
        yield
        ctx.manipulation.go("digging", "back-filling")
        ctx.world.idle(DIG_PASS_TIME * rec.passes, "back-fill", motors_on=True)
        # where it lies and how deep under the soil: the judge's burial check (rocky7/harness/judge.py)
        ctx.emit("manipulation", "buried", "seismometer placed and back-filled")
        self.draw_arm(joints, "bury seismometer")
        if not rec.covered:  # the cameras still see it over the back-filled hole
            raise Fault(f"bury seismometer: {rec.note}", DIG_SOIL)
        yield


# ----------------------------------------------------------------------------- images


@register_handler("image")
class Image(_ScienceOp):
    """``image closeup [at T]`` / ``image panorama`` / ``image stereo``: full-resolution frames saved."""

    uses_arm = False

    def steps(self) -> Generator[None, None, None]:
        ctx, hw = self.ctx, self.hw
        kind = self.params.kind
        lst = ctx.world.local_solar_time
        ctx.vision.go("capturing", f"{kind} image")
        if kind == "closeup":
            at = None
            if self.params.at is not None:
                d = self.designation(self.params.at)
                yield from self._into_view(d)
                if ctx.vision.state != "capturing":
                    ctx.vision.go("capturing", f"{kind} image")
                at = (d.x, d.y)
            shot = hw.closeup(ctx.rng, lst, at=at)
            ctx.world.idle(IMAGE_TIME, "image")
            ctx.emit("vision", "image", f"close-up, {shot.camera} camera, full resolution "
                     f"{shot.image.shape[1]}x{shot.image.shape[0]}"
                     + ("" if at is None or shot.target_pixel is not None else " (target not in view)"),
                     camera=shot.camera, target_pixel=shot.target_pixel)
            p = self.product(f"closeup-{self.command.id}.png")
            if p is not None:
                from rocky7.draw.science_run import save_image

                save_image(shot.image, p)
        elif kind == "panorama":
            front, rear = hw.panorama(ctx.rng, lst)
            ctx.world.idle(2 * IMAGE_TIME, "image")
            ctx.emit("vision", "image", "panorama: front and rear left cameras, full resolution")
            p = self.product(f"panorama-{self.command.id}.png")
            if p is not None:
                from rocky7.draw.science_run import save_panorama

                save_panorama([front.image, rear.image], ["front left", "rear left"], p)
        else:  # stereo
            cap = ctx.world.stereo_capture("front")
            ctx.world.idle(IMAGE_TIME, "image")
            ctx.emit("vision", "image", "stereo pair, front cameras, full resolution")
            if cap is not None:
                for side, im in (("left", cap.left), ("right", cap.right)):
                    p = self.product(f"stereo-{self.command.id}-{side}.png")
                    if p is not None:
                        from rocky7.draw.science_run import save_image

                        save_image(im, p)
        ctx.vision.go("idle", "image stored")
        yield

    def _into_view(self, d: Designation) -> Generator[None, None, None]:
        """Bring the target into a camera pair's view (``manipulation.view_plans``: the smallest turn either way,
        the front or the rear pair; a back-off then the turn; a turn to face it and a drive), the first plan whose
        moves the hazard map allows (``ctx.check``); a plan stopped on the way is planned again from where the
        rover then stands, ``VIEW_TRIES`` times at most."""
        ctx = self.ctx
        first: str | None = None
        stopped: set[tuple[str, bool]] = set()  # the kinds of move a rock stopped: (turn or straight, its sign)
        for _ in range(VIEW_TRIES):
            plans = view_plans((d.x, d.y), ctx.estimate.pose, self._cameras(), ctx.vehicle)
            if not plans:
                return
            if ctx.vision.state != "idle":
                ctx.vision.go("idle", "target out of view")
            chosen = None
            for plan in plans:
                if any(_move_kind(m) in stopped for m in plan):
                    continue  # a move that way was stopped by a rock the hazard map does not hold
                refusal = ctx.check(plan)
                if refusal is None:
                    chosen = plan
                    break
                first = first or refusal
            if chosen is None:
                raise Fault(f"image closeup at {d.name}: the target is out of the cameras' view and each of the "
                            f"{len(plans)} ways to bring it into view (turns either way, front or rear cameras, a "
                            f"back-off then a turn, a drive) would sweep the vehicle into a hazard (the first: "
                            f"{first})", ARM_BLOCKED)
            ctx.emit("vision", "into-view", f"{d.name} is out of the cameras' view: "
                     + ", ".join(describe(mm) for mm in chosen))
            try:
                yield from self._position(chosen)
            except _Blocked as b:
                first = first or b.reason
                if b.motion is not None:
                    stopped.add(_move_kind(b.motion))
                continue
        if view_plans((d.x, d.y), ctx.estimate.pose, self._cameras(), ctx.vehicle):
            raise Fault(f"image closeup at {d.name}: the target is out of the cameras' view and the moves to see it "
                        f"were stopped ({first})", ARM_BLOCKED)

    def finish(self, status: Status) -> None:
        if self.ctx.vision.state == "capturing":
            self.ctx.vision.go("idle", f"image {status.value}")


__all__ = ["CalibrateSpectrometer", "SpectrometerReading", "Laser", "Dig", "Dump", "BurySeismometer", "Image",
           "onboard", "Fault"]
