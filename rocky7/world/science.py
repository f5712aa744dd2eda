"""The world side of Rocky 7's science operations: ground truth for digging, dumping, seismometer burial,
the spectrometer's view and the science images (paper sections 2 and 5).

Everything here is simulator truth.  The rover's onboard software (``rocky7.rover``) commands the arm
joints and the scoops and receives what the instruments return (a spectrum, an image, "the scoop
stalled"); it never reads what this module knows (which rock the spot is on, its material, the soil
surface).  The evaluation reads the records kept here (:class:`ScienceRecord`).

Where the arm really is.  The rover plans the arm from its *estimated* pose (``rocky7.rover.manipulation``);
the world puts the tool where the commanded joints put it from the *true* pose
(:func:`true_planar_pose` + :func:`~rocky7.hardware.arm.forward_kinematics`).  Localization error therefore
shows up as a dig in the wrong place or a spectrometer spot off the rock, as it would on Mars.

Digging (``dig``).  The clamshell holds 40 cm^3 (``SCOOP_CAPACITY``), far less than a hole, so a dig is
a series of passes (project choice, how a small clamshell digs): each pass opens the clamshell, lowers
the soil of the hole's disc (radius ``HOLE_RADIUS``) by one pass depth through the terrain's soil API
(``Terrain.remove_soil``), closes on it; every pass but the last is dumped on a spoil pile beside the hole
(``SPOIL_OFFSET`` to the rover's right of the hole, the left if rock is there), the last pass stays in the
clamshell as the sample.  The scoop finds the surface by touch (a guarded move: the joint current
rises when the scoop meets the soil; project choice), so the depth is measured from the true local
surface.  When a pass meets rock (``RockInTheWay``: an exposed rock cell in the disc or a buried part
reaching into the pass), :func:`scoop_can_take` decides: a pebble no wider than the clamshell's mouth
(``SCOOP_MOUTH``) goes with the pass's soil (the sample on the last pass, else the spoil pile); a heavier one
up to ``PUSH_MAX_MASS`` (the arm's push against sliding friction in Mars gravity) is pushed out of the hole;
either way it leaves the height field (``Terrain.take_rock``) and is recorded (:class:`PebbleRecord`,
``DigRecord.pebbles``; a pushed pebble is not drawn again at its new place, only recorded there).  Only a
bigger rock stops the dig: it faults with the rock's size and the depth reached; the soil already dug stays
on the spoil pile, the clamshell is empty.  Volume is conserved: removed = spoil + sample (the pebbles' own
volume is not counted as soil).

Dumping (``dump``).  The clamshell opens above the ground at the tool point; the sample falls as a
mound (``Terrain.deposit_soil``, radius ``DUMP_RADIUS``).  It "arrived at the lander" when the mound's
centre lies inside the lander's footprint (``terrain.lander_radius``, 0.75 m): the sample-return
check of issue 6, verified in the terrain by the soil volume gained inside that disc.

Seismometer burial (``bury_seismometer``).  Dig the hole (all passes to the spoil pile), take the 5 cm
cylinder (section 5) from its stowage with the tongs, lower it upright to the hole's bottom, release,
then scoop the spoil pile back (cell by cell, exactly what was piled) and back-fill the hole with it
(``deposit_soil`` over the hole): the height field rises by the spoil plus the volume the seismometer
displaces.  The end state (:class:`BurialRecord`) is the seismometer's position, its bottom and top
heights, and the soil above its top; it is checked (``ok``) when the instrument lies inside the hole
with at least ``MIN_COVER`` of soil above it.  The rover carries one seismometer: a second burial faults.
The record is the state at the run's end: a later dig or dump over the instrument changes the soil above
it, and the record (its ``surface_z``, ``cover``, ``ok``) is judged again after each.

Spectrometer target (``spectrometer_view``).  The line of sight from the aperture (the tool point,
along the approach vector) is marched through the height field to the first surface it meets: that
is the laser spot.  The field-of-view footprint there (:func:`~rocky7.science.spectrometer.spot_on_plane`)
is sampled on a polar grid and each sample looks up the terrain's per-cell rock index: the area
fractions of rock materials and soil make the :class:`~rocky7.science.spectrometer.Target`, with the
terrain's ``dust_coating`` and the true surface normal.  The material the spot is mostly on is the
largest area fraction; a reading of a designated rock is judged against that rock's material
(``rocky7/harness/judge.py``), so a spot that misses the rock is a failed identification.

What the rover commands (:class:`ScienceActuators`, ``World.instruments``): joint angles, a dig depth, a
release; each call reads the true pose itself and returns only what the rover could measure or see
(``rocky7.world.readings``).  The operators' designation of a rock carries the lander stereo's
range-dependent error (:func:`designation_sigma`, ``World.designation``).

Images.  Close-ups are the navigation cameras at full resolution (section 5: "we have directly extended
the navigation imaging for scientific use. Close-up, full resolution images"): the left camera of the
pair that sees the target, rendered by :mod:`rocky7.world.camera` at its full 320 x 240 (the stereo
pipeline works at 160 x 120).  The laser image is the same camera with the 680 nm spot added: the spot
is projected through the true lens, hidden when the terrain is in front of it (depth test), and drawn
as a Gaussian of ``LASER_SPOT_PX`` pixels whose brightness saturates the B/W CCD (project choice).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from collections.abc import Callable
from typing import Any

import numpy as np

from rocky7.constants import MAX_DIG_DEPTH, SEISMOMETER_DIAMETER
from rocky7.obstacles import (  # noqa: F401  (the one home of the size rules; re-exported for the science code)
    HOLE_RADIUS,
    MEASURABLE_MIN_DIAMETER,
    MEASURABLE_MIN_HEIGHT,
    PUSH_MAX_MASS,
    ROCK_DENSITY,
    SCOOP_MOUTH,
    measurable_rock,
    scoop_action,
)
from rocky7.hardware.arm import ArmGeometry, ArmJoints, ArmState, PlanarPose, forward_kinematics
from rocky7.hardware.scoops import SCOOP_CAPACITY, Holding, ScoopFault, ScoopState, SEISMOMETER_WIDTH
from rocky7.science.library import SpectralLibrary, load_library
from rocky7.science.spectrometer import (
    Calibration,
    Reading,
    Spectrometer,
    SpectrometerConfig,
    Spot,
    Target,
    spot_on_plane,
)
from rocky7.hardware.sun import SunModel
from rocky7.world.readings import BurialResult, DigResult, DumpResult, ScienceFault, ScienceFaultReason
from rocky7.world.terrain import NoSoilHere, RockInTheWay, Terrain, hull_volume

DIG_REACH_MARGIN = 0.015  # [m] project choice: the scoop cups' lips reach this far beyond the hub (the arm's 33 cm)
SPOIL_OFFSET = 0.12  # [m] project choice: spoil pile centre beside the hole, clear of it (0.035 + 0.05 < 0.12)
SPOIL_RADIUS = 0.05  # [m] project choice
DUMP_RADIUS = 0.03  # [m] project choice: a 40 cm^3 sample falls as a mound about 6 cm across
SEISMOMETER_HEIGHT = 0.05  # [m] project choice: section 5 gives only the 5 cm diameter; taken as tall as wide
MIN_COVER = 0.02  # [m] project choice: soil over the seismometer that shelters it from the wind (section 5)
LASER_SPOT_PX = 1.5  # [px] project choice: Gaussian sigma of the imaged 680 nm spot
LASER_PEAK_DN = 255.0  # [DN] project choice: the laser saturates the CCD at its centre
SPOT_SAMPLES_R = 8  # polar samples of the spectrometer footprint: radii
SPOT_SAMPLES_A = 24  # and angles (8 x 24 + 1 = 193 samples)
RAY_STEP = 0.002  # [m] line-of-sight march step (the terrain grid is 2 cm)
PATCH_RADIUS = 0.25  # [m] the terrain patch kept around a hole for its drawing
RAY_MAX = 1.5  # [m] farthest the spectrometer is taken to see a surface (project choice)


MAX_PEBBLES_PER_DIG = 20  # project choice: a bound on the pebbles one dig handles


def scoop_can_take(rock: Any) -> str | None:
    """What the scoop does with a rock in the hole: "lift" (no wider than ``SCOOP_MOUTH``: it goes with the
    pass's soil, into the sample or onto the spoil pile), "push" (heavier up to ``PUSH_MAX_MASS``, i.e. the
    arm's push ``ARM_PUSH_FORCE`` against sliding friction on Mars: pushed out of the hole), or None (the
    dig stops: ``dig.rock``)."""
    return scoop_action(rock.diameter, hull_volume(rock.vertices, rock.faces))


# ----------------------------------------------------------------------------- records (ground truth)


@dataclass(frozen=True)
class DigRecord:
    """One dig, as it happened in the terrain."""

    x: float  # [m] hole centre (the true tool point)
    y: float
    commanded_depth: float  # [m]
    depth: float  # [m] depth reached (= commanded when ok)
    surface_z: float  # [m] soil surface at the centre before digging
    removed: float  # [m^3] soil taken out of the hole
    spoil: float  # [m^3] of it put on the spoil pile
    sample: float  # [m^3] of it kept in the clamshell
    passes: int
    spoil_xy: tuple[float, float] | None
    ok: bool
    rock_id: int | None = None  # the rock met (ground truth), when not ok
    rock_material: str | None = None
    purpose: str = "sample"  # "sample" | "burial"
    pebbles: tuple["PebbleRecord", ...] = ()  # the small rocks the scoop took out of the hole


@dataclass(frozen=True)
class PebbleRecord:
    """A rock small enough for the scoop, met while digging (:func:`scoop_can_take`)."""

    rock_id: int
    diameter: float  # [m]
    height: float  # [m] above the soil
    mass: float  # [kg] hull volume x ROCK_DENSITY
    fate: str  # "sample" (in the clamshell), "spoil" (lifted onto the spoil pile), "pushed aside"
    to_xy: tuple[float, float]  # [m] where it went


@dataclass(frozen=True)
class DumpRecord:
    x: float  # [m] where the sample landed (tool point)
    y: float
    volume: float  # [m^3]
    distance_to_lander: float  # [m] from the lander's centre
    at_lander: bool  # inside the lander's footprint: a returned sample
    lander_soil_gain: float  # [m^3] soil volume gained inside the lander's footprint (terrain check)


@dataclass(frozen=True)
class BurialRecord:
    """The buried seismometer's end state in the terrain."""

    x: float  # [m] axis of the cylinder (the hole centre)
    y: float
    hole_depth: float  # [m]
    bottom_z: float  # [m] the cylinder's bottom (the hole's bottom)
    top_z: float  # [m] its top
    surface_z: float  # [m] soil surface above its axis after back-filling
    cover: float  # [m] soil above its top (surface_z - top_z)
    original_surface_z: float  # [m] the surface before the dig
    ok: bool  # inside the hole, upright, and at least MIN_COVER under the soil
    note: str = ""


