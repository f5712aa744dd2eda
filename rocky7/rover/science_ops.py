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
* the world (:class:`rocky7.world.science.ScienceWorld`, one per run, kept beside ``ctx.world`` in
  :func:`run_science`'s weak map -- nothing is added to the executive's or the world's objects) does
  what physically happens with the commanded joints at the TRUE pose: the soil removed, the spot the
  spectrometer really sees, the images.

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
aim point is tried while it is off the rock (``_Pointing.point``, ``laser_check``).  Each reading is judged, for the record only,
against the designated rock's true material: a spot on the soil beside the rock is a failed
identification (``on_target`` gives the fraction of the spot on the rock).

Products (only when the run has a folder, ``ctx.run_dir``): ``spectra.csv`` (one row per reading: true
material vs best match, score, confidence, spot), ``spectrum-<id>.png`` (spectrum against its best match),
``arm-<id>.png`` (arm pose), ``laser-<id>.png`` (the imaged 680 nm spot), ``hole-<id>.png`` (the dug
hole), ``closeup-<id>.png``, ``panorama-<id>.png``, ``stereo-<id>-left.png`` / ``-right.png``.  Drawing
is done by :mod:`rocky7.draw` (imported only when a product is written); the onboard decisions never
depend on it.

Timing (project choices, the paper gives none): arm move ``ARM_MOVE_TIME``, one dig pass
``DIG_PASS_TIME``, a spectrum ``SPECTRUM_TIME``, the calibration sequence ``CALIBRATION_TIME``, an image
``IMAGE_TIME``, a grasp or a release ``GRASP_TIME``.  The motors are on during arm work.

Faults.  Every fault carries its :mod:`rocky7.failures` category (``Fault(message, category)``), is told in
the planner's terms (which rock stopped the positioning, "too low for a side approach -- try `approach
down`", how big the rock in the hole was) and is recorded as a ``fault`` event with the category.

Images.  ``image closeup [at T]``: the left camera of the pair that sees T (front first), at full
resolution (section 5); a T that neither pair sees is first brought into view (``manipulation.into_view``).  ``image panorama``: the left cameras of both pairs (front and rear: 2 x 120 deg
of the horizon) without turning the rover -- a turn would change the mission's path.  ``image stereo``:
both images of the front pair at full resolution.
"""

from __future__ import annotations

import csv
import math
import weakref
from collections.abc import Generator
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
from rocky7.hardware.arm import ArmJoints, PlanarPose
from rocky7.rover.executive import CommandBehaviour, Status, register_handler
from rocky7.rover.manipulation import (
    MAX_ROUNDS, aim_candidates, find_laser_spot, into_view, laser_on_rock, laser_range, dig_goal, dig_plan_margin,
    dump_goal, ground_plane_z, PositioningTooFar, plan_reach, reacquire_radius, settle, spectrometer_aim,
    tilt_compensated,
)
from rocky7.world.readings import Designation
from rocky7.hardware.scoops import Holding, ScoopFault
from rocky7.hardware.vehicle import Straight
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
# this far (one nominal translation, Table 5) and approach again once
GRASP_TIME = 10.0  # [s] close or open the tongs on the seismometer (project choice)
CALIBRATION_POSE = ArmJoints(phi=0.0, theta=math.radians(45.0), sigma=math.radians(45.0))  # scoop axis straight
# down in front of the vehicle: the white target faces the sky (project choice)

SPECTRA_COLUMNS = ("command", "src", "time_s", "local_solar_time_s", "target", "approach", "true_material",
                   "spot_material", "spot_fraction", "on_target", "best_match", "score_rad", "confidence", "margin_rad", "dust_fraction",
                   "matched", "second_match", "spot_x_m", "spot_y_m", "spot_z_m", "spot_distance_m",
                   "spot_diameter_m", "emission_angle_rad", "rock_id", "materials")


class Fault(Exception):
    """A fault of the running science command: its message (in the planner's terms) and its
    :mod:`rocky7.failures` category become the command's fault."""

    def __init__(self, message: str, category: str) -> None:
        from rocky7.failures import check_category

        super().__init__(message)
        self.category = check_category(category)


class _Blocked(Exception):
    """A positioning move that the executive refused or the world stopped (``reason`` says why)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


# ----------------------------------------------------------------------------- per-run state


@dataclass
class Onboard:
    """What the rover itself keeps between commands: its spectrometer calibration, its scoops as commanded."""

    calibration: Calibration | None = None
    calibration_time: float | None = None  # [s] local solar time of the white reference
    matcher: Any = None
    pipelines: dict = field(default_factory=dict)  # the rover's stereo pipelines for re-acquisition


@dataclass
class RunScience:
    world: Any  # rocky7.world.science.ScienceWorld (ground truth, world side)
    onboard: Onboard
    spectra_started: bool = False  # spectra.csv written by this run already


_RUNS: "weakref.WeakKeyDictionary[Any, RunScience]" = weakref.WeakKeyDictionary()


def run_science(ctx: Any) -> RunScience:
    """The science state of this run (created on first use, attached to the run's world)."""
    rs = _RUNS.get(ctx.world)
    if rs is None:
        from rocky7.world.science import ScienceWorld

        sw = ScienceWorld(ctx.world.terrain, sun=ctx.world.sun, lander=tuple(ctx.settings.lander))
        rs = RunScience(sw, Onboard())
        _RUNS[ctx.world] = rs
    return rs


# ----------------------------------------------------------------------------- the handlers' common outline


class _ScienceOp(CommandBehaviour):
    """start -> the steps generator; update -> one step; finish -> stow the arm and record the end."""

    uses_arm = True

    def start(self) -> Status | None:
        self.rs = run_science(self.ctx)
        self.sw = self.rs.world
        self.onboard = self.rs.onboard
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
            held = self.sw.scoops.holding is not Holding.NOTHING
            nxt = "holding" if held else "stowed"
            if m.state != nxt:
                m.go(nxt, f"{self.command.op} {status.value}: arm stowed")

    def steps(self) -> Generator[None, None, None]:  # pragma: no cover - every handler defines it
        raise NotImplementedError
        yield

    # ---- shared steps -----------------------------------------------------------------------------------
    def designation(self, target: Any) -> Designation:
        from rocky7.world.science import designate

        d = designate(self.ctx.world.terrain, target)
        if d is None:
            from rocky7.world.science import MEASURABLE_MIN_DIAMETER, MEASURABLE_MIN_HEIGHT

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
              approach_kind: str | None = None) -> Generator[None, None, ArmJoints]:
        """Bring ``goal`` into reach from wherever the rover stands, then set the arm (the one approach routine
        of every arm operation: section 4.5's vehicle rotation and eq. 9's drive, ``manipulation.plan_reach``).

        The goal is corrected for the vehicle's estimated tilt (``tilt_compensated``).  A dig (``dig_depth``
        given: ``goal`` is then the hole's centre on the ground) is aimed at the plane the wheels stand on
        (``ground_plane_z``), positioned ``dig_plan_margin`` deeper than its bottom so that slip and relief
        do not leave the bottom out of reach.  ``tilt_z=False`` keeps the goal's height (dumping: the
        clamshell opens in the air, only where matters).  Every positioning move goes through ``ctx.move``;
        when one is refused or stopped (a rock in the way) or no plan exists from here, the rover backs away
        once and plans again from there (another approach); then the fault says why in the planner's terms.
        """
        last: _Blocked | ArmFault | None = None
        for attempt in range(len(APPROACH_RETREATS) + 1):
            if attempt:
                back = APPROACH_RETREATS[attempt - 1]
                self.ctx.emit("manipulation", "re-approach",
                              f"{what}: {'positioning blocked' if isinstance(last, _Blocked) else 'no approach'} "
                              f"from here ({last}); backing {abs(back.distance):.2f} m to approach again")
                try:
                    yield from self._position([back])
                except _Blocked as b:
                    raise Fault(f"{what}: the approach is blocked ({last}) and backing away too ({b.reason})",
                                ARM_BLOCKED) from None
            try:
                j = yield from self._reach_once(goal, approach, what, tilt_z, dig_depth)
                return j
            except _Blocked as b:
                last = b
            except ArmFault as err:
                if isinstance(err, PositioningTooFar) or err.reason is ArmFaultReason.TOO_DEEP:
                    raise Fault(_reach_fault(err, what, dig_depth), ARM_OUT_OF_REACH) from None
                last = err
        if isinstance(last, _Blocked):
            raise Fault(f"{what}: no approach for the arm: positioning stopped ({last.reason})", ARM_BLOCKED)
        low = des is not None and des.kind == "rock" and approach_kind == "side"
        if low:
            raise Fault(f"{what}: the rock ({des.height * 100:.0f} cm high) is too low for a side approach from "
                        "where the rover can stand; try `approach down`", ARM_OUT_OF_REACH)
        raise Fault(f"{what}: no position of the vehicle brings the arm to the target along its approach",
                    ARM_OUT_OF_REACH)

    def _position(self, motions) -> Generator[None, None, None]:
        """Make positioning moves through ``ctx.move``; a refused or stopped one raises :class:`_Blocked`."""
        ctx = self.ctx
        for mot in motions:
            out = ctx.move(mot)
            if out.fault:
                raise Fault(f"{self.command.op}: {out.fault}", SENSOR_FAULT)
            if not out.completed:
                raise _Blocked(out.reason or "the move was refused")
            yield

    def _reach_once(self, goal: np.ndarray, approach: np.ndarray, what: str, tilt_z: bool,
                    dig_depth: float | None) -> Generator[None, None, ArmJoints]:
        ctx = self.ctx
        m = ctx.manipulation
        st = None
        for rnd in range(MAX_ROUNDS + 1):
            est = ctx.estimate.pose
            pitch, roll = ctx.estimate.pitch, ctx.estimate.roll
            if dig_depth is not None:
                # the hole's bottom on the plane under the wheels, planned a little deeper (dig_plan_margin)
                zg = ground_plane_z(est, pitch, roll, float(goal[0]), float(goal[1]))
                extra = dig_plan_margin(dig_depth)
                g_site = np.array([goal[0], goal[1], zg - dig_depth - extra])
                g_l = tilt_compensated(g_site, approach, est, pitch, roll)[0]
                a_l = np.asarray(approach, float)  # the scoop goes down; its exact angle does not matter
                surf = tilt_compensated(np.array([goal[0], goal[1], zg]), approach, est, pitch, roll)[0][2] - extra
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
                         + (", ".join(_describe(mm) for mm in plan.motions) or "no move"),
                         alpha=plan.paper.alpha, drive=plan.paper.drive,
                         phi=plan.final.joints.phi, theta=plan.final.joints.theta, sigma=plan.final.joints.sigma)
            if m.state != "moving":
                m.go("moving", f"positioning the vehicle for the arm ({what})")
            yield from self._position(plan.motions)
        assert st is not None and st.joints is not None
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

    def true_pose(self) -> np.ndarray:
        """The simulator's true 3-D pose, for the world side only."""
        return self.ctx.world.world_from_rover()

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


def _science_category(err: Any) -> str:
    """The failure category of a world-side :class:`~rocky7.world.science.ScienceFault`."""
    from rocky7.world.science import ScienceFaultReason as R

    return {R.DIG_INTO_ROCK: DIG_ROCK, R.DIG_OUT_OF_REACH: ARM_OUT_OF_REACH, R.DIG_TOO_DEEP: PLAN_INFEASIBLE,
            R.NO_SAMPLE: PLAN_INFEASIBLE, R.SCOOPS_BUSY: PLAN_INFEASIBLE, R.NO_SEISMOMETER: PLAN_INFEASIBLE,
            R.NOTHING_IN_VIEW: SCIENCE_POINTING, R.NO_SOIL: DIG_SOIL}[err.reason]


def _describe(m: Any) -> str:
    from rocky7.hardware.vehicle import describe

    return describe(m)


# ----------------------------------------------------------------------------- spectrometer


def _calibration_valid(onboard: Onboard, sw: Any, lst: float) -> bool:
    return (onboard.calibration is not None and onboard.calibration_time is not None
            and lst - onboard.calibration_time <= sw.instrument.config.max_calibration_age)


def _calibrate(op: _ScienceOp, reason: str) -> Generator[None, None, None]:
    ctx, sw = op.ctx, op.sw
    ctx.manipulation.go("calibrating", reason)
    tool = sw.tool(op.true_pose(), CALIBRATION_POSE)
    lst = ctx.world.local_solar_time
    try:
        cal = sw.dark_and_white(tool, lst, ctx.rng)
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
        from rocky7.world.science import ScienceFault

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
            tool = self.sw.tool(self.true_pose(), joints)
            try:
                view = self.sw.spectrometer_view(tool)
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
            last_checked = (cand, joints, view)
            on, detail = self.laser_check(view, joints, cand, kind, a)
            self.ctx.emit("manipulation", "laser-check", f"{what}: aim {k + 1} of {len(cands)}: {detail}",
                          on_target=on, aim=[cand.x, cand.y])
            yield
            if on:
                break
        else:
            if not checked and unreached is not None:
                raise unreached
            if not self.verify_aim:  # `laser` images the spot wherever it is: the record says where
                self.des, self.joints, view = last_checked
                self.aim_missed = True
                return view
            raise Fault(f"{what}: the laser spot did not land on the rock from any of {len(cands)} aim points "
                        "(the reading would be of the ground beside it)", SCIENCE_POINTING)
        self.des = cand
        self.joints = joints
        return view

    def laser_check(self, view: Any, joints: ArmJoints, cand: Designation, kind: str,
                    approach: np.ndarray) -> tuple[bool, str]:
        """Shine the laser and image it (section 5), with a laser-off frame beside it; find the spot in the
        image and its range along the line of sight (``manipulation.laser_range``, body frame); on the rock
        when that range is within ``laser_on_target_range``."""
        ctx = self.ctx
        lst = ctx.world.local_solar_time
        ctx.vision.go("capturing", "laser spot check")
        shot = self.sw.laser_image(self.true_pose(), view, ctx.rng, lst)
        end = shot.camera.split()[0]
        off = self.sw.closeup(self.true_pose(), ctx.rng, lst, at=tuple(view.spot.centre))  # the same camera
        ctx.world.idle(2 * IMAGE_TIME, "laser on / off images")
        ctx.vision.go("idle", "laser images stored")
        self._last_shot = (view, shot)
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
        from rocky7.hardware.vehicle import body_to_site

        ctx, ob = self.ctx, self.onboard
        est = ctx.estimate.pose
        c, s_ = math.cos(est.heading), math.sin(est.heading)
        dx, dy = des.x - est.x, des.y - est.y
        xr, yr = c * dx + s_ * dy, -s_ * dx + c * dy  # rover frame (estimated)
        end = "front" if xr >= 0 else "rear"
        sign = 1.0 if end == "front" else -1.0  # the rear pair's travel frame is a half turn
        ctx.vision.go("capturing", f"re-acquire {des.name} with the {end} cameras")
        cap = ctx.world.stereo_capture(end)
        ctx.world.idle(STEREO_LOOK_TIME, "stereo re-acquisition")
        ctx.vision.go("processing", "stereo pipeline (science re-acquisition)")
        found = None
        if cap is not None:
            if end not in ob.pipelines:
                from rocky7.rover.vision.pipeline import StereoPipeline

                ob.pipelines[end] = StereoPipeline(end)  # type: ignore[arg-type]
            ctx.metrics.stereo_frames += 1
            level = body_to_site(0.0, ctx.estimate.pitch, ctx.estimate.roll)
            res = ob.pipelines[end].process(cap.left, cap.right, level_from_rover=level)
            radius = reacquire_radius(float(ctx.estimate.sigma_xy))
            found = find_rock(res.elevation, (sign * xr, sign * yr), des.height, search_radius=radius)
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

    def laser_shot(self, view: Any, label: str) -> dict[str, Any]:
        """Image the 680 nm spot (section 5); the record of where the reading was taken."""
        ctx = self.ctx
        last = getattr(self, "_last_shot", None)
        if last is not None and last[0] is view:
            shot = last[1]  # the image of the aim's check is the record
        else:
            ctx.vision.go("capturing", "laser spot image")
            shot = self.sw.laser_image(self.true_pose(), view, ctx.rng, ctx.world.local_solar_time)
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
        view = yield from self.point()
        self.ctx.manipulation.go("imaging", "laser on")
        info = self.laser_shot(view, f"laser on {self.des.name}")
        c = view.spot.centre
        self.ctx.emit("vision", "laser-spot", f"680 nm spot at ({c[0]:.3f}, {c[1]:.3f}, {c[2]:.3f}) m"
                      + ("" if info["visible"] else " (not visible in the image)")
                      + (" - not on the rock from any aim point" if self.aim_missed else ""),
                      x=c[0], y=c[1], z=c[2], pixel=info["pixel"], visible=info["visible"], camera=info["camera"])
        yield


@register_handler("spectrometer")
class SpectrometerReading(_Pointing):
    """``spectrometer T [approach down|side]``: reach, point, calibrate if needed, measure, match, record."""

    def steps(self) -> Generator[None, None, None]:
        ctx, sw, ob = self.ctx, self.sw, self.onboard
        lst = ctx.world.local_solar_time
        if not _calibration_valid(ob, sw, lst) and sw.scoops.holding is not Holding.NOTHING:
            raise Fault("spectrometer not calibrated: the white target cannot be deployed while the scoops hold "
                        f"{sw.scoops.holding.value}; calibrate spectrometer before digging", PLAN_INFEASIBLE)
        view = yield from self.point()
        lst = ctx.world.local_solar_time
        if not _calibration_valid(ob, sw, lst):
            why = "no calibration yet" if ob.calibration is None else "calibration older than 30 min"
            yield from _calibrate(self, f"calibrate if needed: {why}")
        ctx.manipulation.go("measuring", f"spectrum of {self.des.name}")
        info = self.laser_shot(view, f"spectrometer on {self.des.name}")
        lst = ctx.world.local_solar_time
        try:
            reading = sw.measure(view, ob.calibration, lst, ctx.rng)
        except SpectrometerFault as err:
            raise Fault(f"spectrometer: {err}", SENSOR_FAULT) from None
        ctx.world.idle(SPECTRUM_TIME, "spectrum", motors_on=False)
        if ob.matcher is None:
            from rocky7.science.matching import Matcher

            ob.matcher = Matcher(sw.library)
        match = ob.matcher.match(reading.reflectance)
        true, on_target = self.truth(view)
        matched = match.name == true
        ctx.metrics.spectrometer_readings += 1
        ctx.metrics.spectrometer_matched += int(matched)
        c = view.spot.centre
        ctx.emit("manipulation", "spectrum",
                 f"{self.des.name}: best match {match.name} (score {math.degrees(match.score):.2f} deg, confidence "
                 f"{match.confidence:.2f}); true {true} " + ("[match]" if matched else "[MISMATCH]")
                 + ("" if on_target is None else f", {on_target:.0%} of the spot on the rock"),
                 best=match.name, true=true, spot_material=view.true_material, on_target=on_target,
                 score=match.score, confidence=match.confidence,
                 matched=matched, spot=[c[0], c[1], c[2]], laser_pixel=info["pixel"])
        self._write(view, match, matched, lst, true, on_target)
        p = self.product(f"spectrum-{self.command.id}.png")
        if p is not None:
            from rocky7.draw.science import draw_spectrum_match
            from rocky7.draw.science_run import spectrum_title

            ctx.pictures.draw(draw_spectrum_match, reading.wavelengths, reading.reflectance, match, sw.library, p,
                              true_material=true, title=spectrum_title(self.des.name, self.kind, lst))
        self.draw_arm(self.joints, f"spectrometer on {self.des.name} (approach {self.kind})")
        yield

    def truth(self, view: Any) -> tuple[str, float | None]:
        """(true material, fraction of the spot on the target rock) -- ground truth, for the record only.

        A rock target is judged against the rock the operators designated (the nearest rock to the mission's
        point, within its radius): a spot on the soil beside it is a failed identification.  A point target
        is judged against what the spot is mostly on.
        """
        target = self.params.target
        if isinstance(target, RockTarget):
            from rocky7.world.science import designated_rock

            rock = designated_rock(self.ctx.world.terrain, target)
            if rock is not None:
                return rock.material, float(view.rock_fractions.get(rock.id, 0.0))
        return view.true_material, None

    def _write(self, view: Any, match: Any, matched: bool, lst: float, true: str, on_target: float | None) -> None:
        d = self.ctx.run_dir
        if d is None:
            return
        path = Path(d) / "spectra.csv"
        new = not self.rs.spectra_started  # the first reading of this run starts the file afresh
        self.rs.spectra_started = True
        c = view.spot.centre
        row = [self.command.id, str(self.command.src), f"{self.ctx.now:.3f}", f"{lst:.3f}", self.des.name, self.kind,
               true, view.true_material, f"{view.fractions[view.true_material]:.4f}",
               "" if on_target is None else f"{on_target:.4f}", match.name, f"{match.score:.6f}",
               f"{match.confidence:.6f}", f"{match.margin:.6f}",
               "" if match.dust_fraction is None else f"{match.dust_fraction:.4f}", int(matched),
               match.ranked[1][0] if len(match.ranked) > 1 else "", f"{c[0]:.4f}", f"{c[1]:.4f}", f"{c[2]:.4f}",
               f"{view.spot.distance:.4f}", f"{math.sqrt(view.spot.minor_diameter * view.spot.major_diameter):.4f}",
               f"{view.spot.emission_angle:.4f}", "" if view.rock_id is None else view.rock_id,
               ";".join(f"{k}={v:.3f}" for k, v in sorted(view.fractions.items()))]
        with path.open("w" if new else "a", encoding="utf-8", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            if new:
                w.writerow(SPECTRA_COLUMNS)
            w.writerow(row)
        if path not in self.ctx.products:
            self.ctx.products.append(path)


# ----------------------------------------------------------------------------- dig, dump, burial


@register_handler("dig")
class Dig(_ScienceOp):
    """``dig T depth D``: reach the spot, dig in clamshell passes; the clamshell then holds the sample."""

    def steps(self) -> Generator[None, None, None]:
        from rocky7.world.science import ScienceFault

        ctx, sw = self.ctx, self.sw
        if sw.scoops.holding is not Holding.NOTHING:
            raise Fault(f"dig: the scoops already hold {sw.scoops.holding.value}; dump it first", PLAN_INFEASIBLE)
        des = self.designation(self.params.target)
        depth = float(self.params.depth)
        goal, a = dig_goal(des.x, des.y, 0.0)
        joints = yield from self.reach(goal, a, f"dig {des.name}", dig_depth=depth)
        ctx.manipulation.go("digging", f"dig {depth * 100:.1f} cm")
        try:
            rec = sw.dig(self.true_pose(), joints, depth)
        except ScienceFault as err:
            last = sw.record.digs[-1] if sw.record.digs else None
            passes = max(last.passes, 1) if last is not None else 1
            ctx.world.idle(DIG_PASS_TIME * passes, "dig", motors_on=True)
            ctx.metrics.digs_failed += 1
            self._draw(last)
            raise Fault(f"dig: {err}", _science_category(err)) from None
        ctx.world.idle(DIG_PASS_TIME * rec.passes, "dig", motors_on=True)
        ctx.metrics.digs_ok += 1
        ctx.metrics.extra["sample_m3"] = rec.sample
        ctx.emit("manipulation", "dug", f"{rec.depth * 100:.1f} cm in {rec.passes} passes; the clamshell holds "
                 f"{rec.sample * 1e6:.0f} cm^3", x=rec.x, y=rec.y, depth=rec.depth, removed=rec.removed,
                 sample=rec.sample, passes=rec.passes)
        ctx.manipulation.go("holding", "sample in the clamshell")
        self._draw(rec)
        self.draw_arm(joints, f"dig {des.name} {depth * 100:.0f} cm")
        yield

    def _draw(self, rec: Any) -> None:
        if rec is None or self.sw.last_patch is None:
            return
        p = self.product(f"hole-{self.command.id}.png")
        if p is None:
            return
        from rocky7.draw.science_run import draw_hole

        self.ctx.pictures.draw(draw_hole, self.sw.last_patch, p, dig=rec, title=f"dig at ({rec.x:.2f}, {rec.y:.2f}) m")


@register_handler("dump")
class Dump(_ScienceOp):
    """``dump sample``: near the lander, deliver it to the lander; elsewhere drop it in front of the rover."""

    def steps(self) -> Generator[None, None, None]:
        from rocky7.world.science import ScienceFault

        ctx, sw = self.ctx, self.sw
        if sw.scoops.holding is not Holding.SOIL:
            raise Fault(f"dump: no sample held (the scoops hold {sw.scoops.holding.value})", PLAN_INFEASIBLE)
        goal, a, to_lander = dump_goal(ctx.estimate.pose, tuple(ctx.settings.lander))
        joints = yield from self.reach(goal, a, "dump at the lander" if to_lander else "dump", tilt_z=False)
        ctx.manipulation.go("dumping", "opening the clamshell" + (" over the lander" if to_lander else ""))
        try:
            rec = sw.dump(self.true_pose(), joints)
        except ScienceFault as err:
            raise Fault(f"dump: {err}", _science_category(err)) from None
        ctx.world.idle(ARM_MOVE_TIME / 2, "dump", motors_on=True)
        ctx.metrics.extra["sample_returned"] = bool(rec.at_lander) or bool(ctx.metrics.extra.get("sample_returned"))
        ctx.metrics.extra["sample_returned_m3"] = (float(ctx.metrics.extra.get("sample_returned_m3", 0.0))
                                                   + (rec.lander_soil_gain if rec.at_lander else 0.0))
        ctx.emit("manipulation", "dumped", f"{rec.volume * 1e6:.0f} cm^3 at ({rec.x:.2f}, {rec.y:.2f}) m, "
                 f"{rec.distance_to_lander:.2f} m from the lander" + (" - sample returned" if rec.at_lander else ""),
                 x=rec.x, y=rec.y, volume=rec.volume, at_lander=rec.at_lander, lander_soil_gain=rec.lander_soil_gain)
        yield


@register_handler("bury_seismometer")
class BurySeismometer(_ScienceOp):
    """``bury seismometer at P depth D``: dig the hole, grasp the 5 cm cylinder, place it, back-fill."""

    def steps(self) -> Generator[None, None, None]:
        from rocky7.world.science import ScienceFault

        ctx, sw = self.ctx, self.sw
        if not sw.seismometer_aboard:
            b = sw.record.burial
            where = f" (it is buried at ({b.x:.2f}, {b.y:.2f}) m)" if b is not None else ""
            raise Fault(f"bury seismometer: no seismometer aboard, the rover carries one{where}", PLAN_INFEASIBLE)
        if sw.scoops.holding is not Holding.NOTHING:
            raise Fault(f"bury seismometer: the scoops hold {sw.scoops.holding.value}; dump it first", PLAN_INFEASIBLE)
        p = self.params.at
        depth = float(self.params.depth)
        goal, a = dig_goal(float(p.x), float(p.y), 0.0)
        joints = yield from self.reach(goal, a, "bury seismometer", dig_depth=depth)
        ctx.manipulation.go("digging", f"hole {depth * 100:.0f} cm for the seismometer")
        try:
            rec = sw.bury_seismometer(self.true_pose(), joints, depth)
        except ScienceFault as err:
            ctx.metrics.digs_failed += int(bool(sw.record.digs) and not sw.record.digs[-1].ok)
            raise Fault(f"bury seismometer: {err}", _science_category(err)) from None
        dig = sw.record.digs[-1]
        ctx.world.idle(DIG_PASS_TIME * dig.passes, "dig hole", motors_on=True)
        yield
        ctx.manipulation.go("grasping", "tongs on the 5 cm seismometer")
        ctx.world.idle(GRASP_TIME + ARM_MOVE_TIME, "grasp seismometer", motors_on=True)
        yield
        ctx.manipulation.go("placing", "seismometer into the hole")
        ctx.world.idle(GRASP_TIME + ARM_MOVE_TIME, "place seismometer", motors_on=True)
        yield
        ctx.manipulation.go("digging", "back-filling")
        ctx.world.idle(DIG_PASS_TIME * dig.passes, "back-fill", motors_on=True)
        ctx.metrics.burial_ok = bool(rec.ok)
        ctx.metrics.seismometer_cover_m = float(rec.cover)
        ctx.metrics.extra["seismometer_xy_m"] = [round(rec.x, 6), round(rec.y, 6)]
        ctx.emit("manipulation", "buried", f"seismometer at ({rec.x:.2f}, {rec.y:.2f}) m, bottom "
                 f"{rec.bottom_z * 100:.1f} cm, {rec.cover * 100:.1f} cm of soil above it"
                 + ("" if rec.ok else f" - NOT OK: {rec.note}"), x=rec.x, y=rec.y, bottom_z=rec.bottom_z,
                 cover=rec.cover, ok=rec.ok)
        pth = self.product(f"hole-{self.command.id}.png")
        if pth is not None and sw.last_patch is not None:
            from rocky7.draw.science_run import draw_hole

            ctx.pictures.draw(draw_hole, sw.last_patch, pth, dig=dig, burial=rec,
                              title=f"seismometer burial at ({rec.x:.2f}, {rec.y:.2f}) m")
        self.draw_arm(joints, "bury seismometer")
        if not rec.ok:
            raise Fault(f"bury seismometer: {rec.note}", DIG_SOIL)
        yield


# ----------------------------------------------------------------------------- images


@register_handler("image")
class Image(_ScienceOp):
    """``image closeup [at T]`` / ``image panorama`` / ``image stereo``: full-resolution frames saved."""

    uses_arm = False

    def steps(self) -> Generator[None, None, None]:
        ctx, sw = self.ctx, self.sw
        kind = self.params.kind
        lst = ctx.world.local_solar_time
        ctx.vision.go("capturing", f"{kind} image")
        T = self.true_pose()
        if kind == "closeup":
            at = None
            if self.params.at is not None:
                d = self.designation(self.params.at)
                moves = into_view((d.x, d.y), ctx.estimate.pose, self._cameras(), ctx.vehicle)
                if moves:
                    ctx.vision.go("idle", "target out of view")
                    ctx.emit("vision", "into-view", f"{d.name} is out of the cameras' view: "
                             + ", ".join(_describe(mm) for mm in moves))
                    try:
                        yield from self._position(moves)
                    except _Blocked as b:
                        raise Fault(f"image closeup at {d.name}: the target is out of the cameras' view and the "
                                    f"move to see it was stopped ({b.reason})", ARM_BLOCKED) from None
                    ctx.vision.go("capturing", f"{kind} image")
                    T = self.true_pose()
                at = (d.x, d.y, float(ctx.world.terrain.height_at(d.x, d.y)))
            shot = sw.closeup(T, ctx.rng, lst, at=at)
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
            shots = [sw.closeup(T, ctx.rng, lst, at=None)]
            from rocky7.world import camera as cam

            pair = cam.TRUE_PAIRS["rear"]
            rear = cam.render(ctx.world.terrain, pair.left, T @ pair.rover_from_left, rng=ctx.rng, sun_time=lst,
                              sun=ctx.world.sun)
            ctx.world.idle(2 * IMAGE_TIME, "image")
            ctx.emit("vision", "image", "panorama: front and rear left cameras, full resolution")
            p = self.product(f"panorama-{self.command.id}.png")
            if p is not None:
                from rocky7.draw.science_run import save_panorama

                save_panorama([shots[0].image, rear.image], ["front left", "rear left"], p)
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

    def finish(self, status: Status) -> None:
        if self.ctx.vision.state == "capturing":
            self.ctx.vision.go("idle", f"image {status.value}")


__all__ = ["CalibrateSpectrometer", "SpectrometerReading", "Laser", "Dig", "Dump", "BurySeismometer", "Image",
           "run_science", "Fault", "SPECTRA_COLUMNS"]