@dataclass(frozen=True)
class SpectrometerView:
    """What the spectrometer really looks at (ground truth for one pointing)."""

    aperture: np.ndarray  # (3,) [m]
    line_of_sight: np.ndarray  # (3,) unit
    spot: Spot  # laser-marked centre and footprint
    target: Target  # materials by area, dust, normal
    true_material: str  # the largest area fraction (what the spot is mostly on)
    rock_id: int | None  # the rock under the spot centre, if any
    fractions: dict[str, float]  # area fractions by material
    rock_fractions: dict[int, float] = field(default_factory=dict)  # area fractions by rock id (soil left out)


@dataclass(frozen=True)
class HolePatch:
    """The height field around a hole before and after digging (for the drawing of the dug hole)."""

    before: np.ndarray  # (h, w) float32 [m]
    after: np.ndarray  # (h, w) float32 [m]
    x0: float  # [m] site x of the patch's first column edge
    y0: float  # [m] site y of its first row edge
    resolution: float  # [m]
    x: float  # [m] hole centre
    y: float


@dataclass
class ScienceRecord:
    """Everything the science operations did to the world (for the run summary and the tests)."""

    digs: list[DigRecord] = field(default_factory=list)
    dumps: list[DumpRecord] = field(default_factory=list)
    burial: BurialRecord | None = None
    readings: list[tuple[SpectrometerView, Reading]] = field(default_factory=list)  # each spectrum and what it
    # really looked at


# ----------------------------------------------------------------------------- helpers


def true_planar_pose(terrain: Terrain, x: float, y: float, heading: float) -> PlanarPose:
    """The arm equations' level vehicle at the TRUE pose: z = mean ground height under the six wheels
    (the rover frame's origin is on the ground; the same convention as ``camera.rover_pose_on_terrain``)."""
    from rocky7.hardware.vehicle import Vehicle

    w = Vehicle().wheel_positions
    c, s = math.cos(heading), math.sin(heading)
    px = np.clip(x + c * w[:, 0] - s * w[:, 1], 0.0, terrain.width - 1e-6)
    py = np.clip(y + s * w[:, 0] + c * w[:, 1], 0.0, terrain.length - 1e-6)
    return PlanarPose(float(x), float(y), float(np.mean(terrain.height_at(px, py))), float(heading))


def arm_in_world(world_from_rover: np.ndarray, joints: ArmJoints, arm: ArmGeometry = ArmGeometry()) -> ArmState:
    """Forward kinematics in the rover frame, carried into the site by the TRUE 3-D pose (4, 4)."""
    st = forward_kinematics(PlanarPose(0.0, 0.0, 0.0, 0.0), joints, arm)
    R, t = world_from_rover[:3, :3], world_from_rover[:3, 3]
    return ArmState(shoulder=R @ st.shoulder + t, tool=R @ st.tool + t, approach=R @ st.approach, link=R @ st.link,
                    plane_normal=R @ st.plane_normal)


def pose_heading(pose: PlanarPose | np.ndarray) -> float:
    if isinstance(pose, PlanarPose):
        return pose.heading
    return math.atan2(float(pose[1, 0]), float(pose[0, 0]))


def pose_matrix(pose: PlanarPose | np.ndarray) -> np.ndarray:
    """``world_from_rover`` (4, 4) of a level PlanarPose, or the matrix itself."""
    if isinstance(pose, PlanarPose):
        from rocky7.world.camera import rover_pose

        return rover_pose(pose.x, pose.y, pose.heading, pose.z)
    return np.asarray(pose, float)


def _soil_volume_in_disc(terrain: Terrain, x: float, y: float, radius: float) -> float:
    """[m^3] soil-surface volume (above z = 0) of the cells whose centres lie in the disc: a terrain check."""
    res = terrain.resolution
    i0, i1 = max(int((x - radius) / res) - 1, 0), min(int((x + radius) / res) + 1, terrain.nx - 1)
    j0, j1 = max(int((y - radius) / res) - 1, 0), min(int((y + radius) / res) + 1, terrain.ny - 1)
    if i1 < i0 or j1 < j0:
        return 0.0
    jj, ii = np.mgrid[j0 : j1 + 1, i0 : i1 + 1]
    sel = np.hypot((ii + 0.5) * res - x, (jj + 0.5) * res - y) <= radius
    return float(np.asarray(terrain.soil, dtype=float)[jj[sel], ii[sel]].sum() * res * res)


def march_line_of_sight(terrain: Terrain, origin: np.ndarray, direction: np.ndarray,
                        max_range: float = RAY_MAX, step: float = RAY_STEP) -> np.ndarray | None:
    """(3,) [m] first point where the ray from ``origin`` along ``direction`` meets the height field, or None.

    Vectorised march at ``step``, then the crossing is interpolated linearly between the two samples.
    An origin already below the surface returns the origin.
    """
    o = np.asarray(origin, float)
    v = np.asarray(direction, float)
    v = v / np.linalg.norm(v)
    t = np.arange(0.0, max_range + step, step)
    p = o[None, :] + t[:, None] * v[None, :]
    gap = p[:, 2] - terrain.height_at(p[:, 0], p[:, 1])  # > 0 above the surface
    below = np.flatnonzero(gap <= 0.0)
    if below.size == 0:
        return None
    k = int(below[0])
    if k == 0:
        return o.copy()
    g0, g1 = gap[k - 1], gap[k]
    f = g0 / (g0 - g1) if g0 != g1 else 1.0
    return p[k - 1] + f * (p[k] - p[k - 1])


def _footprint_samples(spot: Spot, normal: np.ndarray, line_of_sight: np.ndarray) -> np.ndarray:
    """(n, 3) points covering the spot's ellipse on the target plane, equal-area polar grid (+ centre)."""
    n = normal / np.linalg.norm(normal)
    v = line_of_sight / np.linalg.norm(line_of_sight)
    major = v - (v @ n) * n  # the line of sight projected on the plane: the stretched axis
    if np.linalg.norm(major) < 1e-9:
        major = np.cross(n, [1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.cross(n, [0.0, 1.0, 0.0])
    major /= np.linalg.norm(major)
    minor = np.cross(n, major)
    rr = np.sqrt((np.arange(SPOT_SAMPLES_R) + 0.5) / SPOT_SAMPLES_R)  # equal-area rings
    aa = 2.0 * np.pi * (np.arange(SPOT_SAMPLES_A) + 0.5) / SPOT_SAMPLES_A
    r, a = np.meshgrid(rr, aa, indexing="ij")
    u = (r * np.cos(a)).ravel() * spot.major_diameter / 2.0
    w = (r * np.sin(a)).ravel() * spot.minor_diameter / 2.0
    pts = spot.centre[None, :] + u[:, None] * major[None, :] + w[:, None] * minor[None, :]
    return pts


# ----------------------------------------------------------------------------- the world's science hardware


class ScienceWorld:
    """The arm's end effector, the spectrometer and the seismometer in the simulated world.

    ``scoops`` is the end effector's actuator state (commanded by the rover, physically here).
    ``record`` keeps the ground truth of every operation.  All randomness comes from the generator each
    call is given.
    """

    def __init__(self, terrain: Terrain, *, library: SpectralLibrary | None = None,
                 spectrometer: SpectrometerConfig | None = None, sun: SunModel | None = None,
                 lander: tuple[float, float] | None = None, arm: ArmGeometry | None = None) -> None:
        self.terrain = terrain
        self.library = library or load_library()
        self.instrument = Spectrometer(self.library, spectrometer or SpectrometerConfig())
        self.sun = sun or SunModel()
        self.lander = tuple(lander) if lander is not None else tuple(terrain.lander)
        self.arm = arm or ArmGeometry()
        self.scoops = ScoopState()
        self.seismometer_aboard = True
        self.record = ScienceRecord()
        self.last_patch: HolePatch | None = None
        self.view: SpectrometerView | None = None  # where the spectrometer looks now (set by ScienceActuators.point)

    # ---- the arm in the world --------------------------------------------------------------------
    def tool(self, true_pose: PlanarPose | np.ndarray, joints: ArmJoints) -> ArmState:
        """Where the commanded joints really put the tool: forward kinematics from the TRUE pose.

        ``true_pose`` is a level :class:`PlanarPose` or the true 3-D ``world_from_rover`` (4, 4) of the
        simulator (``World.world_from_rover()``): the arm then tilts with the body's pitch and roll.
        """
        if isinstance(true_pose, PlanarPose):
            return forward_kinematics(true_pose, joints, self.arm)
        return arm_in_world(np.asarray(true_pose, float), joints, self.arm)

    def _changed(self) -> None:
        from rocky7.world.camera import invalidate_render_cache

        invalidate_render_cache()  # the shaded terrain the cameras use is cached per terrain
        self._rejudge_burial()

    def _rejudge_burial(self) -> None:
        """The buried seismometer judged again on today's soil: a dig over it took its cover away (the summary
        kept the cover at burial), a dump over it added to it."""
        b = self.record.burial
        if b is None:
            return
        surface = self.surface_z(b.x, b.y)
        if surface == b.surface_z:
            return
        cover = surface - b.top_z
        ok = cover >= MIN_COVER - 1e-9
        note = ""
        if cover < 0.0:
            note = (f"a later dig uncovered the seismometer: its top is {-cover * 100:.1f} cm above the soil "
                    f"(need {MIN_COVER * 100:.0f} cm of soil over it)")
        elif not ok:
            note = (f"a later dig left only {cover * 100:.1f} cm of soil above the seismometer "
                    f"(need {MIN_COVER * 100:.0f} cm)")
        self.record.burial = replace(b, surface_z=surface, cover=cover, ok=ok, note=note)

    def _window(self, x: float, y: float, r: float) -> tuple[slice, slice]:
        res = self.terrain.resolution
        j0, j1 = max(int((y - r) / res), 0), min(int((y + r) / res) + 1, self.terrain.ny)
        i0, i1 = max(int((x - r) / res), 0), min(int((x + r) / res) + 1, self.terrain.nx)
        return slice(j0, j1), slice(i0, i1)

    def surface_z(self, x: float, y: float) -> float:
        return float(self.terrain.height_at(x, y))

    # ---- digging -----------------------------------------------------------------------------------
    def _spoil_site(self, x: float, y: float, heading: float) -> tuple[float, float]:
        right = np.array([math.sin(heading), -math.cos(heading)])
        return float(x + SPOIL_OFFSET * right[0]), float(y + SPOIL_OFFSET * right[1])

    def _put_spoil(self, x: float, y: float, heading: float, volume: float) -> tuple[float, float]:
        """Dump ``volume`` beside the hole (right of the rover, else left); returns where it went."""
        for side in (1.0, -1.0):
            sx, sy = self._spoil_site(x, y, heading if side > 0 else heading + math.pi)
            try:
                self.terrain.deposit_soil(sx, sy, SPOIL_RADIUS, volume)
                return sx, sy
            except NoSoilHere:
                continue
        raise ScienceFault(ScienceFaultReason.NO_SOIL, f"rock on both sides of the hole at ({x:.2f}, {y:.2f}) m")

    def _dig_hole(self, tool: ArmState, heading: float, depth: float, keep_sample: bool,
                  purpose: str) -> tuple[DigRecord, tuple[float, float] | None, float]:
        """Dig at the true tool point; returns the record, the spoil site and the spoil volume."""
        if not 0.0 < depth <= MAX_DIG_DEPTH + 1e-9:
            raise ScienceFault(ScienceFaultReason.DIG_TOO_DEEP, f"dig depth {depth * 100:.1f} cm")
        if self.scoops.holding is not Holding.NOTHING:
            raise ScienceFault(ScienceFaultReason.SCOOPS_BUSY, f"the scoops hold {self.scoops.holding.value}")
        x, y = float(tool.tool[0]), float(tool.tool[1])
        surface = self.surface_z(x, y)
        bottom = surface - depth
        # the guarded move found the surface; can the arm reach the bottom from the true shoulder?
        reach = float(np.linalg.norm(tool.shoulder - np.array([x, y, bottom])))
        if reach > self.arm.length + DIG_REACH_MARGIN:
            err = ScienceFault(ScienceFaultReason.DIG_OUT_OF_REACH,
                               f"the hole's bottom at ({x:.2f}, {y:.2f}) m, {depth * 100:.1f} cm deep, is "
                               f"{reach * 100:.1f} cm from the shoulder (arm {self.arm.length * 100:.0f} cm)")
            err.drop = float(tool.shoulder[2] - surface)
            raise err
        win = self._window(x, y, PATCH_RADIUS)
        patch_before = np.array(self.terrain.heights[win], dtype=np.float32)
        area = math.pi * HOLE_RADIUS ** 2
        n_pass = max(1, math.ceil(depth * area / SCOOP_CAPACITY - 1e-9))
        dz = depth / n_pass
        removed = spoil = 0.0
        done = 0.0
        spoil_xy: tuple[float, float] | None = None
        rock = None
        sample = 0.0
        pebbles: list[PebbleRecord] = []
        for k in range(n_pass):
            last = k == n_pass - 1
            v = None
            while v is None:
                try:
                    v = self.terrain.remove_soil(x, y, HOLE_RADIUS, dz)
                except RockInTheWay as hit:
                    fate = scoop_can_take(hit.rock)
                    if fate is None or len(pebbles) >= MAX_PEBBLES_PER_DIG:
                        rock = hit.rock
                        break
                    pebbles.append(self._take_pebble(hit.rock, fate, x, y, heading, in_sample=last and keep_sample))
            if rock is not None:
                break
            removed += v
            done += dz
            keep = min(v, SCOOP_CAPACITY) if (last and keep_sample) else 0.0
            to_pile = v - keep
            if to_pile > 0:
                spoil_xy = self._put_spoil(x, y, heading, to_pile)
                spoil += to_pile
            sample = keep
        self._changed()
        res = self.terrain.resolution
        self.last_patch = HolePatch(before=patch_before, after=np.array(self.terrain.heights[win], dtype=np.float32),
                                    x0=win[1].start * res, y0=win[0].start * res, resolution=res, x=x, y=y)
        ok = rock is None
        rec = DigRecord(x=x, y=y, commanded_depth=depth, depth=done, surface_z=surface, removed=removed,
                        spoil=spoil, sample=sample, passes=n_pass if ok else int(round(done / dz)),
                        spoil_xy=spoil_xy, ok=ok, rock_id=None if ok else rock.id,
                        rock_material=None if ok else rock.material, purpose=purpose, pebbles=tuple(pebbles))
        self.record.digs.append(rec)
        if not ok:
            mass = ROCK_DENSITY * float(hull_volume(rock.vertices, rock.faces))
            raise ScienceFault(ScienceFaultReason.DIG_INTO_ROCK,
                               f"a rock {rock.diameter * 100:.1f} cm across and {rock.height * 100:.1f} cm high "
                               f"(about {mass:.1f} kg), too big for the scoop to lift or push aside, at ({x:.2f}, "
                               f"{y:.2f}) m after {done * 100:.1f} of {depth * 100:.1f} cm")
        return rec, spoil_xy, spoil

    def _take_pebble(self, rock: Any, fate: str, x: float, y: float, heading: float, in_sample: bool) -> PebbleRecord:
        """Take a small rock out of the hole at (x, y): lifted with the pass's soil, or pushed aside."""
        vol = self.terrain.take_rock(rock.id)
        d = np.array([rock.x - x, rock.y - y])
        n = float(np.linalg.norm(d))
        u = d / n if n > 1e-6 else np.array([1.0, 0.0])
        if fate == "lift":
            fate = "sample" if in_sample else "spoil"  # with the soil of its pass
            to = (x, y) if in_sample else self._spoil_site(x, y, heading)
        else:
            fate = "pushed aside"
            r = HOLE_RADIUS + 0.5 * rock.diameter + self.terrain.resolution
            to = (float(x + r * u[0]), float(y + r * u[1]))
        return PebbleRecord(rock_id=int(rock.id), diameter=float(rock.diameter), height=float(rock.height),
                            mass=ROCK_DENSITY * vol, fate=fate, to_xy=(float(to[0]), float(to[1])))

    def dig(self, true_pose: PlanarPose | np.ndarray, joints: ArmJoints, depth: float) -> DigRecord:
        """Dig a sample hole ``depth`` [m] deep at the tool point; the clamshell then holds the sample.

        Raises :class:`ScienceFault` (rock met, out of reach, scoops busy); the record is kept either way.
        """
        tool = self.tool(true_pose, joints)
        try:
            self.scoops = self.scoops.open_clamshell()
        except ScoopFault as err:
            raise ScienceFault(ScienceFaultReason.SCOOPS_BUSY, str(err)) from None
        try:
            rec, _, _ = self._dig_hole(tool, pose_heading(true_pose), depth, keep_sample=True, purpose="sample")
        except ScienceFault:
            self.scoops = self.scoops.close_aperture()  # empty, closed
            raise
        self.scoops = self.scoops.scoop(rec.sample)
        return rec

    # ---- dumping --------------------------------------------------------------------------------------
    def dump(self, true_pose: PlanarPose | np.ndarray, joints: ArmJoints) -> DumpRecord:
        """Open the clamshell at the tool point: the sample falls on the ground there."""
        if self.scoops.holding is not Holding.SOIL:
            raise ScienceFault(ScienceFaultReason.NO_SAMPLE, f"the scoops hold {self.scoops.holding.value}")
        tool = self.tool(true_pose, joints)
        x, y = float(tool.tool[0]), float(tool.tool[1])
        lx, ly = self.lander
        r_l = float(self.terrain.lander_radius)
        before = _soil_volume_in_disc(self.terrain, lx, ly, r_l) if r_l > 0 else 0.0
        volume = self.scoops.sample_volume
        try:
            self.terrain.deposit_soil(x, y, DUMP_RADIUS, volume)
        except NoSoilHere:
            raise ScienceFault(ScienceFaultReason.NO_SOIL, f"the dump point ({x:.2f}, {y:.2f}) m is rock") from None
        self.scoops, _ = self.scoops.dump()
        self.scoops = self.scoops.close_aperture()
        self._changed()
        after = _soil_volume_in_disc(self.terrain, lx, ly, r_l) if r_l > 0 else 0.0
        dist = math.hypot(x - lx, y - ly)
        rec = DumpRecord(x=x, y=y, volume=volume, distance_to_lander=dist, at_lander=dist <= r_l,
                         lander_soil_gain=after - before)
        self.record.dumps.append(rec)
        return rec

    # ---- seismometer --------------------------------------------------------------------------------
    def bury_seismometer(self, true_pose: PlanarPose | np.ndarray, joints: ArmJoints, depth: float) -> BurialRecord:
        """Dig the hole, place the seismometer upright at its bottom, back-fill with the spoil."""
        if not self.seismometer_aboard:
            where = self.record.burial
            at = f" it is buried at ({where.x:.2f}, {where.y:.2f}) m" if where else ""
            raise ScienceFault(ScienceFaultReason.NO_SEISMOMETER, f"the rover carries one seismometer;{at}")
        if depth < SEISMOMETER_HEIGHT:
            raise ScienceFault(ScienceFaultReason.DIG_TOO_DEEP,
                               f"a {depth * 100:.1f} cm hole cannot hold the {SEISMOMETER_HEIGHT * 100:.0f} cm "
                               "seismometer under soil")
        tool = self.tool(true_pose, joints)
        try:
            self.scoops = self.scoops.open_clamshell()
        except ScoopFault as err:
            raise ScienceFault(ScienceFaultReason.SCOOPS_BUSY, str(err)) from None
        res = self.terrain.resolution
        win = self._window(float(tool.tool[0]), float(tool.tool[1]), SPOIL_OFFSET + SPOIL_RADIUS + 2 * res)
        before = np.array(self.terrain.soil[win], dtype=np.float64)  # to know exactly what the spoil pile is
        try:
            rec, spoil_xy, spoil = self._dig_hole(tool, pose_heading(true_pose), depth, keep_sample=False,
                                                   purpose="burial")
        except ScienceFault:
            self.scoops = self.scoops.close_aperture()
            raise
        x, y = rec.x, rec.y
        bottom = rec.surface_z - depth
        # grasp the 5 cm cylinder with the tongs, place it, release (section 5)
        self.scoops = self.scoops.close_aperture().to_gripper().grasp(SEISMOMETER_WIDTH, Holding.SEISMOMETER)
        self.seismometer_aboard = False
        self.scoops = self.scoops.release().close_aperture()
        # scoop the spoil pile back: exactly the cells it raised, by what they rose
        rise = np.asarray(self.terrain.soil[win], dtype=np.float64) - before
        jj, ii = np.nonzero(rise > 1e-7)
        taken = 0.0
        j_off, i_off = win[0].start, win[1].start
        for j, i in zip(jj.tolist(), ii.tolist()):  # the pile's few dozen cells (not a hot path)
            rise_ji = float(rise[j, i])
            j, i = j + j_off, i + i_off
            cx, cy = (i + 0.5) * res, (j + 0.5) * res
            if math.hypot(cx - x, cy - y) <= HOLE_RADIUS + res:
                continue  # the hole itself
            try:
                taken += self.terrain.remove_soil(cx, cy, res * 0.49, rise_ji)
            except RockInTheWay:
                continue
        # back-fill: the spoil plus the seismometer's displaced volume raise the hole's surface
        v_seis = math.pi * (SEISMOMETER_DIAMETER / 2.0) ** 2 * SEISMOMETER_HEIGHT
        self.terrain.deposit_soil(x, y, HOLE_RADIUS, taken + v_seis)
        self._changed()
        surface = self.surface_z(x, y)
        if self.last_patch is not None:
            lp = self.last_patch
            win = self._window(x, y, PATCH_RADIUS)
            self.last_patch = HolePatch(before=lp.before, after=np.array(self.terrain.heights[win], dtype=np.float32),
                                        x0=lp.x0, y0=lp.y0, resolution=lp.resolution, x=x, y=y)
        top = bottom + SEISMOMETER_HEIGHT
        cover = surface - top
        ok = cover >= MIN_COVER - 1e-9 and rec.ok
        note = "" if ok else f"only {cover * 100:.1f} cm of soil above the seismometer (need {MIN_COVER * 100:.0f} cm)"
        burial = BurialRecord(x=x, y=y, hole_depth=depth, bottom_z=bottom, top_z=top, surface_z=surface, cover=cover,
                              original_surface_z=rec.surface_z, ok=ok, note=note)
        self.record.burial = burial
        return burial

    # ---- spectrometer ------------------------------------------------------------------------------
    def sun_direction(self, local_solar_time: float) -> np.ndarray:
        return self.sun.direction(local_solar_time)

    def spectrometer_view(self, tool: ArmState) -> SpectrometerView:
        """The truth of what the aperture at ``tool`` looks at (laser spot, footprint, materials)."""
        hit = march_line_of_sight(self.terrain, tool.tool, tool.approach)
        if hit is None:
            raise ScienceFault(ScienceFaultReason.NOTHING_IN_VIEW,
                               f"no surface within {RAY_MAX:g} m along the line of sight")
        normal = self.terrain.normal_at(hit[0], hit[1])
        try:
            spot = spot_on_plane(tool.tool, tool.approach, hit, normal, self.instrument.config.fov_full_angle,
                                 self.instrument.config.aperture_diameter)
        except ValueError as err:
            raise ScienceFault(ScienceFaultReason.NOTHING_IN_VIEW, str(err)) from None
        pts = _footprint_samples(spot, normal, tool.approach)
        res = self.terrain.resolution
        i = np.clip((pts[:, 0] / res).astype(np.int64), 0, self.terrain.nx - 1)
        j = np.clip((pts[:, 1] / res).astype(np.int64), 0, self.terrain.ny - 1)
        rid = np.asarray(self.terrain.rock_id)[j, i]
        fractions: dict[str, float] = {}
        ids, counts = np.unique(rid, return_counts=True)
        for k, c in zip(ids.tolist(), counts.tolist()):
            name = self.terrain.settings.soil_material if k < 0 else self.terrain.rocks[k].material
            fractions[name] = fractions.get(name, 0.0) + c / rid.size
        rock_fractions = {int(k): c / rid.size for k, c in zip(ids.tolist(), counts.tolist()) if k >= 0}
        centre_rock = self.terrain.rock_at(spot.centre[0], spot.centre[1])
        true = max(sorted(fractions), key=lambda n: fractions[n])
        target = Target(materials=fractions, dust_coating=float(self.terrain.settings.dust_coating),
                        normal=tuple(float(c) for c in normal))
        return SpectrometerView(aperture=tool.tool.copy(), line_of_sight=tool.approach.copy(), spot=spot,
                                target=target, true_material=true,
                                rock_id=None if centre_rock is None else centre_rock.id, fractions=fractions,
                                rock_fractions=rock_fractions)

    def dark_and_white(self, tool: ArmState, local_solar_time: float, rng: np.random.Generator) -> Calibration:
        """The calibration sequence on the hardware: dark reference, white target out (scoops through
        360 deg), white reference, target stowed; the scoops end at the aperture angle."""
        from rocky7.science.spectrometer import calibration_sequence

        self.scoops, cal = calibration_sequence(self.instrument, self.scoops, self.sun_direction(local_solar_time),
                                                tool.approach, local_solar_time, rng)
        return cal

    def measure(self, view: SpectrometerView, calibration: Calibration | None, local_solar_time: float,
                rng: np.random.Generator) -> Reading:
        """A calibrated reading of the true target (SpectrometerFault without a valid calibration)."""
        if not self.scoops.aperture_open and self.scoops.holding is Holding.NOTHING and not self.scoops.target_deployed:
            self.scoops = self.scoops.open_aperture()
        return self.instrument.measure(self.scoops, calibration, view.target, self.sun_direction(local_solar_time),
                                       local_solar_time, rng, spot=view.spot)

    # ---- images -------------------------------------------------------------------------------------
    def closeup(self, true_pose: PlanarPose | np.ndarray, rng: np.random.Generator, local_solar_time: float,
                at: tuple[float, float, float] | None = None) -> "Closeup":
        """A full-resolution image from the left camera of the pair that sees ``at`` (front if neither)."""
        from rocky7.world import camera as cam

        wfr = pose_matrix(true_pose)
        chosen, pix = "front", None
        if at is not None:
            for end in ("front", "rear"):
                uv = self._project(wfr, end, np.asarray(at, float))
                if uv is not None:
                    chosen, pix = end, uv
                    break
        pair = cam.TRUE_PAIRS[chosen]
        r = cam.render(self.terrain, pair.left, wfr @ pair.rover_from_left, rng=rng, sun_time=local_solar_time,
                       sun=self.sun)
        return Closeup(image=r.image, depth=r.depth, camera=f"{chosen} left", target_pixel=pix)

    def _project(self, world_from_rover: np.ndarray, end: str, point: np.ndarray) -> tuple[float, float] | None:
        """Pixel of a site point in the ``end`` pair's left camera, None when outside the image."""
        from rocky7.world import camera as cam

        pair = cam.TRUE_PAIRS[end]
        cam_from_world = cam.invert(world_from_rover @ pair.rover_from_left)
        pc = cam_from_world[:3, :3] @ point + cam_from_world[:3, 3]
        if pc[2] <= 0:
            return None
        uv = pair.left.project(pc)
        if not np.all(np.isfinite(uv)):
            return None
        u, v = float(uv[0]), float(uv[1])
        if not (0 <= u <= pair.left.width - 1 and 0 <= v <= pair.left.height - 1):
            return None
        return u, v

    def laser_image(self, true_pose: PlanarPose | np.ndarray, view: SpectrometerView, rng: np.random.Generator,
                    local_solar_time: float) -> "Closeup":
        """The 680 nm spot imaged: a close-up with the spot drawn where the camera sees it (if it does)."""
        from rocky7.world import camera as cam

        shot = self.closeup(true_pose, rng, local_solar_time, at=tuple(view.spot.centre))
        if shot.target_pixel is None:
            return Closeup(image=shot.image, depth=shot.depth, camera=shot.camera, target_pixel=None,
                           laser_visible=False)
        u, v = shot.target_pixel
        end = shot.camera.split()[0]
        pair = cam.TRUE_PAIRS[end]
        wfr = pose_matrix(true_pose)
        cam_from_world = cam.invert(wfr @ pair.rover_from_left)
        pc = cam_from_world[:3, :3] @ view.spot.centre + cam_from_world[:3, 3]
        d_img = float(shot.depth[int(round(v)), int(round(u))])
        visible = not (math.isfinite(d_img) and d_img < pc[2] - 0.02)  # terrain in front of the spot hides it
        img = shot.image
        if visible:
            h, w = img.shape
            yy, xx = np.mgrid[0:h, 0:w]
            g = np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2.0 * LASER_SPOT_PX ** 2))
            img = np.clip(img.astype(np.float32) + g * LASER_PEAK_DN, 0, 255).astype(np.uint8)
        return Closeup(image=img, depth=shot.depth, camera=shot.camera, target_pixel=(u, v), laser_visible=visible)


class ScienceActuators:
    """The arm, the scoops, the spectrometer and the science cameras as the rover commands them.

    Commands in (joint angles, a dig depth, a release), observations out (a calibration, a spectrum, images,
    a :class:`~rocky7.world.readings.DigResult`...): every call uses the TRUE pose itself (``pose()``, the
    simulator's ``world_from_rover``), and nothing returned says where the tool really was or what it really
    touched.  The spectrometer's current aim (:meth:`point`) is kept here, world side; the truth of each
    reading goes to ``world.record.readings`` for the judge (``rocky7/harness/judge.py``).
    """

    def __init__(self, world: ScienceWorld, pose: Callable[[], np.ndarray]) -> None:
        self._w = world
        self._pose = pose

    @property
    def max_calibration_age(self) -> float:
        """[s] the spectrometer's dark and white references are valid this long (its configuration)."""
        return float(self._w.instrument.config.max_calibration_age)

    @property
    def library(self) -> SpectralLibrary:
        """The spectral library the rover's matcher carries (the same USGS / RELAB data)."""
        return self._w.library

    def calibrate(self, joints: ArmJoints, local_solar_time: float, rng: np.random.Generator) -> Calibration:
        """Dark reference, white target out, white reference with the arm at ``joints`` (ScoopFault when the
        scoops hold something, SpectrometerFault when the instrument cannot calibrate)."""
        return self._w.dark_and_white(self._w.tool(self._pose(), joints), local_solar_time, rng)

    def point(self, joints: ArmJoints) -> None:
        """Set the arm: the spectrometer looks along its axis from there (``ScienceFault`` NOTHING_IN_VIEW when
        its line of sight meets no surface: no laser spot can show)."""
        self._w.view = None
        self._w.view = self._w.spectrometer_view(self._w.tool(self._pose(), joints))

    def _aimed(self) -> SpectrometerView:
        if self._w.view is None:
            raise ScienceFault(ScienceFaultReason.NOTHING_IN_VIEW, "the arm is not pointed at anything")
        return self._w.view

    def laser_images(self, rng: np.random.Generator, local_solar_time: float) -> tuple[Closeup, Closeup]:
        """The 680 nm laser on and off: two frames of the camera that sees the spot (the spot drawn in the first)."""
        view = self._aimed()
        shot = self._w.laser_image(self._pose(), view, rng, local_solar_time)
        off = self._w.closeup(self._pose(), rng, local_solar_time, at=tuple(view.spot.centre))
        return shot, off

    def laser_image(self, rng: np.random.Generator, local_solar_time: float) -> Closeup:
        """One frame with the laser on."""
        return self._w.laser_image(self._pose(), self._aimed(), rng, local_solar_time)

    def spectrum(self, calibration: Calibration | None, local_solar_time: float, rng: np.random.Generator) -> Reading:
        """A reading of what the aperture looks at (SpectrometerFault without a valid calibration)."""
        view = self._aimed()
        reading = self._w.measure(view, calibration, local_solar_time, rng)
        self._w.record.readings.append((view, reading))
        return reading

    def dig(self, joints: ArmJoints, depth: float) -> DigResult:
        """Dig ``depth`` [m] at the tool point; ScienceFault (with ``passes``, the passes made) when it cannot."""
        try:
            rec = self._w.dig(self._pose(), joints, depth)
        except ScienceFault as err:
            err.passes = max(self._w.record.digs[-1].passes, 1) if self._w.record.digs else 1
            raise
        return DigResult(rec.depth, rec.passes, rec.sample)

    def dump(self, joints: ArmJoints) -> DumpResult:
        """Open the clamshell at the tool point."""
        return DumpResult(self._w.dump(self._pose(), joints).volume)

    def bury_seismometer(self, joints: ArmJoints, depth: float) -> BurialResult:
        """Dig the hole, place the seismometer, back-fill; ScienceFault (``dig_failed`` True when the hole's
        dig met rock) when it cannot."""
        try:
            rec = self._w.bury_seismometer(self._pose(), joints, depth)
        except ScienceFault as err:
            err.dig_failed = bool(self._w.record.digs) and not self._w.record.digs[-1].ok
            raise
        return BurialResult(self._w.record.digs[-1].passes, bool(rec.ok), rec.note)

    def hole_image(self) -> HolePatch | None:
        """The height field around the last hole before and after (the close-range stereo of the dig site)."""
        return self._w.last_patch

    def closeup(self, rng: np.random.Generator, local_solar_time: float,
                at: tuple[float, float] | None = None) -> Closeup:
        """A full-resolution frame of the left camera of the pair that sees the site point ``at`` (x, y) on the
        ground (front when neither does, or when ``at`` is None)."""
        p = None
        if at is not None:
            p = (float(at[0]), float(at[1]), float(self._w.terrain.height_at(float(at[0]), float(at[1]))))
        return self._w.closeup(self._pose(), rng, local_solar_time, at=p)

    def panorama(self, rng: np.random.Generator, local_solar_time: float) -> list[Closeup]:
        """The left cameras of both pairs at full resolution, front then rear (2 x 120 deg of the horizon)."""
        from rocky7.world import camera as cam

        wfr = self._pose()
        front = self._w.closeup(wfr, rng, local_solar_time, at=None)
        pair = cam.TRUE_PAIRS["rear"]
        rear = cam.render(self._w.terrain, pair.left, wfr @ pair.rover_from_left, rng=rng,
                          sun_time=local_solar_time, sun=self._w.sun)
        return [front, Closeup(image=rear.image, depth=rear.depth, camera="rear left", target_pixel=None)]


@dataclass(frozen=True)
class Closeup:
    image: np.ndarray  # (240, 320) uint8 [DN] full resolution
    depth: np.ndarray  # (240, 320) float32 [m] truth (not saved with the products)
    camera: str  # "front left" | "rear left"
    target_pixel: tuple[float, float] | None  # where the target / laser spot is in the image
    laser_visible: bool | None = None


def measurable(rock: Any) -> bool:
    """A rock the spectrometer can measure: ``MEASURABLE_MIN_DIAMETER`` across, ``MEASURABLE_MIN_HEIGHT`` high."""
    return bool(measurable_rock(float(rock.diameter), float(rock.height)))


def designated_rock(terrain: Terrain, target: Any) -> Any:
    """The rock a ``RockTarget`` names (ground truth): of the rocks the instrument can measure
    (:func:`measurable`), the one whose edge is nearest the mission's point, within its radius; None when
    there is none.  The one rule of ``rock near P within R`` (dsl/REFERENCE.md): the operators' designation,
    the goto to the rock and the judge of a reading all use it."""
    if not terrain.rocks:
        return None
    ok = measurable_rock(terrain.rock_diameter, terrain.rock_height) & ~terrain.rock_taken
    if not ok.any():
        return None
    d = np.maximum(np.hypot(terrain.rock_x - float(target.near_x), terrain.rock_y - float(target.near_y))
                   - 0.5 * terrain.rock_diameter, 0.0)
    d = np.where(ok, d, np.inf)
    i = int(np.argmin(d))
    if d[i] > float(target.within):
        return None
    return terrain.rocks[i]


def designate(terrain: Terrain, target: Any) -> Any:
    """The operators' designation of a ``RockTarget`` (see ``rocky7.rover.manipulation``): the rock of
    :func:`designated_rock`, as picked in the lander's images -- its position, size and height; None when
    there is no measurable rock there.  A ``PointTarget`` designates the ground at its point.
    The material is never part of it."""
    from rocky7.commands import RockTarget
    from rocky7.world.readings import Designation

    if not isinstance(target, RockTarget):
        return Designation(getattr(target, "name", None) or "point", float(target.x), float(target.y))
    r = designated_rock(terrain, target)
    if r is None:
        return None
    return Designation(target.name, float(r.x), float(r.y), "rock", float(r.diameter), float(r.height))


# The operators' designation error (DESIGN.md, "Operators' station": designations carry the error of the lander's
# stereo, not the truth).  bench/RESULTS-designation.md measured the lander-stereo designation of ground points
# (issue 16: 720 clicks per range on mars_nominal and vl2): median error 1.0 / 2.3 / 11.1 / 24.4 cm at
# 2 / 5 / 10 / 15 m, almost all of it along the line of sight (median range error 0.9 / 2.2 / 11.0 / 24.3 cm).
# The model: a normal error along the line of sight from the lander's camera head whose median |error| is
# DESIGNATION_K * r^2 (stereo range error grows with the square of the range), never below DESIGNATION_FLOOR.
DESIGNATION_K = 1.09e-3  # [1/m] least-squares fit of median |error| = K r^2 to the 5, 10 and 15 m rows
DESIGNATION_FLOOR = 0.010  # [m] the 2 m row's median error (below ~3 m the K r^2 law undershoots it)
_MEDIAN_ABS_NORMAL = 0.6744897501960817  # median of |N(0, 1)| (scipy.stats.halfnorm.median())


def designation_sigma(slant_range: float) -> float:
    """[m] standard deviation of the designation's error along the line of sight at ``slant_range`` [m] from the
    lander's camera head (the model above)."""
    return max(DESIGNATION_FLOOR, DESIGNATION_K * slant_range ** 2) / _MEDIAN_ABS_NORMAL


def designation_error(d: Any, lander: tuple[float, float], terrain: Terrain,
                      rng: np.random.Generator) -> tuple[float, float]:
    """(dx, dy) [m] site-frame error of the designated rock ``d``: one normal draw of
    :func:`designation_sigma` along the line of sight from the lander's head (``LANDER_MAST_HEIGHT`` above the
    ground at ``lander``) to the rock's top, projected on the ground.  The size and height are kept (the rover re-measures the height with its own stereo)."""
    from rocky7.world.lander_camera import LANDER_MAST_HEIGHT

    lx, ly = float(lander[0]), float(lander[1])
    head = np.array([lx, ly, float(terrain.height_at(lx, ly)) + LANDER_MAST_HEIGHT])
    top = np.array([d.x, d.y, float(terrain.height_at(d.x, d.y))])  # the height field holds the rock's top
    ray = top - head
    r = float(np.linalg.norm(ray))
    if r < 1e-9:
        return 0.0, 0.0
    e = float(rng.normal(0.0, designation_sigma(r)))
    return e * float(ray[0]) / r, e * float(ray[1]) / r


def summary_counts(record: ScienceRecord) -> dict[str, Any]:
    """The science fields of the run summary from the ground-truth record."""
    b = record.burial
    return {
        "digs_ok": sum(1 for d in record.digs if d.ok and d.purpose == "sample"),
        "digs_failed": sum(1 for d in record.digs if not d.ok),
        "burial_ok": None if b is None else bool(b.ok),
        "seismometer_cover_m": None if b is None else float(b.cover),
    }
